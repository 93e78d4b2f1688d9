"""The points that pull the fit: the largest residuals and the largest influence, under the results
table.

Read from ``LabResult.diagnosis`` (:func:`calib.influence.diagnose`, computed
once in :mod:`app.lab.compute`). A draft (a control moving) has no diagnosis:
the view keeps the last resting setting's lists, dimmed and marked so
(:func:`app.views.html_view.hold`), until the control rests.
"""

from __future__ import annotations

import numpy as np

from app.lab.result import LabResult

from .html_view import HtmlViewHandles, build_html, show_or_hold
from .results_table import TABLE_STYLE
from .style import esc

__all__ = ["build", "update", "render_html"]

NAME = "influence"  # its key in LabResult.prerendered (app.views.pages)


def build(gui) -> HtmlViewHandles:
    return build_html(gui, "influence-view", "")


def update(handles: HtmlViewHandles, result: LabResult) -> None:
    show_or_hold(handles, result, NAME, render_html)


def _point_name(result: LabResult, i: int) -> str:
    """Point i of those given to the method, as the rig numbers it (and whether it is an
    outlier)."""
    if result.used_index is None or i >= len(result.used_index):
        return f"point {i}"
    j = int(result.used_index[i])
    outlier = result.observations is not None and bool(np.asarray(result.observations.outlier)[j])
    return f"rig point {j}" + (" (an outlier)" if outlier else "")


def render_html(result: LabResult) -> str:
    """The points with the largest residuals and the largest influence (``LabResult.diagnosis``).

    A point's influence is how far (RMS, px) the rig's reprojection moves
    when the point is left out: a large residual with a small influence is
    outvoted; a large influence is a point the fit leans on.
    """
    if result.diagnosis is None:
        return ""
    by_residual, by_influence = result.diagnosis

    def rows(infos, kind: str) -> str:
        return "".join(f'<tr data-kind="{kind}" data-point="{p.index}">'
                       f'<td>{esc(_point_name(result, p.index))}</td>'
                       f"<td>{p.residual_px:.2f}</td><td>{_shift(p.shift_px)}</td></tr>"
                       for p in infos)

    head = "<tr><th>point</th><th>residual (px)</th><th>influence (px)</th></tr>"
    return ('<div data-calib="influence"><h4>Largest residuals</h4>'
            f'<div style="overflow-x:auto"><table class="cl-results" style="{TABLE_STYLE}">{head}'
            f'{rows(by_residual, "residual")}</table></div><h4>Largest influence</h4>'
            f'<div style="overflow-x:auto"><table class="cl-results" style="{TABLE_STYLE}">{head}'
            f'{rows(by_influence, "influence")}</table></div>'
            '<p class="cl-note">Influence: how far the rig\'s reprojection moves (RMS) when the '
            'point is left out. A large residual with a small influence is outvoted by the others; '
            'a large influence is a point the fit leans on.</p></div>')


def _shift(x: float) -> str:
    return "∞" if np.isinf(x) else ("–" if not np.isfinite(x) else f"{x:.3f}")
