"""The Experiment tab: the Monte Carlo plot (bias and spread versus noise) for the current camera.

The experiment is :func:`calib.study.run_experiment` and its figures
:func:`calib.study.plot.experiment_image`; this tab asks for them in the lab's
worker (never in a callback) and shows them: four parameters at a time, drawn
for the panel's width (a selector chooses which four), the one-line
conclusion and the run's caption under the figure, and a button that shows
every parameter full size in a window over the page.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .style import esc

__all__ = ["ExperimentHandles", "ExperimentFigures", "build", "show_running", "show_figure",
           "show_error", "run",
           "set_present",
           "LAB_NOISE_PX", "LAB_TRIALS"]

_PLACEHOLDER = np.full((8, 8, 3), 255, np.uint8)

# A quick run for a lecture: a few seconds on a 2-core machine.
LAB_NOISE_PX = (0.25, 0.5, 1.0, 2.0)
LAB_TRIALS = 40
_GROUP_LABEL = "parameters"


@dataclass
class ExperimentFigures:
    """What one run shows: the panel's figures (group name -> RGB image), the full figure, the
    conclusion."""

    groups: dict[str, np.ndarray]
    full: np.ndarray
    conclusion: str
    present_groups: dict[str, np.ndarray] | None = None  # the same, drawn for presentation mode


@dataclass
class ExperimentHandles:
    status: object  # GuiHtmlHandle
    button: object  # GuiButtonHandle
    image: object  # GuiImageHandle: the figure of the chosen parameters
    group: object = None  # GuiDropdownHandle: which parameters
    conclusion: object = None  # GuiHtmlHandle
    full_button: object = None  # GuiButtonHandle
    gui: object = None
    figures: ExperimentFigures | None = None
    modal: list = field(default_factory=list)
    present: bool = False  # presentation mode: its figures (larger fonts)


def build(gui, on_run: Callable[[], None]) -> ExperimentHandles:
    """The tab's content; ``on_run`` asks the lab to run the experiment (in its worker)."""
    gui.add_html('<div class="cl"><p>Monte Carlo: for the current camera and rig, many noisy '
                 'images at several noise levels; the bias and the spread of each method\'s '
                 'estimates.</p></div>')
    status = gui.add_html('<div class="cl" data-calib="experiment-status"><p>Press the button: it '
                          'takes a few seconds.</p></div>')
    button = gui.add_button("Run experiment")
    button.on_click(lambda event: on_run())
    group = gui.add_dropdown(_GROUP_LABEL, options=("-",), visible=False)
    image = gui.add_image(_PLACEHOLDER, format="png", visible=False)
    conclusion = gui.add_html("", visible=False)
    full_button = gui.add_button("Show every parameter, full size", visible=False)
    h = ExperimentHandles(status, button, image, group, conclusion, full_button, gui)
    group.on_update(lambda event: _show_group(h))
    full_button.on_click(lambda event: _open_full(h))
    return h


def show_running(h: ExperimentHandles, text: str) -> None:
    h.status.content = ('<div class="cl" data-calib="experiment-status" data-state="running">'
                        f'<p>{esc(text)}</p></div>')
    h.button.disabled = True


def show_figure(h: ExperimentHandles, figures: ExperimentFigures | np.ndarray, text: str) -> None:
    """Show a run's figures (or one image) with the caption ``text``."""
    if isinstance(figures, np.ndarray):
        figures = ExperimentFigures({"all": figures}, figures, "")
    h.figures = figures
    names = tuple(figures.groups)
    if h.group is not None:
        if tuple(h.group.options) != names:
            h.group.options = names
        if h.group.value not in names:
            h.group.value = names[0]
        h.group.visible = len(names) > 1
    _show_group(h)
    h.image.visible = True
    if h.conclusion is not None:
        h.conclusion.content = ('<div class="cl" data-calib="experiment-conclusion"><p><b>'
                                f'{esc(figures.conclusion)}'
                                '</b></p></div>')
        h.conclusion.visible = bool(figures.conclusion)
    if h.full_button is not None:
        h.full_button.visible = True
    h.status.content = ('<div class="cl" data-calib="experiment-status" data-state="done">'
                        f'<p>{esc(text)}</p></div>')
    h.button.disabled = False


def _show_group(h: ExperimentHandles) -> None:
    if h.figures is None:
        return
    name = (h.group.value if h.group is not None and h.group.value in h.figures.groups
            else next(iter(h.figures.groups)))
    groups = (h.figures.present_groups if h.present and h.figures.present_groups
              else h.figures.groups)
    h.image.image = groups[name]


def set_present(h: ExperimentHandles, present: bool) -> None:
    """Presentation mode on or off: the figure drawn for it (ticks of 18 px and more) or the normal
    one."""
    if h.present != bool(present):
        h.present = bool(present)
        _show_group(h)


def _open_full(h: ExperimentHandles) -> None:
    """A window over the page with every parameter's panel (the command line's figure) and a Close
    button."""
    if h.figures is None or h.gui is None or h.modal:
        return
    modal = h.gui.add_modal("The experiment, every parameter")
    with modal:
        h.gui.add_html('<div class="cl" data-calib="experiment-full"></div>')
        h.gui.add_image(h.figures.full, format="png")
        h.gui.add_button("Close").on_click(lambda event: _close_full(h))
    h.modal.append(modal)


def _close_full(h: ExperimentHandles) -> None:
    while h.modal:
        h.modal.pop().close()


def show_error(h: ExperimentHandles, message: str) -> None:
    h.status.content = (f'<div class="cl" data-calib="experiment-status" data-state="error">'
                        f'<p class="cl-error">{esc(message)}</p></div>')
    h.button.disabled = False


def run(state, rig) -> tuple[ExperimentFigures, str]:
    """The experiment for the camera of ``state`` on ``rig``: (its figures, caption)."""
    from app.lab.compute import true_camera
    from calib.study import default_methods, run_experiment
    from calib.study.plot import conclusion, experiment_image, parameter_groups

    result = run_experiment(true_camera(state, rig), rig.points_world_mm, noise_px=LAB_NOISE_PX,
                            trials=LAB_TRIALS, methods=default_methods(), seed=int(state.seed),
                            scene=rig.name)
    names = [(", ".join(group), group) for group in parameter_groups(result)]
    groups = {name: experiment_image(result, group, for_panel=True) for name, group in names}
    present = {name: experiment_image(result, group, for_panel=True, present=True)
               for name, group in names}
    return (ExperimentFigures(groups, experiment_image(result), conclusion(result), present),
            result.caption())
