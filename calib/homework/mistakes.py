"""The usual mistakes, each a named transformation of the correct key.

A :class:`Mistake` predicts the answers a student who made it would give,
from the key's own values (never by re-deriving them). The checker compares
each wrong answer with every prediction: an answer that matches one, within
the item's tolerance, is explained by that mistake, and its message says
which equation and what went wrong.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

__all__ = ["Mistake", "MISTAKES", "mistakes_for", "predict"]


@dataclass(frozen=True)
class Mistake:
    """A usual mistake.

    Attributes
    ----------
    name : str
        A short identifier (shown in reports: ``m34_sign``).
    title : str
        The mistake in a few words.
    eq : str
        The lecture's equation it concerns.
    message : str
        What went wrong and how to see it, for the student.
    kinds : tuple of str
        The problem kinds it applies to.
    transform : callable
        Key values -> the predicted answers that differ (other items as in the key).
    """

    name: str
    title: str
    eq: str
    message: str
    kinds: tuple[str, ...]
    transform: Callable[[dict], dict]


_ALL = ("decompose-m34", "decompose-homogeneous", "dlt")
_HOMOGENEOUS = ("decompose-homogeneous", "dlt")


def _rows(v: dict) -> np.ndarray:
    return np.stack([v["r1"], v["r2"], v["r3"]])


def _negate(v: dict, names) -> dict:
    return {n: -v[n] for n in names if n in v}


def _m34_sign(v):
    return _negate(v, ("m34", "r1", "r2", "r3", "tx", "ty", "tz"))


def _epsilon_sign(v):
    # rho -> -rho flips r3 = rho a3 and t = rho K^-1 b; r1 (eq. 9) has no rho, so r2 = r3 x r1
    # flips.
    return _negate(v, ("epsilon", "rho", "r2", "r3", "t"))


def _scale(v, names, factor) -> dict:
    return {n: v[n] * factor for n in names if n in v}


def _transposed(v):
    R = _rows(v)
    return {"r1": R[:, 0], "r2": R[:, 1], "r3": R[:, 2]}


def _principal_swapped_in_r(v):
    # r1 = m34/alpha (m1 - v0 m3) = r1 + (u0 - v0)/alpha r3, since m34 m3 = r3; t_x likewise with
    # m34 = t_z.
    du = v["u0"] - v["v0"]
    return {
        "r1": v["r1"] + du / v["alpha"] * v["r3"],
        "r2": v["r2"] - du / v["beta"] * v["r3"],
        "tx": v["tx"] + du * v["m34"] / v["alpha"],
        "ty": v["ty"] - du * v["m34"] / v["beta"],
    }


MISTAKES: tuple[Mistake, ...] = (
    Mistake(
        "m34_sign",
        "m34 with the wrong sign: the camera behind the rig",
        "14",
        "Eq. (14) gives only |m34| = 1/|m3|; the sign is that of t_z = m34 (eq. 16). "
        "The world origin is in front of the camera, so t_z > 0 and m34 = +1/|m3|. "
        "With m34 < 0 every r_i and t flip sign: the rig would be behind the camera (z < 0).",
        ("decompose-m34",),
        _m34_sign,
    ),
    Mistake(
        "epsilon_sign",
        "epsilon with the wrong sign: the camera behind the rig",
        "5",
        "epsilon = +1 or -1 in rho = epsilon/|a3| (eq. 5) is fixed by the known sign of t_z: "
        "t = rho K^-1 b gives t_z = rho b3, so epsilon = sign(b3) for t_z > 0. "
        "The other sign flips rho, r3 and t, and r2 = r3 x r1 with them (r1 of eq. 9 has no rho): "
        "det R is still +1 but the rig would be behind the camera.",
        _HOMOGENEOUS,
        _epsilon_sign,
    ),
    Mistake(
        "m34_squared_forgotten",
        "alpha, beta, u0, v0 without the factor m34^2",
        "15",
        "M was divided by m34 (eq. 14), so a cross or dot product of two of its rows carries "
        "1/m34^2: alpha = m34^2 |m1 x m3|, beta = m34^2 |m2 x m3|, u0 = m34^2 m1 . m3, "
        "v0 = m34^2 m2 . m3 (eq. 15).",
        ("decompose-m34",),
        lambda v: _scale(v, ("alpha", "beta", "u0", "v0"), 1.0 / v["m34"] ** 2),
    ),
    Mistake(
        "m34_not_squared",
        "alpha, beta, u0, v0 with m34 instead of m34^2",
        "15",
        "Each of m1 and m3 carries a factor 1/m34, so their cross and dot products carry 1/m34^2: "
        "the factor in eq. (15) is m34^2, not m34.",
        ("decompose-m34",),
        lambda v: _scale(v, ("alpha", "beta", "u0", "v0"), 1.0 / v["m34"]),
    ),
    Mistake(
        "r_without_m34",
        "r1, r2, r3 without the factor m34",
        "15-16",
        "r3 = m34 m3 (eq. 15), r1 = m34/alpha (m1 - u0 m3), r2 = m34/beta (m2 - v0 m3) (eq. 16): "
        "without m34 the rows of R are not unit vectors (check |r3| = 1).",
        ("decompose-m34",),
        lambda v: _scale(v, ("r1", "r2", "r3"), 1.0 / v["m34"]),
    ),
    Mistake(
        "t_without_m34",
        "t without the factor m34",
        "16",
        "t_x = m34/alpha (m14 - u0), t_y = m34/beta (m24 - v0) and t_z = m34 (eq. 16): "
        "the translation keeps the scale m34 that eq. (14) divided out; t_z is m34 itself, not 1.",
        ("decompose-m34",),
        lambda v: {**_scale(v, ("tx", "ty"), 1.0 / v["m34"]), "tz": 1.0},
    ),
    Mistake(
        "rho_squared_forgotten",
        "alpha, beta, u0, v0 without the factor rho^2",
        "5, 8",
        "rho (A b) = K (R t) (eq. 3): A is K R divided by rho, so a product of two rows of A "
        "carries 1/rho^2. u0 = rho^2 a1 . a3, v0 = rho^2 a2 . a3 (eq. 5), "
        "alpha = rho^2 |a1 x a3| sin theta, beta = rho^2 |a2 x a3| sin theta (eq. 8).",
        ("decompose-homogeneous",),
        lambda v: _scale(v, ("alpha", "beta", "u0", "v0"), 1.0 / v["rho"] ** 2),
    ),
    Mistake(
        "t_without_rho",
        "t without the factor rho",
        "after 9",
        "Eq. (3), rho (A b) = K (R t), gives K t = rho b, so t = rho K^-1 b (after eq. 9): "
        "K^-1 b alone is t divided by rho, the scale of the unit-norm M (|t| would come out near 1 "
        "instead of in millimetres).",
        ("decompose-homogeneous",),
        lambda v: _scale(v, ("t",), 1.0 / v["rho"]),
    ),
    Mistake(
        "theta_in_degrees",
        "theta in degrees where radians are asked",
        "8",
        "theta of eq. (8), the arccos of the cosine, is asked in radians (the library's unit; "
        "degrees are only for display): a value near 90 is degrees. Multiply by pi/180 "
        "(90 deg = 1.5708 rad).",
        _HOMOGENEOUS,
        lambda v: {"theta": float(np.degrees(v["theta"]))},
    ),
    Mistake(
        "cos_theta_sign",
        "the minus sign of cos theta dropped",
        "8",
        "cos theta = -(a1 x a3) . (a2 x a3) / (|a1 x a3| |a2 x a3|) (eq. 8): the minus comes from "
        "eq. (6), where rho^2 (a1 x a3) = -alpha r2 - alpha cot theta r1. "
        "Without it theta becomes pi - theta.",
        _HOMOGENEOUS,
        lambda v: {"theta": float(np.pi - v["theta"])},
    ),
    Mistake(
        "r1_r2_swapped",
        "r1 and r2 swapped",
        "9, 16",
        "r1 is the camera's x axis (image u, to the right) and r2 its y axis (image v, down): in "
        "eq. (14) r1 goes with alpha and u0 (the first row of M), r2 with beta and v0 "
        "(the second). In eq. (9) r1 comes from a2 x a3 "
        "(eq. 6: rho^2 (a2 x a3) = beta/sin theta r1).",
        _ALL,
        lambda v: {"r1": v["r2"], "r2": v["r1"]},
    ),
    Mistake(
        "r1_sign",
        "r1 with the wrong sign",
        "9, 16",
        "r1 = m34/alpha (m1 - u0 m3) in eq. (16), r1 = (a2 x a3)/|a2 x a3| in eq. (9): "
        "keep the order of the difference and of the cross product. Check that r1 x r2 = r3 "
        "(R is a rotation, det R = +1).",
        _ALL,
        lambda v: {"r1": -v["r1"]},
    ),
    Mistake(
        "r2_sign",
        "r2 with the wrong sign",
        "9, 16",
        "r2 = m34/beta (m2 - v0 m3) in eq. (16), r2 = r3 x r1 (not r1 x r3) in eq. (9). Check that "
        "r1 x r2 = r3 (R is a rotation, det R = +1).",
        _ALL,
        lambda v: {"r2": -v["r2"]},
    ),
    Mistake(
        "R_transposed",
        "the columns of R given for its rows",
        "13",
        "r1, r2, r3 are the rows of R (eq. 13: X_cam = R X_world + t, so r_i^T is row i); "
        "the columns of R are the world axes seen from the camera.",
        _ALL,
        _transposed,
    ),
    Mistake(
        "u0_v0_swapped_in_r",
        "r1 or t_x computed with v0 (r2 or t_y with u0)",
        "16",
        "In eq. (16) r1 = m34/alpha (m1 - u0 m3) and t_x = m34/alpha (m14 - u0) use u0, "
        "from the first row of eq. (14); r2 and t_y use v0, from the second row.",
        ("decompose-m34",),
        _principal_swapped_in_r,
    ),
    Mistake(
        "u0_v0_swapped",
        "u0 and v0 swapped",
        "5, 15",
        "u0 comes from the first row of M (m1 or a1) with m3 or a3, v0 from the second "
        "(eqs. 5, 15); u0 is the horizontal coordinate of the principal point.",
        _ALL,
        lambda v: {"u0": v["v0"], "v0": v["u0"]},
    ),
    Mistake(
        "alpha_beta_swapped",
        "alpha and beta swapped",
        "8, 15",
        "alpha (the horizontal focal length) comes from the first row of M (m1 x m3 or a1 x a3), "
        "beta from the second (eqs. 8, 15).",
        _ALL,
        lambda v: {"alpha": v["beta"], "beta": v["alpha"]},
    ),
)


def mistakes_for(kind: str) -> tuple[Mistake, ...]:
    """The mistake models that apply to ``kind``."""
    return tuple(m for m in MISTAKES if kind in m.kinds)


def predict(mistake: Mistake, key_values: dict[str, Any]) -> dict[str, Any]:
    """The answers a student making ``mistake`` gives: the key with the mistake's changes.

    Only items of the key are predicted (a mistake about rho predicts nothing
    for a kind without rho).
    """
    changed = mistake.transform(key_values)
    return {**key_values, **{n: changed[n] for n in changed if n in key_values}}
