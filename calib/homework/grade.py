"""Grading a class: every submission in a folder against the problems in another.

Which problem a submission answers, first found wins:

1. a ``problem`` key in the submission (JSON key or CSV line ``problem,<id>``):
   the problem's ``id`` (e.g. ``decompose-m34-7``) or its file name without
   ``.json``;
2. a ``seed`` key (with ``kind`` when several kinds share that seed);
3. the file name ``<student>__<problem>.json`` or ``.csv`` (two underscores).

The student is the ``student`` key, else the file name before ``__`` (the
whole name without ``__``). A submission that cannot be read or matched is
reported on its row with the reason; it never stops the batch. Every entry of
the submissions folder but a hidden one gets a row: a folder, a dangling
symbolic link or a special file a row saying why it was skipped.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

from ..errors import CalibError
from ..textfile import write_output_file
from .answers import load_answers_file, parse_answers
from .check import CORRECT, MISSING, CheckResult, check_answers
from .items import KINDS, items_of
from .keys import key_for
from .problems import Problem, read_problem

__all__ = [
    "GradeRow",
    "load_problems",
    "grade_submission",
    "grade_directory",
    "write_report",
    "report_text",
    "row_detail",
    "REPORT_COLUMNS",
]

SEPARATOR = "__"
REPORT_COLUMNS = ("student", "file", "problem", "kind", "status", "score", "out_of", "percent")


@dataclass(frozen=True, eq=False)
class GradeRow:
    """One submission's grade: a check result, or the error that prevented it."""

    student: str
    file: str
    problem_id: str = ""
    kind: str = ""
    result: CheckResult | None = None
    error: str = ""

    @property
    def status(self) -> str:
        if self.result is None:
            return "skipped" if self.error.startswith("skipped:") else "error"
        return "all correct" if self.result.all_correct else "wrong"

    @property
    def score(self) -> int:
        return self.result.n_correct if self.result else 0

    @property
    def out_of(self) -> int:
        return (
            self.result.n_items if self.result else (len(items_of(self.kind)) if self.kind else 0)
        )


def _skipped_because(path: Path) -> str | None:
    """Why an entry of the submissions folder is not a submission (None: it is one)."""
    if path.is_symlink() and not path.exists():
        return "skipped: a symbolic link to nothing (its target does not exist)"
    if path.is_dir():
        return (
            "skipped: a folder, not a submission file (submissions are files in the folder itself)"
        )
    if not path.is_file():
        return "skipped: not a regular file (a FIFO, device or socket)"
    return None


def load_problems(problems_dir) -> tuple[dict[str, Problem], list[str]]:
    """Every ``*.json`` problem in ``problems_dir``, by id and by file stem, and warnings for
    bad ones.

    Raises
    ------
    CalibError
        When the folder does not exist or holds no readable problem.
    """
    folder = Path(problems_dir)
    if not folder.is_dir():
        raise CalibError(f"{folder}: not a folder of problem files")
    problems: dict[str, Problem] = {}
    warnings = []
    for path in sorted(folder.glob("*.json")):
        try:
            problem = read_problem(path)
        except CalibError as exc:
            warnings.append(f"skipped problem {path.name}: {exc}")
            continue
        problems[path.stem] = problem
        problems.setdefault(problem.id, problem)
    if not problems:
        raise CalibError(
            f"{folder}: no readable problem file (*.json) in it"
            + (f"; {warnings[0]}" if warnings else "")
        )
    return problems, warnings


def _names_from_file(path: Path) -> tuple[str, str]:
    stem = path.stem
    student, sep, problem = stem.partition(SEPARATOR)
    return (student, problem) if sep else (stem, "")


def _find_problem(raw, from_file: str, problems: dict[str, Problem]) -> Problem:
    named = raw.meta("problem")
    if named:
        if named in problems:
            return problems[named]
        raise CalibError(f"names problem {named!r}, which is not in the problems folder")
    seed = raw.meta("seed")
    if seed:
        kind = raw.meta("kind")
        matches = {
            p.id: p
            for p in problems.values()
            if str(p.seed) == seed.split(".")[0] and (kind is None or p.kind == kind)
        }
        if len(matches) == 1:
            return next(iter(matches.values()))
        if not matches:
            raise CalibError(f"names seed {seed}, but no problem in the folder has it")
        raise CalibError(
            f"seed {seed} is ambiguous ({', '.join(sorted(matches))}): "
            "add a 'problem' or 'kind' key"
        )
    if from_file:
        if from_file in problems:
            return problems[from_file]
        raise CalibError(
            f"the file name names problem {from_file!r}, which is not in the problems folder"
        )
    raise CalibError(
        f"names no problem: add a 'problem' key or name the file <student>{SEPARATOR}<problem>.json"
    )


def grade_submission(path, problems: dict[str, Problem], keys: dict | None = None) -> GradeRow:
    """Grade one submission file; every failure becomes the row's ``error``."""
    path = Path(path)
    student, from_file = _names_from_file(path)
    problem = None
    try:
        raw = load_answers_file(path)
        student = raw.meta("student") or student
        problem = _find_problem(raw, from_file, problems)
        # Partial: an unanswered item scores nothing and is named, as the page's check names it.
        values, notes = parse_answers(raw, problem.kind, partial=True)
        keys = {} if keys is None else keys
        if problem.id not in keys:
            keys[problem.id] = key_for(problem)
        result = check_answers(keys[problem.id], values, notes)
    except CalibError as exc:
        message = str(exc).removeprefix(f"{path}: ").removeprefix(f"{path} ")
        problem = problem or problems.get(
            from_file
        )  # an unreadable file may still name its problem
        return GradeRow(
            student,
            path.name,
            problem.id if problem else from_file,
            problem.kind if problem else "",
            None,
            message,
        )
    return GradeRow(student, path.name, problem.id, problem.kind, result)


def grade_directory(problems_dir, submissions_dir) -> tuple[list[GradeRow], list[str]]:
    """Grade every file in ``submissions_dir`` (hidden files skipped), sorted by student.

    Returns
    -------
    rows : list of GradeRow
    warnings : list of str
        Problem files that could not be read.
    """
    problems, warnings = load_problems(problems_dir)
    folder = Path(submissions_dir)
    if not folder.is_dir():
        raise CalibError(f"{folder}: not a folder of submissions")
    keys: dict = {}
    rows = [_row(p, problems, keys) for p in sorted(folder.iterdir()) if not p.name.startswith(".")]
    return sorted(rows, key=lambda r: (r.student.lower(), r.file)), warnings


def _row(path: Path, problems: dict[str, Problem], keys: dict) -> GradeRow:
    """One entry's row: its grade, why it was skipped, or the failure that stopped its grading."""
    skipped = _skipped_because(path)
    if skipped is not None:
        return GradeRow(_names_from_file(path)[0], path.name, error=skipped)
    try:
        return grade_submission(path, problems, keys)
    except (ValueError, TypeError, OverflowError, RecursionError, MemoryError) as exc:
        # Every known bad input is a CalibError already; should one still slip through, it costs
        # this submission its grade (the row says why), never the class its report.
        return GradeRow(
            _names_from_file(path)[0],
            path.name,
            error=f"could not be graded ({type(exc).__name__}: {str(exc)[:80]})",
        )


def _item_columns(rows: list[GradeRow]) -> list[str]:
    kinds = [k for k in KINDS if any(r.kind == k for r in rows)] or list(KINDS[:1])
    names: list[str] = []
    for kind in kinds:
        names += [it.name for it in items_of(kind) if it.name not in names]
    return names


def _cell(result: CheckResult | None, name: str) -> str:
    if result is None:
        return ""
    verdict = next((v for v in result.items if v.name == name), None)
    if verdict is None:
        return ""
    if verdict.status == CORRECT:
        return "correct"
    if verdict.status == MISSING:
        return "missing"
    return "wrong" + (": " + " ".join(verdict.mistakes) if verdict.mistakes else "")


def row_detail(row: GradeRow) -> str:
    """A row's verdict in words, as the lecturer's table and ``homework grade`` print it.

    The wrong items, the unanswered ones named apart, and the mistakes
    recognised; the error for a row that could not be graded.
    """
    if row.result is None:
        return row.error
    unanswered = row.result.unanswered
    wrong = [n for n in row.result.wrong if n not in unanswered]
    parts = ([f"wrong: {', '.join(wrong)}"] if wrong else []) + (
        [f"not answered: {', '.join(unanswered)}"] if unanswered else [])
    detail = "; ".join(parts) or "-"
    if row.result.mistakes:
        detail += " (" + ", ".join(m.mistake.name for m in row.result.mistakes) + ")"
    return detail


def _report_table(rows: list[GradeRow]) -> list[list]:
    items = _item_columns(rows)
    table = [[*REPORT_COLUMNS, *items, "mistakes", "error"]]
    for r in rows:
        percent = f"{100.0 * r.score / r.out_of:.0f}" if r.out_of else "0"
        mistakes = " ".join(m.mistake.name for m in r.result.mistakes) if r.result else ""
        table.append([r.student, r.file, r.problem_id, r.kind, r.status, r.score, r.out_of, percent,
                      *(_cell(r.result, n) for n in items), mistakes, r.error])
    return table


def report_text(rows: list[GradeRow]) -> str:
    """The class report as CSV text: the bytes :func:`write_report` writes (lines end CRLF)."""
    buffer = io.StringIO(newline="")
    csv.writer(buffer).writerows(_report_table(rows))
    return buffer.getvalue()


def write_report(rows: list[GradeRow], path, *, overwrite: bool = True) -> list[str]:
    """Write :func:`report_text` to the regular file ``path``; returns the header."""
    write_output_file(path, report_text(rows), "report", overwrite=overwrite)
    return _report_table(rows)[0]
