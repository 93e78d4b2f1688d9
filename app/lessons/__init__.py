"""Lessons: the lecture as a sequence of guided experiments, one TOML file per lesson.

:mod:`app.lessons.loader` reads and validates the files (:func:`list_lessons`,
:func:`load_lesson`, :func:`step_setting`); :mod:`app.lessons.questions`
computes a question's answer from the derivation of the step's setting and
checks a student's text against it (:func:`expected_answer`, :func:`check_answer`).
"""

from .loader import (EXTRA_FIELDS, REQUIREMENTS, TABS, Lesson, LessonError, Step, StepSetting,
                     list_lessons, load_lesson, parse_lesson, split_math, step_setting)
from .questions import ANSWERS, Question, QuestionError, Tolerance, check_answer, expected_answer

__all__ = ["Lesson", "Step", "Question", "Tolerance", "StepSetting", "LessonError", "QuestionError",
           "ANSWERS", "TABS", "EXTRA_FIELDS", "REQUIREMENTS", "list_lessons", "load_lesson",
           "parse_lesson", "step_setting", "split_math", "expected_answer", "check_answer"]
