"""Decompositions of a projection matrix into intrinsics and pose.

Shared by the methods and by homework, so that a key and a solve compute every
number in one place:

- :func:`decompose_homogeneous`: eqs. (3)-(9) and t = rho K^-1 b, for a
  unit-norm M (the homogeneous method).
- :func:`decompose_m34`: eqs. (13)-(16), for M with m34 = 1 (the m34 method,
  the lecture's homework; zero skew by assumption).

Each returns the ordered :class:`~calib.derivation.Step` s and the recovered
parameters. Frames and units: :mod:`calib.conventions`.

The formulas of eqs. (5)-(9) and (14)-(16) are written once, as array
functions that also take a stack of M (:func:`homogeneous_parameters`,
:func:`m34_parameters`, :func:`depth_signs`): a single decomposition uses them
with one M, the Monte Carlo study (:mod:`calib.study`) with one M per trial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import intrinsic_matrix
from .derivation import Step
from .rotation import orthonormality_error
from .sheets.homogeneous import SHEET
from .sheets.m34 import SHEET as M34

__all__ = [
    "Decomposition",
    "decompose_homogeneous",
    "decompose_m34",
    "epsilon_in_front",
    "mirrored_pairing",
    "homogeneous_parameters",
    "m34_parameters",
    "depth_signs",
]


@dataclass(frozen=True, eq=False)
class Decomposition:
    """Parameters recovered from M, and the steps that found them."""

    alpha: float
    beta: float
    theta: float
    u0: float
    v0: float
    R_cam_world: np.ndarray
    t_cam_world_mm: np.ndarray
    scale: float  # rho (eq. 3) or m34 (eq. 14): K [R | t] = scale * M
    epsilon: int
    steps: tuple[Step, ...]
    warnings: tuple[str, ...] = ()

    @property
    def K(self) -> np.ndarray:
        return intrinsic_matrix(self.alpha, self.beta, self.theta, self.u0, self.v0)


def epsilon_in_front(
    M: np.ndarray, points_h: np.ndarray | None, tz_positive: bool = True, *, symbol: str = "epsilon"
) -> tuple[int, str]:
    """The sign epsilon (eq. 5; for the m34 method the sign of m34, eq. 14): the rig in front.

    With points: the sign that puts most of them in front, i.e. the sign of
    the median of m3 . P_i (their depth is epsilon / |a3| times it). Without:
    the sign that makes t_z positive (``tz_positive``), i.e. the world origin
    in front of the camera. ``symbol`` names the sign in the returned note.
    """
    if points_h is not None:
        ahead = int(_count_ahead(M, points_h))
        n = len(points_h)
        eps = 1 if 2 * ahead > n else -1
        return eps, (
            f"m3 . P_i > 0 for {ahead} of {n} points, so {symbol} = {eps:+d} puts "
            f"{'them' if eps > 0 else 'the others'} in front (z > 0)"
        )
    s = float(M[2, 3])
    eps = (1 if s > 0 else -1) * (1 if tz_positive else -1)
    want = "positive" if tz_positive else "negative"
    if symbol == "epsilon":
        return eps, (
            f"b3 = {s:+.4g}; epsilon = {eps:+d} makes t_z = rho b3 {want} (we know the sign of t_z)"
        )
    return eps, f"t_z = m34, and t_z is known to be {want}: m34 = {eps:+d} / |m3|"


def _count_ahead(M: np.ndarray, points_h: np.ndarray) -> np.ndarray:
    """How many points have m3 . P_i > 0, for M (3, 4) or a stack (..., 3, 4).

    More than half ahead is the median of m3 . P_i being positive.
    """
    m3 = np.asarray(M, dtype=float)[..., 2, :, None]  # (..., 4, 1)
    return np.count_nonzero((points_h @ m3)[..., 0] > 0, axis=-1)


def depth_signs(M: np.ndarray, points_h: np.ndarray) -> np.ndarray:
    """epsilon of eq. (5) (or the sign of m34, eq. 14) for each M of a stack: the points in front.

    The sign that puts most points in front, as :func:`epsilon_in_front` with points.
    """
    return np.where(2 * _count_ahead(M, points_h) > len(points_h), 1, -1)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a . b over the last axis (one pair of vectors, or stacks of them)."""
    return np.einsum("...i,...i->...", a, b)


def _norm(a: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a, axis=-1)


def _intrinsic_matrices(alpha, beta, theta, u0, v0) -> np.ndarray:
    """:func:`calib.camera.intrinsic_matrix` (eq. 4) stacked: (...) -> (..., 3, 3)."""
    shape = np.shape(alpha)
    params = np.broadcast_arrays(*(np.ravel(p) for p in (alpha, beta, theta, u0, v0)))
    return np.array([intrinsic_matrix(*p) for p in zip(*params)]).reshape(shape + (3, 3))


def homogeneous_parameters(M: np.ndarray, epsilon) -> dict[str, np.ndarray]:
    """Eqs. (5)-(9) and t = rho K^-1 b for M (3, 4) or a stack (..., 3, 4), with its epsilon (...).

    Returns every intermediate by the name the steps of
    :func:`decompose_homogeneous` show (``rho``, ``r3``, ``u0``, ``v0``,
    ``a1_x_a3``, ``a2_x_a3``, ``norm_a1_x_a3``, ``norm_a2_x_a3``, ``cos_theta``,
    ``theta``, ``alpha``, ``beta``, ``r1``, ``r2``, ``R``, ``K``, ``t``).
    """
    M = np.asarray(M, dtype=float)
    a1, a2, a3, b = M[..., 0, :3], M[..., 1, :3], M[..., 2, :3], M[..., :, 3]

    rho = epsilon / _norm(a3)  # Eq. (5).
    r3 = rho[..., None] * a3
    u0 = rho**2 * _dot(a1, a3)
    v0 = rho**2 * _dot(a2, a3)

    a1_x_a3, a2_x_a3 = np.cross(a1, a3), np.cross(a2, a3)  # Eq. (6).
    n13, n23 = _norm(a1_x_a3), _norm(a2_x_a3)  # Eq. (7).

    cos_theta = np.clip(-_dot(a1_x_a3, a2_x_a3) / (n13 * n23), -1.0, 1.0)  # Eq. (8).
    theta = np.arccos(cos_theta)
    alpha = rho**2 * n13 * np.sin(theta)
    beta = rho**2 * n23 * np.sin(theta)

    r1 = a2_x_a3 / n23[..., None]  # Eq. (9).
    r2 = np.cross(r3, r1)

    K = _intrinsic_matrices(alpha, beta, theta, u0, v0)  # After eq. (9).
    t = rho[..., None] * np.linalg.solve(K, b[..., None])[..., 0]
    return {
        "rho": rho,
        "r3": r3,
        "u0": u0,
        "v0": v0,
        "a1_x_a3": a1_x_a3,
        "a2_x_a3": a2_x_a3,
        "norm_a1_x_a3": n13,
        "norm_a2_x_a3": n23,
        "cos_theta": cos_theta,
        "theta": theta,
        "alpha": alpha,
        "beta": beta,
        "r1": r1,
        "r2": r2,
        "R": np.stack([r1, r2, r3], axis=-2),
        "K": K,
        "t": t,
    }


def m34_parameters(M: np.ndarray, epsilon) -> dict[str, np.ndarray]:
    """Eqs. (14)-(16) for M (3, 4) or a stack (..., 3, 4), with the sign of m34 (...).

    Each M is divided by its own m34 first. Returns ``m34``, ``r3``,
    ``alpha``, ``beta``, ``u0``, ``v0``, ``r1``, ``r2``, ``R``, ``t`` (zero
    skew: theta = pi/2, eq. 13).
    """
    M = np.asarray(M, dtype=float)
    M = M / M[..., 2:3, 3:4]
    m1, m2, m3 = M[..., 0, :3], M[..., 1, :3], M[..., 2, :3]
    m14, m24 = M[..., 0, 3], M[..., 1, 3]

    m34 = epsilon / _norm(m3)  # Eq. (14).

    r3 = m34[..., None] * m3  # Eq. (15).
    alpha = m34**2 * _norm(np.cross(m1, m3))
    beta = m34**2 * _norm(np.cross(m2, m3))
    u0 = m34**2 * _dot(m1, m3)
    v0 = m34**2 * _dot(m2, m3)

    r1 = (m34 / alpha)[..., None] * (m1 - u0[..., None] * m3)  # Eq. (16).
    r2 = (m34 / beta)[..., None] * (m2 - v0[..., None] * m3)
    t = np.stack([m34 / alpha * (m14 - u0), m34 / beta * (m24 - v0), m34], axis=-1)
    return {
        "m34": m34,
        "r3": r3,
        "alpha": alpha,
        "beta": beta,
        "u0": u0,
        "v0": v0,
        "r1": r1,
        "r2": r2,
        "R": np.stack([r1, r2, r3], axis=-2),
        "t": t,
    }


# What det R = -1 means and which option undoes each of its two causes (the methods' warnings and
# errors).
MIRRORED_PAIRING = (
    "the rig and the image pair through a mirror (det R = -1: no rotation maps this rig onto this "
    "image): either the image's v axis points up (switch the image axes, --image-axes v-up, or "
    "back to v-down if it was given) or the rig's axes are left-handed, e.g. Z measured into the "
    "rig (mirror one world axis, --mirror-world X, Y or Z)"
)


def _checks(K, R, t, scale, M, sheet) -> tuple[Step, list[str]]:
    """The ``"checks"`` step of ``sheet`` (R a rotation, K [R | t] = scale M), and warnings."""
    reproduced = K @ np.column_stack([R, t])
    err = float(np.max(np.abs(reproduced - scale * M)) / max(np.max(np.abs(scale * M)), 1e-300))
    ortho = orthonormality_error(R)
    det = float(np.linalg.det(R))
    warnings = []
    if ortho > 1e-3:
        warnings.append(f"R is not orthonormal: max |R^T R - I| = {ortho:.2e}")
    if det < 0:
        warnings.append(f"det R = {det:+.3f} < 0: {MIRRORED_PAIRING}")
    elif err > 1e-6:
        warnings.append(
            f"K [R | t] does not reproduce the scaled M (relative error {err:.1e}): eq. (9) forces "
            "det R = +1 (r2 = r3 x r1), so r1 comes out negated (K is unaffected), and M has "
            f"det R = -1: {MIRRORED_PAIRING}"
        )
    values = {"max_abs_RtR_minus_I": ortho, "det_R": det, "relative_reproduction_error": err}
    return sheet.step("checks", values), warnings


def decompose_homogeneous(
    M: np.ndarray, points_h: np.ndarray | None = None, tz_positive: bool = True
) -> Decomposition:
    """Intrinsic and extrinsic parameters from a unit-norm M (eqs. 3-9).

    Parameters
    ----------
    M : (3, 4) array_like
        The projection matrix up to scale (the homogeneous method returns
        |M| = 1; any scale works).
    points_h : (N, 4) array_like, optional
        Homogeneous rig points, to choose epsilon so they are in front.
    tz_positive : bool
        Without points: the known sign of t_z.

    Notes
    -----
    With M = (A b) and rows a1, a2, a3 of A, rho (A b) = K (R t) (eq. 3) gives

    - rho = epsilon / |a3|, r3 = rho a3, u0 = rho^2 a1 . a3, v0 = rho^2 a2 . a3 (5)
    - cos theta = -(a1 x a3) . (a2 x a3) / (|a1 x a3| |a2 x a3|),
      alpha = rho^2 |a1 x a3| sin theta, beta = rho^2 |a2 x a3| sin theta (8)
    - r1 = (a2 x a3) / |a2 x a3|, r2 = r3 x r1 (9)
    - t = rho K^-1 b.
    """
    M = np.asarray(M, dtype=float)
    a1, a2, a3 = M[:, :3]
    b = M[:, 3]
    eps, why = epsilon_in_front(M, points_h, tz_positive)
    p = homogeneous_parameters(M, eps)
    theta = float(p["theta"])
    steps = [
        SHEET.step("3", {"a1": a1, "a2": a2, "a3": a3, "b": b, "norm_M": float(np.linalg.norm(M))}),
        SHEET.step("5", {"epsilon": eps, **_pick(p, "rho", "r3", "u0", "v0")}, note=why),
        SHEET.step("6", _pick(p, "a1_x_a3", "a2_x_a3")),
        SHEET.step("7", _pick(p, "norm_a1_x_a3", "norm_a2_x_a3")),
        SHEET.step(
            "8",
            {
                "cos_theta": float(p["cos_theta"]),
                "theta": theta,
                "theta_deg": float(np.degrees(theta)),
                **_pick(p, "alpha", "beta"),
            },
        ),
        SHEET.step("9", _pick(p, "r1", "r2")),
        SHEET.step("translation", _pick(p, "K", "t")),
    ]
    check, warnings = _checks(p["K"], p["R"], p["t"], p["rho"], M, SHEET)
    steps.append(check)
    return Decomposition(
        float(p["alpha"]),
        float(p["beta"]),
        theta,
        float(p["u0"]),
        float(p["v0"]),
        p["R"],
        p["t"],
        float(p["rho"]),
        eps,
        tuple(steps),
        tuple(warnings),
    )


def decompose_m34(
    M: np.ndarray, points_h: np.ndarray | None = None, tz_positive: bool = True
) -> Decomposition:
    """Intrinsic and extrinsic parameters from M with m34 = 1 (eqs. 13-16).

    The model of eq. (13) has no skew: K = [[alpha, 0, u0], [0, beta, v0], [0, 0, 1]].

    Parameters
    ----------
    M : (3, 4) array_like
        Rows (m1^T m14), (m2^T m24), (m3^T 1); any scale is first divided out
        so that M[2, 3] = 1.
    points_h : (N, 4) array_like, optional
        Homogeneous rig points, to choose the sign of m34 so they are in front.
    tz_positive : bool
        Without points: the known sign of t_z (= m34).

    Notes
    -----
    From eq. (14), m34 m3 = r3 and |r3| = 1, so |m34| = 1 / |m3|; its sign is
    that of t_z = m34. Then (eq. 15) r3 = m34 m3, alpha = m34^2 |m1 x m3|,
    beta = m34^2 |m2 x m3|, u0 = m34^2 m1 . m3, v0 = m34^2 m2 . m3 and
    (eq. 16) r1 = m34 / alpha (m1 - u0 m3), r2 = m34 / beta (m2 - v0 m3),
    t_x = m34 / alpha (m14 - u0), t_y = m34 / beta (m24 - v0), t_z = m34.
    """
    M = np.asarray(M, dtype=float)
    M = M / M[2, 3]
    m1, m2, m3 = M[:, :3]
    m14, m24 = M[0, 3], M[1, 3]
    eps, why = epsilon_in_front(M, points_h, tz_positive, symbol="the sign of m34")
    p = m34_parameters(M, eps)
    r1, r2, t = p["r1"], p["r2"], p["t"]
    steps = [
        M34.step("13", {"m1": m1, "m2": m2, "m3": m3, "m14": m14, "m24": m24}),
        M34.step("14", {"norm_m3": float(np.linalg.norm(m3)), "m34": p["m34"]}, note=why),
        M34.step("15", _pick(p, "r3", "alpha", "beta", "u0", "v0")),
        M34.step("16", {"r1": r1, "r2": r2, "tx": t[0], "ty": t[1], "tz": t[2]}),
    ]
    K = intrinsic_matrix(p["alpha"], p["beta"], np.pi / 2, p["u0"], p["v0"])
    check, warnings = _checks(K, p["R"], t, p["m34"], M, M34)
    # Eq. (13) has no skew; r1 . r2 = -cos(theta) says how much the data has.
    cos_implied = float(np.clip(-(r1 @ r2), -1.0, 1.0))
    theta_implied = float(np.degrees(np.arccos(cos_implied)))
    check.values.update({"r1_dot_r2": float(r1 @ r2), "theta_implied_deg": theta_implied})
    if abs(r1 @ r2) > 1e-3:
        warnings.append(
            f"the m34 model has no skew, but r1 . r2 = {r1 @ r2:+.2e}: the data implies "
            f"theta = {theta_implied:.4f} deg, which eq. (13) cannot represent "
            "(use the homogeneous method)"
        )
    steps.append(check)
    return Decomposition(
        float(p["alpha"]),
        float(p["beta"]),
        np.pi / 2,
        float(p["u0"]),
        float(p["v0"]),
        p["R"],
        t,
        float(p["m34"]),
        eps,
        tuple(steps),
        tuple(warnings),
    )


def _pick(values: dict, *names: str) -> dict:
    """The entries ``names`` of ``values``, in that order (the values a step shows)."""
    return {name: values[name] for name in names}


def mirrored_pairing(M: np.ndarray, points_world_mm: np.ndarray) -> bool:
    """Whether a projection matrix pairs the rig and the image through a mirror.

    With its sign chosen so that the points are in front (m3 . X + m34 > 0),
    M = rho K (R | t) with rho > 0, so det M_3x3 = rho^3 det K det R: for
    alpha, beta > 0 (det K > 0) the sign of det R. Negative: no rotation maps
    this rig onto this image (the image's v axis points up, or the rig's axes
    are left-handed), and a camera with det R = +1 fits it only with alpha or
    beta negative.
    """
    M = np.asarray(M, dtype=float)
    depth = np.asarray(points_world_mm, dtype=float) @ M[2, :3] + M[2, 3]
    return bool(np.linalg.det(np.sign(np.mean(depth)) * M[:, :3]) < 0)
