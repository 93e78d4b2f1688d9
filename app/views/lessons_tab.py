"""The Lessons tab: the lesson player (the lessons themselves are data: :mod:`app.lessons`).

A lesson is a path through the lab: each step sets the lab (its state, from
:func:`app.lessons.step_setting`), says what to watch, marks the derivation's
step of one equation, and may ask a question whose answer the lab computes.

- :class:`LessonPlayer` is the logic, without viser (tested alone): which
  lesson and step, the student's own setting remembered on entering and given
  back on leaving, the question's check against the derivation of the step's
  setting (never against what the student moved since).
- :func:`step_html` renders a step from the player and the lab's current
  result: the text (formulas as MathML), what to watch, the marked derivation
  step with its live numbers, the question. Marking is a ``<style>`` rule on
  the derivation panel's ``<div class="cl-step" data-eq=...>``: viser puts
  ``add_html`` content in the page with innerHTML, so the rule applies to the
  whole page while a lesson is open, and goes with it.
- :func:`build` makes the tab's controls on a lab (``BrowserLab``); every
  callback only queues a job in the lab's worker, which applies the state
  (``lab.apply_state``) and the controls follow it. "Try it yourself": every
  control stays live during a lesson; "Back to this step" sets the step again.
"""

from __future__ import annotations

import html
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from app.lab.compute import compute
from app.lab.result import LabResult
from app.lab.state import LabState
from app.lessons import Lesson, QuestionError, check_answer, list_lessons, split_math, step_setting
from app.mathml import to_mathml
from calib.errors import CalibError
from calib.pointsfile import read_points

from .derivation_panel import step_html as derivation_step_html
from .style import esc

__all__ = ["LessonPlayer", "LessonsHandles", "available", "build", "offer", "update", "step_html",
           "list_html", "highlight_css", "HIGHLIGHT_CLASS"]

# The mark on the derivation's highlighted step (the rule is sent only while a lesson is open).
HIGHLIGHT_CLASS = "cl-lesson-mark"
_MARK_STYLE = "background: #fff4cc; box-shadow: inset 5px 0 0 #e0a800; padding-left: 0.6em;"


def oulu_file() -> Path:
    """Where the Oulu points file of the lecture's Figure 1.17 is looked for:
    ``$CALIB_LAB_DATA/oulu/points.csv`` (by default ``../shared/data``, beside the repository)."""
    from app.data_folder import data_dir

    return data_dir() / "oulu" / "points.csv"


def available(data) -> set[str]:
    """The data a lesson may require that a lab with ``data`` (a PointsFile, or None) has.

    ``oulu`` when ``data`` is the Oulu file: its name says so, or its points are
    those of :func:`oulu_file` (a copy under another name, an upload).
    """
    if data is None:
        return set()
    if "oulu" in str(data.source).lower():
        return {"oulu"}
    path = oulu_file()
    if not path.is_file():
        return set()
    try:
        oulu = read_points(path)
    except (CalibError, OSError):
        return set()
    same = (oulu.points_world_mm.shape == data.points_world_mm.shape
            and np.array_equal(oulu.points_world_mm, data.points_world_mm)
            and np.array_equal(oulu.pixels_px, data.pixels_px))
    return {"oulu"} if same else set()


# ---- the logic --------------------------------------------------------------------------------

@dataclass
class LessonPlayer:
    """Where a student is in the lessons.

    Parameters
    ----------
    lessons : sequence of Lesson
        Those offered (:func:`app.lessons.list_lessons` with the lab's data).

    Attributes
    ----------
    lesson : Lesson or None
        The open lesson (None: the list is shown).
    index : int
        The current step, 0-based.
    saved : LabState or None
        The student's setting when the lesson was entered; restored on leaving.
    feedback : (bool, str) or None
        The last check of the current step's question.
    """

    lessons: Sequence[Lesson]
    lesson: Lesson | None = None
    index: int = 0
    saved: LabState | None = None
    feedback: tuple[bool, str] | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def names(self) -> list[str]:
        return [lesson.name for lesson in self.lessons]

    def find(self, name: str) -> Lesson:
        for lesson in self.lessons:
            if lesson.name == name:
                return lesson
        raise CalibError(f"no lesson {name!r} here; the lessons are: {', '.join(self.names())}",
                         parameter="lesson")

    def open(self, name: str, current: LabState) -> LabState:
        """Enter lesson ``name`` at its first step; returns the state to apply.

        ``current`` (the student's setting) is remembered only when no lesson is
        open: going from one lesson to another still restores the setting from
        before the first.
        """
        lesson = self.find(name)
        with self._lock:
            if self.lesson is None:
                self.saved = current
            self.lesson, self.index, self.feedback = lesson, 0, None
        return self.state()

    def go(self, delta: int) -> LabState | None:
        """Move ``delta`` steps (clamped to the lesson); the new step's state, or None if it did
        not move."""
        with self._lock:
            if self.lesson is None:
                return None
            index = min(max(self.index + delta, 0), len(self.lesson.steps) - 1)
            if index == self.index:
                return None
            self.index, self.feedback = index, None
        return self.state()

    def state(self) -> LabState:
        """The current step's state (its setting on the scene's defaults:
        :func:`app.lessons.step_setting`)."""
        if self.lesson is None:
            raise CalibError("no lesson is open")
        return step_setting(self.lesson, self.index).state

    def tab(self) -> str | None:
        return None if self.lesson is None else step_setting(self.lesson, self.index).tab

    def where(self) -> tuple[str | None, int]:
        """The open lesson's name (None: the list) and the step's index."""
        with self._lock:
            return (None if self.lesson is None else self.lesson.name), self.index

    def place(self, name: str | None, index: int) -> bool:
        """Stand at lesson ``name``, step ``index`` (a class follower: the lecturer's place); True
        if it moved.

        No setting is applied or remembered: a follower's setting is the
        lecturer's already, and leaving gives nothing back. A lesson this lab
        does not offer (its data is missing here) leaves it where it was.
        """
        lesson = None
        if name is not None:
            lesson = next((x for x in self.lessons if x.name == name), None)
            if lesson is None:
                return False
            index = min(max(int(index), 0), len(lesson.steps) - 1)
        with self._lock:
            if lesson is self.lesson and (lesson is None or index == self.index):
                return False
            self.lesson, self.index, self.saved, self.feedback = (
                lesson, (index if lesson else 0), None, None)
        return True

    def leave(self) -> LabState | None:
        """Close the lesson; the student's setting from before it (None if none was open)."""
        with self._lock:
            saved, self.lesson, self.index, self.saved, self.feedback = (
                self.saved, None, 0, None, None)
        return saved

    @property
    def step(self):
        return None if self.lesson is None else self.lesson.steps[self.index]

    def check(self, text: str, step_result: Callable[[LabState], LabResult]) -> tuple[bool, str]:
        """Check ``text`` against the current question, computed from ``step_result(self.state())``.

        The answer is the derivation's for the step's setting, whatever the
        controls show now (the student may have tried something else since).
        """
        step = self.step
        if step is None or step.question is None:
            ok, message = False, "This step asks no question."
        else:
            try:
                ok, message = check_answer(step.question, text, step_result(self.state()))
            except QuestionError as exc:
                ok, message = False, f"The lab cannot answer this here: {exc}"
        self.feedback = (ok, message)
        return ok, message


# ---- rendering --------------------------------------------------------------------------------

def _rich(text: str) -> str:
    """A step's words: paragraphs, with the LaTeX between $...$ as inline MathML."""
    paragraphs = []
    for para in text.split("\n\n"):
        parts = [to_mathml(s, display="inline") if kind == "math" else esc(s)
                 for kind, s in split_math(para)]
        paragraphs.append(f"<p>{''.join(parts)}</p>")
    return "".join(paragraphs)


def highlight_css(eq: str | None) -> str:
    """The page-wide rule that marks the derivation's step of equation ``eq`` ('' for none)."""
    if not eq:
        return ""
    sel = f'.cl-step[data-eq="{html.escape(eq, quote=True)}"]'
    return (f"<style>{sel} {{ {_MARK_STYLE} }} {sel} .cl-eq::after "
            f"{{ content: ' ◀ lesson'; color: #a06d00; }}</style>")


def list_html(lessons: Sequence[Lesson]) -> str:
    """The lessons on offer: name, title, summary."""
    rows = "".join(f'<tr data-lesson="{esc(le.name)}"><td><b>{esc(le.title)}</b><br>'
                   f'<code>{esc(le.name)}</code> · '
                   f"{len(le.steps)} steps</td><td>{esc(le.summary)}</td></tr>" for le in lessons)
    return (f'<div class="cl" data-calib="lessons" data-count="{len(lessons)}"><h3>Lessons</h3>'
            "<p>Guided experiments through the lecture: choose one and press "
            "<i>Open the lesson</i>. "
            "Your own setting is kept and given back when you leave.</p>"
            f'<table class="cl-results cl-lesson-list">{rows}</table></div>')


def _watch_html(eq: str | None, result: LabResult | None) -> str:
    """The derivation's steps of equation ``eq`` from ``result``, live, as the derivation panel
    draws them."""
    if not eq or result is None:
        return ""
    steps = result.derivation.steps if result.derivation is not None else result.failed_steps
    shown = "".join(derivation_step_html(i, s) for i, s in enumerate(steps, start=1) if s.eq == eq)
    if not shown:
        return ""
    return f'<div class="cl-lesson-watch" data-calib="lesson-watch">{shown}</div>'


def step_html(player: LessonPlayer, result: LabResult | None) -> str:
    """The open lesson's current step (or the list when none is open), with ``result``'s live
    numbers."""
    lesson, step = player.lesson, player.step
    if lesson is None or step is None:
        return list_html(player.lessons)
    i, n = player.index + 1, len(lesson.steps)
    eq = step.highlight
    marked = (f'<p class="cl-note">In the Derivation tab, eq. ({esc(eq)}) is marked; '
              'here it is, live:</p>'
              if eq else "")
    tab = player.tab()
    go_tab = ""
    if tab and tab != "lessons":  # the lesson stays on stage: say which panel to put there
        go_tab = (f'<p class="cl-note">Put the <b>{esc(tab.capitalize())}</b> on stage '
                  '(its button above the '
                  "controls), then come back to the Lesson.</p>")
    failure = ""
    if result is not None and result.error:
        kind = "cl-moment" if step.expect_error else "cl-error"
        failure = (f'<p class="{kind}">{"As expected: " if step.expect_error else ""}'
                   f'{esc(result.error)}</p>')
    question = ""
    if step.question is not None:
        question = (f'<p class="cl-question" data-calib="lesson-question"><b>Question.</b> '
                    f"{esc(step.question.prompt)}</p>")
    return (f'<div class="cl cl-lesson" data-calib="lesson" data-lesson="{esc(lesson.name)}" '
            f'data-step="{i}" '
            f'data-steps="{n}" data-highlight="{esc(eq or "")}">{highlight_css(eq)}'
            f'<h3>{esc(lesson.title)}</h3><p '
            f'data-calib="lesson-position"><b>Step {i} of {n}</b></p>'
            f'<h4 data-calib="lesson-step-title">{esc(step.title)}</h4>{_rich(step.text)}'
            '<p><b>Watch:</b> '
            f'{esc(step.watch)}</p>{go_tab}{failure}{question}{marked}{_watch_html(eq, result)}'
            '<p class="cl-note">Try it yourself: every control stays live. '
            '<i>Back to this step</i> sets the '
            "step again; <i>Leave the lesson</i> gives your own setting back.</p></div>")


def feedback_html(feedback: tuple[bool, str] | None) -> str:
    if feedback is None:
        return '<div class="cl" data-calib="lesson-check"></div>'
    ok, message = feedback
    return (f'<div class="cl" data-calib="lesson-check" data-ok="{str(ok).lower()}"><p class="'
            f'{"cl-ok" if ok else "cl-error"}">{esc(message)}</p></div>')


# ---- the tab ----------------------------------------------------------------------------------

# The two buttons of the step row (one viser button group: one line in the panel).
PREVIOUS, NEXT = "◀ Previous", "Next ▶"


@dataclass
class LessonsHandles:
    """The tab's handles, its player, and the last result shown (for re-rendering on a step
    change)."""

    player: LessonPlayer
    choose: object
    open_button: object
    steps: object
    view: object
    answer: object
    check_button: object
    feedback: object
    again_button: object
    leave_button: object
    result: LabResult | None = None
    last: str = ""


def offer(h: LessonsHandles, data) -> bool:
    """Offer the lessons a lab with ``data`` can run (an uploaded Oulu file adds Figure 1.17).

    Returns whether the list changed; an open lesson stays open either way.
    """
    lessons = list_lessons(have=available(data))
    if [lesson.name for lesson in lessons] == h.player.names():
        return False
    with h.player._lock:
        h.player.lessons = list(lessons)
    h.choose.options = h.player.names()
    if h.player.lesson is None:
        h.view.content = list_html(h.player.lessons)
    return True


def build(gui, lab, *, data=None, lessons: Sequence[Lesson] | None = None) -> LessonsHandles:
    """The Lessons tab in the current container of ``gui``, driving ``lab``.

    ``lab`` gives ``session`` (its ``state``, ``data``, ``submit``), ``rig``
    and ``apply_state(state)`` (it may not have its session yet: the callbacks
    use it later); ``lessons`` defaults to those whose data the lab starts
    with, ``data`` (a :class:`calib.pointsfile.PointsFile`; :func:`available`).

    Inside a lesson the tab reads, top to bottom: Previous | Next, the step,
    the answer box and its check, Back to this step, Leave the lesson; outside
    it, the chooser and the list.
    """
    if lessons is None:
        lessons = list_lessons(have=available(data))
    player = LessonPlayer(list(lessons))
    names = player.names()
    h = LessonsHandles(
        player=player,
        choose=gui.add_dropdown("lesson", names, initial_value=names[0]),
        open_button=gui.add_button("Open the lesson"),
        steps=gui.add_button_group("step", (PREVIOUS, NEXT), visible=False),
        view=gui.add_html(list_html(player.lessons)),
        answer=gui.add_text("your answer", initial_value="", visible=False),
        check_button=gui.add_button("Check my answer", visible=False),
        feedback=gui.add_html(feedback_html(None)),
        again_button=gui.add_button("Back to this step", visible=False,
                                    hint="set the lab to this step's setting again"),
        leave_button=gui.add_button("Leave the lesson", visible=False,
                                    hint="your own setting comes back"),
    )

    def touched() -> None:  # a class follower detaches before its own move (app.classroom)
        hook = getattr(lab, "lesson_touched", None)
        if hook is not None:
            hook()

    def job(fn: Callable[[], None]) -> Callable[[object], None]:
        return lambda _event: (touched(), lab.session.submit(fn))

    def step(event) -> None:
        delta = -1 if event.target.value == PREVIOUS else +1
        touched()
        lab.session.submit(lambda: _apply(h, lab, player.go(delta)))

    h.open_button.on_click(job(lambda: open_lesson(h, lab, h.choose.value)))
    h.steps.on_click(step)
    h.again_button.on_click(job(lambda: _apply(h, lab, player.state() if player.lesson else None)))
    h.leave_button.on_click(job(lambda: leave_lesson(h, lab)))
    h.check_button.on_click(job(lambda: check(h, lab, h.answer.value)))
    return h


def open_lesson(h: LessonsHandles, lab, name: str) -> None:
    """Enter lesson ``name`` (in the lab's worker): remember the student's setting, set step 1."""
    _apply(h, lab, h.player.open(name, lab.session.state))


def leave_lesson(h: LessonsHandles, lab) -> None:
    saved = h.player.leave()
    _apply(h, lab, saved)


def check(h: LessonsHandles, lab, text: str) -> tuple[bool, str]:
    """Check the student's answer against the derivation of the step's setting (computed here)."""
    def step_result(state: LabState) -> LabResult:
        if h.result is not None and h.result.state == state:
            return h.result
        return compute(state, lab.session.data, rig=lab.rig)

    ok, message = h.player.check(str(text), step_result)
    h.feedback.content = feedback_html(h.player.feedback)
    return ok, message


def follow(h: LessonsHandles, where: tuple[str | None, int]) -> None:
    """Show the lesson and step ``where`` (the lecturer's :meth:`LessonPlayer.where`) without
    touching the setting."""
    if h.player.place(*where):
        h.answer.value = ""
        _show(h)


def _apply(h: LessonsHandles, lab, state: LabState | None) -> None:
    """Set the lab to ``state`` (None: nothing moved) and show where the player is.

    A lab with ``lesson_moved()`` (a class's lecturer: the followers' Lessons
    tabs follow) is told after every move.
    """
    if state is not None:
        lab.apply_state(state)
        h.answer.value = ""
    _show(h)
    moved = getattr(lab, "lesson_moved", None)
    if moved is not None:
        moved()


def _show(h: LessonsHandles) -> None:
    player = h.player
    inside = player.lesson is not None
    asks = inside and player.step.question is not None
    for handle, visible in ((h.choose, not inside), (h.open_button, not inside), (h.steps, inside),
                            (h.again_button, inside), (h.leave_button, inside),
                            (h.answer, asks), (h.check_button, asks)):
        if handle.visible != visible:
            handle.visible = visible
    if inside and h.choose.value != player.lesson.name:
        h.choose.value = player.lesson.name
    h.feedback.content = feedback_html(player.feedback)
    _render(h)


def _render(h: LessonsHandles) -> None:
    content = step_html(h.player, h.result)
    if content != h.last:
        h.view.content = content
        h.last = content


def update(h: LessonsHandles, result: LabResult) -> None:
    """A new result: the open step's live numbers (the list does not change)."""
    h.result = result
    if h.player.lesson is not None:
        _render(h)
