"""The calibration methods, one module each; every ``solve`` returns a Derivation.

- :mod:`calib.methods.homogeneous`: eqs. (1)-(9), P m = 0 by SVD.
- :mod:`calib.methods.m34`: eqs. (10)-(16), m34 = 1 and least squares.
"""

from __future__ import annotations

from typing import Callable

from ..derivation import Derivation
from . import homogeneous, m34

METHODS: dict[str, Callable[..., Derivation]] = {
    "homogeneous": homogeneous.solve,
    "m34": m34.solve,
}

__all__ = ["METHODS", "solve"]


def solve(method: str, points_world_mm, pixels_px, **options) -> Derivation:
    """Run ``method`` by name (see :data:`METHODS`)."""
    from ..errors import CalibError

    try:
        fn = METHODS[method]
    except KeyError:
        raise CalibError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}") from None
    return fn(points_world_mm, pixels_px, **options)
