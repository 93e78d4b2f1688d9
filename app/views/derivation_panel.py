"""The derivation panel: the current method's steps, in order, with the live numbers.

Everything shown is read from ``Derivation.steps`` (equation number, title,
LaTeX rendered as MathML, values, note), or, when the method failed, from the
steps its error carried (``LabResult.failed_steps``, e.g. eqs. 1-2 for a
planar rig); nothing is recomputed here. Value names are shown by their
symbols (:func:`calib.parameters.symbol`). Singular values are listed with the
smallest highlighted; matrices are shown as small bracketed tables, their
first rows only when large.
"""

from __future__ import annotations

import functools
import re

import numpy as np

from app.lab.result import LabResult
from app.mathml import to_mathml
from calib.derivation import Step
from calib.parameters import symbol

from .html_view import HtmlViewHandles, build_html, show
from .style import esc

__all__ = ["build", "update", "render_html", "step_html"]

NAME = "derivation"  # its key in LabResult.prerendered (app.views.pages)

# Matrix display limits: enough to see the pattern of eq. (2), small enough for a panel.
_MAX_ROWS = 4
_MAX_COLS = 12
_MAX_VECTOR = 12
_ARRAY_DIGITS = 5  # significant digits in vectors and matrices (scalars: 6)
_ARRAY_FORMAT = f"%.{_ARRAY_DIGITS}g"
# Matrices shown as the slides print them: K to four decimals.
_FIXED_FORMATS = {"K": "%.4f"}
# Singular values below this fraction of the largest have collapsed (as app.lab.moments counts
# them).
_COLLAPSED_REL = 1e-6
_SINGULAR = ("singular_values", "singular_values_relative")


def build(gui) -> HtmlViewHandles:
    return build_html(gui, "derivation")


def update(handles: HtmlViewHandles, result: LabResult) -> None:
    # rendered in a compute worker, or here
    show(handles, result.prerendered.get(NAME) or render_html(result))


def render_html(result: LabResult) -> str:
    """The panel for ``result``: a header, the steps, the warnings (or the error)."""
    d = result.derivation
    head = (f'<h3>Method <span data-calib="method">{esc(result.state.method)}</span> '
            f'on {esc(result.source)}, '
            f'{len(result.points_world_mm)} points</h3>')
    if d is None:
        steps = result.failed_steps
        done = "".join(step_html(i, s) for i, s in enumerate(steps, start=1))
        why = (f'<p class="cl-moment" data-calib="failure-why">{esc(result.moments[0])}</p>'
               if result.moments else "")
        collapsed = any(k in _SINGULAR for s in steps for k in s.values)
        where = (" The singular values in red have collapsed to zero: that is where it fails."
                 if collapsed else "")
        body = (f'{why}<p>The method stopped after {len(steps)} step(s); '
                f'here they are.{where}</p>{done}' if steps
                else f'{why}<p>No derivation: the method stopped before its first step '
                     '(see the message above).</p>')
        return (f'<div class="cl" data-calib="derivation" data-steps="{len(steps)}" '
                'data-failed="true" '
                f'data-method="{esc(result.state.method)}">{head}{body}</div>')
    options = ", ".join(f"{k} = {v}" for k, v in result.options.items())
    if options:  # on the heading's line: the formulas start higher
        head = (head[:-len("</h3>")]
                + f'<span class="cl-options">; options: {esc(options)}</span></h3>')
    steps = "".join(step_html(i, s) for i, s in enumerate(d.steps, start=1))
    warnings = "".join(f'<p class="cl-note">Warning (also above): {esc(w)}</p>' for w in d.warnings)
    return (f'<div class="cl" data-calib="derivation" data-steps="{len(d.steps)}" '
            f'data-method="{esc(d.method)}">{head}{steps}{warnings}</div>')


def step_html(i: int, step: Step) -> str:
    rows = "".join(f"<tr><th>{esc(symbol(k))}</th><td{_data(k, v)}>{_value_html(k, v)}</td></tr>"
                   for k, v in step.values.items())
    note = f'<p class="cl-note">Note: {_note_html(step.note)}</p>' if step.note else ""
    return (f'{_step_head(i, step.eq, step.title, step.latex)}'
            f'{"<table class=cl-vals>" + rows + "</table>" if rows else ""}{note}</div>')


@functools.lru_cache(maxsize=1024)
def _step_head(i: int, eq: str, title: str, latex: str) -> str:
    """The step's heading and formula: the same strings on every update, built once."""
    label = f"eq. ({esc(eq)})" if eq else "check"
    return (f'<div class="cl-step" data-eq="{esc(eq)}"><h4><span class="cl-eq">{label}</span> {i}. '
            f'{esc(title)}</h4>{to_mathml(latex)}')


# A row of a matrix written in a note as text, "(0^T P_i^T -v_i P_i^T)": shown as mathematics.
_ROW_IN_NOTE = re.compile(r"\(((?:[^()]*?\^T){2,}[^()]*?)\)")
_POINT = re.compile(r"\bP_(\w)")


@functools.lru_cache(maxsize=64)
def _note_html(note: str) -> str:
    """A step's note, escaped, its matrix rows written as text rendered as MathML (inline)."""
    out, at = [], 0
    for m in _ROW_IN_NOTE.finditer(note):
        # an entry ends at its transpose: "-v_i P_i^T"
        entries = re.findall(r"\S.*?\^T", m.group(1))
        latex = r"\begin{pmatrix}" + " & ".join(_POINT.sub(r"\\mathbf{P}_\1", e) for e in entries) \
            + r"\end{pmatrix}"
        out += [esc(note[at:m.start()]), to_mathml(latex, display="inline")]
        at = m.end()
    return "".join(out) + esc(note[at:])


def _data(name: str, value) -> str:
    """data-name / data-value on a scalar's cell, so that a test (or a script) reads the full
    number."""
    if (isinstance(value, (bool, np.bool_))
            or not isinstance(value, (int, float, np.integer, np.floating))):
        return f' data-name="{esc(name)}"'
    return f' data-name="{esc(name)}" data-value="{float(value):.12g}"'


def _num(x, digits: int = 6) -> str:
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if x == 0:
        return "0"
    return f"{x:.{digits}g}"


def _value_html(name: str, value) -> str:
    if isinstance(value, str):
        return esc(value)
    if isinstance(value, dict):
        return esc(", ".join(f"{k} {_num(v) if np.isscalar(v) else v}" for k, v in value.items()))
    arr = np.asarray(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    if arr is None:
        return (f'<span class="cl-num">{esc(_num(value))}</span>' if np.isscalar(value)
                else esc(value))
    if arr.dtype.kind not in "fiub":
        return esc(value)
    if name == "shape" and arr.ndim == 1:
        return f'<span class="cl-num">{" × ".join(str(int(x)) for x in arr)}</span>'
    if arr.ndim == 0:
        return f'<span class="cl-num">{_num(arr.item())}</span>'
    if arr.ndim == 1:
        return _vector_html(name, arr)
    if arr.ndim == 2:
        return _matrix_html(arr, _FIXED_FORMATS.get(name))
    return esc(f"array of shape {arr.shape}")


def _nums(arr: np.ndarray, fmt: str | None = None) -> list[str]:
    """Array entries as text (_ARRAY_DIGITS significant digits, or ``fmt``; integers as integers),
    fast."""
    if arr.dtype.kind in "iub":
        return [str(int(x)) for x in arr.tolist()]
    if fmt is not None:
        return [fmt % (x + 0.0) for x in arr.tolist()]
    return [("0" if x == 0 else _ARRAY_FORMAT % x) for x in arr.tolist()]


def _vector_html(name: str, arr: np.ndarray) -> str:
    shown = _nums(arr[:_MAX_VECTOR])
    if name in _SINGULAR and len(arr) and len(arr) <= _MAX_VECTOR:
        top = float(np.max(np.abs(arr))) or 1.0
        collapsed = [abs(x) < _COLLAPSED_REL * top for x in arr.tolist()]
        for i in range(len(arr) - 1):
            if collapsed[i]:  # collapsed: the lesson of a planar rig, in red
                shown[i] = f'<b class="cl-min" data-calib="collapsed-singular-value">{shown[i]}</b>'
        shown[-1] = (f'<b class="cl-min" data-calib="smallest-singular-value" '
                     f'data-collapsed="{str(collapsed[-1]).lower()}">{shown[-1]}</b>')
    more = f", … ({len(arr)} in all)" if len(arr) > _MAX_VECTOR else ""
    return f'<span class="cl-num">[{", ".join(shown)}{more}]</span>'


def _matrix_html(arr: np.ndarray, fmt: str | None = None) -> str:
    """The first rows; of a matrix wider than _MAX_COLS, the first columns, an ellipsis and the
    last one."""
    wide = arr.shape[1] > _MAX_COLS
    rows = arr[:_MAX_ROWS, list(range(_MAX_COLS - 1)) + [-1]] if wide else arr[:_MAX_ROWS]
    cells = [_nums(row, fmt) for row in rows]
    if wide:
        cells = [c[:-1] + ["…"] + c[-1:] for c in cells]
    body = "".join("<tr><td>" + "</td><td>".join(c) + "</td></tr>" for c in cells)
    more = ""
    if arr.shape[0] > _MAX_ROWS or arr.shape[1] > _MAX_COLS:
        more = (f'<div class="cl-note">first {len(rows)} of {arr.shape[0]} rows '
                f'({arr.shape[0]} × {arr.shape[1]})</div>')
    return f'<div style="overflow-x:auto"><table class="cl-mat">{body}</table></div>{more}'
