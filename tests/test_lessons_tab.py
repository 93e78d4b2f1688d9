"""The lesson player and refine's instruments view, without a browser.

- :class:`app.views.lessons_tab.LessonPlayer`: step navigation (clamped), the
  step's state is the loader's (:func:`app.lessons.step_setting`), leaving gives
  back the student's own setting (also after changing lessons), a question is
  checked against the derivation of the step's setting, computed independently
  here, and not against what the controls show.
- the rendered step: "Step i of n", the mark on the derivation's equation, the
  live copy of that step carrying the derivation's own smallest singular value.
- :mod:`app.views.instruments_view`: every heat-map cell is the covariance's
  correlation (computed here with numpy), every map cell the one-sigma of
  :func:`calib.instruments.projection_uncertainty_map`, labelled by the symbols.
- a real server on ``--lesson`` with a browser-less client: the lab opens on the
  lesson, steps set the state and the controls, leaving restores the setting.
- ``calib-lab lessons`` and ``serve --lesson`` with an unknown name.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from app.lab.compute import compute
from app.lab.state import LabState
from app.lessons import expected_answer, list_lessons, load_lesson, step_setting
from app.views import instruments_view, lessons_tab
from app.views.lessons_tab import LessonPlayer, available, step_html
from calib.instruments import image_grid, projection_uncertainty_map, rig_depth_mm
from calib.methods.refine import params_from_camera
from calib.parameters import symbol
from waiting import until as _until

LESSON = "degenerate-rigs"


@pytest.fixture
def player():
    return LessonPlayer(list_lessons())


def _student() -> LabState:
    return LabState.from_scene("corner", alpha=1111.0, sigma_px=2.0, method="m34")


def test_opening_sets_step_one_and_remembers_the_students_setting(player):
    student = _student()
    state = player.open(LESSON, student)
    lesson = load_lesson(LESSON)
    assert state == step_setting(lesson, 0).state
    assert player.saved == student and player.index == 0


def test_navigation_moves_one_step_and_stops_at_both_ends(player):
    player.open(LESSON, _student())
    lesson = load_lesson(LESSON)
    assert player.go(-1) is None and player.index == 0
    seen = [player.state()]
    for i in range(1, len(lesson.steps)):
        state = player.go(+1)
        assert player.index == i and state == step_setting(lesson, i).state
        seen.append(state)
    assert player.go(+1) is None and player.index == len(lesson.steps) - 1
    assert player.go(-1) == step_setting(lesson, len(lesson.steps) - 2).state
    # The lesson flattens the rig: its depth falls over the steps that set it.
    depths = [s.rig_depth for s in seen]
    assert (depths[0] == 1.0 and depths[-1] == 0.0
            and all(a >= b for a, b in zip(depths, depths[1:])))


def test_leaving_restores_the_setting_from_before_the_first_lesson(player):
    student = _student()
    player.open(LESSON, student)
    player.go(+1)
    # another lesson: the student's setting is still the first one
    player.open("null-vector", player.state())
    assert player.lesson.name == "null-vector" and player.index == 0
    assert player.leave() == student
    assert player.lesson is None and player.saved is None and player.leave() is None


def test_an_unknown_lesson_is_one_line():
    from calib.errors import CalibError

    with pytest.raises(CalibError, match="no lesson 'nope'.*degenerate-rigs"):
        LessonPlayer(list_lessons()).open("nope", _student())


def _question_step(lesson_name: str) -> int:
    lesson = load_lesson(lesson_name)
    return next(i for i, s in enumerate(lesson.steps) if s.question is not None)


def test_a_question_is_checked_against_the_steps_derivation_not_the_controls(player):
    player.open(LESSON, _student())
    for _ in range(_question_step(LESSON)):
        player.go(+1)
    question = player.step.question
    truth = expected_answer(question, compute(player.state()))  # independent of the player
    calls = []

    def step_result(state):
        calls.append(state)
        return compute(state)

    ok, message = player.check(f"{truth * 1.5:.6g}", step_result)
    assert not ok and "too high" in message and question.explain in message
    ok, message = player.check(f"{truth * 0.5:.6g}", step_result)
    assert not ok and "too low" in message
    ok, message = player.check("abc", step_result)
    assert not ok and "not a number" in message
    ok, message = player.check(f"{truth:.8g}", step_result)
    assert ok and message.startswith("Right") and player.feedback == (True, message)
    assert all(s == player.state() for s in calls)  # always the step's setting


def test_the_figure_lesson_is_offered_only_with_the_oulu_data(oulu):
    from calib.pointsfile import PointsFile

    def names(data):
        return [le.name for le in list_lessons(have=available(data))]

    other = PointsFile(oulu.points_world_mm[:-1], oulu.pixels_px[:-1], oulu.line_numbers[:-1],
                       "mine.txt")
    renamed = PointsFile(oulu.points_world_mm, oulu.pixels_px, oulu.line_numbers, "upload.csv")
    assert "figure-1-17" not in names(None) and "figure-1-17" not in names(other)
    # by its points, whatever its name
    assert "figure-1-17" in names(oulu) and "figure-1-17" in names(renamed)


def _attr(html: str, name: str) -> list[str]:
    return re.findall(rf'{name}="([^"]*)"', html)


def test_the_step_shows_its_place_its_math_the_mark_and_the_live_numbers(player):
    player.open(LESSON, _student())
    player.go(+1)
    player.go(+1)
    player.go(+1)
    result = compute(player.state())
    page = step_html(player, result)
    n = len(player.lesson.steps)
    assert f"Step 4 of {n}" in page and player.step.title in page
    assert "<math" in page  # the text's $...$ as MathML
    eq = player.step.highlight
    assert f'.cl-step[data-eq="{eq}"]' in page  # the page-wide rule marking the derivation's step
    smallest = float(result.derivation.value("singular_values")[-1])
    shown = re.search(r'data-calib="smallest-singular-value"[^>]*>([^<]+)<', page)
    assert shown is not None and float(shown.group(1)) == pytest.approx(smallest, rel=1e-4)
    assert player.step.question.prompt in page


def test_the_list_names_every_lesson_and_no_rule_marks_anything(player):
    page = step_html(player, None)
    assert _attr(page, "data-lesson") == [le.name for le in list_lessons()]
    assert "<style>" not in page and lessons_tab.highlight_css(None) == ""


# ---- the instruments ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def refined():
    return compute(LabState.from_scene("two-faces", method="refine", sigma_px=0.5))


def test_the_heat_map_shows_the_covariances_correlations_by_symbol(refined):
    est = refined.derivation.estimate
    cov = np.asarray(est.covariance)
    sd = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sd, sd)
    page = instruments_view.render_html(refined)
    svg = re.search(r'<svg data-calib="correlation-map".*?</svg>', page, re.S).group(0)
    cells = re.findall(r'<rect x="[^"]*" y="[^"]*" width="30" height="30" fill="[^"]*" '
                       r'data-i="(\d+)" data-j="(\d+)" data-value="([^"]*)"', svg)
    k = len(est.sigma_names)
    assert len(cells) == k * k
    for i, j, v in cells:
        assert float(v) == pytest.approx(corr[int(i), int(j)], abs=1e-5)
    for name in est.sigma_names:
        assert f">{symbol(name).split(' (')[0]}</text>" in svg


def test_the_uncertainty_map_is_the_instruments_one_sigma_per_cell(refined):
    est = refined.derivation.estimate
    cam = est.camera
    q = len(cam.kappa)
    p = params_from_camera(cam, q)
    grid, (rows, cols) = image_grid(cam.width_px, cam.height_px, instruments_view.GRID_STEP_PX)
    want = projection_uncertainty_map(p, est.covariance, q,
                                      rig_depth_mm(p, refined.points_world_mm), grid,
                                      names=est.sigma_names)
    page = instruments_view.render_html(refined)
    svg = re.search(r'<svg data-calib="uncertainty-map".*?</svg>', page, re.S).group(0)
    cells = re.findall(r'data-u="([^"]*)" data-v="([^"]*)" data-value="([^"]*)"', svg)
    assert len(cells) == rows * cols
    got = np.array([float(v) for _, _, v in cells])
    np.testing.assert_allclose(got, want, rtol=1e-5)
    np.testing.assert_allclose([[float(u), float(v)] for u, v, _ in cells], grid)
    assert float(_attr(svg, "data-max")[0]) == pytest.approx(want.max(), rel=1e-5)
    assert "px" in svg  # the scale is in pixels


def test_a_linear_method_has_no_instruments():
    page = instruments_view.render_html(
        compute(LabState.from_scene("two-faces", method="homogeneous")))
    assert 'data-available="false"' in page and "refine" in page


# ---- a real server, a browser-less client -------------------------------------------------------

def test_serve_on_a_lesson_steps_set_the_lab_and_leaving_restores_it():
    from app.bench.headless_client import HeadlessClient
    from app.server import LabServer

    server = LabServer(host="127.0.0.1", port=0, compute_workers=0, lesson=LESSON)
    client = None
    try:
        client = HeadlessClient(server.port)
        _until(lambda: len(server.labs) == 1, "the lab")
        lab = next(iter(server.labs.values()))
        h = lab.lessons
        lesson = load_lesson(LESSON)
        _until(lambda: h.player.lesson is not None, "the lesson to open")
        assert lab.session.wait_idle(60.0)
        assert lab.session.state == step_setting(lesson, 0).state
        assert 'data-step="1"' in h.view.content and h.steps.visible and not h.open_button.visible
        assert h.choose.value == LESSON
        opened_from = h.player.saved
        # Next, up to the step that flattens the rig to 10 %.
        target = next(i for i, s in enumerate(lesson.steps) if s.setting.get("rig_depth") == 0.1)
        for _ in range(target):
            lab.session.submit(lambda: lessons_tab._apply(h, lab, h.player.go(+1)))
        assert lab.session.wait_idle(60.0)
        assert (lab.session.state.rig_depth == 0.1
                and lab.session.state == step_setting(lesson, target).state)
        assert lab.session.last_result.state.rig_depth == 0.1
        # the controls follow
        assert lab.controls.inputs["sigma_px"].value == lab.session.state.sigma_px
        assert f'data-step="{target + 1}"' in h.view.content
        # Try it yourself, then check the question: the answer is the step's, not the tried
        # setting's.
        lab.update(sigma_px=3.0)
        truth = expected_answer(lesson.steps[target].question,
                                compute(step_setting(lesson, target).state))
        assert lessons_tab.check(h, lab, f"{truth * 2:.6g}")[0] is False
        assert 'data-ok="false"' in h.feedback.content
        assert lessons_tab.check(h, lab, f"{truth:.8g}")[0] is True
        assert 'data-ok="true"' in h.feedback.content
        # Leave: the setting from before the lesson comes back.
        lab.session.submit(lambda: lessons_tab.leave_lesson(h, lab))
        assert lab.session.wait_idle(60.0)
        assert lab.session.state == opened_from and h.player.lesson is None
        assert ('data-calib="lessons"' in h.view.content and not h.leave_button.visible
                and h.open_button.visible)
        # The instruments view is in the page and says it needs refine.
        assert 'data-available="false"' in lab.instruments.last
    finally:
        if client is not None:
            client.close()
        server.stop()


# ---- the command line ---------------------------------------------------------------------------

def test_calib_lab_lessons_lists_every_lesson(capsys):
    from app.cli.main import main

    assert main(["lessons"]) == 0
    out = capsys.readouterr().out
    for lesson in list_lessons():
        assert re.search(rf"^{re.escape(lesson.name)}\s+{re.escape(lesson.title)}", out, re.M)


def test_serve_with_an_unknown_lesson_is_one_line_and_exit_2(capsys):
    from app.cli.main import main

    assert main(["serve", "--port", "0", "--lesson", "no-such-lesson"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: --lesson: no lesson 'no-such-lesson'")


def test_in_the_v_up_frame_refine_refuses_and_the_maps_stay_away():
    """v-up pixels of a right-handed rig are a mirrored pairing: refine says so and draws no map (no
    wrong one)."""
    result = compute(LabState.from_scene("two-faces", method="refine", image_axes="v-up"))
    assert result.derivation is None and "mirror" in result.error
    html = instruments_view.render_html(result)
    assert 'data-calib="uncertainty-map"' not in html and 'data-calib="correlation-map"' not in html


def test_the_figure_lesson_on_the_oulu_data_opens_and_its_question_is_the_files_derivation(
        oulu_path):
    from app.bench.headless_client import HeadlessClient
    from app.browser_lab import MAX_FILE_POINTS
    from app.server import LabServer
    from calib.pointsfile import read_points

    data = read_points(oulu_path, max_points=MAX_FILE_POINTS)
    server = LabServer(host="127.0.0.1", port=0, compute_workers=0, data=data, lesson="figure-1-17")
    client = None
    try:
        client = HeadlessClient(server.port)
        _until(lambda: len(server.labs) == 1, "the lab")
        lab = next(iter(server.labs.values()))
        h = lab.lessons
        assert "figure-1-17" in h.player.names()
        _until(lambda: h.player.lesson is not None, "the lesson to open")
        assert lab.session.wait_idle(60.0)
        result = lab.session.last_result
        assert (result.state.use_file and result.derivation is not None
                and len(result.points_world_mm) == len(data.points_world_mm))
        lesson = load_lesson("figure-1-17")
        truth = expected_answer(lesson.steps[0].question,
                                compute(step_setting(lesson, 0).state, data))
        assert (lessons_tab.check(h, lab, f"{truth:.8g}")[0]
                and not lessons_tab.check(h, lab, f"{truth + 5:.8g}")[0])
    finally:
        if client is not None:
            client.close()
        server.stop()
