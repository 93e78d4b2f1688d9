"""Lessons as data: one TOML file per lesson in this folder, read with :mod:`tomllib` and validated.

The format (every key below is checked; an unknown key is refused)::

    title = "Degenerate rigs"                  # required
    summary = "Why a rig needs depth."         # required, one or two sentences
    requires = ["oulu"]                        # optional: data the lesson needs (REQUIREMENTS)
    [setting]                                  # optional: where step 1 starts from
    scene = "two-faces"

    [[steps]]
    title = "One plane"                        # required
    text = "Every point satisfies $Z = 0$ ..." # required; LaTeX between $...$
    setting = { scene = "plane" }              # optional; LabState fields, rig_depth, tab
    highlight = 2                              # optional; the derivation's equation number
    watch = "the error under the image"        # required, one line
    expect_error = true                        # optional; the step is about a failure
    [steps.question]                           # optional
    prompt = "How many equations?"
    answer = "n_equations"                     # a name in app.lessons.questions.ANSWERS
    tolerance = 0                              # absolute (a number) or relative ("1%")
    explain = "Each point gives two (eq. 1)."

Settings accumulate: a step's lab is the lesson's ``[setting]`` and every
setting up to that step, applied to the scene's defaults
(``LabState.from_scene``), never to the student's controls; so a step's
question has one answer whatever the student did before.

>>> [lesson.name for lesson in list_lessons()][:2]
['projection', 'null-vector']
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Iterable, Mapping

from app.lab.state import RANGES, LabState
from calib.conventions import ImageAxes
from calib.methods import METHODS
from scenes import list_scenes

from .questions import ANSWERS, Question, Tolerance

__all__ = ["Lesson", "Step", "Question", "StepSetting", "LessonError", "LESSONS_DIR", "TABS",
           "EXTRA_FIELDS", "REQUIREMENTS", "list_lessons", "load_lesson", "parse_lesson",
           "step_setting", "split_math",
           "refuse_unknown_keys", "text_field", "paragraphs", "tolerance_of", "question_of"]

LESSONS_DIR = Path(__file__).resolve().parent
# The lab's tabs a step may open.
TABS = ("derivation", "results", "experiment", "homework", "lessons")
# Setting keys beyond LabState's fields: the rig-depth control (a fraction, 1 = the rig as built,
# 0 = flattened onto a plane) and the open tab.
EXTRA_FIELDS = ("rig_depth", "tab")
# Data a lesson may need, and what it is; the player offers such a lesson only where it is found.
REQUIREMENTS = {"oulu": "the Oulu points file of the lecture's Figure 1.17 (oulu/points.csv)"}

_LESSON_KEYS = {"title", "summary", "requires", "setting", "steps"}
_STEP_KEYS = {"title", "text", "setting", "highlight", "watch", "question", "expect_error"}
_QUESTION_KEYS = {"prompt", "answer", "tolerance", "explain"}
_EQUATIONS = range(1, 29)  # the lecture numbers eqs. (1)-(28)
_NAME = re.compile(r"^(?:\d+-)?([a-z0-9][a-z0-9-]*)$")


class LessonError(ValueError):
    """A lesson file that is not valid; the message is one line naming the file and the step."""


@dataclass(frozen=True)
class Step:
    """One step of a lesson (see the module docstring for the meaning of each field)."""

    title: str
    text: str
    watch: str
    setting: Mapping[str, Any] = field(default_factory=dict)
    highlight: str | None = None
    question: Question | None = None
    expect_error: bool = False


@dataclass(frozen=True)
class Lesson:
    """A lesson: its name (the file name without its order prefix), words, steps and needs."""

    name: str
    title: str
    summary: str
    steps: tuple[Step, ...]
    setting: Mapping[str, Any] = field(default_factory=dict)
    requires: tuple[str, ...] = ()
    path: Path | None = None

    def settings(self, index: int) -> dict[str, Any]:
        """The accumulated setting of step ``index`` (0-based): the lesson's, then each step's up
        to it."""
        merged = dict(self.setting)
        for step in self.steps[: index + 1]:
            merged.update(step.setting)
        return merged


@dataclass(frozen=True)
class StepSetting:
    """What a step sets: the lab's state, the tab to open, and keys this LabState does not have
    yet."""

    state: LabState
    tab: str | None
    pending: Mapping[str, Any]


def step_setting(lesson: Lesson, index: int, state_cls: type = LabState) -> StepSetting:
    """The lab of step ``index``: ``state_cls.from_scene(scene, **fields)`` and the tab.

    A setting key that ``state_cls`` does not have (``rig_depth`` before the
    lab has that control) is returned in ``pending`` instead of applied.
    """
    merged = lesson.settings(index)
    tab = merged.pop("tab", None)
    names = {f.name for f in dataclasses.fields(state_cls)}
    pending = {k: merged.pop(k) for k in list(merged) if k not in names}
    scene = merged.pop("scene", None) or state_cls().scene
    return StepSetting(state_cls.from_scene(scene, **merged), tab, MappingProxyType(pending))


def split_math(text: str) -> list[tuple[str, str]]:
    """A step's text as ("text", words) and ("math", LaTeX) pieces, for a renderer.

    >>> split_math("so $n = 6$ points")
    [('text', 'so '), ('math', 'n = 6'), ('text', ' points')]
    """
    parts = text.split("$")
    return [("math" if i % 2 else "text", part) for i, part in enumerate(parts) if part]


# ---- reading and validating ----------------------------------------------------------------------

def _files() -> list[Path]:
    return sorted(LESSONS_DIR.glob("*.toml"))


def _name_of(path: Path) -> str:
    m = _NAME.match(path.stem)
    if not m:
        raise LessonError(f"{path.name}: a lesson file is named NN-name.toml "
                          "(lowercase, digits, hyphens)")
    return m.group(1)


# Each lesson file parsed once while it is unchanged (its modification time and size): every
# page that joins builds a Lessons tab, and parsing the nine files was a quarter of a page's
# join (about 4 of 16 ms of the server's CPU, in a class of 12 headless pages). A Lesson is
# frozen: shared safely.
_PARSED: dict[Path, tuple[tuple[int, int], Lesson]] = {}


def _parsed(path: Path) -> Lesson:
    stat = path.stat()
    stamp = (stat.st_mtime_ns, stat.st_size)
    kept = _PARSED.get(path)
    if kept is None or kept[0] != stamp:
        kept = (stamp, parse_lesson(path.read_text(encoding="utf-8"), path))
        _PARSED[path] = kept  # one item replaced whole: safe from the server's threads
    return kept[1]


def list_lessons(have: Iterable[str] | None = None) -> list[Lesson]:
    """Every shipped lesson, in order; with ``have``, only those whose ``requires`` it covers."""
    lessons = [_parsed(p) for p in _files()]
    if have is not None:
        have = set(have)
        lessons = [lesson for lesson in lessons if set(lesson.requires) <= have]
    return lessons


def load_lesson(name: str) -> Lesson:
    """The lesson called ``name`` (its file name without the order prefix, e.g.
    ``degenerate-rigs``)."""
    for path in _files():
        if name in (_name_of(path), path.stem):
            return parse_lesson(path.read_text(encoding="utf-8"), path)
    known = ", ".join(_name_of(p) for p in _files())
    raise LessonError(f"no lesson {name!r}; the lessons are: {known}")


def parse_lesson(text: str, path: Path | str = "lesson.toml") -> Lesson:
    """Read and validate one lesson's TOML text (``path`` names it in messages and gives its
    name)."""
    path = Path(path)
    where = path.name
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise LessonError(f"{where}: not valid TOML: {exc}") from None
    refuse_unknown_keys(data, _LESSON_KEYS, where, "lesson")
    title = text_field(data, "title", where)
    summary = text_field(data, "summary", where)
    requires = data.get("requires", [])
    if not isinstance(requires, list) or any(r not in REQUIREMENTS for r in requires):
        raise LessonError(f"{where}: requires must be a list of {sorted(REQUIREMENTS)}, "
                          f"got {requires!r}")
    base = _setting(data.get("setting", {}), where)
    steps_data = data.get("steps")
    if not isinstance(steps_data, list) or not steps_data:
        raise LessonError(f"{where}: a lesson needs at least one [[steps]]")
    steps = tuple(_step(s, f"{where}: step {i}") for i, s in enumerate(steps_data, 1))
    return Lesson(_name_of(path), title, summary, steps, MappingProxyType(base), tuple(requires),
                  path)


def refuse_unknown_keys(table: Mapping, allowed: set[str], where: str, what: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise LessonError(f"{where}: unknown {what} key(s) {', '.join(extra)}; "
                          f"allowed: {', '.join(sorted(allowed))}")


def text_field(table: Mapping, key: str, where: str, *, one_line: bool = False) -> str:
    value = table.get(key)
    if not isinstance(value, str) or not value.strip():
        raise LessonError(f"{where}: {key} must be a non-empty string")
    if one_line and "\n" in value.strip():
        raise LessonError(f"{where}: {key} must be one line")
    if value.count("$") % 2:
        raise LessonError(f"{where}: {key} has an unmatched $ (LaTeX goes between $...$)")
    return value.strip()


def paragraphs(text: str) -> str:
    """A text's lines joined into paragraphs (a blank line separates two)."""
    return "\n\n".join(" ".join(p.split()) for p in re.split(r"\n\s*\n", text))


def _step(data: Any, where: str) -> Step:
    if not isinstance(data, dict):
        raise LessonError(f"{where}: a step must be a table")
    refuse_unknown_keys(data, _STEP_KEYS, where, "step")
    title = text_field(data, "title", where, one_line=True)
    where = f"{where} ({title})"
    highlight = data.get("highlight")
    if highlight is not None:
        if isinstance(highlight, bool) or str(highlight) not in {str(k) for k in _EQUATIONS}:
            raise LessonError(f"{where}: highlight must be one of the lecture's equation "
                              "numbers 1-28, "
                              f"got {highlight!r}")
        highlight = str(highlight)
    expect_error = data.get("expect_error", False)
    if not isinstance(expect_error, bool):
        raise LessonError(f"{where}: expect_error must be true or false")
    question = question_of(data["question"], where) if "question" in data else None
    if question is not None and expect_error:
        raise LessonError(f"{where}: a step that expects an error has no derivation to ask about")
    return Step(title, paragraphs(text_field(data, "text", where)),
                text_field(data, "watch", where, one_line=True),
                MappingProxyType(_setting(data.get("setting", {}), where)), highlight, question,
                expect_error)


def question_of(data: Any, where: str, answers=ANSWERS,
                table: str = "app.lessons.questions.ANSWERS") -> Question:
    """A step's ``[question]`` table; its answer is one of ``answers`` (``table`` names them)."""
    if not isinstance(data, dict):
        raise LessonError(f"{where}: question must be a table")
    refuse_unknown_keys(data, _QUESTION_KEYS, where, "question")
    answer = data.get("answer")
    if answer not in answers:
        raise LessonError(f"{where}: unknown answer name {answer!r} (a quantity the lab "
                          f"computes; see {table})")
    return Question(text_field(data, "prompt", where), answer,
                    tolerance_of(data.get("tolerance"), where),
                    text_field(data, "explain", where))


def tolerance_of(value: Any, where: str) -> Tolerance:
    if isinstance(value, str) and re.fullmatch(r"\s*\d+(\.\d+)?\s*%\s*", value):
        return Tolerance("relative", float(value.strip().rstrip("%")) / 100.0)
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0:
        return Tolerance("absolute", float(value))
    raise LessonError(f"{where}: tolerance must be a number >= 0 (absolute) or a "
                      "percentage like \"1%\" "
                      f"(relative), got {value!r}")


def _setting(data: Any, where: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise LessonError(f"{where}: setting must be a table")
    fields = {f.name: f for f in dataclasses.fields(LabState)}
    out = {}
    for key, value in data.items():
        if key == "tab":
            if value not in TABS:
                raise LessonError(f"{where}: tab must be one of {', '.join(TABS)}, got {value!r}")
        elif key == "rig_depth":
            if not _is_number(value) or not 0.0 <= value <= 1.0:
                raise LessonError(f"{where}: rig_depth is a fraction from 0 (flat) to 1 "
                                  f"(as built), got {value!r}")
            value = float(value)
        elif key in fields:
            value = _field_value(key, value, type(fields[key].default), where)
        else:
            raise LessonError(f"{where}: unknown state field {key!r} in setting "
                              "(LabState's fields, "
                              f"{' and '.join(EXTRA_FIELDS)})")
        out[key] = value
    return out


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _field_value(key: str, value: Any, kind: type, where: str) -> Any:
    """A setting's value, of the field's type and within its range."""
    if kind is bool:
        ok = isinstance(value, bool)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind is float:
        ok = _is_number(value)
        value = float(value) if ok else value
    else:
        ok = isinstance(value, str)
    if not ok:
        raise LessonError(f"{where}: {key} must be a {kind.__name__}, got {value!r}")
    choices = {"scene": list_scenes(), "method": list(METHODS),
               "image_axes": [a.value for a in ImageAxes]}
    if key in choices and value not in choices[key]:
        raise LessonError(f"{where}: {key} must be one of {', '.join(choices[key])}, got {value!r}")
    if key in RANGES and not RANGES[key].min <= value <= RANGES[key].max:
        r = RANGES[key]
        raise LessonError(f"{where}: {key} = {value!r} is outside the control's range "
                          f"{r.min:g}..{r.max:g}")
    return value
