"""The homogeneous method (eqs. 1-9): P m = 0 solved for the unit vector m.

Each point gives two rows of the 2n x 12 matrix P of eq. (2),

    ( P_i^T   0^T    -u_i P_i^T )
    ( 0^T     P_i^T  -v_i P_i^T )

and the unit vector m minimising |P m|^2 is P's right singular vector of the
smallest singular value (``np.linalg.svd(P)``, the last row of V^T). M
(3 x 4, |M| = 1) is then decomposed by eqs. (5)-(9)
(:func:`calib.decompose.decompose_homogeneous`). The words of each step are in
:mod:`calib.sheets.homogeneous`.

Examples
--------
>>> import numpy as np
>>> from calib.methods import homogeneous
>>> from calib.camera import Camera
>>> rng = np.random.default_rng(0)
>>> X = rng.uniform(-100, 100, (20, 3))
>>> cam = Camera(alpha=900., beta=880., u0=380., v0=290., R_cam_world=np.eye(3),
...              t_cam_world_mm=np.array([0., 0., 800.]))
>>> d = homogeneous.solve(X, cam.project(X)[0])
>>> round(d.estimate.camera.alpha, 6), d.estimate.rms_px < 1e-9
(900.0, True)
"""

from __future__ import annotations

import numpy as np

from .. import normalization as hartley
from ..conventions import DEFAULT_HEIGHT_PX, DEFAULT_WIDTH_PX
from ..decompose import decompose_homogeneous
from ..derivation import Derivation, Step
from ..errors import DegenerateRigError
from ..sheets.homogeneous import SHEET
from ..validate import PLANAR_TOL, check_correspondences, homogeneous
from ._linear import estimate_from

__all__ = ["solve", "design_matrix", "null_vector", "degenerate_rig_error", "MIN_POINTS"]

MIN_POINTS = 6
WHY_MIN_POINTS = "2n equations for the 11 degrees of freedom of M up to scale"

# P m = 0 has a second solution when P's second-smallest right singular vector v_11 solves it
# too. Its residual is measured with P's columns at unit length, |P v_11| / |D v_11| with D the
# column norms, so that the units of X and u, v drop out. Measured: realistic rigs (the test
# scenarios, in mm, m or um; six points) give 3e-4 or more; all points but one on a plane give
# 3e-16 with exact data and up to 1e-9 read from a 9-digit points file.
_UNIQUE_TOL = 1e-6


def design_matrix(points_h: np.ndarray, pixels_px: np.ndarray) -> np.ndarray:
    """The 2n x 12 matrix P of eq. (2), rows interleaved (u-row, v-row) per point."""
    X = np.asarray(points_h, dtype=float)
    u, v = pixels_px[:, :1], pixels_px[:, 1:2]
    P = np.zeros((2 * len(X), 12))
    P[0::2, 0:4] = X
    P[0::2, 8:12] = -u * X
    P[1::2, 4:8] = X
    P[1::2, 8:12] = -v * X
    return P


def _fixed_sign(m: np.ndarray) -> np.ndarray:
    """m or -m, whichever has its largest entry positive (m is known up to sign; this fixes it)."""
    return m if m[np.argmax(np.abs(m))] > 0 else -m


def null_vector(points_h: np.ndarray, pixels_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unit m minimising |P m| (eq. 2) and P's singular values, descending.

    m is the last right singular vector of ``np.linalg.svd(P)``, its sign
    fixed (largest entry positive). Nothing is checked: the singular values
    show a student how they collapse for a rig that does not fix m.
    """
    _, singular, Vt = np.linalg.svd(design_matrix(points_h, pixels_px), full_matrices=False)
    return _fixed_sign(Vt[-1]), singular


def solve(
    points_world_mm,
    pixels_px,
    *,
    labels=None,
    image_size_px: tuple[int, int] = (DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX),
    normalize: bool = False,
) -> Derivation:
    """Calibrate by the homogeneous linear method of eqs. (1)-(9).

    Parameters
    ----------
    points_world_mm : (N, 3) array_like
        Rig points, N >= 6, not coplanar.
    pixels_px : (N, 2) array_like
        Their observed pixels (frame: :mod:`calib.conventions`).
    labels : sequence of str, optional
        Names of the points for messages (e.g. file line numbers).
    image_size_px : (int, int)
        Width and height, carried into the estimated camera.
    normalize : bool
        Solve eq. (2) in Hartley's frame (:mod:`calib.normalization`) and map
        M back; adds a step with the condition before and after.

    Returns
    -------
    Derivation
        Steps (1), (2) build, [Hartley], (2) solve, (3), (5)-(9), t, checks, RMS.

    Raises
    ------
    CalibError
        Too few points (:class:`~calib.errors.TooFewPointsError`), non-finite
        values, repeated points, a planar or collinear rig or one whose m is
        not unique (:class:`~calib.errors.DegenerateRigError`, with P's
        singular values as evidence), or points behind the camera.
    """
    X3, uv = check_input(points_world_mm, pixels_px, MIN_POINTS, "homogeneous", WHY_MIN_POINTS,
                         labels)
    Xh = homogeneous(X3)
    n = len(Xh)
    P = design_matrix(Xh, uv)                                             # Eq. (2).
    steps = [SHEET.step("1", {"n_points": n}),
             SHEET.step("2", {"shape": [2 * n, 12], "first_rows": P[:4]}, rows=2 * n)]
    if normalize:  # the same eq. (2) for the normalized points and pixels
        norm = hartley.normalize(X3, uv)
        P_solved = design_matrix(norm.points_h, norm.pixels)
        steps.append(hartley.normalization_step(
            norm, hartley.condition_number(P, rank=11), hartley.condition_number(P_solved, rank=11),
            system="P (eq. 2)"))
    else:
        P_solved = P

    # P = U Sigma V^T; V is 12 x 12 either way, and U is not needed beyond its first 12 columns.
    _, singular, Vt = np.linalg.svd(P_solved, full_matrices=False)
    _check_unique(P_solved, singular, Vt[-2], X3, uv, steps[:2])
    m = _fixed_sign(Vt[-1])                                               # m = v_12.

    extra = {}
    if normalize:  # M = T_px^-1 M' T_world, unit norm again
        extra = {"m_normalized": m}
        m = hartley.denormalize(m.reshape(3, 4), norm.T_px, norm.T_world).reshape(-1)
        m = _fixed_sign(m / np.linalg.norm(m))
    M = m.reshape(3, 4)
    steps.append(SHEET.step("2-solve", {
        "singular_values": singular, "smallest_singular_value": float(singular[-1]),
        "condition_sigma1_over_sigma11": float(singular[0] / singular[-2]),
        "m": m, "residual_norm_Pm": float(singular[-1]), "M": M, **extra}))

    dec = decompose_homogeneous(M, Xh)                                    # Eqs. (3)-(9).
    steps.extend(dec.steps)
    estimate, rms_step = estimate_from(M, dec, Xh, uv, labels, image_size_px, sheet=SHEET)
    steps.append(rms_step)
    options = {"n_points": n, "normalize": True} if normalize else {"n_points": n}
    return Derivation("homogeneous", tuple(steps), estimate, dec.warnings, options)


def check_input(points_world_mm, pixels_px, min_points: int, method: str, why: str, labels):
    """:func:`calib.validate.check_correspondences`, adding eq. (2)'s evidence to a degenerate rig.

    Shared by the linear methods (see :func:`degenerate_rig_error`).
    """
    try:
        X3, uv = check_correspondences(points_world_mm, pixels_px, min_points=min_points,
                                       method=method, why=why, labels=labels)
    except DegenerateRigError as exc:
        raise degenerate_rig_error(exc, points_world_mm, pixels_px) from None
    try:
        _check_two_off_plane(X3, labels)
    except DegenerateRigError as exc:
        raise _with_evidence(exc, X3, uv, _build_steps(X3, uv)) from None
    return X3, uv


def _check_two_off_plane(X3: np.ndarray, labels) -> None:
    """Fail where every point but one lies on a plane: eq. (2) (and 11) has a second solution.

    The plane's equation n . X = d, placed in m's blocks, is satisfied by all points but that one,
    whose two rows alone then meet the three coefficients of n's direction (the Z columns of a
    plane Z = 0): an exact null vector beside the camera's, whatever the noise. With noise it is
    even the smaller, and the DLT returned alpha = 1e-15 px (issue 24).
    """
    def axes(points):  # (ascending relative singular values, the plane's normal) by a 3 x 3 eigh
        centered = points - points.mean(axis=0)
        values, vectors = np.linalg.eigh(centered.T @ centered)
        s = np.sqrt(np.maximum(values, 0.0))
        return (s / s[-1] if s[-1] > 0 else s), vectors[:, 0], centered

    _, normal, centered = axes(X3)
    lone = int(np.argmax(np.abs(centered @ normal)))
    rest, _, _ = axes(np.delete(X3, lone, axis=0))
    if rest[1] >= PLANAR_TOL and rest[0] < PLANAR_TOL:  # the rest planar, not collinear
        name = labels[lone] if labels is not None else f"point {lone + 1}"
        raise DegenerateRigError(
            f"every point but one ({name}) lies on a plane: its two equations alone meet the "
            "plane normal's columns of eq. (2), which gives it a second exact null vector: m is "
            "not unique and the camera not fixed; raise a second point off the plane, or spread "
            "the points over two faces",
            evidence={"kind": "not-unique", "lone_point": lone}) from None


def _check_unique(P: np.ndarray, singular: np.ndarray, v11: np.ndarray, X3, uv, steps) -> None:
    """Fail when P m = 0 has a second independent solution, v_11 (see ``_UNIQUE_TOL``).

    A planar rig is caught earlier (:func:`calib.validate.check_rig_geometry`);
    this catches the rest, e.g. all points but one on a plane.
    """
    residual = float(singular[-2] / np.linalg.norm(np.linalg.norm(P, axis=0) * v11))
    if residual < _UNIQUE_TOL:
        raise _with_evidence(DegenerateRigError(
            f"the points do not fix the camera: P m = 0 (eq. 2) has a second null vector "
            f"(|P v11| = {residual:.1e} with unit columns), so m is not unique; e.g. all points "
            "but one lie on a plane: spread the points over two or more faces",
            evidence={"kind": "not-unique", "unit_column_residual_v11": residual}), X3, uv, steps)


def degenerate_rig_error(exc: DegenerateRigError, points_world_mm, pixels_px) -> DegenerateRigError:
    """``exc`` (a planar or collinear rig) carrying what eq. (2) shows of it.

    Its evidence gains ``singular_values_relative``, the singular values of P
    (eq. 2) in Hartley's frame divided by the largest, and its steps are the
    derivation up to eq. (2), so that a view explains the failure without
    recomputing it. Used by both linear methods.
    """
    if exc.evidence.get("kind") not in ("planar", "collinear"):
        return exc
    X3 = np.asarray(points_world_mm, dtype=float)  # validated up to the rig's shape
    uv = np.asarray(pixels_px, dtype=float)
    return _with_evidence(exc, X3, uv, _build_steps(X3, uv))


def _build_steps(X3: np.ndarray, uv: np.ndarray) -> list[Step]:
    """Eqs. (1) and (2) built, for a failure's derivation."""
    n = len(X3)
    first_rows = design_matrix(homogeneous(X3[:2]), uv[:2])
    return [SHEET.step("1", {"n_points": n}),
            SHEET.step("2", {"shape": [2 * n, 12], "first_rows": first_rows}, rows=2 * n)]


def _with_evidence(exc: DegenerateRigError, X3, uv, build: list[Step]) -> DegenerateRigError:
    """A copy of ``exc`` with P's singular values in Hartley's frame and the steps up to eq. (2)."""
    norm = hartley.normalize(X3, uv)
    singular = np.linalg.svd(design_matrix(norm.points_h, norm.pixels), compute_uv=False)
    relative = singular / singular[0]
    solve_step = SHEET.step("2-degenerate", {"singular_values": singular,
                                             "singular_values_relative": relative})
    return DegenerateRigError(str(exc), parameter=exc.parameter,
                              evidence={**exc.evidence, "singular_values_relative": relative},
                              steps=(*build, solve_step))
