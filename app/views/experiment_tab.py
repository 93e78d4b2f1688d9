"""The Experiment tab: the Monte Carlo plot (bias and spread versus noise) for the current camera.

The experiment itself lives in :mod:`calib.experiment` (built by another
engineer); this tab only asks for it, in the lab's worker, and shows the
figure it returns. Where the module is absent the tab says so and offers no
button.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
from dataclasses import dataclass
from typing import Callable

import numpy as np

from app.lab.compute import LabResult

from .style import esc

__all__ = ["ExperimentHandles", "available", "build", "update", "show_running", "show_figure", "show_error"]

log = logging.getLogger(__name__)

_PLACEHOLDER = np.full((8, 8, 3), 255, np.uint8)


def available() -> bool:
    """Whether :mod:`calib.experiment` can be imported here."""
    try:
        return importlib.util.find_spec("calib.experiment") is not None
    except (ImportError, ValueError):
        return False


@dataclass
class ExperimentHandles:
    status: object  # GuiHtmlHandle
    button: object | None = None  # GuiButtonHandle
    image: object | None = None  # GuiImageHandle


def build(gui, on_run: Callable[[], None]) -> ExperimentHandles:
    """The tab's content; ``on_run`` asks the lab to run the experiment (in its worker)."""
    gui.add_html('<div class="cl"><p>Monte Carlo: for the current camera and rig, many noisy images at '
                 'several noise levels; the bias and the spread of each method\'s estimates.</p></div>')
    if not available():
        return ExperimentHandles(gui.add_html(
            '<div class="cl" data-calib="experiment-status"><p class="cl-moment">The experiment is not '
            'available: the module calib.experiment is not installed in this version.</p></div>'))
    h = ExperimentHandles(gui.add_html('<div class="cl" data-calib="experiment-status"><p>Press the button: it '
                                       'takes a few seconds.</p></div>'))
    h.button = gui.add_button("Run experiment")
    h.button.on_click(lambda event: on_run())
    h.image = gui.add_image(_PLACEHOLDER, format="png", visible=False)
    return h


def update(handles: ExperimentHandles, result: LabResult) -> None:
    """Nothing live: the figure belongs to the run that made it."""


def show_running(h: ExperimentHandles, text: str) -> None:
    h.status.content = f'<div class="cl" data-calib="experiment-status" data-state="running"><p>{esc(text)}</p></div>'
    if h.button is not None:
        h.button.disabled = True


def show_figure(h: ExperimentHandles, image_rgb: np.ndarray, text: str) -> None:
    h.image.image = image_rgb
    h.image.visible = True
    h.status.content = f'<div class="cl" data-calib="experiment-status" data-state="done"><p>{esc(text)}</p></div>'
    h.button.disabled = False


def show_error(h: ExperimentHandles, message: str) -> None:
    h.status.content = (f'<div class="cl" data-calib="experiment-status" data-state="error">'
                        f'<p class="cl-error">{esc(message)}</p></div>')
    if h.button is not None:
        h.button.disabled = False


def run(state, rig) -> tuple[np.ndarray, str]:
    """Run :mod:`calib.experiment` for the camera of ``state`` on ``rig``: (RGB figure, caption)."""
    from calib.errors import CalibError

    if not available():
        raise CalibError("the experiment is not available: calib.experiment is not installed")
    raise CalibError("the experiment module's interface is not wired yet")
