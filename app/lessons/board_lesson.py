"""The board lesson: "one plane fails, many planes succeed", played in the Board tab.

The lesson is a TOML file in ``app/lessons/board/`` of the format of
:mod:`app.lessons.loader` (title, summary, setting, steps with text, watch,
expect_error and a question), whose settings are
:class:`app.lab.board.BoardSetting` fields; its questions name quantities of
:data:`BOARD_ANSWERS`, read from the live derivation of the step's setting
(:func:`app.lessons.questions.check_answer` with this table).

>>> lesson = load_board_lesson()
>>> lesson.title, len(lesson.steps)
('One plane fails, many planes succeed', 6)
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import numpy as np

from app.lab.board import TRUE_K, BoardSetting

from .loader import (Lesson, LessonError, Step, paragraphs, question_of, refuse_unknown_keys,
                     text_field)
from .questions import Quantity, QuestionError

__all__ = ["BOARD_ANSWERS", "BOARD_LESSON", "load_board_lesson", "setting_of"]

BOARD_LESSON = Path(__file__).resolve().parent / "board" / "10-one-plane-many-planes.toml"
_LESSON_KEYS = {"title", "summary", "setting", "steps"}
_STEP_KEYS = {"title", "text", "setting", "watch", "question", "expect_error"}


def _value(name: str, index=None):
    def read(d, _result) -> float:
        try:
            v = np.asarray(d.value(name), float)
        except KeyError:
            raise QuestionError(f"the {d.method} derivation has no value {name!r}") from None
        return float(v if index is None else v[index])
    return read


def _sigma(name: str):
    def read(d, _result) -> float:
        sigma = d.estimate.sigma or {}
        if name not in sigma:
            raise QuestionError(f"{name} is not a free parameter of this refinement")
        return float(sigma[name])
    return read


BOARD_ANSWERS = {
    "n_views": Quantity("views used", _value("n_views")),
    "V_rows": Quantity("rows of V (two per view, plus the zero-skew row)", _value("V_rows")),
    "rank_V": Quantity("the numerical rank of V", _value("rank_V")),
    "s5_relative": Quantity("s5 / s1 of V", _value("singular_values_relative", 4)),
    "linear_fx": Quantity("the closed-form fx", lambda d, _r: float(d.estimate.linear_K[0, 0])),
    "error_linear_fx": Quantity("the closed-form fx minus the truth's",
                                lambda d, _r: float(d.estimate.linear_K[0, 0] - TRUE_K[0, 0])),
    "fx": Quantity("the refined fx", lambda d, _r: float(d.estimate.K[0, 0])),
    "rms_px": Quantity("the RMS reprojection error", lambda d, _r: float(d.estimate.rms_px)),
    "worst_view_rms_px": Quantity("the worst view's RMS", _value("worst_view_rms_px")),
    "sigma_alpha": Quantity("one sigma of fx (alpha)", _sigma("alpha")),
    "sigma_k1": Quantity("one sigma of k1", _sigma("k1")),
}


def _setting(data, where: str) -> dict:
    if not isinstance(data, dict):
        raise LessonError(f"{where}: setting must be a table")
    fields = {f.name: f for f in dataclasses.fields(BoardSetting)}
    unknown = set(data) - set(fields)
    if unknown:
        raise LessonError(f"{where}: unknown setting {', '.join(sorted(unknown))} (BoardSetting "
                          f"fields: {', '.join(fields)})")
    return dict(data)


def load_board_lesson(path: Path = BOARD_LESSON) -> Lesson:
    """The board lesson, validated (an unknown key, setting or answer name is refused)."""
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    where = Path(path).name
    refuse_unknown_keys(data, _LESSON_KEYS, where, "lesson")
    steps = []
    for i, s in enumerate(data.get("steps", []), start=1):
        at = f"{where} step {i}"
        refuse_unknown_keys(s, _STEP_KEYS, at, "step")
        question = (question_of(s["question"], at, BOARD_ANSWERS,
                                "app.lessons.board_lesson.BOARD_ANSWERS")
                    if "question" in s else None)
        steps.append(Step(text_field(s, "title", at), paragraphs(text_field(s, "text", at)),
                          text_field(s, "watch", at, one_line=True),
                          _setting(s.get("setting", {}), at),
                          None, question, bool(s.get("expect_error", False))))
    return Lesson("one-plane-many-planes", text_field(data, "title", where),
                  text_field(data, "summary", where), tuple(steps),
                  _setting(data.get("setting", {}), where), (), Path(path))


def setting_of(lesson: Lesson, index: int) -> BoardSetting:
    """Step ``index``'s board: the lesson's setting and every step's up to it, from defaults."""
    return BoardSetting(**lesson.settings(index))
