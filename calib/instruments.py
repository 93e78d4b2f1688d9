r"""Instruments on refine's covariance: parameter correlations and the projection uncertainty map.

Refine (:mod:`calib.methods.refine`) ends with the covariance of its free
parameters, :math:`\Sigma = s^2 (J^T J)^{-1}`. Two readings of it:

- :func:`correlation_matrix`: :math:`C_{ij} = \Sigma_{ij} / (\sigma_i \sigma_j)`.
  A far camera sees the rig almost orthographically; then only alpha / t_z is
  fixed by the image, and alpha and t_z are correlated near +1.
- :func:`projection_uncertainty_map`: for each pixel of a grid, the point seen
  there at a given depth is back-projected with the estimate (a fixed world
  point), and the 1-sigma spread of its reprojection under :math:`\Sigma` is
  :math:`J_p \Sigma J_p^T` (2 x 2, :math:`J_p = \partial \mathbf{p} / \partial \mathbf{x}`
  at that fixed point), as mrcal shows for boards. Where the map is small the
  calibration predicts well; it grows away from where the rig was seen.

Parameter vectors are in the order of :func:`calib.methods.refine.parameter_names`
(alpha, beta, theta [rad], u0, v0, rx, ry, rz, tx, ty, tz, kappa1..kappa_q); a
covariance may cover a subset (the free parameters, ``Estimate.sigma_names``),
the others held fixed.

>>> import numpy as np
>>> correlation_matrix(np.array([[4.0, 1.0], [1.0, 1.0]]))
array([[1. , 0.5],
       [0.5, 1. ]])
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from .distortion import lambda_from_d2
from .methods.refine import model_and_jacobian, parameter_names

__all__ = [
    "correlation_matrix",
    "back_project",
    "rig_depth_mm",
    "image_grid",
    "projection_uncertainty_map",
    "MAP_MODES",
]

# How the 2 x 2 pixel covariance of a grid point is read as one number (pixels, one sigma):
# "max": the semi-major axis of the 1-sigma ellipse, sqrt(largest eigenvalue) (mrcal's worst
# direction);
# "rms": sqrt(trace / 2), the RMS over the two image axes.
MAP_MODES = ("max", "rms")


def correlation_matrix(covariance) -> np.ndarray:
    r"""Correlations :math:`\Sigma_{ij} / \sqrt{\Sigma_{ii}\Sigma_{jj}}` of a covariance.

    Parameters
    ----------
    covariance : (p, p) array_like
        Symmetric; a parameter with zero or non-finite variance gets NaN
        correlations (its diagonal entry stays 1 only when its variance is positive).

    Returns
    -------
    (p, p) ndarray
        Unit diagonal, entries in [-1, 1] (clipped against rounding).
    """
    C = np.asarray(covariance, dtype=float)
    if C.ndim != 2 or C.shape[0] != C.shape[1]:
        raise ValueError(f"a covariance must be a square matrix, got shape {C.shape}")
    var = np.diag(C)
    ok = np.isfinite(var) & (var > 0)
    inv_sd = np.where(ok, 1.0 / np.sqrt(np.where(ok, var, 1.0)), np.nan)
    corr = np.clip(C * inv_sd[:, None] * inv_sd[None, :], -1.0, 1.0)
    corr[np.diag_indices_from(corr)] = np.where(ok, 1.0, np.nan)
    return corr


def _pose(params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R_cam_world and t_cam_world_mm of a parameter vector."""
    return Rotation.from_rotvec(params[5:8]).as_matrix(), params[8:11]


def back_project(params, distortion_terms: int, pixels_px, depth_mm) -> np.ndarray:
    r"""World points seen at ``pixels_px`` at camera depth ``depth_mm``, by the model of refine.

    The inverse of eq. (17) in refine's form is explicit: with
    :math:`\mathbf{m} = K_2^{-1}(\mathbf{p} - \mathbf{c})` (m_y = (v - v_0) sin(theta) / beta,
    m_x = (u - u_0) / alpha + cot(theta) m_y), the ideal normalized point is
    :math:`\mathbf{n} = \lambda(|\mathbf{m}|^2)\,\mathbf{m}`, the camera point
    :math:`z(\mathbf{n}, 1)` and the world point :math:`R^T(\mathbf{X}_c - \mathbf{t})`.

    Parameters
    ----------
    params : (11 + q,) array_like
    distortion_terms : int
        q.
    pixels_px : (G, 2) array_like
    depth_mm : float or (G,) array_like
        z in the camera frame, > 0.

    Returns
    -------
    (G, 3) ndarray
        World points (mm).
    """
    x = np.asarray(params, dtype=float)
    uv = np.asarray(pixels_px, dtype=float).reshape(-1, 2)
    alpha, beta, theta, u0, v0 = x[:5]
    kappa = x[11 : 11 + distortion_terms]
    my = (uv[:, 1] - v0) * np.sin(theta) / beta
    mx = (uv[:, 0] - u0) / alpha + np.cos(theta) / np.sin(theta) * my
    lam = lambda_from_d2(mx**2 + my**2, kappa) if len(kappa) else 1.0
    z = np.broadcast_to(np.asarray(depth_mm, dtype=float), (len(uv),))
    Xc = np.stack([lam * mx * z, lam * my * z, z], axis=1)
    R, t = _pose(x)
    return (Xc - t) @ R


def rig_depth_mm(params, points_world_mm) -> float:
    """The depth of the rig seen by the camera of ``params``: the median z of its points (mm)."""
    R, t = _pose(np.asarray(params, dtype=float))
    return float(np.median((np.asarray(points_world_mm, dtype=float) @ R.T + t)[:, 2]))


def image_grid(
    width_px: int, height_px: int, step_px: float = 32.0
) -> tuple[np.ndarray, tuple[int, int]]:
    """Pixel centers of a regular grid over the image, row by row, and its (rows, columns).

    The grid starts half a step in from the top-left corner, so that it is
    symmetric about the image center when the step divides the size.
    """
    us = np.arange(step_px / 2.0, width_px, step_px)
    vs = np.arange(step_px / 2.0, height_px, step_px)
    uu, vv = np.meshgrid(us, vs)
    return np.column_stack([uu.ravel(), vv.ravel()]), (len(vs), len(us))


def _columns(names: Sequence[str] | None, distortion_terms: int) -> np.ndarray:
    """Indices into the full parameter vector of the covariance's parameters."""
    full = parameter_names(distortion_terms)
    if names is None:
        return np.arange(len(full))
    unknown = [n for n in names if n not in full]
    if unknown:
        raise ValueError(
            f"unknown parameter name(s) {unknown} for q = {distortion_terms}; known: {full}"
        )
    return np.array([full.index(n) for n in names], dtype=int)


def projection_uncertainty_map(
    params,
    covariance,
    distortion_terms: int,
    depth_mm,
    grid_px,
    *,
    names: Sequence[str] | None = None,
    mode: str = "max",
) -> np.ndarray:
    r"""One sigma, in pixels, of the reprojection of the point seen at each grid pixel at
    ``depth_mm``.

    Each grid pixel is back-projected with the estimate to the world point at
    that camera depth (:func:`back_project`); that point is held fixed and its
    projection :math:`\mathbf{p}(\mathbf{x})` is linearized in the parameters:
    :math:`\Sigma_p = J_p \Sigma J_p^T` with :math:`J_p` from
    :func:`calib.methods.refine.model_and_jacobian` (the columns of the
    parameters ``names``; the others are fixed and contribute nothing).

    Parameters
    ----------
    params : (11 + q,) array_like
        The estimate (order :func:`calib.methods.refine.parameter_names`).
    covariance : (k, k) array_like
        Of the parameters ``names`` (``Estimate.covariance``).
    distortion_terms : int
        q.
    depth_mm : float or (G,) array_like
        Camera depth of the back-projected points (e.g. :func:`rig_depth_mm`).
    grid_px : (G, 2) array_like
        Pixels (e.g. :func:`image_grid`).
    names : sequence of str, optional
        The covariance's order (``Estimate.sigma_names``); default: every
        parameter of :func:`calib.methods.refine.parameter_names`.
    mode : {"max", "rms"}
        ``"max"``: the 1-sigma ellipse's semi-major axis, sqrt of the largest
        eigenvalue of :math:`\Sigma_p`; ``"rms"``: sqrt(trace / 2).

    Returns
    -------
    (G,) ndarray
        Pixels; NaN where the back-projected point is not in front of the camera.
    """
    if mode not in MAP_MODES:
        raise ValueError(f"mode must be one of {MAP_MODES}, got {mode!r}")
    x = np.asarray(params, dtype=float)
    cols = _columns(names, distortion_terms)
    C = np.asarray(covariance, dtype=float)
    if C.shape != (len(cols), len(cols)):
        raise ValueError(f"the covariance is {C.shape} but {len(cols)} parameters are named")
    X = back_project(x, distortion_terms, grid_px, depth_mm)
    _, J = model_and_jacobian(x, X, distortion_terms)
    Jp = J[..., cols]  # (G, 2, k)
    # Sigma_p's three distinct entries, a = var u, c = var v, b = cov(u, v): two matrix products
    # (a three-operand einsum and a batched eigvalsh took 1.4 ms of the map's 1.8 for 432 cells).
    JC = (Jp.reshape(-1, len(cols)) @ C).reshape(Jp.shape)  # one (2G, k) product, not G small ones
    a = np.einsum("gk,gk->g", JC[:, 0], Jp[:, 0])
    b = np.einsum("gk,gk->g", JC[:, 0], Jp[:, 1])
    c = np.einsum("gk,gk->g", JC[:, 1], Jp[:, 1])
    if mode == "rms":
        return np.sqrt(np.maximum((a + c) / 2.0, 0.0))
    # The larger eigenvalue of [[a, b], [b, c]]: (a + c) / 2 + sqrt(((a - c) / 2)^2 + b^2).
    return np.sqrt(np.maximum((a + c) / 2.0 + np.hypot((a - c) / 2.0, b), 0.0))
