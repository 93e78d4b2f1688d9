"""Homework input bounded: hostile numbers, nesting and seeds get one line and exit 2; grade goes
on.

Issue 14's cases: a 400-digit integer (OverflowError before), 5000 digits
(ValueError), 100k-deep nesting (RecursionError), ``"seed": NaN`` (ValueError),
a dlt image size of -5 x -5, a seed range of 1e11 seeds; and ``grade`` on a
folder holding each of them, a dangling link and a subfolder: a row for every
entry, the good submission graded.
"""

from __future__ import annotations

import csv
import json
import time

import pytest

from app.cli.main import main

HOSTILE = {
    "digits400": '{"problem": "dlt-3", "m34": ' + "9" * 400 + "}",
    "digits5000": '{"problem": "dlt-3", "m34": ' + "9" * 5000 + "}",
    "deep": "[" * 100_000 + "]" * 100_000,
    "nan_seed": '{"seed": NaN, "kind": "dlt"}',
    "inf_seed": '{"seed": Infinity, "kind": "dlt"}',
    "huge_float": '{"problem": "dlt-3", "m34": 1e308}',
}


@pytest.fixture
def problem(tmp_path):
    path = tmp_path / "dlt-3.json"
    assert main(["homework", "new", "--kind", "dlt", "--seed", "3", "--out", str(path)]) == 0
    return path


def _one_error_line(capsys, code: int) -> str:
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_a_hostile_answer_file_is_one_line_and_exit_2(problem, tmp_path, capsys, name):
    answers = tmp_path / f"{name}.json"
    answers.write_text(HOSTILE[name])
    capsys.readouterr()
    line = _one_error_line(capsys, main(["homework", "check", str(problem), str(answers)]))
    assert str(answers) in line


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_a_hostile_problem_file_is_one_line_and_exit_2(tmp_path, capsys, name):
    path = tmp_path / f"{name}.json"
    path.write_text(HOSTILE[name].replace('"problem": "dlt-3"', '"kind": "decompose-m34"'))
    _one_error_line(capsys, main(["homework", "key", str(path)]))


def test_a_csv_answer_beyond_a_sane_magnitude_or_in_pythons_syntax_is_refused(problem, tmp_path,
                                                                              capsys):
    for text in ("u0," + "9" * 400, "u0,1_0", "u0,1e300"):
        answers = tmp_path / "a.csv"
        answers.write_text(f"problem,dlt-3\n{text}\n")
        capsys.readouterr()
        line = _one_error_line(capsys, main(["homework", "check", str(problem), str(answers)]))
        assert "u0" in line


def test_a_dlt_problem_with_a_negative_image_size_is_refused(problem, tmp_path, capsys):
    data = json.loads(problem.read_text())
    data["image_size_px"] = [-5, -5]
    bad = tmp_path / "neg.json"
    bad.write_text(json.dumps(data))
    capsys.readouterr()
    assert "image_size_px" in _one_error_line(capsys, main(["homework", "key", str(bad)]))


def test_a_seed_range_too_large_is_refused_before_it_is_built(tmp_path, capsys):
    start = time.process_time()
    code = main(["homework", "new", "--kind", "dlt", "--seed", "1-100000000000", "--out",
                 str(tmp_path / "x")])
    assert "a range of 1 to" in _one_error_line(capsys, code)
    # a list of 1e11 seeds would never finish (not a timing figure)
    assert time.process_time() - start < 5.0
    assert not (tmp_path / "x").exists()


def test_grade_gives_every_entry_a_row_and_writes_its_report(problem, tmp_path, capsys):
    problems = tmp_path / "problems"
    problems.mkdir()
    (problems / problem.name).write_text(problem.read_text())
    subs = tmp_path / "subs"
    subs.mkdir()
    for name, text in HOSTILE.items():
        (subs / f"{name}__dlt-3.json").write_text(text)
    capsys.readouterr()
    assert main(["homework", "key", "--json", str(problem)]) == 0
    (subs / "good__dlt-3.json").write_text(capsys.readouterr().out)
    (subs / "folder").mkdir()
    (subs / "dangling.json").symlink_to(tmp_path / "nowhere.json")
    report = tmp_path / "report.csv"
    assert main(["homework", "grade", str(problems), str(subs), "--out", str(report)]) == 0
    rows = {r["file"]: r for r in csv.DictReader(report.open())}
    assert set(rows) == {*(f"{n}__dlt-3.json" for n in HOSTILE), "good__dlt-3.json", "folder",
                         "dangling.json"}
    assert rows["good__dlt-3.json"]["status"] == "all correct"
    for name in HOSTILE:
        assert (rows[f"{name}__dlt-3.json"]["status"] == "error"
                and rows[f"{name}__dlt-3.json"]["error"])
    assert rows["folder"]["status"] == "skipped" and "folder" in rows["folder"]["error"]
    assert rows["dangling.json"]["status"] == "skipped" and "link" in rows["dangling.json"]["error"]
