"""``calib-lab homework``: new, key, check, grade, as a user runs them.

The first test is the README's walk-through: generate a problem, answer it
with a short numpy script that follows the lecture's eqs. (14)-(16) and
knows nothing of calib/, and get "all correct".
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from app.cli.main import main
from calib.homework import items_of, key_for, new_problem
from scenes import load_scene

# The README's example, verbatim: a student's answer with numpy only.
STUDENT_SCRIPT = '''\
# solve_m34.py: answer a decompose-m34 problem by the lecture's eqs. (14)-(16), numpy only
import json, sys
import numpy as np
p = json.load(open(sys.argv[1]))
m1, m2, m3 = (np.array(p[k]) for k in ("m1", "m2", "m3"))
m34 = 1 / np.linalg.norm(m3)                        # eq. (14): |r3| = 1, and t_z = m34 > 0
alpha = m34**2 * np.linalg.norm(np.cross(m1, m3))   # eq. (15)
beta = m34**2 * np.linalg.norm(np.cross(m2, m3))
u0, v0 = m34**2 * m1 @ m3, m34**2 * m2 @ m3
r1, r2, r3 = m34 / alpha * (m1 - u0 * m3), m34 / beta * (m2 - v0 * m3), m34 * m3   # eqs. (15), (16)
tx, ty = m34 / alpha * (p["m14"] - u0), m34 / beta * (p["m24"] - v0)             # eq. (16)
a = dict(m34=m34, alpha=alpha, beta=beta, u0=u0, v0=v0, tx=tx, ty=ty, tz=m34)
json.dump({**{k: float(v) for k, v in a.items()}, "r1": r1.tolist(), "r2": r2.tolist(),
           "r3": r3.tolist()},
          open(sys.argv[2], "w"))
'''


def _run(capsys, *argv) -> tuple[int, str, str]:
    rc = main(["homework", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("seed", [7, 123])
def test_a_new_user_answers_by_hand_with_numpy_and_gets_all_correct(tmp_path, capsys, seed):
    problem = tmp_path / "p.json"
    assert _run(capsys, "new", "--kind", "decompose-m34", "--seed", seed, "--out", problem)[0] == 0
    script = tmp_path / "solve_m34.py"
    script.write_text(STUDENT_SCRIPT)
    answers = tmp_path / "answers.json"
    subprocess.run([sys.executable, str(script), str(problem), str(answers)], check=True,
                   cwd=tmp_path)
    rc, out, err = _run(capsys, "check", problem, answers)
    assert rc == 0, out
    assert "All correct: 11/11." in out and "WRONG" not in out and err == ""


def test_new_prints_the_problem_and_differs_by_seed(capsys):
    rc, out7, _ = _run(capsys, "new", "--kind", "decompose-m34", "--seed", "7")
    _, out8, _ = _run(capsys, "new", "--kind", "decompose-m34", "--seed", "8")
    data = json.loads(out7)
    assert rc == 0 and data["id"] == "decompose-m34-7" and out7 != out8
    assert {"m1", "m2", "m3", "m14", "m24", "kind", "seed", "statement", "version"} <= set(data)


def test_new_writes_a_class_set_for_a_range_of_seeds(tmp_path, capsys):
    rc, out, _ = _run(capsys, "new", "--kind", "dlt", "--seed", "1-5", "--out", tmp_path / "class")
    assert (rc == 0 and sorted(p.name for p in (tmp_path / "class").iterdir())
            == [f"dlt-{i}.json" for i in range(1, 6)])


@pytest.mark.parametrize("kind", ["decompose-m34", "decompose-homogeneous", "dlt"])
def test_key_prints_every_step_and_its_json_is_a_valid_answer(tmp_path, capsys, kind):
    problem = tmp_path / "p.json"
    problem.write_text(new_problem(kind, 3, load_scene).to_json())
    rc, text, _ = _run(capsys, "key", problem)
    key = key_for(new_problem(kind, 3, load_scene))
    assert rc == 0
    for step in key.steps:
        assert step.title in text
    assert all(f"  {it.name} = " in text for it in items_of(kind))
    rc, js, _ = _run(capsys, "key", problem, "--json")
    (tmp_path / "k.json").write_text(js)
    assert [s["title"] for s in json.loads(js)["steps"]] == [s.title for s in key.steps]
    assert _run(capsys, "check", problem, tmp_path / "k.json")[0] == 0


def test_check_names_the_wrong_items_and_the_mistake_and_exits_1(tmp_path, capsys):
    problem = tmp_path / "p.json"
    problem.write_text(new_problem("decompose-homogeneous", 2, load_scene).to_json())
    answers = key_for(new_problem("decompose-homogeneous", 2, load_scene)).answers_dict()
    answers["theta"] = float(np.degrees(answers["theta"]))
    (tmp_path / "a.json").write_text(json.dumps(answers))
    rc, out, _ = _run(capsys, "check", problem, tmp_path / "a.json")
    assert rc == 1
    assert ("WRONG theta" in out and "theta_in_degrees" in out
            and "Score 10/11; wrong: theta." in out)
    assert "tolerance: relative 0.0001" in out
    rc, js, _ = _run(capsys, "check", problem, tmp_path / "a.json", "--json")
    result = json.loads(js)
    assert (rc == 1 and result["wrong"] == ["theta"]
            and result["mistakes"][0]["name"] == "theta_in_degrees")
    assert result["items"][4]["tolerance"] == pytest.approx(1e-4 * result["items"][4]["expected"])


def test_check_reads_csv_answers(tmp_path, capsys):
    problem = tmp_path / "p.json"
    problem.write_text(new_problem("dlt", 4, load_scene).to_json())
    key = key_for(new_problem("dlt", 4, load_scene)).answers_dict()
    lines = [f"{k}," + ",".join(f"{float(x)!r}" for x in np.ravel(v)) for k, v in key.items()]
    (tmp_path / "a.csv").write_text("key,value\n" + "\n".join(lines) + "\n")
    assert _run(capsys, "check", problem, tmp_path / "a.csv")[0] == 0


BAD_ANSWERS = {
    "missing.json": ('{"m34": 1.0}', "missing alpha, beta"),
    "shape.json": ('{"m34": 1, "alpha": 1, "beta": 1, "u0": 1, "v0": 1, "r1": [1, 2, 3, 4], '
                   '"r2": [0, 1, 0], "r3": [0, 0, 1], "tx": 1, "ty": 1, "tz": 1}',
                   "'r1' must be 3 numbers, got 4 values"),
    "text.json": ('{"m34": 1, "alpha": "about a thousand", "beta": 1, "u0": 1, "v0": 1, '
                  '"r1": [1, 0, 0], "r2": [0, 1, 0], "r3": [0, 0, 1], "tx": 1, "ty": 1, "tz": 1}',
                  "'alpha' must be a number, got the text"),
    "empty.json": ("", "the file is empty"),
    "notjson.json": ("m34 = 1639\n{", "not valid JSON"),
    "bad.csv": ("m34,1639\nalpha 1665\n", "bad.csv line 2: expected 'key,value"),
    "badnumber.csv": ("m34,1639\nr1,0.1,zero,0.3\n",
                      "bad.csv line 2: 'r1' component 2 must be a number"),
}


@pytest.mark.parametrize("name", list(BAD_ANSWERS))
def test_malformed_answer_files_exit_2_with_one_clear_line(tmp_path, capsys, name):
    problem = tmp_path / "p.json"
    problem.write_text(new_problem("decompose-m34", 0, load_scene).to_json())
    text, message = BAD_ANSWERS[name]
    path = tmp_path / ("bad.csv" if name == "badnumber.csv" else name)
    path.write_text(text)
    rc, out, err = _run(capsys, "check", problem, path)
    assert rc == 2 and out == ""
    assert (err.startswith("error: ") and err.count("\n") == 1 and message in err
            and "Traceback" not in err)


@pytest.mark.parametrize("text,message", [
    ("", "the file is empty"),
    ("{", "not valid JSON"),
    ('{"kind": "decompose-m34", "m1": [1, 2, 3]}', "missing m2, m3, m14, m24"),
    ('{"kind": "decompose-m34", "m1": [1, 2], "m2": [1, 2, 3], "m3": [1, 2, 3], '
     '"m14": 1, "m24": 1}',
     "'m1' must be an array of shape 3"),
    ('{"kind": "essay"}', "'kind' must be one of"),
    ('{"kind": "decompose-m34", "m1": [1, 2, 3], "m2": [1, 2, 3], "m3": [0, 0, 0], '
     '"m14": 1, "m24": 1}',
     "the given numbers describe no camera"),
    ('{"kind": "dlt", '
     '"points_world_mm": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0], [1, 2, 0]], '
     '"pixels_px": [[1, 1], [2, 1], [1, 2], [2, 2], [3, 2], [2, 3]], "image_size_px": [768, 576]}',
     "the rig is planar"),
])
def test_malformed_problem_files_exit_2_with_one_clear_line(tmp_path, capsys, text, message):
    problem = tmp_path / "p.json"
    problem.write_text(text)
    rc, out, err = _run(capsys, "key", problem)
    assert (rc == 2 and out == "" and err.startswith("error: ") and err.count("\n") == 1
            and message in err)


def test_missing_files_and_folders_exit_2(tmp_path, capsys):
    assert (_run(capsys, "check", tmp_path / "nope.json", tmp_path / "a.json")[2]
            == f"error: {tmp_path / 'nope.json'}: no such file\n")
    rc, _, err = _run(capsys, "grade", tmp_path / "none", tmp_path, "--out", tmp_path / "r.csv")
    assert rc == 2 and "not a folder of problem files" in err
    rc, _, err = _run(capsys, "new", "--kind", "dlt", "--seed", "x")
    assert rc == 2 and "--seed must be a whole number" in err


def test_grade_a_mixed_class(tmp_path, capsys):
    problems, subs = tmp_path / "problems", tmp_path / "submissions"
    assert _run(capsys, "new", "--kind", "decompose-m34", "--seed", "1-3", "--out",
                problems)[0] == 0
    keys = {s: key_for(new_problem("decompose-m34", s, load_scene)).answers_dict()
            for s in (1, 2, 3)}
    subs.mkdir()
    # good, by file name
    (subs / "ada__decompose-m34-1.json").write_text(json.dumps(keys[1]))
    # wrong (m34 with the wrong sign), as CSV naming its problem inside
    flipped = {k: (np.negative(v).tolist() if k in ("m34", "r1", "r2", "r3", "tx", "ty", "tz")
                   else v)
               for k, v in keys[2].items()}
    (subs / "bob.csv").write_text("problem,decompose-m34-2\n" + "\n".join(
        f"{k}," + ",".join(repr(float(x)) for x in np.ravel(v)) for k, v in flipped.items()) + "\n")
    # good, naming its seed and the student inside
    (subs / "whatever.json").write_text(json.dumps({**keys[3], "seed": 3, "student": "cy"}))
    # malformed: not JSON; missing keys; an unknown problem; no problem named at all
    (subs / "dan__decompose-m34-1.json").write_text("{ not json")
    (subs / "eve__decompose-m34-2.json").write_text(json.dumps({"m34": keys[2]["m34"]}))
    (subs / "fay__decompose-m34-99.json").write_text(json.dumps(keys[1]))
    (subs / "gus.json").write_text(json.dumps(keys[1]))
    report = tmp_path / "report.csv"
    rc, out, _ = _run(capsys, "grade", problems, subs, "--out", report)
    assert rc == 0 and "graded 4 of 7 submissions (3 unreadable)" in out
    rows = {r["student"]: r for r in csv.DictReader(report.open())}
    assert list(rows) == ["ada", "bob", "cy", "dan", "eve", "fay", "gus"]
    assert (rows["ada"]["status"] == "all correct" and rows["ada"]["score"] == "11"
            and rows["ada"]["percent"] == "100")
    assert (rows["bob"]["status"] == "wrong" and rows["bob"]["score"] == "4"
            and rows["bob"]["out_of"] == "11")
    assert (rows["bob"]["r1"] == "wrong: m34_sign" and rows["bob"]["alpha"] == "correct"
            and rows["bob"]["mistakes"] == "m34_sign")
    assert rows["cy"]["status"] == "all correct" and rows["cy"]["problem"] == "decompose-m34-3"
    assert rows["dan"]["status"] == "error" and "not valid JSON" in rows["dan"]["error"]
    # A partial hand-in: scored item by item, the unanswered named (as the page's check scores it).
    assert rows["eve"]["status"] == "wrong" and rows["eve"]["score"] == "1"
    assert rows["eve"]["m34"] == "correct"
    assert rows["eve"]["alpha"] == "missing" and rows["eve"]["error"] == ""
    assert "decompose-m34-99" in rows["fay"]["error"] and "names no problem" in rows["gus"]["error"]
    assert all(r["error"] == "" for r in rows.values() if r["status"] != "error")
