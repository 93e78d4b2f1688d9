"""Checking answers against the key: a verdict per item, and the mistakes recognised.

Each item is compared with the key under its tolerance rule
(:mod:`calib.homework.items`). A wrong item is then compared with every
mistake model's prediction (:mod:`calib.homework.mistakes`); the mistakes are
chosen greedily, the one explaining the most wrong items first (a tie goes
to the one whose changes are most fully matched), so that "every r_i and t
flipped" is reported as one wrong sign of m34, not as five errors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..derivation import jsonable
from .items import Item, compare, items_of, tolerance_of
from .keys import Key
from .mistakes import Mistake, mistakes_for, predict

__all__ = ["ItemVerdict", "FoundMistake", "CheckResult", "check_answers"]

CORRECT, WRONG, MISSING = "correct", "wrong", "missing"


@dataclass(frozen=True, eq=False)
class ItemVerdict:
    """The verdict on one answer item.

    Attributes
    ----------
    name : str
    status : str
        ``"correct"``, ``"wrong"`` or ``"missing"`` (not answered, partial checks only).
    given, expected : float, ndarray or None
    deviation : float
        Largest deviation per component (block-relative for M); NaN when missing.
    tolerance : float
        The tolerance it was held to (per component, or relative for M).
    rule : str
        The tolerance rule in words.
    mistakes : tuple of str
        Names of the mistakes that explain a wrong answer.
    hint : str
        For a wrong answer no mistake explains: the formula and equation.
    """

    name: str
    status: str
    given: Any
    expected: Any
    deviation: float
    tolerance: float
    rule: str
    mistakes: tuple[str, ...] = ()
    hint: str = ""

    def to_dict(self, *, show_expected: bool = True) -> dict:
        out = {
            "name": self.name,
            "status": self.status,
            "given": jsonable(self.given),
            "deviation": None if np.isnan(self.deviation) else self.deviation,
            "tolerance": self.tolerance,
            "rule": self.rule,
            "mistakes": list(self.mistakes),
            "hint": self.hint,
        }
        if show_expected:
            out["expected"] = jsonable(self.expected)
        return out


@dataclass(frozen=True, eq=False)
class FoundMistake:
    """A mistake recognised in the answers, with the items it explains."""

    mistake: Mistake
    items: tuple[str, ...]

    def to_dict(self) -> dict:
        m = self.mistake
        return {
            "name": m.name,
            "title": m.title,
            "eq": m.eq,
            "message": m.message,
            "items": list(self.items),
        }


@dataclass(frozen=True, eq=False)
class CheckResult:
    """Every item's verdict and the mistakes found."""

    problem_id: str
    kind: str
    items: tuple[ItemVerdict, ...]
    mistakes: tuple[FoundMistake, ...]
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def n_correct(self) -> int:
        return sum(v.status == CORRECT for v in self.items)

    @property
    def n_items(self) -> int:
        return len(self.items)

    @property
    def wrong(self) -> list[str]:
        """Items wrong or not answered."""
        return [v.name for v in self.items if v.status != CORRECT]

    @property
    def unanswered(self) -> list[str]:
        """Items not answered (a partial hand-in): counted as not correct, and named as such."""
        return [v.name for v in self.items if v.status == MISSING]

    @property
    def all_correct(self) -> bool:
        return not self.wrong

    def verdict(self, name: str) -> ItemVerdict:
        return next(v for v in self.items if v.name == name)

    def to_dict(self, *, show_expected: bool = True) -> dict:
        return {
            "problem": self.problem_id,
            "kind": self.kind,
            "all_correct": self.all_correct,
            "score": f"{self.n_correct}/{self.n_items}",
            "n_correct": self.n_correct,
            "n_items": self.n_items,
            "wrong": self.wrong,
            "items": [v.to_dict(show_expected=show_expected) for v in self.items],
            "mistakes": [m.to_dict() for m in self.mistakes],
            "notes": list(self.notes),
        }


def _explained(
    items: dict[str, Item], wrong: dict[str, Any], key: Key
) -> list[tuple[Mistake, set[str], float]]:
    """For each mistake: the wrong items matching its prediction, and the fraction of its changes
    matched."""
    out = []
    for mistake in mistakes_for(key.kind):
        predicted = predict(mistake, key.values)
        changed = {
            n
            for n in predicted
            if n in items and not compare(items[n], predicted[n], key.values[n], key.values)[0]
        }
        # Held to the prediction's own scale: |m1 x m3| is ~1e-6 of alpha, so alpha's tolerance
        # would match anything.
        matched = {
            n
            for n in changed & set(wrong)
            if compare(items[n], wrong[n], predicted[n], predicted)[0]
        }
        if matched:
            out.append((mistake, matched, len(matched) / len(changed)))
    return out


def _cover(candidates) -> list[tuple[Mistake, tuple[str, ...]]]:
    """Greedy: the mistake explaining the most still-unexplained items first."""
    remaining = [(m, set(s), f) for m, s, f in candidates]
    chosen, explained = [], set()
    while remaining:
        remaining.sort(key=lambda c: (-len(c[1] - explained), -c[2]))
        m, s, _ = remaining.pop(0)
        new = s - explained
        if not new:
            break
        chosen.append((m, tuple(sorted(new))))
        explained |= new
    return chosen


def check_answers(key: Key, answers: dict[str, Any], notes=()) -> CheckResult:
    """Check parsed answers (see :func:`calib.homework.answers.parse_answers`) against ``key``.

    Items absent from ``answers`` are ``"missing"`` (the parser decides
    whether that is allowed).
    """
    items = {it.name: it for it in items_of(key.kind)}
    verdicts: dict[str, dict] = {}
    wrong: dict[str, Any] = {}
    for name, item in items.items():
        expected = key.values[name]
        tol, rule = tolerance_of(item, key.values)
        if name not in answers:
            verdicts[name] = dict(status=MISSING, given=None, deviation=float("nan"))
        else:
            ok, dev = compare(item, answers[name], expected, key.values)
            verdicts[name] = dict(
                status=CORRECT if ok else WRONG, given=answers[name], deviation=dev
            )
            if not ok:
                wrong[name] = answers[name]
        verdicts[name].update(expected=expected, tolerance=tol, rule=rule)
    found = _cover(_explained(items, wrong, key))
    by_item = {}
    for mistake, names in found:
        for n in names:
            by_item.setdefault(n, []).append(mistake.name)
    out = []
    for name, v in verdicts.items():
        hint = ""
        if v["status"] == WRONG and name not in by_item:
            hint = items[name].formula
        out.append(ItemVerdict(name, mistakes=tuple(by_item.get(name, ())), hint=hint, **v))
    return CheckResult(
        key.problem.id,
        key.kind,
        tuple(out),
        tuple(FoundMistake(m, names) for m, names in found),
        tuple(notes),
    )
