"""The Monte Carlo plot: error versus noise, one line per method, the bound as a band.

Pure functions of an :class:`calib.study.ExperimentResult` (matplotlib's
Agg canvas, no pyplot state, safe from any thread): the command line writes
:func:`experiment_figure_png`, the browser lab shows :func:`experiment_image`.

Each panel is one parameter (its label and unit from :mod:`calib.parameters`:
theta and the rotation in degrees), log-log: the
root-mean-square error about the truth of each method (bias and spread
together) against the noise per pixel coordinate, and, shaded, refine's
predicted standard deviation at the truth (the Cramer-Rao bound for Gaussian
noise) widened by two standard errors of a standard deviation estimated from
the trials: where an efficient, unbiased estimator's points fall.
"""

from __future__ import annotations

import io
import textwrap

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from ..parameters import PARAMETERS
from .runner import ExperimentResult

__all__ = ["experiment_figure", "experiment_figure_png", "experiment_image"]

BAND_STANDARD_ERRORS = 2.0  # half-width of the bound's band, in standard errors of a std estimate
COLUMNS = 4
PANEL_INCHES = (3.2, 2.4)
DPI = 100
MARKERS = "osD^vP*X"
TITLE_CHARACTERS = 150  # per line of the title, which fits the four panels' width at fontsize 10


def experiment_figure(result: ExperimentResult) -> Figure:
    """The figure (a grid of panels, one per parameter)."""
    P = len(result.parameters)
    rows = int(np.ceil(P / COLUMNS))
    fig = Figure(figsize=(PANEL_INCHES[0] * COLUMNS, PANEL_INCHES[1] * rows + 0.8), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, COLUMNS, squeeze=False).ravel()
    noise = result.noise_px
    rmse = result.rmse
    half = BAND_STANDARD_ERRORS * result.std_error
    for j, name in enumerate(result.parameters):
        ax = axes[j]
        parameter = PARAMETERS[name]
        factor = parameter.factor
        bound = factor * result.bound[:, j]
        if np.all(np.isfinite(bound)):
            ax.fill_between(noise, bound * (1 - half), bound * (1 + half), color="0.85", lw=0,
                            label=f"bound ± {BAND_STANDARD_ERRORS:g} s.e.")
            ax.plot(noise, bound, color="0.45", lw=1, ls="--")
        for mi, method in enumerate(result.methods):
            y = factor * rmse[mi, :, j]
            if np.any(np.isfinite(y)):
                ax.plot(noise, y, marker=MARKERS[mi % len(MARKERS)], ms=4, lw=1.2, color=f"C{mi}", label=method)
        ax.set_title(parameter.label, fontsize=10)
        ax.set_xlabel("noise σ (px)", fontsize=8)
        # Log-log: an unbiased estimator's error is a line of slope 1, a bias a floor, and a
        # method that breaks down does not flatten the others.
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # minor labels crowd a range under a decade
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in axes[P:]:
        ax.set_visible(False)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=9, frameon=False)
    title = f"RMS error about the truth versus noise: {result.caption()}"
    fig.suptitle("\n".join(textwrap.wrap(title, TITLE_CHARACTERS)), fontsize=10)
    return fig


def experiment_figure_png(result: ExperimentResult) -> bytes:
    """The figure as PNG bytes."""
    buffer = io.BytesIO()
    experiment_figure(result).savefig(buffer, format="png")
    return buffer.getvalue()


def experiment_image(result: ExperimentResult) -> np.ndarray:
    """The figure as an (H, W, 3) uint8 RGB image (for ``gui.add_image``)."""
    fig = experiment_figure(result)
    canvas = fig.canvas
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
