"""Which points pull the fit: the largest residuals and the leave-one-out influence.

One mistyped or swapped correspondence (the commonest error in hand-clicked
data) bends every parameter of a least-squares fit. Two diagnostics name it:

- the residuals: the points the estimate reprojects worst;
- the influence: how far the reprojection of the whole rig moves when one point
  is left out. Re-solving n times is exact but costs n solves; to first order
  (the standard regression diagnostic, Cook's distance), with J the Jacobian of
  the pixels with respect to the camera's parameters at the estimate, J_i its
  two rows for point i, r_i that point's residual and H_ii = J_i (J^T J)^-1 J_i^T,

      delta_i = (J^T J)^-1 J_i^T (I - H_ii)^-1 r_i,
      shift_i = sqrt(mean_j |J_j delta_i|^2)   (pixels).

  A point far out (high leverage, H_ii near 1) or far off (large r_i) moves
  the fit; a swapped pair moves it most.

The Jacobian is that of the full model (:func:`calib.methods.refine.model_and_jacobian`)
with the estimate's own kappa terms, so every method's estimate is judged the
same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .derivation import Derivation

__all__ = ["PointInfluence", "largest_residuals", "influence", "diagnose"]


@dataclass(frozen=True)
class PointInfluence:
    """One point's place in the fit.

    Attributes
    ----------
    index : int
        Into the points given to the method.
    residual_px : float
        |observed - reprojected|.
    shift_px : float
        RMS movement of the rig's reprojection when the point is left out
        (first order); NaN where it could not be computed.
    """

    index: int
    residual_px: float
    shift_px: float


def largest_residuals(residuals_px: np.ndarray, k: int = 5) -> np.ndarray:
    """Indices of the ``k`` largest residuals, largest first."""
    norms = np.linalg.norm(np.asarray(residuals_px, float), axis=1)
    return np.argsort(-norms, kind="stable")[:k]


def influence(derivation: Derivation, points_world_mm: np.ndarray) -> np.ndarray:
    """shift_i (pixels) for every point: first-order leave-one-out (module docstring).

    Returns NaN for every point where the estimate has no rotation (a mirrored
    pairing, det R < 0) or its Jacobian is singular.
    """
    from .methods import refine

    camera = derivation.estimate.camera
    X = np.asarray(points_world_mm, float)
    n = len(X)
    if np.linalg.det(camera.R_cam_world) <= 0:
        return np.full(n, np.nan)
    # m34's R is orthonormal only up to noise (eq. 16); the Jacobian is taken at the nearest
    # rotation.
    Jf = refine.jacobian_at(camera, points_world_mm, len(camera.kappa))
    J = Jf.reshape(n, 2, -1)
    N = Jf.T @ Jf
    try:
        N_inv = np.linalg.inv(N)
        L = np.linalg.cholesky(N)  # N = L L^T: the quadratic form below as a sum of squares
    except np.linalg.LinAlgError:
        return np.full(n, np.nan)
    r = derivation.estimate.residuals_px
    JN = (Jf @ N_inv).reshape(n, 2, -1)  # J_i (J^T J)^-1, two rows per point
    H = JN @ J.transpose(0, 2, 1)  # (n, 2, 2) diagonal blocks of the hat matrix
    I_minus_H = np.eye(2) - H
    ok = np.linalg.det(I_minus_H) > 1e-12
    e = np.zeros_like(r)
    e[ok] = np.linalg.solve(I_minus_H[ok], r[ok][..., None])[..., 0]
    # (n, p): each point's pull on the parameters, (J^T J)^-1 J_i^T e_i
    delta = (JN * e[..., None]).sum(axis=1)
    # sum_j |J_j delta_i|^2 = delta_i^T (J^T J) delta_i = |L^T delta_i|^2: the rig's reprojection
    # change, never
    # formed (n x 2n); as |L^T delta_i|^2 it cannot come out negative where N is nearly singular (a
    # far camera).
    shift = np.sqrt(np.sum((delta @ L) ** 2, axis=1) / n)
    # a point the fit passes through exactly alone: removing it changes the fit most
    shift[~ok] = np.inf
    return shift


def diagnose(
    derivation: Derivation, points_world_mm: np.ndarray, k: int = 5
) -> tuple[tuple[PointInfluence, ...], tuple[PointInfluence, ...]]:
    """The ``k`` points with the largest residuals, and the ``k`` with the largest influence."""
    r = np.linalg.norm(derivation.estimate.residuals_px, axis=1)
    shift = influence(derivation, points_world_mm)
    by_residual = tuple(
        PointInfluence(int(i), float(r[i]), float(shift[i]))
        for i in largest_residuals(derivation.estimate.residuals_px, k)
    )
    order = np.argsort(-np.nan_to_num(shift, nan=-1.0), kind="stable")[:k]
    by_influence = tuple(
        PointInfluence(int(i), float(r[i]), float(shift[i]))
        for i in order
        if np.isfinite(shift[i]) or np.isinf(shift[i])
    )
    return by_residual, by_influence
