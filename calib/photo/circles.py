"""The circle-center bias: where the image of a round dot has its centroid.

A dot of radius r on a plate is the disk ``D = {C + s a + t b : s^2 + t^2 <= r^2}``
(a, b an orthonormal basis of the plate, normal n = a x b). The camera maps it
to a region P(D) of the image; a detector measures the *area centroid* of that
region,

    c = (1 / |P(D)|) \\int_{P(D)} p dA,

which is not the image P(C) of the dot's center: perspective alone turns the
circle into an ellipse whose center is not the image of the circle's center,
and the distortion of eq. (17) moves it further (Heikkilä 2000, "Geometric
camera calibration using circular control points"). The displacement
``c - P(C)`` is the bias; it grows with r^2 and with the plate's slant.

Two ways to compute c, kept apart so that each checks the other:

* :func:`exact_centroid_px`: integrate over the disk itself. In polar
  coordinates (rho, phi) on the plate, ``dA_image = |det dP/d(s, t)| rho drho
  dphi``; Gauss-Legendre in rho and the trapezoidal rule in phi (periodic,
  hence spectrally accurate), with dP/d(s, t) by central differences of
  :meth:`calib.camera.Camera.project`.
* :func:`centroid_offsets`: Green's theorem on the rim. K rim points at equal
  angles are projected by :mod:`calib.methods.refine`'s model, and the area
  and first moments are rim integrals (:func:`boundary_centroid`, spectrally
  accurate: K = 32 gives ~1e-9 px), vectorised over dots and over stacked
  parameter vectors, with the Jacobian by the chain rule through refine's
  analytic one, so that it can sit inside least squares.

Examples
--------
>>> import numpy as np
>>> from calib.camera import Camera
>>> from calib.methods.refine import params_from_camera
>>> from calib.photo.circles import centroid_offsets, exact_centroid_px
>>> cam = Camera(alpha=970., beta=963., u0=372., v0=277., R_cam_world=np.eye(3),
...              t_cam_world_mm=np.array([0., 0., 500.]), kappa=(-0.3,))
>>> C, n = np.array([[100., 60., 0.]]), np.array([[0.3, 0., -1.]])
>>> exact = exact_centroid_px(cam, C, n, 5.0) - cam.project(C)[0]
>>> poly, _ = centroid_offsets(params_from_camera(cam, 1)[None], C, n, 5.0, 1)
>>> bool(np.abs(poly[0] - exact).max() < 1e-5)
True
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..errors import CalibError
from ..methods.refine import model_and_jacobian

__all__ = ["plate_basis", "boundary_points_world", "exact_centroid_px", "boundary_centroid",
           "centroid_offsets", "DEFAULT_BOUNDARY_POINTS"]

# K rim points per dot: the rim integrals converge spectrally; K = 32 is exact to ~1e-9 px
# for 5 mm dots seen from 0.3-1 m (the quadrature's own floor), where a polygon's shoelace
# formulas would be off by ~4e-4 px.
DEFAULT_BOUNDARY_POINTS = 32
# Step of the central differences in exact_centroid_px, as a fraction of the radius:
# truncation ~ step^2, rounding ~ 1e-16 |p| / step; both far below 1e-8 px here.
_FD_STEP = 1e-4


def plate_basis(normals_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An orthonormal basis (a, b) of the plane of each normal, with a x b = n / |n|.

    Parameters
    ----------
    normals_world : (N, 3) array_like
        Plate normals (any length but zero).

    Returns
    -------
    a, b : (N, 3) ndarray

    Raises
    ------
    CalibError
        For a zero or non-finite normal (a dot off any plate has no disk).
    """
    n = np.atleast_2d(np.asarray(normals_world, dtype=float))
    length = np.linalg.norm(n, axis=1)
    if not np.all(np.isfinite(length)) or np.any(length <= 0):
        raise CalibError("every dot needs its plate's normal (a zero or non-finite normal has no disk)",
                         parameter="normals")
    n = n / length[:, None]
    # Cross with the world axis least aligned with n: never parallel to it.
    helper = np.eye(3)[np.argmin(np.abs(n), axis=1)]
    a = np.cross(helper, n)
    a /= np.linalg.norm(a, axis=1)[:, None]
    return a, np.cross(n, a)


def boundary_points_world(centers_world_mm, normals_world, radius_mm: float, n_points: int) -> np.ndarray:
    """K points at equal angles on each dot's rim: ``C + r (cos phi_k a + sin phi_k b)``.

    Returns
    -------
    (N, K, 3) ndarray
    """
    C = np.atleast_2d(np.asarray(centers_world_mm, dtype=float))
    a, b = plate_basis(normals_world)
    phi = 2.0 * np.pi * np.arange(n_points) / n_points
    return (C[:, None, :] + radius_mm * (np.cos(phi)[None, :, None] * a[:, None, :]
                                         + np.sin(phi)[None, :, None] * b[:, None, :]))


def exact_centroid_px(camera: Camera, centers_world_mm, normals_world, radius_mm: float, *,
                      n_radial: int = 8, n_angular: int = 32) -> np.ndarray:
    """The area centroid of each projected disk, by integrating over the disk.

    ``c = \\int p(s, t) |det J(s, t)| dA / \\int |det J(s, t)| dA`` over the disk
    s^2 + t^2 <= r^2 on the plate, J = dp / d(s, t) the Jacobian of the
    projection *with* distortion (:meth:`Camera.project`), by central
    differences. Quadrature: Gauss-Legendre with ``n_radial`` nodes in rho
    (weight rho), the trapezoidal rule with ``n_angular`` nodes in phi; the
    integrand is smooth, so both converge faster than any power.

    Parameters
    ----------
    camera : Camera
    centers_world_mm : (N, 3) or (3,) array_like
    normals_world : (N, 3) or (3,) array_like
        The plate normal at each dot.
    radius_mm : float
        The dots' radius.

    Returns
    -------
    (N, 2) ndarray
        Pixels (NaN where part of the disk is behind the camera).
    """
    if not radius_mm > 0:
        raise CalibError(f"the dot radius must be positive, got {radius_mm}", parameter="radius_mm")
    C = np.atleast_2d(np.asarray(centers_world_mm, dtype=float))
    a, b = plate_basis(np.atleast_2d(normals_world))
    x, w = np.polynomial.legendre.leggauss(n_radial)
    rho = 0.5 * radius_mm * (x + 1.0)
    w_rho = 0.5 * radius_mm * w * rho  # the polar area element rho drho
    phi = 2.0 * np.pi * np.arange(n_angular) / n_angular
    s = (rho[:, None] * np.cos(phi)).ravel()
    t = (rho[:, None] * np.sin(phi)).ravel()
    weight = np.repeat(w_rho, n_angular) * (2.0 * np.pi / n_angular)
    h = _FD_STEP * radius_mm
    # Five plate positions per node: the node, then +-h along s and along t.
    ds = np.array([0.0, h, -h, 0.0, 0.0])
    dt = np.array([0.0, 0.0, 0.0, h, -h])
    S = s[None, :, None] + ds[None, None, :]
    T = t[None, :, None] + dt[None, None, :]
    X = C[:, None, None, :] + S[..., None] * a[:, None, None, :] + T[..., None] * b[:, None, None, :]
    p, depth = camera.project(X.reshape(-1, 3))
    p = p.reshape(len(C), len(s), 5, 2)
    p[(depth <= 0).reshape(len(C), len(s), 5)] = np.nan
    J_s = (p[:, :, 1] - p[:, :, 2]) / (2.0 * h)
    J_t = (p[:, :, 3] - p[:, :, 4]) / (2.0 * h)
    area_factor = np.abs(J_s[..., 0] * J_t[..., 1] - J_s[..., 1] * J_t[..., 0]) * weight
    return np.einsum("nk,nkc->nc", area_factor, p[:, :, 0]) / area_factor.sum(axis=1)[:, None]


def _d_dphi(f: np.ndarray) -> np.ndarray:
    """Spectral derivative along the last axis of samples at phi_k = 2 pi k / K.

    The derivative of the trigonometric interpolant, the Nyquist mode dropped
    (so that the operator D is real and antisymmetric, D^T = -D).
    """
    K = f.shape[-1]
    m = np.fft.fftfreq(K, 1.0 / K)
    if K % 2 == 0:
        m[K // 2] = 0.0
    return np.fft.ifft(1j * m * np.fft.fft(f, axis=-1), axis=-1).real


def boundary_centroid(vertices: np.ndarray, *, gradient: bool = False):
    r"""Area centroid of regions bounded by smooth closed curves sampled at equal parameter steps.

    Green's theorem turns the area integrals into integrals over the rim,

        A = (1/2) \oint (x dy - y dx),  c_x = (1/2A) \oint x^2 dy,  c_y = -(1/2A) \oint y^2 dx,

    evaluated with the trapezoidal rule in the curve parameter phi and the
    derivatives dx/dphi, dy/dphi of the trigonometric interpolant (D, by FFT):
    for a smooth periodic curve both converge faster than any power of 1/K,
    where a polygon's shoelace formulas converge as 1/K^2. Either orientation
    gives the same centroid.

    Parameters
    ----------
    vertices : (..., K, 2) ndarray
        Rim points at phi_k = 2 pi k / K.
    gradient : bool
        Also return d centroid / d vertices.

    Returns
    -------
    centroid : (..., 2) ndarray
    G : (..., 2, K, 2) ndarray or None
        ``G[..., i, k, j] = d centroid_i / d vertex_k,j``.

    Notes
    -----
    With h = 2 pi / K and D^T = -D: A = h sum x Dy, M_x = (h/2) sum x^2 Dy,
    M_y = -(h/2) sum y^2 Dx, so dA/dx = h Dy, dA/dy = -h Dx, dM_x/dx = h x Dy,
    dM_x/dy = -(h/2) D(x^2), dM_y/dx = (h/2) D(y^2), dM_y/dy = -h y Dx, and
    dc = (dM - c dA) / A.
    """
    P = np.asarray(vertices, dtype=float)
    x, y = P[..., 0], P[..., 1]
    h = 2.0 * np.pi / P.shape[-2]
    Dx, Dy = _d_dphi(x), _d_dphi(y)
    A = 0.5 * h * np.sum(x * Dy - y * Dx, axis=-1)
    M = np.stack([0.5 * h * np.sum(x * x * Dy, axis=-1), -0.5 * h * np.sum(y * y * Dx, axis=-1)], axis=-1)
    centroid = M / A[..., None]
    if not gradient:
        return centroid, None
    dA = h * np.stack([Dy, -Dx], axis=-1)  # (..., K, 2)
    dMx = h * np.stack([x * Dy, -0.5 * _d_dphi(x * x)], axis=-1)
    dMy = h * np.stack([0.5 * _d_dphi(y * y), -y * Dx], axis=-1)
    dM = np.stack([dMx, dMy], axis=-3)  # (..., 2, K, 2)
    G = (dM - centroid[..., :, None, None] * dA[..., None, :, :]) / A[..., None, None, None]
    return centroid, G


def centroid_offsets(params: np.ndarray, centers_world_mm, normals_world, radius_mm: float,
                     distortion_terms: int, *, n_boundary: int = DEFAULT_BOUNDARY_POINTS,
                     jacobian: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Centroid of each projected dot minus the projection of its center, with its Jacobian.

    The correction of refine's model for round dots: a detector measures
    ``model(C) + offset``, not ``model(C)``. The centroid is that of the
    region bounded by K rim points projected by refine's model (distortion
    included), taken relative to the projected center (small numbers, no
    cancellation); its Jacobian follows by the chain rule,

        d offset / d x = sum_k G_k J_k - J_C,

    G_k the derivative of the rim centroid by rim point k
    (:func:`boundary_centroid`), J_k and J_C refine's analytic Jacobians at the
    rim points and the center.

    Parameters
    ----------
    params : (T, p) ndarray
        Stacked parameter vectors, order :func:`calib.methods.refine.parameter_names`.
    centers_world_mm : (n, 3) array_like
    normals_world : (n, 3) array_like
        Each dot's plate normal (its sign does not matter).
    radius_mm : float
    distortion_terms : int
        q (p = 11 + q).
    n_boundary : int
        K, rim points per dot.
    jacobian : bool

    Returns
    -------
    offsets_px : (T, n, 2) ndarray
    J : (T, n, 2, p) ndarray or None
    """
    if not radius_mm > 0:
        raise CalibError(f"the dot radius must be positive, got {radius_mm}", parameter="radius_mm")
    x = np.atleast_2d(np.asarray(params, dtype=float))
    C = np.atleast_2d(np.asarray(centers_world_mm, dtype=float))
    n, K = len(C), int(n_boundary)
    rim = boundary_points_world(C, normals_world, radius_mm, K).reshape(-1, 3)
    pix, J = model_and_jacobian(x, np.concatenate([C, rim]), distortion_terms, jacobian=jacobian)
    center_px, rim_px = pix[:, :n], pix[:, n:].reshape(len(x), n, K, 2)
    offsets, G = boundary_centroid(rim_px - center_px[:, :, None, :], gradient=jacobian)
    if not jacobian:
        return offsets, None
    J_center, J_rim = J[:, :n], J[:, n:].reshape(len(x), n, K, 2, -1)
    return offsets, np.einsum("tnikj,tnkjp->tnip", G, J_rim) - J_center
