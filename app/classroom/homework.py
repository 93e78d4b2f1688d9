"""Class homework: a problem per claimed name, seeded by a server secret; every hand-in graded.

The lecturer hands out a kind; a round number makes each hand-out new. A
student first claims a name (:mod:`app.classroom.identity`: once per class,
held by a code). Their problem's seed is an HMAC of the round and the claim's
safe id under the class's secret (:func:`class_seed`), never shown: the
problem's id names the round and the id, not the seed, so nothing a page
shows draws the same problem again (in the Homework tab or with
``calib-lab homework new``). The same claim in the same round always gets the
same problem (a reload, or a restart with ``--class-dir``, changes nothing).
The worked key of the handed-out kind is refused in the class tab until the
lecturer closes the homework (:meth:`ClassHomework.close_homework`); after
that no hand-in is taken.

Every hand-in is graded exactly as ``calib-lab homework grade`` grades a
folder: it is written as a submission file ``<student id>__<problem>.json``
(``student`` and ``problem`` keys inside: the typed name is never a file
name) beside the problem file, and graded by
:func:`calib.homework.grade.grade_submission`; the class report is
:func:`calib.homework.grade.report_text` of the latest hand-in per student and
problem, so it equals ``homework grade DIR/problems DIR/submissions`` byte for
byte. With a class folder (``--class-dir``) the files are there, plus one line
per hand-in appended to ``submissions.jsonl``, the current hand-out in
``homework.json``, the names in ``claims.json`` and the secret in ``secret``
(readable by its owner only): a restarted server reads them back and loses
nothing.
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import json
import os
import secrets
import tempfile
import threading
import time
import unicodedata
from pathlib import Path

import numpy as np

from calib.errors import CalibError
from calib.homework import KINDS, Problem, items_of, new_problem
from calib.homework.problems import MAX_ABS_NUMBER
from calib.homework.grade import SEPARATOR, GradeRow, grade_directory, grade_submission, report_text

from .identity import Claim, Claims, name_key
from .roster import RateLimit

__all__ = ["ClassHomework", "clean_name", "class_seed", "MAX_NAME_CHARS", "MAX_HANDINS_PER_ROUND"]

MAX_NAME_CHARS = 40
# Class seeds lie above the Homework tab's range (0 .. 10**6) and below the 1e15 a problem file's
# numbers may reach (calib.homework.problems.MAX_ABS_NUMBER): about 2**50 of them.
_SEED_BASE = 10**6 + 1
_SEED_SPAN = int(MAX_ABS_NUMBER) - _SEED_BASE
MAX_HANDINS_PER_ROUND = 50  # per name: enough to mend and hand in again; a flood ends here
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


def class_seed(secret: bytes, round_no: int, student_id: str) -> int:
    """The seed of a claim's problem in a round: an HMAC under the class's secret (unguessable)."""
    message = f"{int(round_no)}:{student_id}".encode("utf-8")
    digest = hmac.new(secret, message, hashlib.sha256).digest()
    return _SEED_BASE + int.from_bytes(digest[:8], "big") % _SEED_SPAN


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return [float(x) for x in value.ravel()]
    return float(value)


class ClassHomework:
    """The hand-out, the names claimed, the problems drawn and the graded hand-ins of one class.

    Parameters
    ----------
    load_rig : callable
        ``load_rig(name) -> rig`` (:func:`scenes.load_scene`).
    directory : path, optional
        The class folder (``--class-dir``); a temporary one by default.
    """

    def __init__(self, load_rig, directory=None):
        self._load_rig = load_rig
        self._tmp = (None if directory is not None
                     else tempfile.TemporaryDirectory(prefix="calib-lab-class-"))
        self.directory = Path(directory if directory is not None else self._tmp.name)
        self.problems_dir = self.directory / "problems"
        self.submissions_dir = self.directory / "submissions"
        try:
            self.problems_dir.mkdir(parents=True, exist_ok=True)
            self.submissions_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CalibError(f"{self.directory}: cannot use it as the class folder "
                             f"({exc.strerror})") from None
        self._lock = threading.Lock()
        self.kind: str | None = None
        self.round = 0
        self.closed = False
        self._secret = self._read_secret()
        self.claims = Claims(self.directory)
        self._rows: dict[str, GradeRow] = {}  # submission file name -> its grade
        self._keys: dict = {}
        self._limits: dict[str, RateLimit] = {}  # student id -> its hand-ins' rate, from any page
        self._counts: dict[tuple[int, str], int] = {}  # (round, student id) -> hand-ins
        self._restore()

    # -- the lecturer -------------------------------------------------------------------------
    def hand_out(self, kind: str) -> int:
        """Start a new round of ``kind``; returns its number."""
        if kind not in KINDS:
            raise CalibError(f"unknown homework kind {kind!r}; choose from {', '.join(KINDS)}")
        with self._lock:
            self.kind, self.round, self.closed = kind, self.round + 1, False
            self._save_state()
            return self.round

    def close_homework(self) -> int:
        """Close the round: no more hand-ins; its worked keys may be shown. Returns the round."""
        with self._lock:
            if self.kind is None:
                raise CalibError("no homework is handed out: there is nothing to close")
            self.closed = True
            self._save_state()
            return self.round

    def key_allowed(self) -> bool:
        """Whether a class problem's worked key may be shown: only once its round is closed."""
        with self._lock:
            return self.kind is None or self.closed

    def rows(self) -> list[GradeRow]:
        """The latest hand-in of each student and problem, ordered as ``homework grade`` orders
        them."""
        with self._lock:
            rows = list(self._rows.values())
        return sorted(rows, key=lambda r: (r.student.lower(), r.file))

    def missing(self, rows: list[GradeRow]) -> tuple[str, ...]:
        """The claimed names with no hand-in of this round among ``rows`` (:meth:`rows`), sorted.

        Before the first hand-out nobody is missing.
        """
        if self.kind is None:
            return ()
        this_round = f"-r{self.round}-"
        handed = {name_key(r.student) for r in rows if this_round in r.problem_id}
        return tuple(sorted((n for n in self.claims.names() if name_key(n) not in handed),
                            key=str.lower))

    def report_csv(self) -> str:
        """The class report: the CSV ``calib-lab homework grade`` writes for the same hand-ins."""
        return report_text(self.rows())

    # -- a student ----------------------------------------------------------------------------
    def claim(self, name: str, code: str = "") -> tuple[Claim, str | None]:
        """Claim ``name`` (:func:`clean_name`) or resume it with its code (:class:`Claims`)."""
        return self.claims.claim(clean_name(name), str(code or "")[:40])

    def problem_for(self, claim: Claim) -> Problem:
        """The claim's problem in the current round (CalibError before a hand-out)."""
        with self._lock:
            kind, round_no = self.kind, self.round
        if kind is None:
            raise CalibError("the lecturer has not handed out a homework yet")
        seed = class_seed(self._secret, round_no, claim.student_id)
        problem = new_problem(kind, seed, self._load_rig)
        return dataclasses.replace(problem, id=f"{kind}-r{round_no}-{claim.student_id}")

    def submit(self, claim: Claim, problem: Problem, values: dict) -> GradeRow:
        """Keep and grade a hand-in: ``values`` item -> float or array (as the Homework tab parses).

        Raises
        ------
        CalibError
            The homework is closed, the problem is not the claim's in this round, or the name
            handed in too often (a rate per name, and :data:`MAX_HANDINS_PER_ROUND`).
        """
        if problem.id != self.problem_for(claim).id:
            raise CalibError("this problem is not yours in the current round: get yours again")
        names = {it.name for it in items_of(problem.kind)}
        answers = {k: _jsonable(v) for k, v in values.items() if k in names}
        record = {"student": claim.name, "problem": problem.id, **answers}
        path = self.submissions_dir / f"{claim.student_id}{SEPARATOR}{problem.id}.json"
        with self._lock:
            if self.closed:
                raise CalibError("the lecturer has closed this homework: no more hand-ins")
            count = self._counts.get((self.round, claim.student_id), 0)
            if count >= MAX_HANDINS_PER_ROUND:
                raise CalibError(f"{claim.name!r} has handed in {count} times this round, "
                                 "the most there may be")
            limit = self._limits.setdefault(claim.student_id, RateLimit(per_s=0.2, burst=3))
            if not limit.allow():
                raise CalibError("You handed in a moment ago: wait a few seconds and check again.")
            self._counts[(self.round, claim.student_id)] = count + 1
            problem_path = self.problems_dir / f"{problem.id}.json"
            if not problem_path.exists():
                self._write_text(problem_path, problem.to_json())
            self._write_json(path, record)
            self._append_log({"time": time.time(), **record})
            row = grade_submission(path, {problem.id: problem}, self._keys)
            self._rows[path.name] = row
        return row

    # -- files --------------------------------------------------------------------------------
    def _read_secret(self) -> bytes:
        """The class's secret (``secret`` in the folder, made on first use, owner-only)."""
        path = self.directory / "secret"
        try:
            if path.is_file():
                text = path.read_text(encoding="ascii").strip()
                if len(text) == 64:
                    return bytes.fromhex(text)
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            secret = secrets.token_bytes(32)
            with os.fdopen(fd, "w", encoding="ascii") as fh:
                fh.write(secret.hex())
            return secret
        except (OSError, ValueError) as exc:
            raise CalibError(f"{path}: cannot keep the class's secret there ({exc})") from None

    def _save_state(self) -> None:  # holds self._lock
        self._write_json(self.directory / "homework.json",
                         {"kind": self.kind, "round": self.round, "closed": self.closed})

    def _restore(self) -> None:
        state = self.directory / "homework.json"
        if state.is_file():
            try:
                data = json.loads(state.read_text(encoding="utf-8"))
                if data.get("kind") in KINDS:
                    self.kind, self.round = data["kind"], int(data["round"])
                    self.closed = bool(data.get("closed", False))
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
        """Write whole or not at all (a temporary file renamed), so a crash never leaves half a
        file."""
        tmp = path.with_name(f".{path.name}.tmp")
        try:
            tmp.write_text(text, encoding="utf-8")
            tmp.replace(path)
        except OSError as exc:
            raise CalibError(f"the class folder cannot be written ({exc.strerror})") from None

    def close(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
