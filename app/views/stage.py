"""The projector's stage: one panel fills the area left of the controls, the others a click
or a key away.

A lab's views are docked panels of one column on the left (:mod:`app.browser_lab`); the stage
shows one of them, or the image and the derivation side by side, or gives the whole area to the
3D view, or (the desk) the image over the derivation beside the 3D view. The choice is a
button group at the top of the controls, keys 1-9, 0 and - press its buttons, and it is part of the
setting in the address (:mod:`app.url_state`). Presentation mode's stage is "image +
derivation"; the normal mode's the desk, until the user chooses.

>>> default(False), default(True)
('desk', 'side')
>>> [s.key for s in STAGES][:4]
['desk', 'side', 'image', 'derivation']
"""

from __future__ import annotations

from dataclasses import dataclass

from app.viser_private import button_keys_html, marked_button_css, stage_layout_css

from .style import SHARES

__all__ = ["Stage", "STAGES", "KEYS", "LABEL", "LABELS", "known", "default", "by_label", "css",
           "keys_html", "panel_mark",
           "canvas_share"]


@dataclass(frozen=True)
class Stage:
    key: str  # in the address (stage=...)
    label: str  # its button
    shown: tuple[str, ...]  # the docked panels shown, in order (none: the 3D view has the area)
    side_by_side: bool = False
    full: bool = True  # the panels take the whole area (no 3D view)


STAGES = (
    Stage("desk", "Desk", ("image", "derivation"), full=False),
    Stage("side", "Image + derivation", ("image", "derivation"), side_by_side=True),
    Stage("image", "Image", ("image",)),
    Stage("derivation", "Derivation", ("derivation",)),
    Stage("3d", "3D", ()),
    Stage("lessons", "Lesson", ("lessons",)),
    Stage("results", "Results", ("results",)),
    Stage("experiment", "Experiment", ("experiment",)),
    Stage("homework", "Homework", ("homework",)),
    Stage("photo", "Photo", ("photo",)),
    Stage("board", "Board", ("board",)),
    Stage("class", "Class", ("class",)),
)
_BY_KEY = {s.key: s for s in STAGES}
LABELS = {s.key: s.label for s in STAGES}
KEYS = "1234567890-="  # the keys of the buttons, in order
LABEL = "on stage"
# The panels in the left column, each known by the mark it holds (panel_mark).
PANELS = ("image", "derivation", "lessons", "results", "experiment", "homework", "photo", "board",
          "class")
# The image's share of the stage beside the derivation: both readable at 1280 x 720.
_SIDE_SPLIT = 0.55


def default(present: bool) -> str:
    """The stage when the user has chosen none: the desk, or in presentation mode
    image + derivation."""
    return "side" if present else "desk"


def by_label(label: str) -> str:
    """The key of the stage whose button reads ``label``."""
    return next(s.key for s in STAGES if s.label == label)


def panel_mark(key: str) -> str:
    """The HTML to put first in a docked panel so that the stage finds it."""
    return f'<span data-stage-panel="{key}" hidden></span>'


def css(key: str, present: bool, buttons=None, stages: tuple[str, ...] | None = None) -> str:
    """The stage's CSS: the panels of ``key`` shown, its button (of the group ``buttons``)
    marked."""
    stage = _BY_KEY[key]
    left, _, split = SHARES[present]
    marks = {name: f'[data-stage-panel="{name}"]' for name in PANELS}
    rules = [stage_layout_css(marks, stage.shown, side_by_side=stage.side_by_side, full=stage.full,
                              left=f"{100 * left:g}vw",
                              split=_SIDE_SPLIT if stage.side_by_side else split)]
    # The image's height: its share of the column on the desk, the whole panel elsewhere.
    share = (split if stage.shown[:1] == ("image",) and len(stage.shown) > 1
             and not stage.side_by_side else 1)
    rules.append(f":root {{ --cl-split-share: {share:g} !important; }}")
    if buttons is not None:
        order = list(stages) if stages is not None else [s.key for s in STAGES]
        if key in order:
            rules.append(marked_button_css(buttons, order.index(key),
                                           "background: #1f4e9e; color: #fff; font-weight: 700;"))
    return "\n".join(rules)


def keys_html(buttons, n: int) -> str:
    """The page's keys for the first ``n`` stage buttons."""
    return button_keys_html(buttons, KEYS[:n])


def canvas_share(key: str, present: bool) -> float:
    """The 3D view's share of the window's width on stage ``key`` (0: hidden)."""
    stage = _BY_KEY[key]
    left, right, _ = SHARES[present]
    if not stage.shown:
        return 1.0 - right
    return 0.0 if stage.full else 1.0 - left - right


def known(key: str) -> bool:
    return key in _BY_KEY
