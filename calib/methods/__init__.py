"""The calibration methods, one module each; every ``solve`` returns a Derivation.

- :mod:`calib.methods.homogeneous`: eqs. (1)-(9), P m = 0 by SVD.
- :mod:`calib.methods.m34`: eqs. (10)-(16), m34 = 1 and least squares.
- :mod:`calib.methods.radial`: eqs. (17)-(28), radial alignment, then kappa.
- :mod:`calib.methods.refine`: every parameter by Levenberg-Marquardt on the pixel error (after eq. 18).

Each module's ``solve(points_world_mm, pixels_px, *, labels=None,
image_size_px=(W, H), **its_own_options)`` validates its input and raises
:class:`calib.errors.CalibError` for what a user can fix.
"""

from __future__ import annotations

import inspect
from typing import Callable

from ..derivation import Derivation
from ..errors import CalibError
from . import homogeneous, m34, radial, refine

METHODS: dict[str, Callable[..., Derivation]] = {
    "homogeneous": homogeneous.solve,
    "m34": m34.solve,
    "radial": radial.solve,
    "refine": refine.solve,
}

__all__ = ["METHODS", "solve", "method_options"]


def method_options(method: str) -> set[str]:
    """The keyword options ``method`` accepts (beyond labels and image size)."""
    params = inspect.signature(_method(method)).parameters
    return {n for n, p in params.items() if p.kind is p.KEYWORD_ONLY} - {"labels", "image_size_px"}


def _method(method: str) -> Callable[..., Derivation]:
    try:
        return METHODS[method]
    except KeyError:
        raise CalibError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}") from None


def solve(method: str, points_world_mm, pixels_px, **options) -> Derivation:
    """Run ``method`` by name (see :data:`METHODS`).

    Options the method does not take are a user error (e.g. ``fix`` for a
    linear method), named in the message.
    """
    fn = _method(method)
    unknown = set(options) - method_options(method) - {"labels", "image_size_px"}
    if unknown:
        names = ", ".join("--" + n.replace("_", "-") for n in sorted(unknown))
        raise CalibError(f"the {method} method does not take {names}")
    return fn(points_world_mm, pixels_px, **options)
