"""The classroom with real websocket clients (app.bench.headless_client): follow, detach, token,
rounds, homework.

The pooling is checked against the students' reports recomputed independently
(numpy on the reported numbers); the class CSV against ``calib-lab homework
grade`` run on the same hand-ins; ``--class-dir`` by a second homework store on
the same folder (a killed ``calib-lab serve --class`` process:
tests/browser/test_classroom.py).
"""

from __future__ import annotations

import collections
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from app.classroom import Classroom
from app.views import lessons_tab
from app.classroom.experiment import COVERAGE_EXPECTED, Report, pool_reports, position
from app.classroom.homework import ClassHomework, class_seed, clean_name
from app.classroom.token import matches
from calib.errors import CalibError
from calib.homework import key_for
from scenes import load_scene
from waiting import holds

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


_wait = holds


@pytest.fixture
def school(tmp_path):
    """A class server and three headless browsers: the lecturer (token typed) and two students."""
    from app.bench.headless_client import HeadlessClient
    from app.server import LabServer
    from app.viser_private import control_id

    cls = Classroom(class_dir=tmp_path / "class")
    srv = LabServer(host="127.0.0.1", port=0, classroom=cls, compute_workers=0)
    clients = []
    try:
        clients += [HeadlessClient(srv.port) for _ in range(3)]
        assert _wait(lambda: len(srv.labs) == 3)
        labs = [srv.labs[k] for k in sorted(srv.labs)]
        for lab in labs:
            assert lab.session.wait_idle(60)
        send = lambda i, handle, value: clients[i].send_gui_update(  # noqa: E731
            control_id(handle), value)
        send(0, labs[0].student.token, cls.token)
        time.sleep(0.15)  # text boxes: the value arrives before the click
        send(0, labs[0].student.enter, True)
        assert _wait(lambda: labs[0].lecturer is not None)
        yield cls, srv, labs, send
    finally:
        for c in clients:
            c.close()
        srv.stop()


def test_lecturer_slider_moves_followers_and_detached_student_stays(school):
    cls, srv, (lec, a, b), send = school
    assert cls.roster.counts() == (2, 2)
    send(0, lec.controls.inputs["alpha"], 1111.0)
    assert _wait(lambda: all(s.controls.inputs["alpha"].value == 1111.0 for s in (a, b)))
    assert _wait(lambda: "1111" in a.derivation.html.content if hasattr(a.derivation, "html")
                 else True)
    send(2, b.student.detach, True)
    assert _wait(lambda: cls.roster.counts() == (2, 1))
    send(0, lec.controls.inputs["alpha"], 1234.0)
    assert _wait(lambda: a.controls.inputs["alpha"].value == 1234.0)
    assert cls.broadcast.wait_idle(30)
    b.session.wait_idle(30)
    # not moved
    assert b.controls.inputs["alpha"].value == 1111.0 and b.session.state.alpha == 1111.0
    send(2, b.student.attach, True)  # back to the lecturer: the lecturer's newest setting
    assert _wait(lambda: b.controls.inputs["alpha"].value == 1234.0)
    assert cls.roster.counts() == (2, 2)


def test_followers_share_one_scene_drawn_once_per_lecturer_result(school, monkeypatch):
    """Five followers: the class's scene is drawn once per broadcast round, no follower's own
    scene at all."""
    from app.bench.headless_client import HeadlessClient
    from app.views import scene3d

    cls, srv, (lec, a, b), send = school
    more = [HeadlessClient(srv.port) for _ in range(3)]
    try:
        assert _wait(lambda: len(srv.labs) == 6)
        followers = [lab for lab in srv.labs.values() if lab is not lec]
        for lab in followers:
            assert lab.session.wait_idle(60)
        assert cls.broadcast.wait_idle(30)
        drawn: collections.Counter = collections.Counter()
        real = scene3d.update

        def counting(h, result):
            drawn[id(h)] += 1
            real(h, result)

        monkeypatch.setattr(scene3d, "update", counting)
        rounds0, computed0 = cls.broadcast.rounds, lec.session.computed
        for alpha in (1101.0, 1202.0, 1303.0):
            send(0, lec.controls.inputs["alpha"], alpha)
            assert _wait(lambda: all(f.controls.inputs["alpha"].value == alpha for f in followers))
            assert cls.broadcast.wait_idle(30)
        rounds = cls.broadcast.rounds - rounds0
        assert 1 <= rounds <= lec.session.computed - computed0
        assert drawn[id(cls.scene)] == rounds  # once per round, for all five
        assert all(drawn[id(f.scene)] == 0 for f in followers)
        # The shared scene shows the lecturer's camera (its pyramid's apex is the camera's center).
        cam = lec.session.last_result.true_camera
        np.testing.assert_allclose(cls.scene.nodes["pyramid_true"].points[0, 0],
                                   cam.center_world_mm * scene3d.MM, atol=1e-5)
        # Each follower's gate is open and its own scene hidden; the lecturer sees its own.
        assert all(f.gate.visible and not f.scene.nodes["root"].visible for f in followers)
        assert not lec.gate.visible and lec.scene.nodes["root"].visible

        # explore: the own scene, drawn in its own lab, the gate shut
        send(2, b.student.detach, True)
        assert _wait(lambda: not b.gate.visible and b.scene.nodes["root"].visible)
        assert b.session.wait_idle(30) and drawn[id(b.scene)] >= 1 and "mesh" in b.scene.nodes
        send(2, b.student.attach, True)
        assert _wait(lambda: b.gate.visible and not b.scene.nodes["root"].visible)

        # Nobody follows: the class's scene is not drawn (no messages to every browser for no
        # one) ...
        for f in followers:
            f.detach()
        assert _wait(lambda: cls.roster.counts()[1] == 0) and cls.broadcast.wait_idle(30)
        drawn_before = drawn[id(cls.scene)]
        send(0, lec.controls.inputs["alpha"], 1404.0)
        assert _wait(lambda: lec.session.state.alpha == 1404.0) and lec.session.wait_idle(30)
        assert cls.broadcast.wait_idle(30) and drawn[id(cls.scene)] == drawn_before
        # ... and one who comes back gets it as the lecturer has it now.
        b.attach()
        assert _wait(lambda: b.controls.inputs["alpha"].value == 1404.0 and b.gate.visible)
        assert drawn[id(cls.scene)] == drawn_before + 1
        # what the lecturer's own scene shows (alpha moved them)
        for key in ("pyramid_true", "image_dots"):
            np.testing.assert_array_equal(cls.scene.nodes[key].points, lec.scene.nodes[key].points)
    finally:
        for c in more:
            c.close()


def test_a_follower_touching_a_control_explores_on_their_own(school):
    cls, srv, (lec, a, b), send = school
    send(1, a.controls.inputs["beta"], 1000.0)
    assert _wait(lambda: not a.following and a.session.state.beta == 1000.0)
    send(0, lec.controls.inputs["alpha"], 1300.0)
    assert _wait(lambda: b.controls.inputs["alpha"].value == 1300.0)
    assert a.session.state.alpha != 1300.0


def test_wrong_or_missing_token_gets_nothing_of_the_lecturers(school):
    cls, srv, (lec, a, b), send = school
    for text in ("", "x" * 5000, cls.token[:-1] + ("A" if cls.token[-1] != "A" else "B")):
        send(1, a.student.token, text)
        time.sleep(0.15)
        send(1, a.student.enter, True)
    time.sleep(0.5)
    a.session.wait_idle(30)
    assert a.lecturer is None and not cls.roster.is_lecturer(a.client_id)
    assert cls.token not in a.student.token.value
    cls.start_round(a)  # called directly, as a forged message could: refused
    cls.hand_out(a, "dlt")
    assert cls.round_no == 0 and cls.homework.kind is None
    assert not matches("", cls.token) and matches(cls.token, cls.token)


def test_class_experiment_pools_the_students_reports(school):
    cls, srv, (lec, a, b), send = school
    send(0, lec.controls.inputs["sigma_px"], 1.0)
    assert _wait(lambda: lec.session.state.sigma_px == 1.0)
    lec.session.wait_idle(30)
    send(0, lec.lecturer.start_round, True)
    assert _wait(lambda: len(cls.round_reports) == 2)
    reports = list(cls.round_reports.values())
    truth = lec.session.last_result.true_camera.parameters()
    assert reports[0].estimate["alpha"] != reports[1].estimate["alpha"]  # each its own noise
    assert _wait(lambda: 'data-n="2"' in lec.lecturer.pooled.content)
    for name in ("alpha", "u0"):
        x = np.array([r.estimate[name] for r in reports])
        s = np.array([r.sigma[name] for r in reports])
        covered = int(np.sum(np.abs(x - truth[name]) <= s))
        assert (f'data-param="{name}" data-n="2" data-covered="{covered}"'
                in lec.lecturer.pooled.content)
        assert f'data-mean="{np.mean(x):.12g}"' in lec.lecturer.pooled.content
    assert _wait(lambda: "where you are" in a.student.position.content)


def test_pooling_matches_an_independent_count():
    rng = np.random.default_rng(4)
    truth = {"alpha": 970.0}
    reports = [Report(str(i), {"alpha": 970.0 + rng.normal(0, 2.0)}, {"alpha": 2.0})
               for i in range(500)]
    p = pool_reports(reports, truth, ("alpha",))["alpha"]
    x = np.array([r.estimate["alpha"] for r in reports])
    assert p.n == 500 and p.counts.sum() == 500
    assert p.mean == pytest.approx(x.mean()) and p.sd == pytest.approx(x.std(ddof=1))
    assert p.coverage == pytest.approx(np.mean(np.abs(x - 970.0) <= 2.0))
    assert abs(p.coverage - COVERAGE_EXPECTED) < 0.07  # Gaussian with the right sigma: about 68 %
    assert np.array_equal(p.counts, np.histogram(np.clip(x, p.edges[0], p.edges[-1]), p.edges)[0])
    assert position(p, 970.0) == pytest.approx(np.mean(x < 970.0))
    biased = pool_reports([Report("b", {"alpha": 980.0}, {"alpha": 2.0})], truth,
                          ("alpha",))["alpha"]
    assert biased.coverage == 0.0 and math.isnan(biased.sd)


def test_hostile_name_is_text_and_bounded():
    assert clean_name("  Ada   Lovelace ") == "Ada Lovelace"
    for bad in ("", "x" * 41, "=HYPERLINK(1)", "a\x00b"):
        with pytest.raises(CalibError):
            clean_name(bad)
    from app.classroom.lecturer_panel import homework_html
    from calib.homework.grade import GradeRow

    html = homework_html([GradeRow("<img src=x onerror=alert(1)>", "f", "p<b>", "dlt", None,
                                   "<script>")])
    assert ("<img" not in html and "&lt;img src=x onerror=alert(1)&gt;" in html
            and "<script>" not in html)
    assert class_seed(b"k", 1, "s-1") == class_seed(b"k", 1, "s-1") != class_seed(b"k", 2, "s-1")
    assert class_seed(b"k", 1, "s-1") != class_seed(b"j", 1, "s-1")  # the secret makes the seed


def _answers(problem, wrong=False):
    key = key_for(problem)
    values = {k: np.asarray(key.values[k], dtype=float) for k in key.values}
    if wrong:
        values["alpha"] = values["alpha"] * 2
        values.pop("tz", None)
    return values


def test_homework_csv_equals_homework_grade_and_survives_a_restart(tmp_path):
    folder = tmp_path / "class"
    hw = ClassHomework(load_scene, folder)
    hw.hand_out("decompose-m34")
    names = ["Ada", "<img src=x onerror=alert(1)>", "Émile Borel"]
    claims, codes = {}, {}
    for i, name in enumerate(names):
        claims[name], codes[name] = hw.claim(name)
        p = hw.problem_for(claims[name])
        hw.submit(claims[name], p, _answers(p, wrong=i == 1))
        if i == 0:
            hw.submit(claims[name], p, _answers(p, wrong=True))  # twice: the latest counts
    out = tmp_path / "grade.csv"
    run = subprocess.run([sys.executable, "-m", "app.cli.main", "homework", "grade",
                          str(folder / "problems"), str(folder / "submissions"), "--out",
                          str(out)], capture_output=True, text=True)
    assert run.returncode in (0, 1), run.stderr
    assert hw.report_csv().encode("utf-8") == out.read_bytes()  # byte for byte: CRLF in both
    # every hand-in, as it arrived
    assert len((folder / "submissions.jsonl").read_text().splitlines()) == 4
    again = ClassHomework(load_scene, folder)  # a restarted server on the same folder
    assert again.kind == "decompose-m34" and again.round == 1
    assert again.report_csv() == hw.report_csv()
    with pytest.raises(CalibError, match="taken"):
        again.claim("ada")  # the names are kept too: without its code, nobody else is Ada
    ada, new = again.claim("ADA", codes["Ada"])
    assert new is None and ada.student_id == claims["Ada"].student_id
    before = hw.problem_for(claims["Ada"]).given["m1"]
    assert np.array_equal(again.problem_for(ada).given["m1"], before)


def test_followers_lessons_tab_follows_the_lecturers_lesson_and_step(school):
    """The lecturer opens a lesson and steps on: every follower's Lessons tab stands there too; a
    detached one stays."""
    cls, srv, (lec, a, b), send = school
    send(2, b.student.detach, True)
    assert _wait(lambda: cls.roster.counts() == (2, 1))
    name = lec.lessons.player.names()[0]
    send(0, lec.lessons.choose, name)
    assert _wait(lambda: lec.lessons.choose.value == name)
    send(0, lec.lessons.open_button, True)
    assert _wait(lambda: lec.lessons.player.where() == (name, 0))
    assert _wait(lambda: a.lessons.player.where() == (name, 0))
    send(0, lec.lessons.steps, lessons_tab.NEXT)
    assert _wait(lambda: lec.lessons.player.where() == (name, 1))
    assert _wait(lambda: a.lessons.player.where() == (name, 1) and a.lessons.steps.visible)
    assert _wait(lambda: a.lessons.last == lessons_tab.step_html(a.lessons.player,
                                                                 a.lessons.result))
    assert cls.broadcast.wait_idle(30)
    assert b.lessons.player.where() == (None, 0)  # exploring on their own: not moved
    send(0, lec.lessons.leave_button, True)
    assert _wait(lambda: a.lessons.player.where() == (None, 0))
