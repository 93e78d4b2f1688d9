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
  accurate: K = 32 gives ~1e-9 px), vectorised over dots, with the Jacobian
  by the chain rule through refine's analytic one, so that it can sit inside
  least squares.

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
>>> poly, _ = centroid_offsets(params_from_camera(cam, 1), C, n, 5.0, 1)
>>> bool(np.abs(poly[0] - exact).max() < 1e-5)
True
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..errors import CalibError
from ..methods import refine, rim
from ..methods.rim import (
    DEFAULT_BOUNDARY_POINTS,
    boundary_centroid,  # noqa: F401
    boundary_points_world,
    plate_basis,
)

__all__ = [
    "plate_basis",
    "boundary_points_world",
    "exact_centroid_px",
    "boundary_centroid",
    "centroid_offsets",
    "DEFAULT_BOUNDARY_POINTS",
]

# Step of the central differences in exact_centroid_px, as a fraction of the radius:
# truncation ~ step^2, rounding ~ 1e-16 |p| / step; both far below 1e-8 px here.
_FD_STEP = 1e-4


def exact_centroid_px(
    camera: Camera,
    centers_world_mm,
    normals_world,
    radius_mm: float,
    *,
    n_radial: int = 8,
    n_angular: int = 32,
) -> np.ndarray:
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
    X = (
        C[:, None, None, :]
        + S[..., None] * a[:, None, None, :]
        + T[..., None] * b[:, None, None, :]
    )
    p, depth = camera.project(X.reshape(-1, 3))
    p = p.reshape(len(C), len(s), 5, 2)
    p[(depth <= 0).reshape(len(C), len(s), 5)] = np.nan
    J_s = (p[:, :, 1] - p[:, :, 2]) / (2.0 * h)
    J_t = (p[:, :, 3] - p[:, :, 4]) / (2.0 * h)
    area_factor = np.abs(J_s[..., 0] * J_t[..., 1] - J_s[..., 1] * J_t[..., 0]) * weight
    return np.einsum("nk,nkc->nc", area_factor, p[:, :, 0]) / area_factor.sum(axis=1)[:, None]


def centroid_offsets(
    params,
    centers_world_mm,
    normals_world,
    radius_mm: float,
    distortion_terms: int,
    *,
    n_boundary: int = DEFAULT_BOUNDARY_POINTS,
    jacobian: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Centroid of each projected dot minus the projection of its center, through refine's model.

    :func:`calib.methods.rim.centroid_offsets` with the projection
    :func:`calib.methods.refine.model_and_jacobian` at ``params`` (order
    :func:`calib.parameters.parameter_names`, q = ``distortion_terms``).

    Returns
    -------
    offsets_px : (n, 2) ndarray
    J : (n, 2, 11 + q) ndarray or None
    """

    def project(points_world_mm, with_jacobian):
        return refine.model_and_jacobian(
            params, points_world_mm, distortion_terms, jacobian=with_jacobian
        )

    return rim.centroid_offsets(
        project,
        centers_world_mm,
        normals_world,
        radius_mm,
        n_boundary=n_boundary,
        jacobian=jacobian,
    )
