"""Reading a student's answers: a JSON object, or ``key,value[,value,value]`` CSV lines.

JSON
    ``{"m34": 1088.95, "alpha": 1335.7, ..., "r1": [0.64, 0.76, 0.02], ...}``:
    numbers (a number written as text, ``"1335.7"``, is accepted), lists of 3
    for vectors, M as 3 lists of 4 or one list of 12. Optional keys:
    ``problem`` (the problem's id), ``seed``, ``student``. The JSON of
    ``calib-lab homework key --json`` is itself a valid answer file.
CSV (for a spreadsheet), or the key's own lines
    One ``key,value[,value,value]`` a line, or ``key = value`` as the worked
    key prints it (``r1 = [0.64, 0.76, 0.02]``, a unit after it, M over
    three lines); ``#`` starts a comment; blank lines
    and a first line ``key,value,...`` are skipped; ``problem,<id>`` and
    ``student,<name>`` lines are allowed. M is one line of 12 values, row by row.

Every malformed file is a one-line :class:`~calib.errors.CalibError` naming
the file (and the line, for CSV).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CalibError
from ..textfile import read_text_file
from .items import items_of
from .problems import MAX_ABS_NUMBER, loads_bounded

__all__ = ["RawAnswers", "load_answers_text", "load_answers_file", "parse_answers", "METADATA_KEYS"]

# Keys an answer file may hold besides the answers; never an answer item.
METADATA_KEYS = ("problem", "seed", "student", "kind", "steps", "warnings", "format", "version")


@dataclass(frozen=True)
class RawAnswers:
    """An answer file's contents before they are checked against a kind.

    Attributes
    ----------
    fields : dict
        Key -> the raw value (JSON value, or the CSV line's list of strings).
    source : str
        The file name, for messages.
    lines : dict
        Key -> CSV line number (empty for JSON).
    """

    fields: dict[str, Any]
    source: str
    lines: dict[str, int] = field(default_factory=dict)

    def meta(self, name: str) -> str | None:
        """A metadata value (``problem``, ``seed``, ``student``) as text, or None."""
        value = self.fields.get(name)
        if isinstance(value, list):
            value = ",".join(value) if value else None
        return None if value is None else str(value).strip()


# The key's own lines (``calib-lab homework key``, the worked key in the page): ``m34 = 937.39``,
# ``r1 = [-0.58, 0.81, 0.10]``, ``t = [...] mm``; a matrix goes on over the next lines.
_ASSIGNMENT = re.compile(r"([A-Za-z][A-Za-z0-9_]*)\s*[=:]\s*(.*)")
_NUMBERS_SPLIT = re.compile(r"[\s,;\[\]()]+")
_UNITS = ("px", "mm", "rad")  # the key's units after a value


def _assigned_cells(value: str) -> list[str]:
    """The numbers of a key line's value (brackets, commas and a trailing unit dropped)."""
    cells = [c for c in _NUMBERS_SPLIT.split(value) if c]
    while cells and cells[-1] in _UNITS:
        cells.pop()
    return cells


def _parse_csv(text: str, source: str) -> RawAnswers:
    fields: dict[str, Any] = {}
    lines: dict[str, int] = {}
    seen_content = False
    open_key = None  # a key line whose brackets are still open (a matrix over several lines)
    for number, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        if body == "Answers":  # the heading above the worked key's answers, pasted with them
            continue
        if open_key is not None:
            fields[open_key] += _assigned_cells(body)
            if body.count("]") >= body.count("["):
                open_key = None
            continue
        assigned = _ASSIGNMENT.fullmatch(body)
        if assigned:
            key, value = assigned.groups()
            if key in fields:
                raise CalibError(f"{source} line {number}: {key!r} appears twice "
                                 f"(first on line {lines[key]})")
            fields[key], lines[key] = _assigned_cells(value), number
            if value.count("[") > value.count("]"):
                open_key = key
            seen_content = True
            continue
        cells = [c.strip().strip('"').strip() for c in body.split(",")]
        while len(cells) > 1 and cells[-1] == "":  # spreadsheets pad rows with empty cells
            cells.pop()
        key = cells[0]
        if not seen_content and key.lower() == "key":
            seen_content = True
            continue  # a header line
        seen_content = True
        if not key or len(cells) < 2:
            raise CalibError(
                f"{source} line {number}: expected 'key,value[,value,value]', got {body[:60]!r}"
            )
        if key in fields:
            raise CalibError(
                f"{source} line {number}: {key!r} appears twice (first on line {lines[key]})"
            )
        fields[key] = cells[1:]
        lines[key] = number
    if not fields:
        raise CalibError(f"{source}: no answers in the file (expected 'key,value' lines)")
    return RawAnswers(fields, source, lines)


def load_answers_text(text: str, source: str = "answers", *, csv: bool | None = None) -> RawAnswers:
    """Parse answers from text: JSON, or CSV lines (``csv=None``: JSON if it starts with ``{``)."""
    if not text.strip():
        raise CalibError(
            f"{source}: the file is empty (answers are a JSON object or 'key,value' CSV lines)"
        )
    if csv is None:
        csv = not text.lstrip().startswith(("{", "["))
    if csv:
        return _parse_csv(text, source)
    data = loads_bounded(text, source, "answer")  # numbers, NaN and nesting bounded
    if not isinstance(data, dict):
        raise CalibError(
            f"{source}: answers must be a JSON object (keys and values), got a "
            f"{type(data).__name__}"
        )
    return RawAnswers(dict(data), source)


def load_answers_file(path) -> RawAnswers:
    """Read an answer file: ``.csv`` as CSV lines, ``.json`` as JSON, any other name by its first
    character."""
    p = Path(path)
    # a spreadsheet's CSV may start with a byte-order mark
    text = read_text_file(p, "answer", encoding="utf-8-sig")
    # other names: JSON if it starts with {
    csv = {".csv": True, ".json": False}.get(p.suffix.lower())
    return load_answers_text(text, str(p), csv=csv)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or value is None or isinstance(value, (list, dict)):
        raise CalibError(f"{where} must be a number, got {json.dumps(value)[:40]}")
    if isinstance(value, str):
        text = value.strip()
        try:
            if (
                "_" in text or len(text) > 40
            ):  # Python's 1_0 is no number a spreadsheet writes; 40 digits is none
                raise ValueError(text)
            x = float(text)
        except ValueError:
            raise CalibError(f"{where} must be a number, got the text {text[:30]!r}") from None
    else:
        x = float(value)
    if not math.isfinite(x):
        raise CalibError(f"{where} must be a finite number, got {value!r}")
    if abs(x) > MAX_ABS_NUMBER:
        raise CalibError(f"{where} is beyond {MAX_ABS_NUMBER:g}, more than any homework number")
    return x


def _where(raw: RawAnswers, name: str) -> str:
    line = raw.lines.get(name)
    return f"{raw.source} line {line}: {name!r}" if line else f"{raw.source}: {name!r}"


def _item_value(raw: RawAnswers, item) -> float | np.ndarray:
    value = raw.fields[item.name]
    where = _where(raw, item.name)
    if isinstance(value, list) and value and isinstance(value[0], list):  # JSON M as rows
        value = [x for row in value for x in (row if isinstance(row, list) else [row])]
    if item.size == 1:
        if isinstance(value, list):
            if len(value) != 1:
                raise CalibError(f"{where} must be a number, got {len(value)} values")
            value = value[0]
        return _number(value, where)
    if not isinstance(value, list) or len(value) != item.size:
        got = f"{len(value)} values" if isinstance(value, list) else json.dumps(value)[:40]
        shape = "3 numbers" if item.size == 3 else "12 numbers (3 rows of 4)"
        raise CalibError(f"{where} must be {shape}, got {got}")
    arr = np.array([_number(x, f"{where} component {i + 1}") for i, x in enumerate(value)])
    return arr.reshape(3, 4) if item.size == 12 else arr


def parse_answers(
    raw: RawAnswers, kind: str, *, partial: bool = False
) -> tuple[dict[str, Any], list[str]]:
    """Check ``raw`` against ``kind``'s items and return (values, notes).

    Parameters
    ----------
    raw : RawAnswers
    kind : str
    partial : bool
        Allow missing items (the browser lab checks what has been typed);
        otherwise a missing item is an error.

    Returns
    -------
    values : dict
        Item -> float or ndarray (M as (3, 4)).
    notes : list of str
        Keys that were ignored (not an item of this kind).

    Raises
    ------
    CalibError
        A missing item (unless ``partial``), a wrong shape, text where a number belongs.
    """
    items = items_of(kind)
    names = [it.name for it in items]
    # line-numbered errors first
    values = {it.name: _item_value(raw, it) for it in items if it.name in raw.fields}
    missing = [n for n in names if n not in raw.fields]
    if missing and not partial:
        raise CalibError(
            f"{raw.source}: missing {', '.join(missing)} (a {kind} answer has {', '.join(names)})"
        )
    notes = [
        f"ignored {k!r}: not an answer of a {kind} problem"
        for k in raw.fields
        if k not in names and k not in METADATA_KEYS
    ]
    return values, notes
