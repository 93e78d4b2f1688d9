"""A class to grade (issue 25), by websocket clients: identity, the key's secret, grading, the lead.

Each test reproduces one way a class's grades or lead went wrong and shows it
refused: the seed shown on a page drew the class problem (and its key) in the
ordinary Homework tab; any page handed in under any name; a second lecturer
page took the lead silently; the page and the table scored a partial hand-in
differently; a name starting with "." vanished on a restart; a follower's
Next in Lessons moved it away while it said it followed; a round pooled pages
that had left. The truths are independent of the code under test: the key
(:func:`calib.homework.key_for`) for scores, ``calib-lab homework grade`` run
as a separate process for the CSV, the lesson's own step setting for Next.
"""

from __future__ import annotations

import csv
import io
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from app.classroom import Classroom
from app.classroom.homework import ClassHomework
from app.views import lessons_tab
from app.views.homework_tab import problem_for
from calib.errors import CalibError
from calib.homework import key_for
from calib.homework.render import format_value
from scenes import load_scene
from waiting import holds

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


_wait = holds


class School:
    """A class server (computing in-process) and headless pages; ``send(i, handle, value)``."""

    def __init__(self, folder, n: int, lesson: str | None = None):
        from app.bench.headless_client import HeadlessClient
        from app.server import LabServer

        self.cls = Classroom(class_dir=folder)
        self.srv = LabServer(
            host="127.0.0.1", port=0, classroom=self.cls, compute_workers=0, lesson=lesson
        )
        self.clients = []
        self.labs = []
        for _ in range(n):
            self.join(HeadlessClient)

    def join(self, client_type=None):
        from app.bench.headless_client import HeadlessClient

        before = set(self.srv.labs)
        self.clients.append((client_type or HeadlessClient)(self.srv.port))
        assert _wait(lambda: len(set(self.srv.labs) - before) == 1)
        lab = self.srv.labs[(set(self.srv.labs) - before).pop()]
        assert lab.session.wait_idle(60)
        self.labs.append(lab)
        return lab

    def send(self, i: int, handle, value) -> None:
        from app.viser_private import control_id

        self.clients[i].send_gui_update(control_id(handle), value)

    def text_then_click(self, i: int, boxes: list, button) -> None:
        for handle, value in boxes:
            self.send(i, handle, value)
        time.sleep(0.15)  # text boxes: the values arrive before the click (viser's send throttle)
        self.send(i, button, True)

    def lead(self, i: int) -> None:
        lab = self.labs[i]
        self.text_then_click(i, [(lab.student.token, self.cls.token)], lab.student.enter)
        assert _wait(lambda: self.cls.lecturer_id == lab.client_id and lab.lecturer is not None)

    def leave(self, i: int) -> None:
        lab = self.labs[i]
        self.clients[i].close()
        assert _wait(lambda: lab.client_id not in self.srv.labs)

    def close(self) -> None:
        for c in self.clients:
            c.close()
        self.srv.stop()


@pytest.fixture
def school(tmp_path):
    made = []

    def make(n: int, lesson: str | None = None) -> School:
        s = School(tmp_path / "class", n, lesson)
        made.append(s)
        return s

    try:
        yield make
    finally:
        for s in made:
            s.close()


def _get_problem(s: School, i: int, name: str, code: str = "") -> None:
    tab = s.labs[i].student.homework
    tab.feedback.content = ""  # what the page says next is this claim's answer
    s.text_then_click(i, [(tab.name, name), (tab.code, code)], tab.get_button)
    assert _wait(lambda: tab.feedback.content != "")


def _handed_out(s: School, kind: str = "decompose-m34") -> None:
    lec = s.labs[0]
    s.send(0, lec.lecturer.kind, kind)
    time.sleep(0.15)
    s.send(0, lec.lecturer.hand_out, True)
    assert _wait(lambda: s.cls.homework.kind == kind)


def _key_lines(problem, skip=()) -> str:
    """The answers as the worked key prints them (``m34 = 937.39``, ``r1 = [...]``), some not."""
    key = key_for(problem)
    return "\n".join(
        f"{name} = {format_value(value, 12)}".replace("\n", " ")
        for name, value in key.values.items()
        if name not in skip
    )


def _hand_in_paste(s: School, i: int, text: str) -> None:
    tab = s.labs[i].student.homework
    tab.feedback.content = ""
    s.text_then_click(i, [(tab.paste, text)], tab.check_button)
    assert _wait(lambda: tab.feedback.content != "")
    assert s.labs[i].session.wait_idle(60)


def _row(s: School, name: str):
    return next(r for r in s.cls.homework.rows() if r.student == name)


def _a_student_with_a_problem(school, name: str):
    """A lecturer (page 0) who handed out decompose-m34, a student (page 1) who claimed ``name``."""
    s = school(2)
    s.lead(0)
    _handed_out(s)
    _get_problem(s, 1, name)
    student = s.labs[1]
    assert _wait(lambda: student.problem is not None)
    return s, student, student.student.homework


def test_the_class_problems_seed_and_key_stay_secret_until_the_homework_is_closed(school):
    s, student, tab = _a_student_with_a_problem(school, "Ada")
    problem = student.problem
    shown = tab.problem_html.content + "".join(str(h.value) for h in (tab.problem_json, tab.seed))
    assert (
        str(problem.seed) not in shown and str(problem.seed) not in problem.id
    )  # the seed is not in the page
    # The trick: every number the heading shows, as a seed in the ordinary Homework tab.
    key = key_for(problem)
    homework = student.homework  # the ordinary Homework tab of the same page
    for number in re.findall(r"\d+", problem.id):
        drawn = problem_for(problem.kind, int(number)) if int(number) <= 10**6 else None
        assert drawn is None or not np.allclose(key_for(drawn).values["m34"], key.values["m34"])
    # Even knowing the seed (the server's secret), the tab refuses it: outside the tab's range.
    s.send(1, homework.kind, problem.kind)
    s.send(1, homework.seed, problem.seed)
    time.sleep(0.15)
    s.send(1, homework.new_button, True)
    assert _wait(lambda: "seed:" in homework.feedback.content)
    assert homework.problem.seed != problem.seed
    # The class tab's hidden key button, clicked by a script: refused while the homework is open.
    s.send(1, tab.key_button, True)
    assert _wait(lambda: "closes the homework" in tab.feedback.content)
    assert tab.key_html.content == ""
    # A student cannot close it; the lecturer can, and then the key is the class problem's.
    s.cls.close_homework(student)
    assert s.cls.homework.key_allowed() is False
    s.send(0, s.labs[0].lecturer.close_homework, True)
    assert _wait(lambda: s.cls.homework.key_allowed() and tab.key_button.visible)
    s.send(1, tab.key_button, True)
    assert _wait(lambda: "homework-key" in tab.key_html.content)
    assert format_value(key.values["m34"]) in tab.key_html.content
    _hand_in_paste(s, 1, _key_lines(problem))
    assert (
        "closed" in tab.feedback.content and not s.cls.homework.rows()
    )  # no hand-ins after closing


def test_a_name_is_claimed_once_and_nobody_else_can_hand_in_under_it(school):
    s = school(4)
    s.lead(0)
    _handed_out(s)
    anna, other, thief = s.labs[1], s.labs[2], s.labs[3]
    _get_problem(s, 1, "Anna")
    assert _wait(lambda: anna.problem is not None)
    code = re.search(r'data-calib="class-code">([^<]+)<', anna.student.homework.who.content).group(
        1
    )
    _hand_in_paste(s, 1, _key_lines(anna.problem))
    assert _wait(lambda: len(s.cls.homework.rows()) == 1) and _row(s, "Anna").score == 11
    # A second "Anna", in any case or width: refused, no problem, nothing handed in.
    for typed in ("Anna", "anna", "ＡＮＮＡ", " ANNA "):
        _get_problem(s, 2, typed)
        assert "taken" in other.student.homework.feedback.content and other.identity is None
    _get_problem(s, 2, "Anna", "AAAA-AAAA")  # a guessed code
    assert "not the code" in other.student.homework.feedback.content and other.identity is None
    other.student.homework.check()
    assert _wait(lambda: "get your problem first" in other.student.homework.feedback.content)
    # A page with its own name cannot hand in on Anna's problem (a forged call): Anna's row stands.
    _get_problem(s, 3, "Mallory")
    assert _wait(lambda: thief.problem is not None)
    with pytest.raises(CalibError, match="not yours"):
        s.cls.submit(thief, thief.identity, anna.problem, {"m34": 1.0})
    assert _row(s, "Anna").score == 11 and _row(s, "Anna").result.n_items == 11
    # Anna reloads (a new page): her name and code resume her claim and her problem.
    s.leave(1)
    again = s.join()
    _get_problem(s, 4, "anna", code.lower())
    assert _wait(lambda: again.problem is not None) and again.problem.id == anna.problem.id
    assert again.identity.student_id == anna.identity.student_id
    files = sorted(p.name for p in s.cls.homework.submissions_dir.iterdir())
    assert files and all(f.startswith(f"{anna.identity.student_id}__") for f in files)


def test_the_page_the_table_the_csv_and_homework_grade_agree_on_a_partial_hand_in(school, tmp_path):
    s, student, tab = _a_student_with_a_problem(school, "Émile")
    # A box that does not parse: nothing handed in, and the page says why.
    _hand_in_paste(s, 1, _key_lines(student.problem, skip=("alpha",)) + "\nalpha = nan")
    assert "not-handed-in" in tab.feedback.content and "finite" in tab.feedback.content
    assert s.cls.homework.rows() == []
    # The key's own format, alpha left out: 10 of 11, alpha named as not answered, everywhere.
    for box in tab.boxes.values():
        s.send(1, box, "")
    _hand_in_paste(s, 1, _key_lines(student.problem, skip=("alpha",)))
    assert _wait(lambda: len(s.cls.homework.rows()) == 1)
    assert (
        'data-correct="10"' in tab.feedback.content
        and "Not answered yet: alpha" in tab.feedback.content
    )
    row = _row(s, "Émile")
    assert (row.score, row.out_of, row.result.unanswered) == (10, 11, ["alpha"])
    assert _wait(lambda: "10/11" in s.labs[0].lecturer.table.content)
    assert "not answered: alpha" in s.labs[0].lecturer.table.content
    page_csv = s.cls.homework.report_csv()
    cells = next(csv.DictReader(io.StringIO(page_csv)))
    got = (cells["score"], cells["out_of"], cells["alpha"], cells["error"])
    assert got == ("10", "11", "missing", "")
    out = tmp_path / "grade.csv"
    folder = s.cls.homework.directory
    grade = [sys.executable, "-m", "app.cli.main", "homework", "grade",
             str(folder / "problems"), str(folder / "submissions")]
    run = subprocess.run([*grade, "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert out.read_bytes() == page_csv.encode("utf-8")  # the same bytes, line endings included
    assert re.search(r"Émile\s+\S+\s+wrong\s+10/11\s+not answered: alpha", run.stdout)
    # The README's form, without --out: the same CSV on standard output.
    bare = subprocess.run(grade, capture_output=True)
    assert bare.returncode == 0 and bare.stdout == page_csv.encode("utf-8")


def test_names_that_start_with_a_dot_survive_a_restart(tmp_path):
    folder = tmp_path / "class"
    hw = ClassHomework(load_scene, folder)
    hw.hand_out("decompose-m34")
    names = [".hidden", "../../etc/passwd", "Ada"]
    for name in names:
        claim, _ = hw.claim(name)
        problem = hw.problem_for(claim)
        key = key_for(problem)
        hw.submit(claim, problem, {k: np.asarray(v, float) for k, v in key.values.items()})
    assert all(
        not p.name.startswith(".") and "/" not in p.name and "passwd" not in p.name
        for p in (folder / "submissions").iterdir()
    )
    again = ClassHomework(load_scene, folder)  # a restarted server on the same folder
    assert sorted(r.student for r in again.rows()) == sorted(names)
    assert all(r.score == 11 for r in again.rows())
    assert again.report_csv() == hw.report_csv()


def test_a_second_lecturer_page_is_announced_to_both_and_the_first_can_take_it_back(school):
    s = school(3)
    s.lead(0)
    first, second = s.labs[0], s.labs[1]
    assert 'data-handed-over="false"' in first.student.follow.content
    s.lead(1)
    assert _wait(lambda: "Another page took the lead" in first.student.follow.content)
    assert first.student.take_back.visible and not s.cls.roster.is_lecturer(first.client_id)
    assert "You take the lead from another page" in second.student.follow.content
    # The first page's buttons no longer lead, and it is told why.
    s.send(0, first.lecturer.hand_out, True)
    assert _wait(lambda: "Take back the" in first.lecturer.homework_status.content)
    assert s.cls.homework.kind is None
    # A student's forged "take back" is refused: it never typed the token.
    s.send(2, s.labs[2].student.take_back, True)
    time.sleep(0.3)
    assert s.cls.lecturer_id == second.client_id
    s.send(0, first.student.take_back, True)
    assert _wait(lambda: s.cls.lecturer_id == first.client_id)
    assert _wait(lambda: "Another page took the lead" in second.student.follow.content)
    assert second.student.take_back.visible and not first.student.take_back.visible
    assert "You take the lead from another page" in first.student.follow.content


def test_a_followers_next_in_lessons_detaches_it(school):
    s = school(2)
    s.lead(0)
    lec, follower = s.labs
    name = lec.lessons.player.names()[0]
    s.send(0, lec.lessons.choose, name)
    assert _wait(lambda: lec.lessons.choose.value == name)
    s.send(0, lec.lessons.open_button, True)
    assert _wait(lambda: follower.lessons.player.where() == (name, 0))
    assert s.cls.broadcast.wait_idle(30) and follower.following
    s.send(1, follower.lessons.steps, lessons_tab.NEXT)
    assert _wait(lambda: follower.lessons.player.where() == (name, 1) and not follower.following)
    assert follower.session.wait_idle(60)
    assert lec.lessons.player.where() == (name, 0)  # the lecturer stays
    assert (
        s.cls.roster.counts() == (1, 0)
        and 'data-following="false"' in follower.student.follow.content
    )
    # Its own lab now stands on step 2's setting, and its controls show it (not the lecturer's).
    step2 = follower.lessons.player.state()
    assert follower.session.state == step2 and follower.session.last_result.state == step2
    used = follower.controls.points_used
    assert used.value == (step2.max_points or used.max)
    assert follower.controls.inputs["alpha"].value == pytest.approx(step2.alpha)
    s.send(0, lec.lessons.steps, lessons_tab.NEXT)  # the lecturer's next step no longer moves it
    assert _wait(lambda: lec.lessons.player.where() == (name, 1))
    s.send(0, lec.lessons.steps, lessons_tab.PREVIOUS)
    assert _wait(lambda: lec.lessons.player.where() == (name, 0)) and s.cls.broadcast.wait_idle(30)
    assert follower.lessons.player.where() == (name, 1)


def test_a_round_counts_each_connected_page_once(school):
    s = school(3)
    s.lead(0)
    lec = s.labs[0]
    s.send(0, lec.controls.inputs["sigma_px"], 1.0)
    assert _wait(lambda: lec.session.state.sigma_px == 1.0) and lec.session.wait_idle(30)
    s.send(0, lec.lecturer.start_round, True)
    assert _wait(lambda: len(s.cls.round_reports) == 2)
    assert _wait(lambda: 'data-param="alpha" data-n="2"' in lec.lecturer.pooled.content)
    s.leave(2)  # a student leaves: the pool no longer counts that page
    assert _wait(lambda: 'data-param="alpha" data-n="1"' in lec.lecturer.pooled.content)
    s.leave(1)  # ... and one reloads: the new page solves the round once, the old one is gone
    s.join()
    assert _wait(
        lambda: (
            'data-param="alpha" data-n="1"' in lec.lecturer.pooled.content
            and len(s.cls.round_reports) == 1
            and s.labs[3].client_id in s.cls.round_reports
        )
    )
    assert s.cls.pools(("alpha",))["alpha"].n == len(s.cls.roster.students()) == 1


def test_hand_ins_are_limited_per_name_whichever_page_sends_them(tmp_path, monkeypatch):
    """Issue 28 item 5: the limit follows the name (two pages holding one claim share it)."""
    import app.classroom.homework as homework

    hw = ClassHomework(load_scene, tmp_path / "class")
    hw.hand_out("dlt")
    anna, code = hw.claim("Anna")
    again, _ = hw.claim("anna", code)  # Anna's second device: the same claim
    problem = hw.problem_for(anna)
    for claim in (anna, again, anna):  # the burst of three, from two pages
        hw.submit(claim, problem, {})
    with pytest.raises(CalibError, match="a moment ago"):
        hw.submit(again, problem, {})
    bob, _ = hw.claim("Bob")  # another name is not held back by Anna's
    hw.submit(bob, hw.problem_for(bob), {})
    monkeypatch.setattr(homework, "MAX_HANDINS_PER_ROUND", 1)
    with pytest.raises(CalibError, match="the most there may be"):
        hw.submit(bob, hw.problem_for(bob), {})
    assert len((tmp_path / "class" / "submissions.jsonl").read_text().splitlines()) == 4


def test_a_followers_opencv_comparison_is_of_the_lecturers_view(school):
    """A follower's page shows the lecturer's result: OpenCV's comparison there is of that."""
    s = school(2)
    s.lead(0)
    lec, follower = s.labs
    s.send(0, lec.controls.inputs["alpha"], 1333.0)
    assert _wait(
        lambda: follower.controls.inputs["alpha"].value == 1333.0
    ) and s.cls.broadcast.wait_idle(30)
    assert lec.session.wait_idle(30)
    shown = lec.session.last_result.derivation.estimate.camera.K[0, 0]
    own = follower.session.last_result.derivation.estimate.camera.K[0, 0]
    assert abs(shown - own) > 1.0  # the follower's own lab idles on its first setting
    s.send(1, follower.opencv.compare, True)
    assert _wait(lambda: "fx" in follower.opencv.view.html.content)
    assert f"{shown:.4f}" in follower.opencv.view.html.content
    assert f"{own:.4f}" not in follower.opencv.view.html.content


def test_a_lesson_every_page_opens_on_does_not_detach_a_follower(school):
    """``serve --class --lesson``: the lesson opened as a page joins is no touch of a student's."""
    from app.lessons import list_lessons

    name = list_lessons(have=lessons_tab.available(None))[0].name
    s = school(2, lesson=name)
    assert all(_wait(lambda lab=lab: lab.lessons.player.where() == (name, 0)) for lab in s.labs)
    assert s.labs[1].session.wait_idle(30) and s.labs[1].following
    assert s.cls.roster.counts() == (2, 2)


def test_who_has_not_handed_in_this_round_is_listed(tmp_path):
    """The lecturer's table lists the claimed names without a hand-in of the current round."""
    from app.classroom.lecturer_panel import homework_html

    hw = ClassHomework(load_scene, tmp_path / "class")
    ada, _ = hw.claim("Ada")
    hw.claim("bob")
    assert hw.missing(hw.rows()) == ()  # nothing handed out: nobody is late
    hw.hand_out("decompose-m34")
    problem = hw.problem_for(ada)
    hw.submit(ada, problem, {k: np.asarray(v, float) for k, v in key_for(problem).values.items()})
    assert hw.missing(hw.rows()) == ("bob",)
    hw.hand_out("decompose-m34")  # a new round: Ada's earlier hand-in does not count for it
    assert hw.missing(hw.rows()) == ("Ada", "bob")
    html = homework_html(hw.rows(), missing=hw.missing(hw.rows()))
    assert "Not handed in yet (2):" in html and 'data-missing="true"' in html
