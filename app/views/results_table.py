"""The results table: true versus recovered for every parameter, the errors and the RMS.

Rows come from ``LabResult.rows`` (built once in :mod:`app.lab.table`), keyed
by the names of :mod:`calib.parameters`, whose labels and units they show; with
a points file there is no truth and the table shows the estimates, their
uncertainties (refine) and the residuals only. The points that pull the fit
are listed under it (:mod:`app.views.influence_table`).
"""

from __future__ import annotations

from app.lab.result import LabResult
from app.lab.table import ParamRow

from .html_view import HtmlViewHandles, build_html, show
from .style import esc, fmt_num

__all__ = ["build", "update", "render_html", "TABLE_STYLE"]

NAME = "results"  # its key in LabResult.prerendered (app.views.pages)

# Digits: values short enough for a panel a third of a projector wide, errors and sigmas two.
_VALUE_DIGITS = 6
_ERROR_DIGITS = 2
# Below this fraction of its scale a value is rounding noise.
_ROUNDING = 1e-9
# Cells never wrap: a number split over two lines is unreadable.
TABLE_STYLE = "white-space:nowrap"


def build(gui) -> HtmlViewHandles:
    return build_html(gui, "results")


def update(handles: HtmlViewHandles, result: LabResult) -> None:
    # rendered in a compute worker, or here
    show(handles, result.prerendered.get(NAME) or render_html(result))


_ASSUMED = ("u0", "v0")
_CENTER_WORDS = {"image": "image center", "linear": "homogeneous estimate's u0, v0",
                 "given": "center given"}


def _cell(name: str, kind: str, value: float | None, digits: int = _VALUE_DIGITS,
          scale: float | None = None) -> str:
    data = "" if value is None else f"{value:.10g}"
    if value is not None and scale and abs(value) < _ROUNDING * scale:
        value = 0.0  # rounding noise (a true t_x of 3.9e-15 mm) shown as what it is
    return (f'<td data-param="{name}" data-kind="{kind}" data-value="{data}">'
            f'{fmt_num(value, digits)}</td>')


def _rel(row: ParamRow) -> str:
    r = row.rel_error
    return (f'<td data-param="{row.name}" data-kind="rel">'
            f'{"–" if r is None else f"{100 * r:.{_ERROR_DIGITS}g} %"}</td>')


def render_html(result: LabResult) -> str:
    d = result.derivation
    truth = result.has_truth
    sig = any(r.sigma is not None for r in result.rows)
    head = ["parameter"] + (["true", "recovered", "error", "rel. error"] if truth
                            else ["estimate"]) + (
        ["± 1 σ"] if sig else [])
    lines = ["<tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr>"]
    # radial does not recover the principal point: it takes the distortion center for it (eq. 17).
    assumed = _ASSUMED if d is not None and d.method == "radial" else ()
    for row in result.rows:
        cells = [f"<td>{esc(row.label)}</td>"]
        if truth and row.name in assumed:
            center = _CENTER_WORDS.get(result.state.radial_center, result.state.radial_center)
            cells += [_cell(row.name, "true", row.true, scale=row.scale),
                      _cell(row.name, "est", row.estimate),
                      f'<td data-param="{row.name}" data-kind="assumed" colspan="2" '
                      'style="text-align:left">'
                      f"assumed: the {esc(center)}</td>"]
        elif truth:
            cells += [_cell(row.name, "true", row.true, scale=row.scale),
                      _cell(row.name, "est", row.estimate),
                      _cell(row.name, "abs", row.abs_error, _ERROR_DIGITS), _rel(row)]
        else:
            cells.append(_cell(row.name, "est", row.estimate))
        if sig:
            cells.append(_cell(row.name, "sigma", row.sigma, _ERROR_DIGITS))
        lines.append("<tr>" + "".join(cells) + "</tr>")
    rms = result.rms_px
    summary = (f'<p class="cl-big">RMS reprojection error: <span data-calib="results-rms" '
               f'data-value="{"" if rms is None else f"{rms:.6g}"}">'
               f'{"—" if rms is None else f"{rms:.4f} px"}</span></p>')
    extra = []
    if d is not None:
        for name, label in (("median_residual_px", "median residual"),
                            ("max_residual_px", "largest residual")):
            try:
                extra.append(f"{label}: {float(d.value(name)):.3f} px")
            except KeyError:
                pass
        if result.state.sigma_px > 0 and truth and result.state.use_file is False:
            extra.append(f"noise σ = {result.state.sigma_px:g} px per coordinate")
    note = ""
    if truth and result.state.image_axes == "v-up":
        note = ('<p class="cl-note">v-up: v₀ and θ are compared in the flipped frame (v₀\' = H − '
                'v₀, θ\' = 180° − θ); R and t are not comparable in a left-handed frame.</p>')
    if not truth:
        note = ('<p class="cl-note">Real data: there is no truth to compare with; the residuals '
                'are the evidence.</p>')
    error = f'<p class="cl-error">{esc(result.error)}</p>' if result.error else ""
    return (f'<div class="cl" data-calib="results">{error}{summary}<p>{esc("; ".join(extra))}</p>'
            f'<div style="overflow-x:auto"><table class="cl-results" style="{TABLE_STYLE}">'
            f'{"".join(lines)}'
            f'</table></div>{note}</div>')
