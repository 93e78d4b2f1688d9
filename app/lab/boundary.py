"""The lab's boundary: every value a browser sends, checked against its control's own range or
options.

A browser (or a script pretending to be one) can send any value for any
control: the slider ranges and the dropdowns' options are drawn in the page,
not enforced by viser. Unchecked, sigma -1, an outlier fraction of 2, an image
of 0 x 0 pixels or a residual gain of 1e308 reached the computation and broke
that lab with "Internal error ... ValueError" on every update. Here each field
of :class:`~app.lab.state.LabState` is checked against one table:

- the sliders: :data:`app.lab.state.RANGES` (the camera's from
  :mod:`calib.parameters`' limits): a number outside its range is *clamped*
  to it; something that is not a finite number is *refused*;
- the choices: the scenes shipped (:func:`scenes.list_scenes`), the methods
  (:data:`calib.methods.METHODS`), the image axes
  (:class:`calib.conventions.ImageAxes`), the image sizes
  (:data:`app.lab.state.IMAGE_SIZES`, or the scene's own), the kappa terms
  q = 1 .. :data:`calib.parameters.MAX_KAPPA_TERMS`: anything else is refused;
- the whole numbers (seed, points used) within their bounds, the switches
  true or false.

A refused value leaves its field as it was; both outcomes come with one line
for the page.

>>> from app.lab.state import LabState
>>> old = LabState.from_scene()
>>> new, notes = check_state(old, old.replace(sigma_px=-1.0, method="magic"))
>>> new.sigma_px, new.method
(0.0, 'homogeneous')
>>> [n.field for n in notes]
['sigma_px', 'method']
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

from calib.conventions import ImageAxes
from calib.methods import METHODS
from calib.parameters import MAX_KAPPA_TERMS
from scenes import list_scenes, load_scene

from .state import (
    IMAGE_SIZES,
    LOSSES,
    MIRRORS,
    POINT_SOURCES,
    POINTS_ORDERS,
    RADIAL_CENTERS,
    RANGES,
    RESIDUAL_SCALES,
    LabState,
)

__all__ = ["Note", "check_state", "MAX_SEED", "MAX_POINTS_USED"]

# The seed control's bounds (a number input, 0 .. 10**6 in the page) and "points used" (0: all of
# them).
MAX_SEED = 10**6
MAX_POINTS_USED = 10**6


@dataclass(frozen=True)
class Note:
    """What the boundary did to one field: ``"clamped"`` to its range or ``"refused"`` (the old
    value kept)."""

    field: str
    action: str
    message: str


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _real(value) -> float | None:
    """``value`` as a finite float, or None (bools, text and NaN are not numbers here)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    x = float(value)
    return x if math.isfinite(x) else None


def _whole(value) -> int | None:
    x = _real(value)
    return int(x) if x is not None and x.is_integer() else None


def _ranged(name: str, value, old):
    r = RANGES[name]
    x = _real(value)
    if x is None:
        return old, Note(name, "refused",
                         f"{name} = {_show(value)} is not a finite number; kept {old:g}")
    clipped = r.clip(x)
    if clipped != x:
        return clipped, Note(name, "clamped",
                             f"{name} = {x:g} is outside {r.min:g} .. {r.max:g}; "
                             f"set to {clipped:g}")
    return x, None


def _counted(name: str, value, old, high: int):
    n = _whole(value)
    if n is None:
        return old, Note(name, "refused",
                         f"{name} = {_show(value)} is not a whole number; kept {old}")
    clipped = min(max(n, 0), high)
    if clipped != n:
        return clipped, Note(name, "clamped",
                             f"{name} = {n} is outside 0 .. {high}; set to {clipped}")
    return n, None


def _chosen(name: str, value, old, options) -> tuple:
    if isinstance(value, str) and value in options:
        return value, None
    shown = ", ".join(map(str, options))
    return old, Note(name, "refused", f"{name} = {_show(value)} is not one of {shown}; kept {old}")


def _switch(name: str, value, old):
    if isinstance(value, bool):
        return value, None
    return old, Note(name, "refused",
                     f"{name} = {_show(value)} is neither true nor false; kept {old}")


def _terms(value, old):
    q = _whole(value)
    if q is None or not 1 <= q <= MAX_KAPPA_TERMS:
        return old, Note("distortion_terms", "refused",
                         f"distortion_terms = {_show(value)} is not 1 .. {MAX_KAPPA_TERMS}; "
                         f"kept {old}")
    return q, None


_CHOICES = {
    "radial_center": lambda: RADIAL_CENTERS,
    "mirror_world": lambda: MIRRORS,
    "points_source": lambda: POINT_SOURCES,
    "points_order": lambda: POINTS_ORDERS,
    "loss": lambda: LOSSES,
    "residual_scale": lambda: RESIDUAL_SCALES,
    "method": lambda: tuple(METHODS),
    "image_axes": lambda: tuple(a.value for a in ImageAxes),
    "scene": lambda: tuple(list_scenes()),
}
_SWITCHES = ("use_file", "normalize", "show_rays")
_COUNTS = {"seed": MAX_SEED, "max_points": MAX_POINTS_USED}


def _size(old: LabState, new: LabState) -> tuple[dict, Note | None]:
    """The image size: one of :data:`IMAGE_SIZES` or the size the lab had (a scene's own)."""
    size = (new.width_px, new.height_px)
    allowed = [*IMAGE_SIZES, (old.width_px, old.height_px)]
    if new.scene in list_scenes():  # a scene's own size (a reset, another scene)
        own = load_scene(new.scene).intrinsics
        allowed.append((int(own["width_px"]), int(own["height_px"])))
    if all(_whole(v) is not None for v in size) and tuple(int(v) for v in size) in allowed:
        return {"width_px": int(size[0]), "height_px": int(size[1])}, None
    offered = ", ".join(f"{w} x {h}" for w, h in IMAGE_SIZES)
    # A label that is no size at all (a dropdown's forged text) stands in both fields: said once.
    sent = _show(size[0]) if size[0] is size[1] else f"{_show(size[0])} x {_show(size[1])}"
    return ({"width_px": old.width_px, "height_px": old.height_px},
            Note("image_size", "refused", f"image size {sent} is not one of "
                                          f"{offered}; kept {old.width_px} x {old.height_px}"))


def _check_field(name: str, value, old):
    if name in RANGES:
        return _ranged(name, value, old)
    if name in _COUNTS:
        return _counted(name, value, old, _COUNTS[name])
    if name in _CHOICES:
        return _chosen(name, value, old, _CHOICES[name]())
    if name in _SWITCHES:
        return _switch(name, value, old)
    if name == "distortion_terms":
        return _terms(value, old)
    # a new field: add its rule
    raise KeyError(f"the lab's boundary has no rule for the field {name!r}")


def check_state(old: LabState, new: LabState, *, has_data: bool = True, scene_allowed=None,
                fields=None) -> tuple[LabState, list[Note]]:
    """``new`` with each field that differs from ``old`` checked: clamped, refused (old value), or
    kept.

    Parameters
    ----------
    old : LabState
        The lab's state before the change (trusted: it passed here before).
    new : LabState
        The state a browser asked for.
    has_data : bool
        Whether the lab holds a points file (``use_file`` is refused without one).
    scene_allowed : callable, optional
        ``scene_allowed(name) -> bool`` replacing the shipped names (a lab on a rig of its own).
    fields : collection of str, optional
        The only fields in which ``new`` may differ from ``old`` (a control's
        one value: one field checked instead of all 32); all by default.

    Returns
    -------
    state : LabState
        What the lab may use.
    notes : list of Note
        One per clamped or refused field, in the order of the state's fields.
    """
    fixed: dict = {}
    notes: list[Note] = []
    for name in _NAMES if fields is None else [n for n in _NAMES if n in fields]:
        value, before = getattr(new, name), getattr(old, name)
        if name in ("width_px", "height_px") or value == before and type(value) is type(before):
            continue
        if name == "scene" and scene_allowed is not None and scene_allowed(value):
            continue
        checked, note = _check_field(name, value, before)
        if name == "use_file" and checked and not has_data:
            checked, note = before, Note(name, "refused",
                                         "use_file: no points file is loaded; load one first")
        if checked is not value:
            fixed[name] = checked
        if note is not None:
            notes.append(note)
    if (new.width_px, new.height_px) != (old.width_px, old.height_px):
        size, note = _size(old, new)
        fixed.update(size)
        if note is not None:
            notes.append(note)
    return (new.replace(**fixed) if fixed else new), notes


_NAMES = tuple(f.name for f in dataclasses.fields(LabState))  # the state's order: the notes' order
