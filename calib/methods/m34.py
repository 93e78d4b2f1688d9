"""The m34 method (eqs. 10-16): fix m34 = 1 and solve 2n x 11 least squares.

Dividing the first two lines of eq. (11) by the third gives, per point,

    P_x m11 + P_y m12 + P_z m13 + m14 - u P_x m31 - u P_y m32 - u P_z m33 = u m34
    P_x m21 + P_y m22 + P_z m23 + m24 - v P_x m31 - v P_y m32 - v P_z m33 = v m34

With m34 = 1 this is K m = U (K: 2n x 11, U: 2n), solved in the least-squares
sense (eq. 12). M is then decomposed by eqs. (13)-(16), a model without skew
(:func:`calib.decompose.decompose_m34`). The choice m34 = 1 fails when the
world origin lies in the camera's focal plane (t_z = 0). The words of each
step are in :mod:`calib.sheets.m34`.
"""

from __future__ import annotations

import numpy as np

from .. import normalization as hartley
from ..conventions import DEFAULT_HEIGHT_PX, DEFAULT_WIDTH_PX
from ..decompose import decompose_m34
from ..derivation import Derivation
from ..sheets.m34 import NORMALIZATION_NOTE, SHEET
from ..validate import homogeneous
from ._linear import estimate_from
from .homogeneous import check_input

__all__ = ["solve", "design_matrix", "MIN_POINTS"]

MIN_POINTS = 6
WHY_MIN_POINTS = "2n >= 11 equations for the 11 unknowns with m34 = 1"


def design_matrix(points_h: np.ndarray, pixels_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 2n x 11 matrix (the lecture's K of eq. 12) and the 2n right-hand side U."""
    X = np.asarray(points_h, dtype=float)
    u, v = pixels_px[:, :1], pixels_px[:, 1:2]
    A = np.zeros((2 * len(X), 11))
    A[0::2, 0:4] = X
    A[0::2, 8:11] = -u * X[:, :3]
    A[1::2, 4:8] = X
    A[1::2, 8:11] = -v * X[:, :3]
    U = np.empty(2 * len(X))
    U[0::2], U[1::2] = pixels_px[:, 0], pixels_px[:, 1]
    return A, U


def _least_squares(A: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, int, np.ndarray, float]:
    """m minimising |A m - U| (eq. 12), A's rank and singular values, and the scaled condition.

    ``np.linalg.lstsq`` solves it by an orthogonal factorisation, on A with
    each column scaled to unit norm (m = D^-1 m', D = diag|a_j|). Why scaled:
    A's columns range from 1 to u P (10^6 for a 2 m rig in a 1920 px image),
    and unscaled the small entries of m (the m3 block) lose digits to that
    range; over 2000 noise-free test scenarios the worst parameter error was
    1e-8 relative unscaled (the limit of tests/test_m34.py), 1e-12 scaled.
    A's own singular values, for the derivation, are ``np.linalg.svd(A)``'s.
    """
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0  # an all-zero column (impossible for a rig with depth) stays as it is
    m_scaled, _, rank, singular_scaled = np.linalg.lstsq(A / scale, U, rcond=None)
    singular = np.linalg.svd(A, compute_uv=False)
    smallest = singular_scaled[-1]
    condition = float(singular_scaled[0] / smallest) if smallest > 0 else float("inf")
    return m_scaled / scale, int(rank), singular, condition


def _condition(singular: np.ndarray) -> float:
    """sigma_1 / sigma_11 of A, unbounded where A is rank-deficient."""
    return float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")


def solve(
    points_world_mm,
    pixels_px,
    *,
    labels=None,
    image_size_px: tuple[int, int] = (DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX),
    normalize: bool = False,
) -> Derivation:
    """Calibrate by the m34 = 1 linear method of eqs. (10)-(16).

    Parameters and errors as :func:`calib.methods.homogeneous.solve`.

    With ``normalize``, eq. (12) is solved in Hartley's frame with m34' = 1
    there, i.e. with the depth of the rig's centroid (not of the world
    origin) fixed: a different constraint, and a different least-squares
    answer with noise (the same without). M = T_px^-1 M' T_world is then
    divided by its own m34, so the M returned and decomposed by eqs. (13)-(16)
    still has m34 = 1.

    Notes
    -----
    Eq. (12) writes the solution with the normal equations,
    m = (K^T K)^-1 K^T U; forming K^T K squares the condition number of a
    system whose columns range from 1 to u P (10^5 here), so the solution is
    computed by an orthogonal factorisation (``numpy.linalg.lstsq``), which
    gives the same m without that loss.
    """
    X3, uv = check_input(points_world_mm, pixels_px, MIN_POINTS, "m34", WHY_MIN_POINTS, labels)
    Xh = homogeneous(X3)
    n = len(Xh)
    A, U = design_matrix(Xh, uv)                                          # Eq. (11).
    steps = [SHEET.step("10", {"n_points": n}),
             SHEET.step("11", {"shape": [2 * n, 11], "first_rows": A[:4], "first_U": U[:4]},
                        rows=2 * n)]
    if normalize:  # the system actually solved (its rank, its residual)
        norm = hartley.normalize(X3, uv)
        A_raw = A
        A, U = design_matrix(norm.points_h, norm.pixels)
        steps.append(hartley.normalization_step(
            norm, hartley.condition_number(A_raw, rank=11), hartley.condition_number(A, rank=11),
            system="K (eq. 12)", note=NORMALIZATION_NOTE))

    m, rank, singular, condition_scaled = _least_squares(A, U)            # Eq. (12).
    M = np.append(m, 1.0).reshape(3, 4)
    residual = A @ m - U

    extra = {}
    if normalize:  # M = T_px^-1 M' T_world, divided by its own m34
        extra = {"M_normalized": M}
        M = hartley.denormalize(M, norm.T_px, norm.T_world)
        M = M / M[2, 3]
        m = M.reshape(-1)[:11]
    steps.append(SHEET.step("12", {
        "m": m, "M": M, "rank": int(rank), "singular_values": singular,
        "condition": _condition(singular),
        "condition_of_normal_equations": _condition(singular) ** 2,
        "condition_columns_scaled": condition_scaled,
        "algebraic_residual_norm": float(np.linalg.norm(residual)), **extra}))

    dec = decompose_m34(M, Xh)                                            # Eqs. (13)-(16).
    steps.extend(dec.steps)
    estimate, rms_step = estimate_from(M, dec, Xh, uv, labels, image_size_px, sheet=SHEET)
    steps.append(rms_step)
    options = {"n_points": n, "normalize": True} if normalize else {"n_points": n}
    return Derivation("m34", tuple(steps), estimate, dec.warnings, options)
