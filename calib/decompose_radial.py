"""Eqs. (21)-(26): what m1, m2 of the radial alignment constraint (eq. 20) give.

With a1, a2 the first three entries of m1, m2 and (b1, b2) their last, and
pixels measured from the distortion center (u0 = v0 = 0, the lecture's
assumption for eq. 17),

    rho (a1; a2) = (alpha r1 - alpha cot(theta) r2; beta / sin(theta) r2)    (21)

so

- beta / alpha = |a2| / |a1|, cos(theta) = -a1 . a2 / (|a1| |a2|)    (22)
- alpha = epsilon rho |a1| sin(theta), beta = epsilon rho |a2| sin(theta)    (23)
- r1 = epsilon / sin(theta) (a1 / |a1| + cos(theta) / |a2| a2),
  r2 = epsilon a2 / |a2|, r3 = r1 x r2    (24)
- t_x = epsilon / sin(theta) (b1 / |a1| + b2 cos(theta) / |a2|),
  t_y = epsilon b2 / |a2|    (25, 26)

with epsilon = sign(rho) = -+1: the twofold ambiguity, resolved by the side of
the center the points are seen on (:func:`epsilon_radial`).

The formulas of eqs. (22)-(26) and the sign are written once, as array
functions that also take a stack of m1, m2 (:func:`radial_parameters`,
:func:`radial_signs`): :func:`decompose_radial` uses them with one, the
batched radial method of the Monte Carlo study
(:mod:`calib.study.batched_radial`) with one per trial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .derivation import Step
from .sheets.radial import SHEET, SIGN_NOTE, SIGN_UNRESOLVED_NOTE

__all__ = [
    "RadialDecomposition",
    "decompose_radial",
    "epsilon_radial",
    "radial_parameters",
    "radial_signs",
    "sign_terms",
]

# Points closer to the distortion center than this fraction of the farthest one's radius are not
# held against the sign epsilon: their side of the center is within the noise.
_SIGN_SURE_FRACTION = 0.05


@dataclass(frozen=True, eq=False)
class RadialDecomposition:
    """What eqs. (21)-(26) recover from m1, m2 of the radial method (eq. 20).

    alpha and beta are known only up to the scale |rho| (eq. 23), and t_z not
    at all: the nonlinear stage (eqs. 27-28) finds them.
    """

    theta: float
    beta_over_alpha: float
    alpha_over_rho: float  # |a1| sin(theta): alpha = |rho| times this (eq. 23)
    beta_over_rho: float  # |a2| sin(theta)
    R_cam_world: np.ndarray
    tx_mm: float
    ty_mm: float
    epsilon: int
    a1: np.ndarray
    a2: np.ndarray
    b: np.ndarray  # (b1, b2)
    candidates: dict  # epsilon -> {"R": ..., "tx": ..., "ty": ...}
    steps: tuple[Step, ...]
    warnings: tuple[str, ...] = ()


def radial_parameters(m12: np.ndarray, epsilon) -> dict[str, np.ndarray]:
    """Eqs. (22)-(26) for m1, m2 (2, 4) or a stack (..., 2, 4), with the sign epsilon (...).

    Returns every quantity by the name the steps of :func:`decompose_radial`
    show: ``norm_a1``, ``norm_a2``, ``beta_over_alpha``, ``cos_theta``,
    ``theta``, ``alpha_over_rho``, ``beta_over_rho``, ``R`` (rows r1, r2, r3),
    ``tx``, ``ty``.
    """
    m12 = np.asarray(m12, dtype=float)
    eps = np.asarray(epsilon, dtype=float)
    a1, a2 = m12[..., 0, :3], m12[..., 1, :3]
    b1, b2 = m12[..., 0, 3], m12[..., 1, 3]
    # Eq. (22). (np.vecdot is the dot product a1 @ a2 of one pair, bit for bit, on a stack too.)
    n1, n2 = np.sqrt(np.vecdot(a1, a1)), np.sqrt(np.vecdot(a2, a2))
    cos_clipped = np.clip(-np.vecdot(a1, a2) / (n1 * n2), -1.0, 1.0)
    theta = np.arccos(cos_clipped)
    sin_t, cos_t = np.sin(theta), np.cos(theta)
    # Eq. (23): alpha and beta are |rho| times these.
    alpha_over_rho, beta_over_rho = n1 * sin_t, n2 * sin_t
    # Eq. (24).
    r1 = (eps / sin_t)[..., None] * (a1 / n1[..., None] + (cos_t / n2)[..., None] * a2)
    r2 = (eps / n2)[..., None] * a2
    r3 = np.cross(r1, r2)
    # Eqs. (25)-(26).
    tx = eps / sin_t * (b1 / n1 + b2 * cos_t / n2)
    ty = eps * b2 / n2
    return {
        "norm_a1": n1,
        "norm_a2": n2,
        "beta_over_alpha": n2 / n1,
        "cos_theta": cos_clipped,
        "theta": theta,
        "alpha_over_rho": alpha_over_rho,
        "beta_over_rho": beta_over_rho,
        "R": np.stack([r1, r2, r3], axis=-2),
        "tx": tx,
        "ty": ty,
    }


def sign_terms(m12: np.ndarray, points_h: np.ndarray, centered_px: np.ndarray) -> np.ndarray:
    """s_i = u_i m1 . P_i + v_i m2 . P_i per point, for m1, m2 (2, 4) or a stack (..., 2, 4).

    ``centered_px`` is (n, 2), or (..., n, 2) with the stack.
    """
    # (..., n, 2): (m1 . P_i, m2 . P_i)
    h = np.asarray(points_h, dtype=float) @ np.swapaxes(m12, -1, -2)
    return np.sum(centered_px * h, axis=-1)


def radial_signs(m12: np.ndarray, points_h: np.ndarray, centered_px: np.ndarray) -> np.ndarray:
    """epsilon = sign(sum_i s_i) (:func:`epsilon_radial`), per m1, m2 of a stack."""
    return np.where(np.sum(sign_terms(m12, points_h, centered_px), axis=-1) > 0, 1, -1)


def epsilon_radial(
    m12: np.ndarray, points_h: np.ndarray, centered_px: np.ndarray
) -> tuple[int, dict, str]:
    """The sign epsilon (eq. 23) for which the first stage is consistent with lambda > 0.

    The ideal point lambda (u, v) = rho (m1 . P, m2 . P) / z (eqs. 17, 19)
    lies on the same side of the distortion center as the observed (u, v)
    when lambda > 0 (the model is invertible) and z > 0 (the point is in
    front). So epsilon = sign(rho) is the sign of
    S = sum_i (u_i m1 . P_i + v_i m2 . P_i): far points weigh most, where the
    sign is surest; the count of points that agree is reported.

    Returns
    -------
    epsilon : int
    values : dict
        ``S``, ``points_agreeing``, ``n_points``, ``far_points_disagreeing``.
    note : str
        The reason, in words.
    """
    s_i = sign_terms(m12, points_h, centered_px)
    total = float(np.sum(s_i))
    eps = 1 if total > 0 else -1
    agree = int(np.sum(eps * s_i > 0))
    # Near the center, noise alone can carry a point across it; only farther points count as
    # contradicting.
    radius = np.linalg.norm(centered_px, axis=1)
    far = radius > _SIGN_SURE_FRACTION * radius.max()
    values = {
        "S": total,
        "points_agreeing": agree,
        "n_points": int(len(s_i)),
        "far_points_disagreeing": int(np.sum(far & (eps * s_i <= 0))),
    }
    return eps, values, SIGN_NOTE.format(S=total, epsilon=eps, agree=agree, n=len(s_i), other=-eps)


def decompose_radial(
    m12: np.ndarray, points_h: np.ndarray | None = None, centered_px: np.ndarray | None = None
) -> RadialDecomposition:
    """Rotation, t_x, t_y, theta and beta / alpha from m1, m2 (eqs. 21-26; see the module
    docstring).

    Parameters
    ----------
    m12 : (2, 4) array_like
        Rows (m1^T m14) and (m2^T m24) up to scale, pixels centered on the
        distortion center (u0 = v0 = 0, the lecture's assumption for eq. 17).
    points_h : (N, 4) array_like, optional
        Homogeneous rig points and
    centered_px : (N, 2) array_like, optional
        their centered observed pixels, to resolve the sign epsilon
        (:func:`epsilon_radial`); without them epsilon = +1 is taken.
    """
    m12 = np.asarray(m12, dtype=float).reshape(2, 4)
    a1, a2 = m12[0, :3], m12[1, :3]
    b = m12[:, 3].copy()
    steps = [SHEET.step("21", {"a1": a1, "a2": a2, "b1": float(b[0]), "b2": float(b[1])})]
    both = radial_parameters(np.stack([m12, m12]), np.array([1, -1]))  # eqs. (22)-(26), each sign
    p = {k: v[0] for k, v in both.items()}  # what does not depend on the sign
    theta = float(p["theta"])
    steps.append(
        SHEET.step(
            "22",
            {
                "norm_a1": float(p["norm_a1"]),
                "norm_a2": float(p["norm_a2"]),
                "beta_over_alpha": float(p["beta_over_alpha"]),
                "cos_theta": float(p["cos_theta"]),
                "theta": theta,
                "theta_deg": float(np.degrees(theta)),
            },
        )
    )
    steps.append(
        SHEET.step(
            "23",
            {
                "alpha_over_rho": float(p["alpha_over_rho"]),
                "beta_over_rho": float(p["beta_over_rho"]),
            },
        )
    )
    candidates = {
        eps: {"R": both["R"][k], "tx": float(both["tx"][k]), "ty": float(both["ty"][k])}
        for k, eps in enumerate((1, -1))
    }
    steps.append(
        SHEET.step(
            "24", {"R_epsilon_plus": candidates[1]["R"], "R_epsilon_minus": candidates[-1]["R"]}
        )
    )
    steps.append(SHEET.step("25", {"b": b}))
    steps.append(
        SHEET.step(
            "26",
            {
                "tx_epsilon_plus": candidates[1]["tx"],
                "ty_epsilon_plus": candidates[1]["ty"],
                "tx_epsilon_minus": candidates[-1]["tx"],
                "ty_epsilon_minus": candidates[-1]["ty"],
            },
        )
    )
    if points_h is not None and centered_px is not None:
        eps, values, why = epsilon_radial(
            m12, np.asarray(points_h, float), np.asarray(centered_px, float)
        )
    else:
        eps, values, why = 1, {}, SIGN_UNRESOLVED_NOTE
    chosen = candidates[eps]
    values.update({"epsilon": eps, "R": chosen["R"], "tx": chosen["tx"], "ty": chosen["ty"]})
    steps.append(SHEET.step("sign", values, note=why))
    warnings = []
    if values.get("far_points_disagreeing", 0):
        warnings.append(
            f"{values['far_points_disagreeing']} point(s) away from the distortion center lie on "
            "the side opposite to the one epsilon predicts (lambda < 0): the center or those "
            "correspondences may be wrong"
        )
    return RadialDecomposition(
        theta,
        float(p["beta_over_alpha"]),
        float(p["alpha_over_rho"]),
        float(p["beta_over_rho"]),
        chosen["R"],
        chosen["tx"],
        chosen["ty"],
        eps,
        a1,
        a2,
        b,
        candidates,
        tuple(steps),
        tuple(warnings),
    )
