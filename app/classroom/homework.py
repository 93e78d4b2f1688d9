"""Class homework: a problem per student (seeded by name and round), every hand-in graded and kept.

The lecturer hands out a kind; a round number makes each hand-out new. A
student's seed is a hash of the round and their name, so the same name in the
same round always gets the same problem (a reload changes nothing) and two
students get different ones.

Every hand-in is graded exactly as ``calib-lab homework grade`` grades a
folder: it is written as a submission file ``<student>__<problem>.json``
(``student`` and ``problem`` keys inside) beside the problem file, and graded
by :func:`calib.homework.grade.grade_submission`; the class report is
:func:`calib.homework.grade.write_report` of the latest hand-in per student and
problem, so it equals ``homework grade DIR/problems DIR/submissions``. With a
class folder (``--class-dir``) the files are there, plus one line per hand-in
appended to ``submissions.jsonl`` and the current hand-out in ``homework.json``:
a restarted server reads them back and loses nothing.
"""

from __future__ import annotations

import hashlib
import json
import re
import tempfile
import threading
import time
import unicodedata
from pathlib import Path

import numpy as np

from calib.errors import CalibError
from calib.homework import KINDS, Problem, items_of, new_problem, read_problem
from calib.homework.grade import SEPARATOR, GradeRow, grade_directory, grade_submission, write_report

__all__ = ["ClassHomework", "clean_name", "seed_for", "MAX_NAME_CHARS"]

MAX_NAME_CHARS = 40
_MAX_SEED = 10**6  # the Homework tab's seed range
_FILE_SAFE = re.compile(r"[^A-Za-z0-9.-]+")
# A spreadsheet runs a cell that starts with one of these as a formula (CSV injection).
_FORMULA_START = ("=", "+", "-", "@")


def clean_name(text: object) -> str:
    """A student's name as typed, checked: 1-40 printable characters, not a spreadsheet formula.

    Raises
    ------
    CalibError
        Empty, too long, control characters, or a leading ``= + - @``.
    """
    name = " ".join(str(text or "").split())
    if not name:
        raise CalibError("type your name first")
    if len(name) > MAX_NAME_CHARS:
        raise CalibError(f"a name has at most {MAX_NAME_CHARS} characters, this one {len(name)}")
    if any(unicodedata.category(c).startswith("C") for c in name):
        raise CalibError("a name may not hold control characters")
    if name.startswith(_FORMULA_START):
        raise CalibError("a name may not start with = + - or @")
    return name


def seed_for(name: str, round_no: int) -> int:
    """The seed of ``name``'s problem in round ``round_no`` (case and spacing do not matter)."""
    text = f"{int(round_no)}:{' '.join(name.split()).casefold()}"
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "big") % _MAX_SEED


def _file_stem(name: str) -> str:
    """A file-safe, unique stem for ``name`` (without the grade separator ``__``)."""
    safe = _FILE_SAFE.sub("_", name).strip("_")[:24] or "student"
    while SEPARATOR in safe:
        safe = safe.replace(SEPARATOR, "_")
    digest = hashlib.sha256(name.encode("utf-8")).hexdigest()[:6]
    return f"{safe}-{digest}"


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return [float(x) for x in value.ravel()]
    return float(value)


class ClassHomework:
    """The hand-out, the problems drawn and the graded hand-ins of one class.

    Parameters
    ----------
    load_rig : callable
        ``load_rig(name) -> rig`` (:func:`scenes.load_scene`).
    directory : path, optional
        The class folder (``--class-dir``); a temporary one by default.
    """

    def __init__(self, load_rig, directory=None):
        self._load_rig = load_rig
        self._tmp = None if directory is not None else tempfile.TemporaryDirectory(prefix="calib-lab-class-")
        self.directory = Path(directory if directory is not None else self._tmp.name)
        self.problems_dir = self.directory / "problems"
        self.submissions_dir = self.directory / "submissions"
        try:
            self.problems_dir.mkdir(parents=True, exist_ok=True)
            self.submissions_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CalibError(f"{self.directory}: cannot use it as the class folder ({exc.strerror})") from None
        self._lock = threading.Lock()
        self.kind: str | None = None
        self.round = 0
        self._rows: dict[str, GradeRow] = {}  # submission file name -> its grade
        self._keys: dict = {}
        self._restore()

    # -- the lecturer -------------------------------------------------------------------------
    def hand_out(self, kind: str) -> int:
        """Start a new round of ``kind``; returns its number."""
        if kind not in KINDS:
            raise CalibError(f"unknown homework kind {kind!r}; choose from {', '.join(KINDS)}")
        with self._lock:
            self.kind, self.round = kind, self.round + 1
            self._write_json(self.directory / "homework.json", {"kind": kind, "round": self.round})
            return self.round

    def rows(self) -> list[GradeRow]:
        """The latest hand-in of each student and problem, ordered as ``homework grade`` orders them."""
        with self._lock:
            rows = list(self._rows.values())
        return sorted(rows, key=lambda r: (r.student.lower(), r.file))

    def report_csv(self) -> str:
        """The class report: the CSV ``calib-lab homework grade`` writes for the same hand-ins."""
        with tempfile.TemporaryDirectory(prefix="calib-lab-report-") as tmp:
            path = Path(tmp) / "report.csv"
            write_report(self.rows(), path)
            return path.read_text(encoding="utf-8")

    # -- a student ----------------------------------------------------------------------------
    def problem_for(self, name: str) -> Problem:
        """``name``'s problem in the current round (CalibError before a hand-out)."""
        name = clean_name(name)
        with self._lock:
            kind, round_no = self.kind, self.round
        if kind is None:
            raise CalibError("the lecturer has not handed out a homework yet")
        return new_problem(kind, seed_for(name, round_no), self._load_rig)

    def submit(self, name: str, problem: Problem, values: dict) -> GradeRow:
        """Keep and grade a hand-in: ``values`` item -> float or array, as the Homework tab parses them."""
        name = clean_name(name)
        names = {it.name for it in items_of(problem.kind)}
        answers = {k: _jsonable(v) for k, v in values.items() if k in names}
        record = {"student": name, "problem": problem.id, **answers}
        path = self.submissions_dir / f"{_file_stem(name)}{SEPARATOR}{problem.id}.json"
        with self._lock:
            problem_path = self.problems_dir / f"{problem.id}.json"
            if not problem_path.exists():
                self._write_text(problem_path, problem.to_json())
            self._write_json(path, record)
            self._append_log({"time": time.time(), **record})
            row = grade_submission(path, {problem.id: problem}, self._keys)
            self._rows[path.name] = row
        return row

    # -- files --------------------------------------------------------------------------------
    def _restore(self) -> None:
        state = self.directory / "homework.json"
        if state.is_file():
            try:
                data = json.loads(state.read_text(encoding="utf-8"))
                if data.get("kind") in KINDS:
                    self.kind, self.round = data["kind"], int(data["round"])
            except (OSError, ValueError, TypeError, KeyError):
                pass  # an unreadable state: the lecturer hands out again
        if any(self.problems_dir.glob("*.json")) and any(self.submissions_dir.iterdir()):
            rows, _ = grade_directory(self.problems_dir, self.submissions_dir)
            self._rows = {r.file: r for r in rows}

    def _append_log(self, record: dict) -> None:
        try:
            with (self.directory / "submissions.jsonl").open("a", encoding="utf-8") as fh:
                fh.write(json.dumps(record) + "\n")
                fh.flush()
        except OSError as exc:
            raise CalibError(f"the class folder cannot be written ({exc.strerror})") from None

    def _write_json(self, path: Path, data: dict) -> None:
        self._write_text(path, json.dumps(data, indent=1))

    def _write_text(self, path: Path, text: str) -> None:
        """Write whole or not at all (a temporary file renamed), so a crash never leaves half a file."""
        tmp = path.with_name(f".{path.name}.tmp")
        try:
            tmp.write_text(text, encoding="utf-8")
            tmp.replace(path)
        except OSError as exc:
            raise CalibError(f"the class folder cannot be written ({exc.strerror})") from None

    def close(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
