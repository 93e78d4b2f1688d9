"""The Experiment tab: the Monte Carlo plot (bias and spread versus noise) for the current camera.

The experiment itself lives in :mod:`calib.experiment` and its figure in
:mod:`calib.plot` (built by other engineers); this tab only asks for them, in
the lab's worker (never in a callback), and shows the figure. Where
:mod:`calib.experiment` is absent the tab says so and offers no button.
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


def show_figure(h: ExperimentHandles, image_rgb: np.ndarray | None, text: str) -> None:
    if image_rgb is not None:
        h.image.image = image_rgb
        h.image.visible = True
    caption, _, table = text.partition("\n\n")
    body = f"<p>{esc(caption)}</p>" + (f'<pre style="font-size:0.75em; overflow-x:auto">{esc(table)}</pre>'
                                         if table else "")
    h.status.content = f'<div class="cl" data-calib="experiment-status" data-state="done">{body}</div>'
    h.button.disabled = False


def show_error(h: ExperimentHandles, message: str) -> None:
    h.status.content = (f'<div class="cl" data-calib="experiment-status" data-state="error">'
                        f'<p class="cl-error">{esc(message)}</p></div>')
    if h.button is not None:
        h.button.disabled = False


# A quick run for a lecture: a few seconds on a 2-core machine (50 trials x 4 levels x 4 methods: ~6 s).
LAB_NOISE_PX = (0.25, 0.5, 1.0, 2.0)
LAB_TRIALS = 40


def run(state, rig) -> tuple[np.ndarray | None, str]:
    """Run :mod:`calib.experiment` for the camera of ``state`` on ``rig``.

    Returns (RGB figure, caption): the figure of :func:`calib.plot.experiment_figure_png`;
    where that is missing, (None, caption and the text table of
    :func:`calib.experiment.format_table`).
    """
    from app.lab.compute import true_camera
    from calib.errors import CalibError

    if not available():
        raise CalibError("the experiment is not available: calib.experiment is not installed")
    experiment = importlib.import_module("calib.experiment")
    result = experiment.run_experiment(true_camera(state, rig), rig.points_world_mm, noise_px=LAB_NOISE_PX,
                                       trials=LAB_TRIALS, methods=experiment.default_methods(),
                                       seed=int(state.seed), scene=rig.name)
    try:
        from calib.plot import experiment_figure_png
    except ImportError:  # no plotting here: the table says the same in numbers
        return None, result.caption() + "\n\n" + experiment.format_table(result)
    return _as_rgb(experiment_figure_png(result)), result.caption()


def _as_rgb(figure) -> np.ndarray:
    """A figure as an RGB array: from a matplotlib Figure, PNG bytes or an array."""
    if isinstance(figure, np.ndarray):
        return figure[..., :3]
    if isinstance(figure, (bytes, bytearray)):
        import cv2

        bgr = cv2.imdecode(np.frombuffer(figure, np.uint8), cv2.IMREAD_COLOR)
        return bgr[..., ::-1].copy()
    canvas = figure.canvas
    canvas.draw()
    rgb = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    import matplotlib.pyplot as plt

    plt.close(figure)
    return rgb
