"""The rim of a round dot and the area centroid of its image: the circle-center correction's model.

A dot of radius r on a plate, ``{C + s a + t b : s^2 + t^2 <= r^2}`` (a, b an
orthonormal basis of the plate), images to a region whose area centroid is
not the image of C (:mod:`calib.photo.circles` derives it). Here the part the
refine method needs inside its least squares, in the methods layer so that
refine can use it: the rim points (:func:`boundary_points_world`), the
centroid of a region from its rim by Green's theorem
(:func:`boundary_centroid`), and the offset centroid - projected center with
its Jacobian (:func:`centroid_offsets`), through a projection it is given
(refine passes its model).
"""

from __future__ import annotations

import numpy as np

from ..errors import CalibError

__all__ = ["plate_basis", "boundary_points_world", "boundary_centroid", "centroid_offsets",
           "DEFAULT_BOUNDARY_POINTS"]

# K rim points per dot: the rim integrals converge spectrally; K = 32 is exact to ~1e-9 px
# for 5 mm dots seen from 0.3-1 m (the quadrature's own floor), where a polygon's shoelace
# formulas would be off by ~4e-4 px.
DEFAULT_BOUNDARY_POINTS = 32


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
        raise CalibError("every dot needs its plate's normal "
                         "(a zero or non-finite normal has no disk)",
                         parameter="normals")
    n = n / length[:, None]
    # Cross with the world axis least aligned with n: never parallel to it.
    helper = np.eye(3)[np.argmin(np.abs(n), axis=1)]
    a = np.cross(helper, n)
    a /= np.linalg.norm(a, axis=1)[:, None]
    return a, np.cross(n, a)


def boundary_points_world(centers_world_mm, normals_world, radius_mm: float,
                          n_points: int) -> np.ndarray:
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
    M = np.stack([0.5 * h * np.sum(x * x * Dy, axis=-1), -0.5 * h * np.sum(y * y * Dx, axis=-1)],
                 axis=-1)
    centroid = M / A[..., None]
    if not gradient:
        return centroid, None
    dA = h * np.stack([Dy, -Dx], axis=-1)  # (..., K, 2)
    dMx = h * np.stack([x * Dy, -0.5 * _d_dphi(x * x)], axis=-1)
    dMy = h * np.stack([0.5 * _d_dphi(y * y), -y * Dx], axis=-1)
    dM = np.stack([dMx, dMy], axis=-3)  # (..., 2, K, 2)
    G = (dM - centroid[..., :, None, None] * dA[..., None, :, :]) / A[..., None, None, None]
    return centroid, G


def centroid_offsets(project, centers_world_mm, normals_world, radius_mm: float, *,
                     n_boundary: int = DEFAULT_BOUNDARY_POINTS,
                     jacobian: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Centroid of each projected dot minus the projection of its center, with its Jacobian.

    The correction of a point model for round dots: a detector measures
    ``model(C) + offset``, not ``model(C)``. The centroid is that of the
    region bounded by K rim points projected by ``project`` (refine's model,
    distortion included), taken relative to the projected center (small
    numbers, no cancellation); its Jacobian follows by the chain rule,

        d offset / d x = sum_k G_k J_k - J_C,

    G_k the derivative of the rim centroid by rim point k
    (:func:`boundary_centroid`), J_k and J_C the projection's Jacobians at the
    rim points and the center.

    Parameters
    ----------
    project : callable
        ``project(points_world_mm (m, 3), jacobian: bool) -> (pixels (m, 2), J (m, 2, p) or None)``.
    centers_world_mm : (n, 3) array_like
    normals_world : (n, 3) array_like
        Each dot's plate normal (its sign does not matter).
    radius_mm : float
    n_boundary : int
        K, rim points per dot.
    jacobian : bool

    Returns
    -------
    offsets_px : (n, 2) ndarray
    J : (n, 2, p) ndarray or None
    """
    if not radius_mm > 0:
        raise CalibError(f"the dot radius must be positive, got {radius_mm}", parameter="radius_mm")
    C = np.atleast_2d(np.asarray(centers_world_mm, dtype=float))
    n, K = len(C), int(n_boundary)
    rim = boundary_points_world(C, normals_world, radius_mm, K).reshape(-1, 3)
    pix, J = project(np.concatenate([C, rim]), jacobian)
    center_px, rim_px = pix[:n], pix[n:].reshape(n, K, 2)
    offsets, G = boundary_centroid(rim_px - center_px[:, None, :], gradient=jacobian)
    if not jacobian:
        return offsets, None
    J_center, J_rim = J[:n], J[n:].reshape(n, K, 2, -1)
    return offsets, np.einsum("nikj,nkjp->nip", G, J_rim) - J_center
