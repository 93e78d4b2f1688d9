"""What each homework kind asks for: its answer items, their shapes and tolerances.

An item is one answer a student gives (``alpha``, ``r1``, ``M``, ...). Its
tolerance rule says how close is right:

``relative``
    |given - key| <= RTOL |key| (scalars: 4 significant figures and more).
``unit``
    each component within UNIT_ATOL of the key (rows of R, unit vectors).
``exact``
    the same integer (epsilon = +1 or -1).
``relative-to-t``
    each component of t within RTOL |t| (a component of t may be near zero,
    so its own size is no scale for it).
``up-to-scale``
    M is known only up to a factor (eq. 3): the given M is first scaled by
    the s minimising |s M_given - M_key| (a negative s is allowed), then each
    block a1, a2, a3 (rows of A) and b is compared with RTOL times that
    block's largest entry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..parameters import PARAMETERS

__all__ = [
    "RTOL",
    "UNIT_ATOL",
    "Item",
    "KIND_ITEMS",
    "KINDS",
    "items_of",
    "tolerance_of",
    "short_tolerance",
    "compare",
]

# Relative tolerance on scalars: generous against rounding in a student's
# arithmetic (the given numbers carry 10 significant digits), strict enough to
# catch every mistake model (the smallest one changes a value by > 1e-3).
RTOL = 1e-4
# Absolute tolerance on the components of a unit vector (a row of R).
UNIT_ATOL = 1e-4


@dataclass(frozen=True)
class Item:
    """One answer item.

    Attributes
    ----------
    name : str
        The key in an answer file (the lecture's symbol).
    size : int
        1 (a number), 3 (a 3-vector) or 12 (the 3 x 4 matrix M).
    rule : str
        The tolerance rule (see the module docstring).
    formula : str
        How it is found, in words and the lecture's equation number: the hint
        shown when an answer is wrong for a reason the checker does not know.
    unit : str
        The unit the answer is given in ("px", "mm", "rad", ""). For a camera
        parameter it comes from :mod:`calib.parameters`, in the library's
        units (an answer is a library value: theta in radians); other items
        (m34, rho, the rows of R, t, M) state their own.
    """

    name: str
    size: int
    rule: str
    formula: str
    unit: str | None = None

    def __post_init__(self):
        if self.unit is None:
            object.__setattr__(self, "unit", _library_unit(self.name))

    @property
    def shape_text(self) -> str:
        if self.rule == "exact":
            return "+1 or -1"
        return {1: "a number", 3: "3 numbers", 12: "12 numbers (M row by row)"}[self.size]


def _library_unit(name: str) -> str:
    """A camera parameter's unit inside the library (its shown unit; radians where shown in
    degrees).

    Anything that is not a camera parameter has no unit unless its item states one.
    """
    p = PARAMETERS.get(name)
    if p is None:
        return ""
    return p.unit if p.factor == 1.0 else "rad"


_R_ITEMS_M34 = (
    Item("r1", 3, "unit", "r1 = m34 / alpha (m1 - u0 m3)  (eq. 16)"),
    Item("r2", 3, "unit", "r2 = m34 / beta (m2 - v0 m3)  (eq. 16)"),
    Item("r3", 3, "unit", "r3 = m34 m3  (eq. 15)"),
)

_R_ITEMS_HOMOGENEOUS = (
    Item("r1", 3, "unit", "r1 = (a2 x a3) / |a2 x a3|  (eq. 9)"),
    Item("r2", 3, "unit", "r2 = r3 x r1  (eq. 9)"),
    Item("r3", 3, "unit", "r3 = rho a3  (eq. 5)"),
)

_INTRINSICS_HOMOGENEOUS = (
    Item("u0", 1, "relative", "u0 = rho^2 (a1 . a3)  (eq. 5)"),
    Item("v0", 1, "relative", "v0 = rho^2 (a2 . a3)  (eq. 5)"),
    Item(
        "theta",
        1,
        "relative",
        "cos theta = -(a1 x a3) . (a2 x a3) / (|a1 x a3| |a2 x a3|), theta in radians  (eq. 8)",
    ),
    Item("alpha", 1, "relative", "alpha = rho^2 |a1 x a3| sin theta  (eq. 8)"),
    Item("beta", 1, "relative", "beta = rho^2 |a2 x a3| sin theta  (eq. 8)"),
)

KIND_ITEMS: dict[str, tuple[Item, ...]] = {
    "decompose-m34": (
        Item(
            "m34",
            1,
            "relative",
            "m34 = 1 / |m3|, positive because t_z = m34 > 0  (eq. 14)",
            unit="mm",
        ),
        Item("alpha", 1, "relative", "alpha = m34^2 |m1 x m3|  (eq. 15)"),
        Item("beta", 1, "relative", "beta = m34^2 |m2 x m3|  (eq. 15)"),
        Item("u0", 1, "relative", "u0 = m34^2 m1 . m3  (eq. 15)"),
        Item("v0", 1, "relative", "v0 = m34^2 m2 . m3  (eq. 15)"),
        *_R_ITEMS_M34,
        Item("tx", 1, "relative-to-t", "t_x = m34 / alpha (m14 - u0)  (eq. 16)"),
        Item("ty", 1, "relative-to-t", "t_y = m34 / beta (m24 - v0)  (eq. 16)"),
        Item("tz", 1, "relative-to-t", "t_z = m34  (eq. 16)"),
    ),
    "decompose-homogeneous": (
        Item("rho", 1, "relative", "rho = epsilon / |a3|  (eq. 5)"),
        Item(
            "epsilon",
            1,
            "exact",
            "epsilon = +1 or -1, the sign that makes t_z = rho b3 positive  (eq. 5)",
        ),
        *_INTRINSICS_HOMOGENEOUS,
        *_R_ITEMS_HOMOGENEOUS,
        Item("t", 3, "relative-to-t", "t = rho K^-1 b  (after eq. 9)", unit="mm"),
    ),
    "dlt": (
        Item(
            "M",
            12,
            "up-to-scale",
            "the unit m minimising |P m|: the right singular vector of P's smallest singular value "
            "(eq. 2); forming P^T P squares P's condition number "
            "and can cost the digits checked here",
        ),
        *_INTRINSICS_HOMOGENEOUS,
        *_R_ITEMS_HOMOGENEOUS,
        Item("t", 3, "relative-to-t", "t = rho K^-1 b  (after eq. 9)", unit="mm"),
    ),
}

KINDS: tuple[str, ...] = tuple(KIND_ITEMS)


def items_of(kind: str) -> tuple[Item, ...]:
    """The answer items of ``kind``, in the order of the derivation."""
    return KIND_ITEMS[kind]


def _t_norm(key_values: dict) -> float:
    if "t" in key_values:
        return float(np.linalg.norm(key_values["t"]))
    return float(np.linalg.norm([key_values["tx"], key_values["ty"], key_values["tz"]]))


def tolerance_of(item: Item, key_values: dict) -> tuple[float, str]:
    """The absolute tolerance per component for ``item`` and the rule in words.

    For ``up-to-scale`` the number is the relative tolerance per block.
    """
    value = key_values[item.name]
    unit = f" {item.unit}" if item.unit else ""
    if item.rule == "relative":
        tol = RTOL * abs(float(value))
        return tol, f"relative {RTOL:g}: |given - key| <= {tol:.3g}{unit}"
    if item.rule == "unit":
        return UNIT_ATOL, f"absolute {UNIT_ATOL:g} per component (a unit vector)"
    if item.rule == "exact":
        return 0.0, "exact (+1 or -1)"
    if item.rule == "relative-to-t":
        tol = RTOL * _t_norm(key_values)
        return tol, f"relative {RTOL:g} of |t|: |given - key| <= {tol:.3g}{unit} per component"
    if item.rule == "up-to-scale":
        return RTOL, (
            f"up to scale and sign; after scaling to the key, each of a1, a2, a3 and b within "
            f"relative {RTOL:g} of its largest entry"
        )
    raise ValueError(f"unknown tolerance rule {item.rule!r}")


def short_tolerance(item: Item, key_values: dict) -> str:
    """The tolerance in a few characters, for a table cell (``± 0.134 px``)."""
    tol, _ = tolerance_of(item, key_values)
    unit = f" {item.unit}" if item.unit else ""
    return {
        "relative": f"± {tol:.3g}{unit}",
        "unit": f"± {tol:g} each",
        "exact": "exact",
        "relative-to-t": f"± {tol:.3g}{unit} each",
        "up-to-scale": f"up to scale, {tol:g} per block",
    }[item.rule]


def _scaled_blocks_error(given: np.ndarray, key: np.ndarray) -> float:
    """Largest block-relative deviation of s * given from key, s by least squares."""
    G, Km = np.asarray(given, float).reshape(3, 4), np.asarray(key, float).reshape(3, 4)
    gg = float(np.sum(G * G))
    if gg == 0.0:
        return float("inf")
    D = (np.sum(G * Km) / gg) * G - Km
    blocks = [(D[i, :3], Km[i, :3]) for i in range(3)] + [(D[:, 3], Km[:, 3])]
    return max(float(np.max(np.abs(d)) / np.max(np.abs(k))) for d, k in blocks)


def compare(item: Item, given, target, scale_values: dict) -> tuple[bool, float]:
    """Whether ``given`` matches ``target`` within ``item``'s tolerance, and the deviation.

    ``target`` is the key's value or a mistake model's prediction, and
    ``scale_values`` the answers it belongs to (the key's, or the whole
    prediction): the tolerance is taken from them, so a prediction is held
    to the same rule at its own scale.
    The deviation is the largest absolute one per component (for
    ``up-to-scale``: the largest block-relative one).
    """
    tol, _ = tolerance_of(item, scale_values)
    if item.rule == "up-to-scale":
        err = _scaled_blocks_error(given, target)
        return bool(err <= tol), err
    err = float(np.max(np.abs(np.asarray(given, float) - np.asarray(target, float))))
    if item.rule == "exact":
        return bool(err == 0.0), err
    return bool(err <= tol), err
