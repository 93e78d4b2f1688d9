"""The lecturer's panel: who is here, the class experiment pooled live, the class homework table.

Built in the lecturer's browser only, after the token (:mod:`app.classroom.token`).
Everything a student sent (names, mistakes) is shown through :func:`esc`.
The renderers are pure functions of values, tested without a browser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib.homework import KINDS
from calib.homework.grade import GradeRow, row_detail
from calib.parameters import PARAMETERS

from app.views.sortable import heading_cells
from app.views.style import esc, fmt_num

from .experiment import COVERAGE_EXPECTED, ParamPool
from .student_panel import TABLE_CSS, colgroup

__all__ = ["LecturerPanel", "build", "counts_html", "pool_html", "histogram_svg", "homework_html",
           "ROUND_PARAMETERS"]

# What a round can pool: the intrinsics every method recovers.
ROUND_PARAMETERS = ("alpha", "beta", "u0", "v0", "theta")
_DEFAULT_CHOSEN = ("alpha", "beta", "u0", "v0")
_W, _H, _PAD = 420, 150, 28  # the histogram's SVG size and margins (px)
_MAX_TABLE_ROWS = 300


@dataclass
class LecturerPanel:
    counts: object
    start_round: object
    chosen: dict
    round_status: object
    pooled: object
    kind: object
    hand_out: object
    close_homework: object
    homework_status: object
    table: object
    download: object

    def chosen_names(self) -> tuple[str, ...]:
        return tuple(name for name, box in self.chosen.items() if box.value)


def build(panel, gui, lab) -> LecturerPanel:
    """Add the lecturer's tabs to ``panel`` (in ``gui``, the lecturer's own); callbacks call
    ``lab``."""
    with panel.add_tab("Lead"):
        counts = gui.add_html(counts_html(0, 0))
        start = gui.add_button(
            "Start a class experiment round", color="blue",
            hint="every student solves your camera and method with their own noise")
        chosen = {name: gui.add_checkbox(f"pool {PARAMETERS[name].symbol}", name in _DEFAULT_CHOSEN)
                  for name in ROUND_PARAMETERS}
        round_status = gui.add_html("")
        kind = gui.add_dropdown("homework kind", KINDS, initial_value=KINDS[0])
        hand_out = gui.add_button("Hand out this homework",
                                  hint="each student gets a problem of their own")
        close = gui.add_button("Close the homework",
                               hint="no more hand-ins; the worked keys may be shown")
        homework_status = gui.add_html("")
    with panel.add_tab("Class experiment"):
        pooled = gui.add_html(pool_html({}, None))
    with panel.add_tab("Hand-ins"):
        download = gui.add_button("Download the class report (CSV)",
                                  hint="the same CSV as calib-lab homework grade")
        table = gui.add_html(homework_html([]))
    p = LecturerPanel(counts, start, chosen, round_status, pooled, kind, hand_out, close,
                      homework_status, table, download)
    close.on_click(lambda event: lab.close_homework())
    start.on_click(lambda event: lab.start_round())
    hand_out.on_click(lambda event: lab.hand_out(str(kind.value)))
    download.on_click(lambda event: lab.download_report())
    for box in chosen.values():
        box.on_update(lambda event: lab.refresh_class())
    return p


def counts_html(connected: int, following: int) -> str:
    return (f'<div class="cl" data-calib="class-counts" data-connected="{int(connected)}" '
            f'data-following="{int(following)}"><p class="cl-big">{int(connected)} connected, '
            f'{int(following)} follow you</p><p>You are the lecturer: your setting is mirrored '
            'to every '
            f'student who follows.</p></div>')


def _shown(name: str, value: float) -> float:
    return PARAMETERS[name].shown(value)


def histogram_svg(pool: ParamPool) -> str:
    """The class's estimates as bars, the predicted spread as a bell, the truth and the mean as
    lines."""
    p = PARAMETERS[pool.name]
    edges = np.array([_shown(pool.name, e) for e in pool.edges])
    lo, hi = float(edges[0]), float(edges[-1])
    x = lambda v: _PAD + (v - lo) / (hi - lo) * (_W - 2 * _PAD)  # noqa: E731
    width = float(edges[1] - edges[0])
    predicted = _shown(pool.name, pool.predicted) if np.isfinite(pool.predicted) else math.nan
    truth = _shown(pool.name, pool.truth)
    grid = np.linspace(lo, hi, 121)
    bell = (pool.n * width * np.exp(-0.5 * ((grid - truth) / predicted) ** 2)
            / (predicted * math.sqrt(2 * math.pi))
            if np.isfinite(predicted) and predicted > 0 else np.zeros_like(grid))
    top = max(float(np.max(pool.counts, initial=0)), float(np.max(bell, initial=0)), 1.0)
    y = lambda c: _H - _PAD - c / top * (_H - 2 * _PAD)  # noqa: E731
    bars = "".join(f'<rect x="{x(edges[i]):.1f}" y="{y(c):.1f}" '
                   f'width="{max(x(edges[i + 1]) - x(edges[i]) - 1, 1):.1f}" '
                   f'height="{y(0) - y(c):.1f}" fill="#1f4e9e" opacity="0.75"/>'
                   for i, c in enumerate(pool.counts) if c > 0)
    curve = " ".join(f"{x(g):.1f},{y(b):.1f}" for g, b in zip(grid, bell))
    lines = (f'<line x1="{x(truth):.1f}" x2="{x(truth):.1f}" y1="{_PAD - 8}" y2="{y(0):.1f}" '
             'stroke="#1b7f3b" stroke-width="2.5"/>')
    if np.isfinite(pool.mean):
        m = _shown(pool.name, pool.mean)
        lines += (f'<line x1="{x(m):.1f}" x2="{x(m):.1f}" y1="{_PAD - 8}" y2="{y(0):.1f}" '
                  'stroke="#d62728" '
                  f'stroke-width="2" stroke-dasharray="5,3"/>')
    unit = f" ({esc(p.unit)})" if p.unit else ""
    return (f'<svg viewBox="0 0 {_W} {_H}" width="100%" data-calib="class-histogram" '
            f'data-param="{esc(pool.name)}" '
            f'data-counts="{",".join(str(int(c)) for c in pool.counts)}" role="img">'
            f'<line x1="{_PAD}" x2="{_W - _PAD}" y1="{y(0):.1f}" y2="{y(0):.1f}" '
            f'stroke="#333"/>{bars}'
            f'<polyline points="{curve}" fill="none" stroke="#e07b00" stroke-width="2"/>{lines}'
            f'<text x="{_PAD}" y="{_H - 8}" font-size="12">{fmt_num(lo, 6)}</text>'
            f'<text x="{_W - _PAD}" y="{_H - 8}" font-size="12" '
            f'text-anchor="end">{fmt_num(hi, 6)}</text>'
            f'<text x="{_W / 2}" y="{_H - 8}" font-size="13" '
            f'text-anchor="middle">{esc(p.symbol)}{unit}</text></svg>')


def _pool_block(pool: ParamPool) -> str:
    p = PARAMETERS[pool.name]
    unit = f" {esc(p.unit)}" if p.unit else ""
    cov = "—" if not np.isfinite(pool.coverage) else f"{100 * pool.coverage:.0f} %"
    mean = "—" if not np.isfinite(pool.mean) else fmt_num(_shown(pool.name, pool.mean), 7)
    sd = "—" if not np.isfinite(pool.sd) else fmt_num(_shown(pool.name, pool.sd), 3)
    pred = ("—" if not np.isfinite(pool.predicted)
            else fmt_num(_shown(pool.name, pool.predicted), 3))
    return (f'<div class="cl-step" data-calib="class-pool" data-param="{esc(pool.name)}" '
            f'data-n="{pool.n}" '
            f'data-covered="{pool.n_covered}" data-coverage="{pool.coverage:.6g}" '
            f'data-mean="{pool.mean:.12g}">'
            f'<h4>{esc(p.symbol)}: mean {mean}{unit} '
            f'(truth {fmt_num(_shown(pool.name, pool.truth), 7)}{unit}); '
            f'spread {sd} against {pred} predicted; within ±1σ of the truth: '
            f'{pool.n_covered}/{pool.n} = {cov}</h4>'
            f'{_outside(pool)}{histogram_svg(pool)}</div>')


def _outside(pool: ParamPool) -> str:
    """The outlying estimates, drawn in no bar: how many, on which side."""
    if not pool.below and not pool.above:
        return ""
    return (f'<p class="cl-note" data-calib="class-outside" data-below="{pool.below}" '
            f'data-above="{pool.above}">Outside the plot: {pool.below} below, {pool.above} above '
            "(far from the rest of the class).</p>")


# The pooled round in the docked panel (its upper half at 1280 x 720): headings and legend small
# enough that the first histogram shows without scrolling. Relative sizes: presentation mode
# scales them.
_POOL_CSS = ("<style>.cl[data-calib=class-experiment] h3 { font-size: 1.0em; "
             "margin: 0.1em 0 0.2em; } "
             ".cl[data-calib=class-experiment] h4 { font-size: 0.82em; font-weight: 600; "
             "margin: 0.3em 0 0.1em; } "
             ".cl[data-calib=class-experiment] .cl-note { font-size: 0.8em; "
             "margin: 0.1em 0; }</style>")


def pool_html(pools: dict[str, ParamPool], heading: str | None) -> str:
    """The pooled round: one histogram per chosen parameter, the coverage against 68 %."""
    if heading is None:
        return ('<div class="cl" data-calib="class-experiment"><p>No round yet. <b>Start a '
                'class experiment round</b> (tab Lead): every student solves your camera with '
                'their own noise, and their estimates gather here.</p></div>')
    legend = ('<p class="cl-note"><span style="color:#1f4e9e">bars</span>: the class; '
              '<span style="color:#e07b00">curve</span>: the predicted spread about the truth; '
              '<span style="color:#1b7f3b">green</span>: the truth; '
              '<span style="color:#d62728">dashed</span>: the class mean. '
              '±1σ should hold the truth for '
              f'{100 * COVERAGE_EXPECTED:.0f} % of the class.</p>')
    return ('<div class="cl" '
            f'data-calib="class-experiment">{_POOL_CSS}<h3>{esc(heading)}</h3>{legend}'
            + "".join(_pool_block(p) for p in pools.values()) + "</div>")


def homework_html(rows: list[GradeRow], heading: str = "",
                  missing: tuple[str, ...] = ()) -> str:
    """The live table: name, score, the named mistakes (every cell escaped); sortable by any column.

    ``missing``: the students who have not handed in, listed in the table (score "—") and
    above it.
    """
    body = []
    for r in rows[:_MAX_TABLE_ROWS]:
        mistakes = row_detail(r)  # as homework grade prints it: wrong, not answered, the mistakes
        body.append('<tr data-calib="class-homework-row" data-sort-row><td '
                    f'class="cl-words">{esc(r.student)}</td>'
                    f'<td class="cl-words">{esc(r.problem_id)}</td><td '
                    f'data-key="{r.score / max(r.out_of, 1):.6f}">'
                    f'{r.score}/{r.out_of}</td><td class="cl-words">{esc(mistakes)}</td></tr>')
    body += ['<tr data-calib="class-homework-row" data-sort-row data-missing="true"><td '
             f'class="cl-words">{esc(name)}</td>'
             f'<td class="cl-words">—</td><td data-key="-1">not handed in</td><td></td></tr>'
             for name in missing]
    more = (f"<p>… and {len(rows) - _MAX_TABLE_ROWS} more (in the CSV).</p>"
            if len(rows) > _MAX_TABLE_ROWS else "")
    table = (f'{TABLE_CSS}<table class="cl-results cl-class" '
             f'data-sortable="hand-ins">{colgroup(25, 25, 16, 34)}'
             f'<tr>{heading_cells(("name", "problem", "score", "mistakes"))}</tr>'
             + "".join(body) + "</table>"
             ) if body else "<p>No hand-ins yet.</p>"
    waiting = (f'<p data-calib="class-missing"><b>Not handed in yet ({len(missing)}):</b> '
               f'{esc(", ".join(missing))}</p>' if missing else "")
    return (f'<div class="cl" data-calib="class-homework" data-rows="{len(rows)}">'
            f'{f"<h3>{esc(heading)}</h3>" if heading else ""}{waiting}{table}{more}</div>')
