"""The Experiment tab: the Monte Carlo plot (bias and spread versus noise) for the current camera.

The experiment is :func:`calib.study.run_experiment` and its figure
:func:`calib.study.plot.experiment_image`; this tab asks for them in the lab's
worker (never in a callback) and shows the figure with its caption.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .style import esc

__all__ = ["ExperimentHandles", "build", "show_running", "show_figure", "show_error", "run", "LAB_NOISE_PX",
           "LAB_TRIALS"]

_PLACEHOLDER = np.full((8, 8, 3), 255, np.uint8)

# A quick run for a lecture: a few seconds on a 2-core machine.
LAB_NOISE_PX = (0.25, 0.5, 1.0, 2.0)
LAB_TRIALS = 40


@dataclass
class ExperimentHandles:
    status: object  # GuiHtmlHandle
    button: object  # GuiButtonHandle
    image: object  # GuiImageHandle


def build(gui, on_run: Callable[[], None]) -> ExperimentHandles:
    """The tab's content; ``on_run`` asks the lab to run the experiment (in its worker)."""
    gui.add_html('<div class="cl"><p>Monte Carlo: for the current camera and rig, many noisy images at '
                 'several noise levels; the bias and the spread of each method\'s estimates.</p></div>')
    status = gui.add_html('<div class="cl" data-calib="experiment-status"><p>Press the button: it takes a few '
                          'seconds.</p></div>')
    button = gui.add_button("Run experiment")
    button.on_click(lambda event: on_run())
    image = gui.add_image(_PLACEHOLDER, format="png", visible=False)
    return ExperimentHandles(status, button, image)


def show_running(h: ExperimentHandles, text: str) -> None:
    h.status.content = f'<div class="cl" data-calib="experiment-status" data-state="running"><p>{esc(text)}</p></div>'
    h.button.disabled = True


def show_figure(h: ExperimentHandles, image_rgb: np.ndarray, text: str) -> None:
    h.image.image = image_rgb
    h.image.visible = True
    h.status.content = f'<div class="cl" data-calib="experiment-status" data-state="done"><p>{esc(text)}</p></div>'
    h.button.disabled = False


def show_error(h: ExperimentHandles, message: str) -> None:
    h.status.content = (f'<div class="cl" data-calib="experiment-status" data-state="error">'
                        f'<p class="cl-error">{esc(message)}</p></div>')
    h.button.disabled = False


def run(state, rig) -> tuple[np.ndarray, str]:
    """The experiment for the camera of ``state`` on ``rig``: (RGB figure, caption)."""
    from app.lab.compute import true_camera
    from calib.study import default_methods, run_experiment
    from calib.study.plot import experiment_image

    result = run_experiment(true_camera(state, rig), rig.points_world_mm, noise_px=LAB_NOISE_PX, trials=LAB_TRIALS,
                            methods=default_methods(), seed=int(state.seed), scene=rig.name)
    return experiment_image(result), result.caption()
