"""Homework: a problem per seed, keys that are derivations, checks that name the usual mistakes.

The lecture's homework derives the intrinsic and extrinsic parameters and m34
from eq. (14), given m1, m2, m3, m14 and m24. Three kinds of problem
(:data:`KINDS`): ``decompose-m34`` (that homework, eqs. 13-16),
``decompose-homogeneous`` (eqs. 3-9) and ``dlt`` (eqs. 1-9 from
correspondences).

- :func:`new_problem` draws a problem from a seed, on a rig the caller
  loads (:mod:`.problems`; this package imports no rig files);
- :func:`key_for` is its worked key: the library's own derivation
  (:mod:`.keys`); nothing here re-derives a number;
- :func:`check` compares answers with the key, item by item under stated
  tolerances (:mod:`.items`), and recognises the usual mistakes, each a named
  transformation of the key (:mod:`.mistakes`);
- :func:`calib.homework.grade.grade_directory` grades a class.

Examples
--------
>>> from calib.homework import new_problem, key_for, check
>>> from scenes import load_scene
>>> problem = new_problem("decompose-m34", 7, load_scene)
>>> key = key_for(problem)
>>> check(problem, key.answers_dict()).all_correct
True
>>> wrong = {**key.answers_dict(), "alpha": key.values["alpha"] / key.values["m34"] ** 2}
>>> [m.mistake.name for m in check(problem, wrong).mistakes]
['m34_squared_forgotten']
"""

from __future__ import annotations

from .answers import RawAnswers, load_answers_file, load_answers_text, parse_answers
from .check import CheckResult, ItemVerdict, check_answers
from .items import KINDS, RTOL, UNIT_ATOL, items_of
from .keys import Key, key_for
from .mistakes import MISTAKES, Mistake, mistakes_for
from .problems import RIG_NAMES, Problem, new_problem, problem_from_dict, read_problem

__all__ = [
    "KINDS",
    "RIG_NAMES",
    "RTOL",
    "UNIT_ATOL",
    "MISTAKES",
    "Problem",
    "Key",
    "Mistake",
    "CheckResult",
    "ItemVerdict",
    "RawAnswers",
    "new_problem",
    "read_problem",
    "problem_from_dict",
    "key_for",
    "items_of",
    "mistakes_for",
    "load_answers_file",
    "load_answers_text",
    "parse_answers",
    "check_answers",
    "check",
]


def check(
    problem: Problem, answers: dict | RawAnswers, *, partial: bool = False, key: Key | None = None
) -> CheckResult:
    """Check answers (a dict as read from JSON, or :class:`RawAnswers`) against the problem's key.

    Raises
    ------
    CalibError
        Malformed answers (see :func:`parse_answers`).
    """
    raw = answers if isinstance(answers, RawAnswers) else RawAnswers(dict(answers), "answers")
    values, notes = parse_answers(raw, problem.kind, partial=partial)
    return check_answers(key or key_for(problem), values, notes)
