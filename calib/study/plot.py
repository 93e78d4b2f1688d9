"""The Monte Carlo plot: error versus noise, one line per method, the bound as a band.

Pure functions of an :class:`calib.study.ExperimentResult` (matplotlib's
Agg canvas, no pyplot state, safe from any thread): the command line writes
:func:`experiment_figure_png`, the browser lab shows :func:`experiment_image`
of a few parameters at a time (:func:`parameter_groups`), sized for its panel
(:data:`PANEL_INCHES`), with :func:`conclusion` under it, and the whole figure
full size on demand.

Each panel is one parameter (its label and unit from :mod:`calib.parameters`:
theta and the rotation in degrees), log-log: the
root-mean-square error about the truth of each method (bias and spread
together) against the noise per pixel coordinate, and, shaded, refine's
predicted standard deviation at the truth (the Cramer-Rao bound for Gaussian
noise) widened by two standard errors of a standard deviation estimated from
the trials: where an efficient, unbiased estimator's points fall. The ticks
are the noise levels themselves (x) and 1, 2, 5 times powers of ten (y; only
the powers when the panel spans more than two decades), written plainly.
"""

from __future__ import annotations

import io
import textwrap

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, NullFormatter, NullLocator

from ..parameters import PARAMETERS
from .runner import ExperimentResult

__all__ = [
    "experiment_figure",
    "experiment_figure_png",
    "experiment_image",
    "parameter_groups",
    "conclusion",
    "GROUP_SIZE",
    "PANEL_INCHES",
    "tick_size_pt",
]

BAND_STANDARD_ERRORS = 2.0  # half-width of the bound's band, in standard errors of a std estimate
COLUMNS = 4
PANEL_INCHES = (3.2, 2.4)  # one panel of the full figure
DPI = 100
MARKERS = "osD^vP*X"
TITLE_CHARACTERS = 150  # per line of the title, which fits the four panels' width at fontsize 10
# The lab's panel: GROUP_SIZE parameters at a time, two columns, fonts that stay about 12 px when
# the
# figure is shown 560-850 px wide.
GROUP_SIZE = 4
LAB_FIGURE_INCHES = (6.4, 5.2)
_LAB_FONTS = {"title": 13, "label": 11, "ticks": 11, "legend": 11}
# Presentation mode shows the panel's figure narrower (about 0.72 of its pixels against 0.83):
# these keep its ticks at 18 px or more for a back row.
_PRESENT_FONTS = {"title": 20, "label": 19, "ticks": 19, "legend": 18}
_FULL_FONTS = {"title": 10, "label": 8, "ticks": 7, "legend": 9}


def parameter_groups(result: ExperimentResult, size: int = GROUP_SIZE) -> list[tuple[str, ...]]:
    """The parameters in runs of ``size``, in the library's order (alpha, beta, theta, u0 first)."""
    p = result.parameters
    return [tuple(p[i : i + size]) for i in range(0, len(p), size)]


def _plain(value: float, _pos=None) -> str:
    return f"{value:g}"


def _log_ticks(ax, values: np.ndarray) -> None:
    """Clean log ticks on y: 1-2-5 per decade over a short range, powers of ten over a long one."""
    v = values[np.isfinite(values) & (values > 0)]
    if not len(v):
        return
    decades = np.log10(v.max()) - np.log10(v.min())
    subs = (1.0, 2.0, 5.0) if decades <= 2.0 else (1.0,)
    ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=subs, numticks=12))
    ax.yaxis.set_major_formatter(FuncFormatter(_plain))
    ax.yaxis.set_minor_formatter(NullFormatter())
    if decades < 0.3:  # less than a factor two: widen, so that at least two ticks show
        mid = np.sqrt(v.max() * v.min())
        ax.set_ylim(mid / 2.2, mid * 2.2)


def _panel(ax, result: ExperimentResult, j: int, fonts: dict) -> None:
    name = result.parameters[j]
    parameter = PARAMETERS[name]
    factor = parameter.factor
    noise = result.noise_px
    bound = factor * result.bound[:, j]
    half = BAND_STANDARD_ERRORS * result.std_error
    shown = []
    if np.all(np.isfinite(bound)):
        ax.fill_between(
            noise,
            bound * (1 - half),
            bound * (1 + half),
            color="0.85",
            lw=0,
            label=f"bound ± {BAND_STANDARD_ERRORS:g} s.e.",
        )
        ax.plot(noise, bound, color="0.45", lw=1, ls="--")
        shown.append(bound)
    for mi, method in enumerate(result.methods):
        y = factor * result.rmse[mi, :, j]
        if np.any(np.isfinite(y)):
            ax.plot(
                noise,
                y,
                marker=MARKERS[mi % len(MARKERS)],
                ms=4,
                lw=1.2,
                color=f"C{mi}",
                label=method,
            )
            shown.append(y)
    ax.set_title(parameter.label, fontsize=fonts["title"])
    ax.set_xlabel("noise σ (px)", fontsize=fonts["label"])
    # Log-log: an unbiased estimator's error is a line of slope 1, a bias a floor, and a
    # method that breaks down does not flatten the others.
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_major_locator(FixedLocator(noise))
    ax.xaxis.set_major_formatter(FuncFormatter(_plain))
    ax.xaxis.set_minor_locator(NullLocator())
    if shown:
        _log_ticks(ax, np.concatenate(shown))
    ax.tick_params(labelsize=fonts["ticks"])
    ax.grid(alpha=0.3)


def experiment_figure(
    result: ExperimentResult,
    parameters: tuple[str, ...] | None = None,
    *,
    for_panel: bool = False,
    present: bool = False,
) -> Figure:
    """The figure: a grid of panels, one per parameter (``parameters``: a subset, by name).

    ``for_panel`` draws the lab's version: two columns, :data:`LAB_FIGURE_INCHES`,
    larger fonts, the caption left to the page; with ``present`` its fonts are
    presentation mode's.
    """
    names = tuple(result.parameters) if parameters is None else tuple(parameters)
    index = [result.parameters.index(n) for n in names]
    P = len(index)
    columns = min(2 if for_panel else COLUMNS, P)
    rows = int(np.ceil(P / columns))
    fonts = (_PRESENT_FONTS if present else _LAB_FONTS) if for_panel else _FULL_FONTS
    size = (
        LAB_FIGURE_INCHES
        if for_panel
        else (PANEL_INCHES[0] * columns, PANEL_INCHES[1] * rows + 0.8)
    )
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax, j in zip(axes, index):
        _panel(ax, result, j, fonts)
    for ax in axes[P:]:
        ax.set_visible(False)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncols=min(len(labels), 3 if for_panel else 8),
        fontsize=fonts["legend"],
        frameon=False,
    )
    if not for_panel:
        title = f"RMS error about the truth versus noise: {result.caption()}"
        fig.suptitle("\n".join(textwrap.wrap(title, TITLE_CHARACTERS)), fontsize=10)
    return fig


def conclusion(result: ExperimentResult) -> str:
    """One sentence: which method comes nearest the bound at the largest noise, and by how much.

    For each method, the median over the parameters it estimates (and refine
    bounds) of RMSE / bound at the largest noise level: 1 is as good as any
    unbiased method can be.
    """
    last = len(result.noise_px) - 1
    bound = result.bound[last]
    ratios = {}
    for mi, method in enumerate(result.methods):
        r = result.rmse[mi, last] / bound
        r = r[np.isfinite(r) & np.isfinite(bound) & (bound > 0)]
        if len(r):
            ratios[method] = float(np.median(r))
    sigma = f"{result.noise_px[last]:g} px"
    if not ratios:
        return f"No method could be compared with the bound at σ = {sigma}."
    ranked = sorted(ratios, key=ratios.get)
    best = ranked[0]
    text = (
        f"At σ = {sigma}, {best} comes nearest the bound (its error {ratios[best]:.1f} × the "
        "smallest possible, median over the parameters)"
    )
    if len(ranked) > 1:
        worst = ranked[-1]
        text += f"; {worst} is farthest ({ratios[worst]:.1f} ×)"
    return text + ". An unbiased method's error is a line of slope 1 here; a floor is a bias."


def experiment_figure_png(result: ExperimentResult) -> bytes:
    """The figure as PNG bytes."""
    buffer = io.BytesIO()
    experiment_figure(result).savefig(buffer, format="png")
    return buffer.getvalue()


def experiment_image(
    result: ExperimentResult,
    parameters: tuple[str, ...] | None = None,
    *,
    for_panel: bool = False,
    present: bool = False,
) -> np.ndarray:
    """The figure as an (H, W, 3) uint8 RGB image (for ``gui.add_image``)."""
    fig = experiment_figure(result, parameters, for_panel=for_panel, present=present)
    canvas = fig.canvas
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def tick_size_pt(*, present: bool = False) -> float:
    """The tick labels' size (points) of the lab's panel figure, normal or presentation mode."""
    return float((_PRESENT_FONTS if present else _LAB_FONTS)["ticks"])
