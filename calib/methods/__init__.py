"""The calibration methods, one module each; every ``solve`` returns a Derivation.

- :mod:`calib.methods.homogeneous`: eqs. (1)-(9), P m = 0 by SVD.
- :mod:`calib.methods.m34`: eqs. (10)-(16), m34 = 1 and least squares.
- :mod:`calib.methods.radial`: eqs. (17)-(28), radial alignment, then kappa.
- :mod:`calib.methods.refine`: every parameter by nonlinear least squares on the
  pixel error (after eq. 18), scipy's least_squares.

:func:`solve` hands radial's and refine's result to
:func:`calib.methods.plausibility.review`, which warns where the camera is
implausible against the linear estimate or the mirrored rig (and restarts
refine from radial's camera where that fits better).

Each module's ``solve(points_world_mm, pixels_px, *, labels=None,
image_size_px=(W, H), **its_own_options)`` validates its input and raises
:class:`calib.errors.CalibError` for what a user can fix. :data:`METHODS`
says what each takes; :func:`solve` runs one by name.

Examples
--------
>>> from calib.methods import METHODS
>>> METHODS["radial"].options, METHODS["homogeneous"].min_points
(('distortion_terms', 'center_from', 'center', 'normalize'), 6)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..derivation import Derivation
from ..errors import CalibError
from . import homogeneous, m34, plausibility, radial, refine

__all__ = ["Method", "METHODS", "solve", "check_options"]

# Every method's solve takes these beside its own options.
COMMON_OPTIONS = ("labels", "image_size_px")


@dataclass(frozen=True)
class Method:
    """What a front end needs to know of a method, without running it.

    Attributes
    ----------
    name : str
        The key in :data:`METHODS` (and the ``--method`` of the command line).
    solve : callable
        ``solve(points_world_mm, pixels_px, *, labels, image_size_px, **options) -> Derivation``.
    min_points : int
        The fewest points it takes (the module's ``MIN_POINTS``).
    options : tuple of str
        Its keyword options beyond ``labels`` and ``image_size_px``, by their library names
        (refine's ``fit``: a stand-in optimizer, the lab's fast path, not a user's option).
    equations : str
        The lecture's equations it follows.
    title : str
        What it does, in one line.
    """

    name: str
    solve: Callable[..., Derivation]
    min_points: int
    options: tuple[str, ...]
    equations: str
    title: str


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("homogeneous", homogeneous.solve, homogeneous.MIN_POINTS, ("normalize",), "1-9",
           "P m = 0 for the unit vector m, by the SVD of P; M decomposed with skew"),
    Method("m34", m34.solve, m34.MIN_POINTS, ("normalize",), "10-16",
           "m34 = 1 and linear least squares; M decomposed without skew"),
    Method("radial", radial.solve, radial.MIN_POINTS,
           ("distortion_terms", "center_from", "center", "normalize"), "17-28",
           "the radial alignment constraint, then t_z, the focal length and kappa"),
    Method("refine", refine.solve, refine.MIN_POINTS,
           ("distortion_terms", "fix", "start", "loss", "loss_scale_px", "circle_radius_mm",
            "normals_world", "fit"),
           "after 18",
           "every parameter by Levenberg-Marquardt on the pixel error, from a linear start"),
)}


def check_options(method: str, options) -> Method:
    """The registry's entry of ``method``, once each of ``options`` is one it takes.

    Raises
    ------
    CalibError
        An unknown method, or an option the method does not take (e.g.
        ``fix`` for a linear method); then ``parameter`` is that option's name.
    """
    try:
        entry = METHODS[method]
    except KeyError:
        raise CalibError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}",
                         parameter="method") from None
    for name in options:
        if name not in entry.options and name not in COMMON_OPTIONS:
            takes = ", ".join(entry.options) or "none"
            raise CalibError(f"the {method} method does not take the parameter {name} "
                             f"(its parameters: {takes})", parameter=name)
    return entry


def solve(method: str, points_world_mm, pixels_px, **options) -> Derivation:
    """Run ``method`` by name (see :data:`METHODS`) with its ``options``.

    Raises
    ------
    CalibError
        As :func:`check_options`, and whatever the method raises.
    """
    entry = check_options(method, options)
    # Nearly degenerate rigs overflow and divide by zero on the way to an answer that the review
    # judges (or a refusal): numpy's floating-point warnings are not a user's business, and a
    # LAPACK that gives up is one line like any other refusal.
    with np.errstate(all="ignore"):
        try:
            derivation = entry.solve(points_world_mm, pixels_px, **options)
            # Every method's camera judged by what the points support (plausibility).
            return plausibility.review(derivation, entry.solve, points_world_mm, pixels_px,
                                       options)
        except CalibError as exc:
            raise plausibility.with_cause(exc, points_world_mm) from None
        except np.linalg.LinAlgError as exc:
            raise CalibError(
                f"the {method} method's linear algebra gave up ({exc}): the points are too "
                f"nearly degenerate for it; {plausibility.geometry_words(points_world_mm)}"
            ) from None
