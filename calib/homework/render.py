"""Problems, keys and check results as text for the command line (the browser tab writes HTML).

Formatting only: every number shown here was computed by the key's
derivation or the checker.
"""

from __future__ import annotations

import numpy as np

from .check import CORRECT, MISSING, CheckResult
from .items import items_of
from .keys import Key
from .mistakes import MISTAKES
from .problems import Problem

# A mistake by its plain name; its identifier stays in the JSON and CSV exports.
_TITLES = {m.name: m.title for m in MISTAKES}

__all__ = ["format_number", "format_value", "problem_text", "key_text", "check_text"]

# Digits shown for the given numbers and the key: as many as the problem states.
_DIGITS = 10


def format_number(x: float, digits: int = _DIGITS) -> str:
    """A float with ``digits`` significant digits, no trailing noise (``1335.707089``)."""
    return f"{float(x) + 0.0:.{digits}g}"  # + 0.0 turns -0.0 (from -u * 0) into 0


def format_value(value, digits: int = _DIGITS) -> str:
    """Numbers and arrays for people: ``[0.1, 0.2, 0.3]``, a matrix one row a line."""
    if value is None:
        return "-"
    if isinstance(value, (bool, str)):
        return str(value)
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        return str(value)
    if arr.ndim == 0:
        return str(int(arr)) if arr.dtype.kind in "iu" else format_number(arr, digits)
    if arr.ndim == 1:
        return "[" + ", ".join(format_value(x, digits) for x in arr) + "]"
    return "[" + ",\n ".join(format_value(row, digits) for row in arr) + "]"


def _given_lines(problem: Problem) -> list[tuple[str, str]]:
    return [(name, format_value(value)) for name, value in problem.given.items()]


def problem_text(problem: Problem) -> str:
    lines = [
        f"Problem {problem.id} ({problem.kind}, seed {problem.seed})",
        "",
        problem.statement,
        "",
        "Given:",
    ]
    for name, text in _given_lines(problem):
        lines.append(f"  {name} = " + text.replace("\n", "\n  " + " " * (len(name) + 3)))
    lines += [
        "",
        "Hand in: " + ", ".join(f"{it.name} ({it.shape_text})" for it in items_of(problem.kind)),
    ]
    return "\n".join(lines)


def key_text(key: Key) -> str:
    """The worked key: every step of the derivation with its values, then the answers."""
    lines = [f"Key of {key.problem.id} ({key.kind})", ""]
    for i, step in enumerate(key.steps, start=1):
        eq = f"eq. ({step.eq})" if step.eq else "check"
        lines.append(f"[{i}] {eq}: {step.title}")
        for name, value in step.values.items():
            text = format_value(value)
            lines.append(f"    {name} = " + text.replace("\n", "\n      " + " " * len(name)))
        if step.note:
            lines.append(f"    note: {step.note}")
    lines += ["", "Answers"]
    for it in items_of(key.kind):
        unit = f" {it.unit}" if it.unit else ""
        text = format_value(key.values[it.name])
        lines.append(f"  {it.name} = " + text.replace("\n", "\n    " + " " * len(it.name)) + unit)
    lines += [f"warning: {w}" for w in key.warnings]
    return "\n".join(lines)


def check_text(result: CheckResult, *, show_expected: bool = True) -> str:
    """A verdict per item with its tolerance, the mistakes recognised, and the score."""
    lines = [f"Check of {result.problem_id} ({result.kind})", ""]
    width = max(len(v.name) for v in result.items)
    for v in result.items:
        mark = {CORRECT: "ok   ", MISSING: "MISS "}.get(v.status, "WRONG")
        line = f"  {mark} {v.name:<{width}}  given {format_value(v.given, 8)}"
        if v.status != CORRECT and show_expected:
            line += f"  expected {format_value(v.expected, 8)}"
        lines.append(line.replace("\n", " "))
        lines.append(f"        {'':<{width}}  tolerance: {v.rule}")
        if v.mistakes:
            lines.append(
                f"        {'':<{width}}  mistake: "
                f"{'; '.join(_TITLES.get(m, m) for m in v.mistakes)}"
            )
        elif v.hint:
            lines.append(f"        {'':<{width}}  hint: {v.hint}")
    for found in result.mistakes:
        m = found.mistake
        lines += [
            "",
            f"Mistake (eq. {m.eq}): {m.title} [{m.name}]; explains {', '.join(found.items)}.",
            f"  {m.message}",
        ]
    lines += [""] + [f"note: {n}" for n in result.notes]
    if result.all_correct:
        lines.append(f"All correct: {result.n_correct}/{result.n_items}.")
    else:
        lines.append(
            f"Score {result.n_correct}/{result.n_items}; wrong: {', '.join(result.wrong)}."
        )
    return "\n".join(lines)
