"""Zhang's method: calibrate from several views of a flat board, step by step.

The lecture's methods need a 3D rig: a planar one makes P of eq. (2) rank
deficient (the degenerate-rigs lesson). A flat board seen in several poses
gives K all the same (Zhang 2000, "A flexible new technique for camera
calibration"):

1. **Z2** per view, the homography H from the board (X, Y) to the pixels, by
   the normalized DLT: a 2n x 9 system, its last right singular vector;
2. **Z3** two constraints per view on B = K^-T K^-1 (r1 and r2 of a rotation
   are orthonormal): v_12^T b = 0 and (v_11 - v_22)^T b = 0;
3. **Z9** the 2N x 6 system V b = 0, solved by SVD; its singular values say how
   many views are enough (1: impossible, 2: with zero skew, 3: general);
4. **K** in closed form from b;
5. **Rt** each view's R and t from K^-1 H, R made orthonormal;
6. the joint refinement of K, distortion and every pose
   (:mod:`calib.methods.board_refine`), with sigma from the covariance, and
   the residuals per view and per point, the worst view named.

Conventions: the board's points are (X, Y) in mm on its plane Z = 0, in the
order the detector gives the corners (:mod:`calib.photo.board`); pixels as
:mod:`calib.conventions` (origin top-left, v down).

Examples
--------
>>> import numpy as np
>>> from calib.methods import zhang
>>> board = zhang.board_points((4, 3), 30.0)
>>> K = np.array([[800., 0., 320.], [0., 780., 240.], [0., 0., 1.]])
>>> views = zhang.synthetic_views(K, board, n_views=3, tilt_deg=30.0)
>>> d = zhang.solve(board, views, refine=False)
>>> np.round(d.estimate.K, 6).tolist()[0]
[800.0, 0.0, 320.0]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..derivation import Derivation, jsonable, residual_summary
from ..errors import CalibError, DegenerateRigError
from ..normalization import apply, similarity_2d
from ..rotation import matrix_from_rotvec, nearest_rotation, orthonormality_error
from ..rotation import rotvec_from_matrix
from ..sheets.zhang import ONE_VIEW, PARALLEL_VIEWS, SHEET, ZERO_SKEW_NOTE

__all__ = [
    "solve", "board_points", "homography", "constraint_rows", "solve_b", "intrinsics_from_b",
    "pose_from_homography", "synthetic_views", "synthetic_poses", "BoardEstimate",
    "BoardDerivation", "MIN_POINTS", "RANK_RTOL",
]

MIN_POINTS = 4  # a homography has 8 degrees of freedom, 2 equations a point
# A singular value of V below this times the largest is zero: the views do not fix b.
RANK_RTOL = 1e-9
# Below this (but above RANK_RTOL) b is determined, but barely: a warning says so.
WEAK_RTOL = 1e-4


@dataclass(frozen=True, eq=False)
class BoardEstimate:
    """The result of Zhang's method: one K and distortion, a pose per view, residuals per view.

    Attributes
    ----------
    K : (3, 3) ndarray
        Refined (or linear, without refinement).
    distortion : (5,) ndarray
        OpenCV's k1, k2, p1, p2, k3 (zeros without refinement).
    rvecs, tvecs : (N, 3) ndarray
        Each view's R_cam_board as a rotation vector, and t (mm).
    view_names : tuple of str
    reprojected_px, residuals_px : tuple of (n, 2) ndarray
        Per view; residuals are observed - reprojected.
    rms_px : float
        Over every point of every view.
    view_rms_px : (N,) ndarray
    worst_view : str
    linear_K : (3, 3) ndarray
        The closed-form K (step K), before refinement.
    sigma : dict or None
        One standard deviation by parameter name (refinement only).
    covariance : ndarray or None
        Of ``sigma_names``.
    """

    K: np.ndarray
    distortion: np.ndarray
    rvecs: np.ndarray
    tvecs: np.ndarray
    view_names: tuple[str, ...]
    reprojected_px: tuple[np.ndarray, ...]
    residuals_px: tuple[np.ndarray, ...]
    rms_px: float
    view_rms_px: np.ndarray
    worst_view: str
    linear_K: np.ndarray
    sigma: dict[str, float] | None = None
    covariance: np.ndarray | None = None
    sigma_names: tuple[str, ...] = ()

    @property
    def R(self) -> np.ndarray:
        """(N, 3, 3) each view's R_cam_board."""
        return np.stack([matrix_from_rotvec(w) for w in self.rvecs])


@dataclass(frozen=True, eq=False)
class BoardDerivation(Derivation):
    """A :class:`calib.derivation.Derivation` whose estimate is a :class:`BoardEstimate`."""

    def summary(self) -> dict:
        """The flat JSON object of ``calib-lab solve-board --json``."""
        est = self.estimate
        K = est.K
        out = {
            "method": self.method, "n_views": len(est.view_names),
            "views": list(est.view_names), "K": K.tolist(), "linear_K": est.linear_K.tolist(),
            "fx": float(K[0, 0]), "fy": float(K[1, 1]), "cx": float(K[0, 2]),
            "cy": float(K[1, 2]), "skew": float(K[0, 1]),
            "distortion": dict(zip(("k1", "k2", "p1", "p2", "k3"), est.distortion.tolist())),
            "rms_px": float(est.rms_px),
            "view_rms_px": dict(zip(est.view_names, est.view_rms_px.tolist())),
            "worst_view": est.worst_view,
            "rvecs": est.rvecs.tolist(), "tvecs": est.tvecs.tolist(),
            "options": jsonable(self.options), "warnings": list(self.warnings),
        }
        if "rms_without_worst_px" in _values(self):
            out["rms_without_worst_px"] = float(self.value("rms_without_worst_px"))
        if est.sigma is not None:
            out["sigma"] = {k: float(v) for k, v in est.sigma.items()}
        return out

    def to_dict(self) -> dict:
        out = self.summary()
        out["steps"] = [s.to_dict() for s in self.steps]
        out["residuals_px"] = [r.tolist() for r in self.estimate.residuals_px]
        return out


def _values(derivation: Derivation) -> set:
    return {k for s in derivation.steps for k in s.values}


# --- The board ----------------------------------------------------------------------------------

def board_points(pattern: tuple[int, int], square_mm: float) -> np.ndarray:
    """(X, Y) in mm of a board's inner corners, row by row as OpenCV's detectors give them.

    ``pattern`` is (columns, rows) of inner corners, e.g. (9, 6); X along a row.
    """
    cols, rows = (int(v) for v in pattern)
    if cols < 2 or rows < 2:
        raise CalibError(f"a board has at least 2 x 2 inner corners, got {cols} x {rows}",
                         parameter="board")
    if not (np.isfinite(square_mm) and square_mm > 0):
        raise CalibError(f"the square must be a positive length in mm, got {square_mm}",
                         parameter="square")
    Y, X = np.mgrid[0:rows, 0:cols]
    return np.column_stack([X.ravel(), Y.ravel()]).astype(float) * float(square_mm)


# --- Z2: the homography of each view ------------------------------------------------------------

def homography(board_mm: np.ndarray, pixels_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H (3 x 3, H[2, 2] > 0, unit norm) with p ~ H (X, Y, 1), by the normalized DLT.

    Returns H and the singular values of the 2n x 9 system in Hartley's frames.
    """
    T_b, T_p = similarity_2d(board_mm), similarity_2d(pixels_px)
    Xn, un = apply(T_b, board_mm), apply(T_p, pixels_px)
    n = len(Xn)
    A = np.zeros((2 * n, 9))
    Xh = np.column_stack([Xn, np.ones(n)])
    A[0::2, 0:3] = Xh
    A[0::2, 6:9] = -un[:, :1] * Xh
    A[1::2, 3:6] = Xh
    A[1::2, 6:9] = -un[:, 1:] * Xh
    _, s, Vt = np.linalg.svd(A, full_matrices=False)
    Hn = Vt[-1].reshape(3, 3)
    H = np.linalg.inv(T_p) @ Hn @ T_b  # H = T_p^-1 H' T_b
    H = H / np.linalg.norm(H)
    return (H if H[2, 2] >= 0 else -H), s


def _transfer_rms(H: np.ndarray, board_mm: np.ndarray, pixels_px: np.ndarray) -> float:
    p = np.column_stack([board_mm, np.ones(len(board_mm))]) @ H.T
    return float(np.sqrt(np.mean(np.sum((p[:, :2] / p[:, 2:] - pixels_px) ** 2, axis=1))))


# --- Z3 and Z9: the constraints on B and their solution -----------------------------------------

def _v(H: np.ndarray, i: int, j: int) -> np.ndarray:
    """v_ij of Zhang's eq. (7), from columns i and j of H: h_i^T B h_j = v_ij^T b."""
    hi, hj = H[:, i], H[:, j]
    return np.array([hi[0] * hj[0], hi[0] * hj[1] + hi[1] * hj[0], hi[1] * hj[1],
                     hi[2] * hj[0] + hi[0] * hj[2], hi[2] * hj[1] + hi[1] * hj[2],
                     hi[2] * hj[2]])


def constraint_rows(H: np.ndarray) -> np.ndarray:
    """The 2 x 6 rows of one view: v_12^T and (v_11 - v_22)^T (Zhang's eq. 8)."""
    return np.array([_v(H, 0, 1), _v(H, 0, 0) - _v(H, 1, 1)])


def solve_b(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """b, the last right singular vector of V, with B11 > 0; and V's singular values."""
    _, s, Vt = np.linalg.svd(V)
    b = Vt[-1]
    return (b if b[0] > 0 else -b), s


def intrinsics_from_b(b: np.ndarray) -> np.ndarray:
    """K from b = (B11, B12, B22, B13, B23, B33), Zhang's Appendix B.

    Raises
    ------
    CalibError
        Where b is not K^-T K^-1 of any camera (B not positive definite): noise or bad
        correspondences larger than the views' leverage.
    """
    B11, B12, B22, B13, B23, B33 = b
    det2 = B11 * B22 - B12**2
    v0 = (B12 * B13 - B11 * B23) / det2
    lam = B33 - (B13**2 + v0 * (B12 * B13 - B11 * B23)) / B11
    if not (det2 > 0 and lam / B11 > 0):
        raise CalibError("the views' b is not K^-T K^-1 of any camera (B is not positive "
                         "definite): the corners are too noisy, or mismatched, for these poses; "
                         "tilt the board more, or check the corners' order")
    alpha = np.sqrt(lam / B11)
    beta = np.sqrt(lam * B11 / det2)
    gamma = -B12 * alpha**2 * beta / lam
    u0 = gamma * v0 / beta - B13 * alpha**2 / lam
    return np.array([[alpha, gamma, u0], [0.0, beta, v0], [0.0, 0.0, 1.0]])


def _image_frame(image_size_px: tuple[int, int]) -> np.ndarray:
    """N: pixels centred on the image and scaled by (w + h) / 2 (upper triangular, as K)."""
    w, h = (float(v) for v in image_size_px)
    f0 = (w + h) / 2.0
    return np.array([[1 / f0, 0.0, -w / 2 / f0], [0.0, 1 / f0, -h / 2 / f0], [0.0, 0.0, 1.0]])


# --- Rt: each view's pose -----------------------------------------------------------------------

def pose_from_homography(K: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """R (nearest rotation), t and the orthonormality error of [r1 r2 r3] before it."""
    A = np.linalg.solve(K, H)  # K^-1 H = [h1' h2' h3']
    lam = 1.0 / np.linalg.norm(A[:, 0])
    if A[2, 2] * lam < 0:  # the board in front: t_z > 0
        lam = -lam
    r1, r2, t = lam * A[:, 0], lam * A[:, 1], lam * A[:, 2]
    R0 = np.column_stack([r1, r2, np.cross(r1, r2)])
    return nearest_rotation(R0), t, orthonormality_error(R0)


# --- The solve ----------------------------------------------------------------------------------

def _check_views(board_mm, views_px, view_names):
    board = np.asarray(board_mm, dtype=float)
    if board.ndim != 2 or board.shape[1] not in (2, 3) or len(board) < MIN_POINTS:
        raise CalibError(f"the board needs at least {MIN_POINTS} points (X, Y) in mm, got "
                         f"shape {board.shape}", parameter="board")
    if board.shape[1] == 3:
        if np.any(np.abs(board[:, 2]) > 1e-9 * max(1.0, np.abs(board).max())):
            raise CalibError("a flat board's points have Z = 0 in its own frame",
                             parameter="board")
        board = board[:, :2]
    if np.linalg.matrix_rank(board - board.mean(axis=0), tol=1e-9 * np.abs(board).max()) < 2:
        raise CalibError("the board's points are collinear: a line fixes no homography",
                         parameter="board")
    views = [np.asarray(v, dtype=float) for v in views_px]
    names = (tuple(str(n) for n in view_names) if view_names is not None
             else tuple(f"view {j + 1}" for j in range(len(views))))
    if len(names) != len(views):
        raise CalibError(f"{len(names)} view names for {len(views)} views")
    if not views:
        raise CalibError("no view of the board: " + ONE_VIEW)
    for name, v in zip(names, views):
        if v.shape != board.shape or not np.all(np.isfinite(v)):
            raise CalibError(f"{name}: {len(board)} finite pixels (u, v) expected, one per board "
                             f"point, got shape {v.shape}")
    return board, views, names


def linear(board_mm, views_px, *, view_names=None, image_size_px=(640, 480)) -> dict:
    """Steps Z2 to Rt: the closed-form K and each view's pose, with the steps' values.

    Returns a dict with ``steps``, ``K``, ``R`` (N, 3, 3), ``t`` (N, 3), ``H`` (N, 3, 3),
    ``zero_skew`` and ``warnings``.

    Raises
    ------
    DegenerateRigError
        One view (``kind`` "one-view"), or views that leave V rank deficient ("parallel"),
        with the singular values of V and the steps so far.
    """
    board, views, names = _check_views(board_mm, views_px, view_names)
    steps = [SHEET.step("board", {"n_views": len(views), "n_points": len(board),
                                  "views": list(names)}, n_views=len(views),
                        n_points=len(board))]
    Hs = []
    for name, uv in zip(names, views):  # Z2
        H, s = homography(board, uv)
        Hs.append(H)
        steps.append(SHEET.step("Z2", {"view": name, "H": H, "singular_values_A": s,
                                       "transfer_rms_px": _transfer_rms(H, board, uv)},
                                view=name, rows=2 * len(board)))
    N = _image_frame(image_size_px)
    rows = np.concatenate([constraint_rows(N @ H / np.linalg.norm(N @ H)) for H in Hs])  # Z3
    steps.append(SHEET.step("Z3", {"rows_per_view": 2, "n_views": len(views), "V": rows}))
    zero_skew = len(views) == 2
    # Zero skew, B12 = 0, as a row of the same size as the others (so that V's singular values
    # compare).
    skew_row = np.array([0, 1, 0, 0, 0, 0]) * np.linalg.norm(rows, axis=1).mean()
    V = np.vstack([rows, skew_row]) if zero_skew else rows
    b, s = solve_b(V)  # Z9
    s_rel = s / s[0]
    rank = int(np.sum(s_rel > RANK_RTOL))
    values = {"V_rows": len(V), "singular_values": s, "singular_values_relative": s_rel,
              "rank_V": rank, "b": b, "zero_skew_assumed": zero_skew, "image_frame_N": N}
    note = SHEET["Z9"].note + (" " + ZERO_SKEW_NOTE if zero_skew else "")
    steps.append(SHEET.step("Z9", values, note=note, rows=len(V)))
    evidence = {"singular_values_relative": s_rel.tolist(), "rank": rank,
                "n_views": len(views)}
    if len(views) == 1:
        raise DegenerateRigError(ONE_VIEW + f" (here V is 2 x 6, rank {rank})",
                                 evidence={**evidence, "kind": "one-view"}, steps=tuple(steps))
    if rank < 5:
        small = ", ".join(f"{x:.1e}" for x in s_rel[rank:])
        raise DegenerateRigError(PARALLEL_VIEWS.format(rank=rank, small=small),
                                 evidence={**evidence, "kind": "parallel"}, steps=tuple(steps))
    warnings = []
    if s_rel[4] < WEAK_RTOL:
        warnings.append(f"V is nearly rank deficient (s5 / s1 = {s_rel[4]:.1e}): the boards are "
                        "close to parallel; the linear K is unreliable, tilt them more")
    Kn = intrinsics_from_b(b)  # K' = N K
    K = np.linalg.solve(N, Kn)
    K = K / K[2, 2]
    if zero_skew:
        K[0, 1] = 0.0  # B12 = 0 exactly means gamma = 0; remove its round-off
    steps.append(SHEET.step("K", {"K": K, "alpha": K[0, 0], "beta": K[1, 1], "gamma": K[0, 1],
                                  "u0": K[0, 2], "v0": K[1, 2]}))
    poses = [pose_from_homography(K, H) for H in Hs]  # Rt
    R = np.stack([p[0] for p in poses])
    t = np.stack([p[1] for p in poses])
    steps.append(SHEET.step("Rt", {"views": list(names),
                                   "rvecs": np.stack([rotvec_from_matrix(r) for r in R]),
                                   "tvecs": t, "orthonormality_error": [p[2] for p in poses]}))
    return {"steps": steps, "K": K, "R": R, "t": t, "H": np.stack(Hs), "zero_skew": zero_skew,
            "warnings": warnings, "board": board, "views": views, "names": names}


def solve(board_mm, views_px, *, view_names=None, image_size_px: tuple[int, int] = (640, 480),
          refine: bool = True, fix: tuple[str, ...] = ("skew",)) -> BoardDerivation:
    """Zhang's method on N views of one flat board: closed form, then the joint refinement.

    Parameters
    ----------
    board_mm : (n, 2) or (n, 3) array_like
        The board's points, (X, Y) in mm (Z = 0), e.g. :func:`board_points`.
    views_px : sequence of (n, 2) array_like
        Each view's pixels of the same points, in the same order.
    view_names : sequence of str, optional
        For the steps and messages (e.g. the photographs' file names).
    image_size_px : (int, int)
        Width and height; the linear step centres its frame on the image.
    refine : bool
        Also the joint refinement (:func:`calib.methods.board_refine.refine`).
    fix : tuple of str
        Held fixed in the refinement: ``skew`` (zero, as OpenCV) and any of k1, k2, p1, p2,
        k3 (at 0), or ``distortion`` for all five.

    Raises
    ------
    CalibError
        Bad input; :class:`calib.errors.DegenerateRigError` for one view or parallel views.
    """
    from . import board_refine  # it builds on this module's estimate

    lin = linear(board_mm, views_px, view_names=view_names, image_size_px=image_size_px)
    options = {"n_views": len(lin["views"]), "n_points": len(lin["board"]),
               "image_size_px": list(image_size_px), "refine": bool(refine), "fix": list(fix),
               "zero_skew_assumed": lin["zero_skew"]}
    warnings = list(lin["warnings"])
    if lin["zero_skew"]:
        warnings.append(ZERO_SKEW_NOTE)
    if refine:
        fit = board_refine.refine(lin["board"], lin["views"], lin["K"], lin["R"], lin["t"],
                                  fix=fix, view_names=lin["names"])
        steps = lin["steps"] + fit["steps"]
        K, dist, rvecs, tvecs = fit["K"], fit["distortion"], fit["rvecs"], fit["tvecs"]
        reprojected, sigma, cov, sigma_names = (fit["reprojected"], fit["sigma"],
                                                fit["covariance"], fit["sigma_names"])
        warnings += fit["warnings"]
    else:
        steps = list(lin["steps"])
        K, dist = lin["K"], np.zeros(5)
        rvecs = np.stack([rotvec_from_matrix(r) for r in lin["R"]])
        tvecs = lin["t"]
        reprojected = [board_refine.project_view(lin["board"], K, dist, w, t)
                       for w, t in zip(rvecs, tvecs)]
        sigma = cov = None
        sigma_names = ()
    estimate, view_steps = _residuals(lin, K, dist, rvecs, tvecs, reprojected, sigma, cov,
                                      sigma_names)
    return BoardDerivation("zhang", tuple(steps + view_steps), estimate, tuple(warnings),
                           options)


def _residuals(lin, K, dist, rvecs, tvecs, reprojected, sigma, cov, sigma_names):
    """The estimate, and the steps of the residuals per view (the worst named) and the RMS."""
    names, views = lin["names"], lin["views"]
    residuals = tuple(uv - p for uv, p in zip(views, reprojected))
    view_rms = np.array([np.sqrt(np.mean(np.sum(r**2, axis=1))) for r in residuals])
    worst = int(np.argmax(view_rms))
    all_r = np.concatenate(residuals)
    others = [r for j, r in enumerate(residuals) if j != worst]
    without = (float(np.sqrt(np.mean(np.sum(np.concatenate(others) ** 2, axis=1))))
               if others else float("nan"))
    point_norms = [np.sqrt(np.sum(r**2, axis=1)) for r in residuals]
    steps = [SHEET.step("views", {
        "views": list(names), "view_rms_px": view_rms, "worst_view": names[worst],
        "worst_view_rms_px": float(view_rms[worst]), "rms_without_worst_px": without,
        "point_residual_px": point_norms}),
        SHEET.step("rms", {**residual_summary(all_r), "linear_rms_px": _linear_rms(lin)})]
    estimate = BoardEstimate(
        K=K, distortion=np.asarray(dist, float), rvecs=np.asarray(rvecs, float),
        tvecs=np.asarray(tvecs, float), view_names=names, reprojected_px=tuple(reprojected),
        residuals_px=residuals, rms_px=float(np.sqrt(np.mean(np.sum(all_r**2, axis=1)))),
        view_rms_px=view_rms, worst_view=names[worst], linear_K=lin["K"], sigma=sigma,
        covariance=cov, sigma_names=tuple(sigma_names))
    return estimate, steps


def _linear_rms(lin) -> float:
    """The RMS of the closed-form K and poses, without distortion."""
    from .board_refine import project_view

    r = np.concatenate([uv - project_view(lin["board"], lin["K"], np.zeros(5),
                                          rotvec_from_matrix(R), t)
                        for uv, R, t in zip(lin["views"], lin["R"], lin["t"])])
    return float(np.sqrt(np.mean(np.sum(r**2, axis=1))))


# --- Synthetic views, for tests, the lab and the bench ------------------------------------------

def synthetic_poses(K, board_mm, *, n_views: int, tilt_deg: float = 30.0,
                    distance_mm: float | None = None, parallel: bool = False):
    """(rvecs, tvecs), each (N, 3): a board in ``n_views`` poses, as :func:`synthetic_views`."""
    board = np.asarray(board_mm, float)[:, :2]
    centre = board.mean(axis=0)
    size = float(np.ptp(board, axis=0).max())
    K = np.asarray(K, float)
    z = distance_mm if distance_mm is not None else 1.6 * size * K[0, 0] / (2 * K[0, 2])
    rvecs, tvecs = [], []
    for j in range(int(n_views)):
        phi = 0.0 if parallel else 2 * np.pi * j / max(int(n_views), 4)
        axis = np.array([np.cos(phi), np.sin(phi), 0.0])
        w = np.radians(tilt_deg) * axis + np.array([0.0, 0.0, 0.0 if parallel else 0.1 * j])
        R = matrix_from_rotvec(w)
        t = np.array([0.0, 0.0, z]) - R @ np.array([*centre, 0.0])
        if not parallel:
            t = t + np.array([0.05 * size * np.cos(3 * phi), 0.05 * size * np.sin(2 * phi), 0])
        else:
            t = t + np.array([0.1 * size * j, 0.0, 0.05 * size * j])
        rvecs.append(rotvec_from_matrix(R))
        tvecs.append(t)
    return np.array(rvecs), np.array(tvecs)


def synthetic_views(K, board_mm, *, n_views: int, tilt_deg: float = 30.0,
                    distance_mm: float | None = None, distortion=(0, 0, 0, 0, 0),
                    noise_px: float = 0.0, rng=None, parallel: bool = False):
    """Pixels of a board in ``n_views`` poses, tilted by ``tilt_deg`` about axes spread around.

    View j turns the board by ``tilt_deg`` about the in-plane axis at angle 2 pi j / max(N, 4)
    (so that 2 views turn about perpendicular axes), and a little about the optical axis,
    centred in front of the camera; ``parallel`` gives every view the first view's orientation
    (a degenerate set). Returns a list of (n, 2) arrays.
    """
    from .board_refine import project_view

    rng = np.random.default_rng(0) if rng is None else rng
    rvecs, tvecs = synthetic_poses(K, board_mm, n_views=n_views, tilt_deg=tilt_deg,
                                   distance_mm=distance_mm, parallel=parallel)
    views = []
    for w, t in zip(rvecs, tvecs):
        uv = project_view(board_mm, K, np.asarray(distortion, float), w, t)
        views.append(uv + rng.normal(0.0, noise_px, uv.shape) if noise_px else uv)
    return views
