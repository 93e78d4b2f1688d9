"""The Homework tab: draw a problem from a seed, type the answers, read feedback that teaches.

Everything here belongs to one call of :func:`build` (one browser): the
problem, its key and the answer boxes. Callbacks are one line each; the work
is in :class:`HomeworkTab`'s methods, which read :mod:`calib.homework` (the
problem, the key's derivation, the checker) and only format what it returns.
A box that does not hold a number gets a message; the boxes keep what was
typed. Problems are drawn on the stored rigs of :mod:`scenes`.
"""

from __future__ import annotations

import re
import threading

import numpy as np

from calib.errors import CalibError
from calib.homework import (KINDS, Problem, RawAnswers, check_answers, items_of, key_for,
                            new_problem, parse_answers)
from calib.homework import load_answers_text
from calib.homework.check import CORRECT, MISSING, CheckResult
from calib.homework.items import short_tolerance
from calib.homework.mistakes import MISTAKES
from calib.homework.render import format_value
from app.mathml import to_mathml
from calib.parameters import symbol
from scenes import load_scene

# the one rendering of a derivation step (MathML and values)
from .derivation_panel import step_html
from .style import esc

__all__ = ["HomeworkTab", "build", "problem_for", "MAX_BOX_CHARS", "MAX_PASTE_CHARS"]

_DEFAULT_KIND = "decompose-m34"
_DEFAULT_SEED = 1
_MAX_SEED = 10**6
_GIVEN_DIGITS = 6  # enough to recognise one's own number in the feedback table
# The longest text each box takes, checked before it is parsed: M is 12 numbers (~300 characters),
# a whole answer sheet of the largest kind a few hundred more.
MAX_BOX_CHARS = 2_000
MAX_PASTE_CHARS = 20_000
# Separators a student may type between numbers: commas, semicolons, white space, brackets.
_SPLIT = re.compile(r"[\s,;\[\]()]+")
# The mistakes by their plain names (the verdicts never show an identifier like m34_not_squared).
_MISTAKE_TITLES = {m.name: m.title for m in MISTAKES}
# Each kind's relation, as the lecture writes it (MathML in the page; the statement says it in
# words).
_RELATION_LATEX = {
    "decompose-m34": (r"m_{34}\begin{pmatrix}\mathbf{m}_1^T & m_{14}\\ \mathbf{m}_2^T & m_{24}\\ "
                      r"\mathbf{m}_3^T & 1\end{pmatrix} = \begin{pmatrix}\alpha\mathbf{r}_1^T + "
                      r"u_0\mathbf{r}_3^T & \alpha t_x + u_0 t_z\\ \beta\mathbf{r}_2^T + "
                      r"v_0\mathbf{r}_3^T & \beta t_y + v_0 t_z\\ "
                      r"\mathbf{r}_3^T & t_z\end{pmatrix}"),
    "decompose-homogeneous": (r"\rho\begin{pmatrix}A & \mathbf{b}\end{pmatrix} = "
                              r"K\begin{pmatrix}R & \mathbf{t}\end{pmatrix}"),
    "dlt": r"P\mathbf{m} = \mathbf{0},\quad \min_{|\mathbf{m}|=1} |P\mathbf{m}|",
}
# Given matrices and vectors up to this many rows are typeset; longer ones (dlt's points) stay as
# text.
_TYPESET_ROWS = 4


def problem_for(kind: str, seed: int) -> Problem:
    """The problem the tab shows for ``kind`` and ``seed``: drawn on the stored rigs."""
    return new_problem(kind, seed, load_scene)


def _box_label(item) -> str:
    return f"{item.name} ({item.unit})" if item.unit else item.name


class HomeworkTab:
    """One browser's homework: its controls, its problem and key, its feedback."""

    def __init__(self, gui):
        self.gui = gui
        # callbacks run in a thread pool; one action at a time per browser
        self.lock = threading.Lock()
        self.problem: Problem | None = None
        self.key = None
        self.boxes: dict = {}
        gui.add_html('<div class="cl"><p>The lecture\'s homework and its cousins: draw a problem, '
                     'work it out (on paper, in numpy), type your answers, and <b>Check</b>. The '
                     'feedback names the usual mistakes and the equation they concern.</p></div>')
        self.kind = gui.add_dropdown("kind", KINDS, initial_value=_DEFAULT_KIND,
                                     hint="decompose-m34 is the lecture's homework (eqs. 13-16)")
        self.seed = gui.add_number("seed", _DEFAULT_SEED, min=0, max=_MAX_SEED, step=1,
                                   hint="each seed is a different problem; your teacher may give "
                                        "you one")
        self.new_button = gui.add_button("New problem")
        self.problem_html = gui.add_html("")
        self.problem_json_folder = gui.add_folder(
            "Problem file (JSON, for calib-lab homework check)", expand_by_default=False)
        with self.problem_json_folder:
            self.problem_json = gui.add_text("problem JSON", "", multiline=True,
                                             hint="copy into a file: calib-lab homework check "
                                                  "FILE ANSWERS")
        self.answers_folder = gui.add_folder("Your answers")
        self.paste = gui.add_text("or paste answers", "", multiline=True,
                                  hint="a JSON object or key,value lines; Check moves it into the "
                                       "boxes")
        self.check_button = gui.add_button("Check", color="blue")
        self.feedback = gui.add_html('<div class="cl" data-calib="homework-feedback"></div>')
        self.key_button = gui.add_button("Show the worked key")
        self.key_html = gui.add_html("")
        # Bound once every handle exists: a browser can click a button as soon as it is drawn.
        self.new_button.on_click(lambda event: self.draw())
        self.check_button.on_click(lambda event: self.check())
        self.key_button.on_click(lambda event: self.toggle_key())
        self.draw()

    # -- actions ------------------------------------------------------------------------
    def draw(self) -> None:
        """A new problem from the kind and seed boxes; new answer boxes when the kind changes."""
        with self.lock:
            try:
                seed = int(self.seed.value)
                if not 0 <= seed <= _MAX_SEED:  # the box's range held here: a script sends any
                    raise CalibError(f"a seed is a whole number from 0 to {_MAX_SEED}, got {seed}")
                problem = problem_for(str(self.kind.value), seed)
            except (CalibError, TypeError, ValueError, OverflowError) as exc:
                self.feedback.content = _error_html(f"seed: {exc}")
                return
            self.show_problem(problem)

    def show_problem(self, problem: Problem, *, with_file: bool = True) -> None:
        """Show ``problem`` with empty boxes (``with_file``: its JSON too); holding :attr:`lock`."""
        kind_changed = self.problem is None or problem.kind != self.problem.kind
        self.problem, self.key = problem, None
        self.problem_html.content = _problem_html(problem)
        self.problem_json.value = problem.to_json() if with_file else ""
        if kind_changed:
            self._rebuild_boxes()
        else:
            for box in self.boxes.values():
                box.value = ""
        self.feedback.content = '<div class="cl" data-calib="homework-feedback"></div>'
        self.key_html.content = ""
        self.key_button.label = "Show the worked key"

    def check(self) -> None:
        """Check what is typed: one message per bad box, a verdict per item for the rest."""
        with self.lock:
            if self.problem is None:
                return
            errors = self._fill_from_paste()
            values, box_errors = self._read_boxes()
            errors += box_errors
            if self.key is None:
                self.key = key_for(self.problem)
            result = check_answers(self.key, values)
            self.feedback.content = _feedback_html(result, self.key, errors)

    def toggle_key(self) -> None:
        """Show or hide the worked key (the derivation's steps, then the answers)."""
        with self.lock:
            if self.problem is None:
                return
            if self.key_html.content:
                self.key_html.content = ""
                self.key_button.label = "Show the worked key"
                return
            if self.key is None:
                self.key = key_for(self.problem)
            self.key_html.content = _key_html(self.key)
            self.key_button.label = "Hide the worked key"

    # -- helpers ------------------------------------------------------------------------
    def _rebuild_boxes(self) -> None:
        for box in self.boxes.values():
            box.remove()
        with self.answers_folder:
            self.boxes = {it.name: self.gui.add_text(_box_label(it), "", hint=it.shape_text)
                          for it in items_of(self.problem.kind)}

    def _fill_from_paste(self) -> list[str]:
        text = str(self.paste.value or "")
        if len(text) > MAX_PASTE_CHARS:  # kept in its box: the student sees what was too long
            return [f"pasted answers: {len(text):,} characters is more than an answer sheet "
                    f"(at most {MAX_PASTE_CHARS:,}); nothing was read from it"]
        if not text.strip():
            return []
        try:
            raw = load_answers_text(text, "pasted answers")
        except CalibError as exc:
            return [str(exc)]
        for name, box in self.boxes.items():
            if name in raw.fields:
                value = raw.fields[name]
                box.value = (", ".join(map(str, _flatten(value))) if isinstance(value, list)
                             else str(value))
        # it is in the boxes now; a later edit of a box must not be overwritten
        self.paste.value = ""
        return []

    def _read_boxes(self) -> tuple[dict, list[str]]:
        """Each non-empty box parsed on its own, so one bad box costs only its own message."""
        values, errors = {}, []
        for name, box in self.boxes.items():
            text = str(box.value or "")
            if len(text) > MAX_BOX_CHARS:
                errors.append(f"the {name} box: {len(text):,} characters is more than an answer "
                              f"(at most {MAX_BOX_CHARS:,})")
                continue
            text = text.strip()
            cells = [c for c in _SPLIT.split(text) if c]
            if not cells:
                continue
            words = [c for c in cells if not _is_number(c)]
            if words:
                errors.append(f"the {name} box: {text[:40]!r} is not a number" if len(cells) <= 2 or
                              len(words) == len(cells)
                              else f"the {name} box: {words[0][:30]!r} is not a number")
                continue
            raw = RawAnswers({name: cells}, f"the {name} box")
            try:
                parsed, _ = parse_answers(raw, self.problem.kind, partial=True)
            except CalibError as exc:
                errors.append(str(exc).replace(f"the {name} box: {name!r}", f"the {name} box"))
                continue
            values.update(parsed)
        return values, errors


def _is_number(text: str) -> bool:
    try:
        float(text.replace(",", "."))
    except ValueError:
        return False
    return True


def _flatten(value) -> list:
    out = []
    for v in value:
        out += _flatten(v) if isinstance(v, list) else [v]
    return out


def _error_html(message: str) -> str:
    return ('<div class="cl" data-calib="homework-feedback"><p '
            f'class="cl-error">{esc(message)}</p></div>')


def _problem_html(problem: Problem) -> str:
    given = "\n".join(f"{name} = {format_value(value)}" for name, value in problem.given.items())
    items = ", ".join(esc(it.name) for it in items_of(problem.kind))
    relation = _RELATION_LATEX.get(problem.kind)
    typeset = "".join(_given_mathml(name, value) for name, value in problem.given.items())
    return (f'<div class="cl" data-calib="homework-problem" data-problem="{esc(problem.id)}">'
            f'<h3>Problem {esc(problem.id)}</h3><p>{esc(problem.statement)}</p>'
            f'{to_mathml(relation) if relation else ""}'
            f'<div data-calib="homework-given-math" style="overflow-x:auto">{typeset}</div>'
            '<pre class="cl-num" data-calib="homework-given" '
            'style="white-space:pre-wrap;user-select:text">'
            f'{esc(given)}</pre><p>Hand in: {items}. Vectors as <code>x, y, z</code>; M as 12 '
            'numbers, row by row.</p></div>')


def _sci(x) -> str:
    """A number for LaTeX: 6 significant digits, 1.2e-05 as 1.2 x 10^-5."""
    text = format_value(x, _GIVEN_DIGITS)
    if "e" not in text:
        return text
    mantissa, exponent = text.split("e")
    return rf"{mantissa}\times 10^{{{int(exponent)}}}"


def _given_mathml(name: str, value) -> str:
    """One given value typeset (a number, a vector as a row, a small matrix); '' for long tables."""
    if isinstance(value, (bool, str)) or value is None:
        return ""
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu" or arr.ndim > 2 or (arr.ndim == 2 and len(arr) > _TYPESET_ROWS):
        return ""
    if arr.ndim == 0:
        body = _sci(arr.item())
    else:
        rows = arr.reshape(1, -1) if arr.ndim == 1 else arr
        body = (r"\begin{pmatrix}" + r"\\ ".join(" & ".join(_sci(x) for x in row) for row in rows)
                + r"\end{pmatrix}" + ("^T" if arr.ndim == 1 else ""))
    return to_mathml(f"{_latex_symbol(name)} = {body}")


def _latex_symbol(name: str) -> str:
    """m14 -> m_{14}, m1 -> bold m_{1}, M -> M."""
    m = re.fullmatch(r"([A-Za-z]+)(\d+)", name)
    if not m:
        return name
    letter, digits = m.groups()
    return (rf"\mathbf{{{letter}}}_{{{digits}}}" if len(digits) == 1 else f"{letter}_{{{digits}}}")


def _verdict(v) -> str:
    """'correct', or 'wrong' with the mistakes that explain it in plain words."""
    if v.status == CORRECT:
        return "correct"
    names = [_MISTAKE_TITLES.get(m, m.replace("_", " ")) for m in v.mistakes]
    return "wrong" + (f": {'; '.join(names)}" if names else "")


def _feedback_html(result: CheckResult, key, errors: list[str]) -> str:
    items = {it.name: it for it in items_of(result.kind)}
    answered = [v for v in result.items if v.status != MISSING]
    if result.all_correct:
        head = f'<p class="cl-big cl-ok">All correct: {result.n_correct}/{result.n_items}.</p>'
    else:
        head = f'<p class="cl-big">{result.n_correct}/{result.n_items} correct.</p>'
    rows = []
    for v in answered:
        verdict = _verdict(v)
        cls = "cl-ok" if v.status == CORRECT else "cl-min"
        # What the server received, shown so that a student sees which number was checked.
        gave = format_value(v.given, _GIVEN_DIGITS).replace("\n", "")
        rows.append(f'<tr data-item="{esc(v.name)}" data-status="{v.status}">'
                    f'<td>{esc(symbol(v.name))}</td><td>{esc(gave)}</td>'
                    f'<td class="{cls}">{esc(verdict)}</td><td title="{esc(v.rule)}">'
                    f'{esc(short_tolerance(items[v.name], key.values))}</td></tr>')
    table = ('<div style="overflow-x:auto"><table class="cl-results"><tr><th>item</th>'
             '<th>you gave</th><th>verdict</th><th>tolerance</th></tr>'
             + "".join(rows) + "</table></div>") if rows else ""
    missing = [v.name for v in result.items if v.status == MISSING]
    left = f'<p>Not answered yet: {esc(", ".join(missing))}.</p>' if missing else ""
    mistakes = "".join(
        f'<p class="cl-moment" data-mistake="{esc(f.mistake.name)}"><b>{esc(f.mistake.title)}</b> '
        f'(eq. {esc(f.mistake.eq)}; {esc(", ".join(f.items))}). {esc(f.mistake.message)}</p>'
        for f in result.mistakes)
    hints = "".join(f'<p class="cl-note">{esc(v.name)} is wrong; it is found by {esc(v.hint)}.</p>'
                    for v in result.items if v.hint)
    bad = "".join(f'<p class="cl-error" data-calib="homework-input-error">{esc(e)}</p>'
                  for e in errors)
    return ('<div class="cl" data-calib="homework-feedback" '
            f'data-all-correct="{str(result.all_correct).lower()}" '
            f'data-correct="{result.n_correct}">{bad}{head}{table}{left}{mistakes}{hints}</div>')


def _key_html(key) -> str:
    steps = "".join(step_html(i, s) for i, s in enumerate(key.steps, start=1))
    answers = "\n".join(f"{it.name} = {format_value(key.values[it.name])}"
                        for it in items_of(key.kind))
    warnings = "".join(f'<p class="cl-moment">Warning: {esc(w)}</p>' for w in key.warnings)
    return (f'<div class="cl" data-calib="homework-key" data-steps="{len(key.steps)}"><h3>Key of '
            f'{esc(key.problem.id)}</h3>{steps}<h4>Answers</h4><pre class="cl-num" '
            f'style="white-space:pre-wrap">{esc(answers)}</pre>'
            f'{warnings}</div>')


def build(gui) -> HomeworkTab:
    """Build the Homework tab's controls in the current container of ``gui`` (one browser's)."""
    return HomeworkTab(gui)
