"""Lessons: every file loads, every step's setting computes, every question is answered by the
lab."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from app.lab.compute import compute
from app.lab.state import LabState
from app.lessons import (ANSWERS, EXTRA_FIELDS, TABS, LessonError, Question, QuestionError,
                         Tolerance, check_answer, expected_answer, list_lessons, load_lesson,
                         parse_lesson, split_math, step_setting)
from app.lessons.questions import parse_number, typed_answer

LESSONS = list_lessons()


def _case(lesson, index: int):
    """A (lesson, step) parameter, marked ``oulu`` where the lesson needs the data."""
    return pytest.param(lesson.name, index,
                        marks=[pytest.mark.oulu] if "oulu" in lesson.requires else [],
                        id=f"{lesson.name}-{index + 1}")


STEPS = [_case(lesson, i) for lesson in LESSONS for i in range(len(lesson.steps))]
QUESTIONS = [_case(lesson, i) for lesson in LESSONS for i, step in enumerate(lesson.steps)
             if step.question]
# The lessons issue 11 asks for, by the lecture's order.
SHIPPED = ("projection", "null-vector", "decomposition", "m34", "degenerate-rigs", "distortion",
           "radial-alignment", "refinement", "figure-1-17")
LAB_FIELDS = {f.name for f in dataclasses.fields(LabState)}


@functools.lru_cache(maxsize=None)
def _lesson(name: str):
    return load_lesson(name)


@pytest.fixture(scope="module")
def step_result(request):
    """compute() of a step's setting, once per step (the Oulu file for lessons that need it)."""
    cache: dict = {}

    def get(name: str, index: int):
        if (name, index) not in cache:
            lesson = _lesson(name)
            data = None
            if "oulu" in lesson.requires:
                data = request.getfixturevalue("oulu")
            setting = step_setting(lesson, index)
            cache[name, index] = setting, compute(setting.state, data)
        return cache[name, index]

    return get


def test_the_issue_lessons_ship_in_order():
    names = [lesson.name for lesson in LESSONS]
    assert tuple(names) == SHIPPED
    assert len(set(names)) == len(names)
    # no data: no Figure 1.17
    assert [lesson.name for lesson in list_lessons(have=())] == list(SHIPPED[:-1])


def test_every_lesson_loads_with_words():
    for lesson in LESSONS:
        assert lesson.title and lesson.summary and lesson.steps
        for step in lesson.steps:
            assert step.title and step.text and step.watch and "\n" not in step.watch
            assert step.text.count("$") % 2 == 0


def test_every_formula_converts_to_mathml():
    """Formulas are rendered like the derivation's; the converter must read each one (no silent
    fallback)."""
    converter = pytest.importorskip("latex2mathml.converter")
    for lesson in LESSONS:
        for step in lesson.steps:
            for kind, piece in split_math(step.text):
                if kind == "math":
                    assert "<math" in converter.convert(piece), (lesson.name, step.title, piece)


@pytest.mark.parametrize("name, index", STEPS)
def test_step_setting_computes(name, index, step_result):
    lesson = _lesson(name)
    step = lesson.steps[index]
    setting, result = step_result(name, index)
    merged = lesson.settings(index)
    assert set(merged) <= LAB_FIELDS | set(EXTRA_FIELDS)
    assert setting.tab is None or setting.tab in TABS
    assert set(setting.pending) <= set(EXTRA_FIELDS) - {"tab"}
    if "rig_depth" in merged:
        assert 0.0 <= merged["rig_depth"] <= 1.0
    for key, value in merged.items():  # the state carries every field the lab has
        if key in LAB_FIELDS:
            assert getattr(setting.state, key) == value
    if step.expect_error:
        # the failure is the pending control's (rig_depth = 0): not on this branch yet
        if setting.pending:
            assert "rig_depth" in setting.pending
        else:
            assert result.error is not None, f"{name} step {index + 1} expects a failure"
        return
    assert result.error is None, f"{name} step {index + 1}: {result.error}"
    if step.highlight is not None:
        assert step.highlight in {s.eq for s in result.derivation.steps}, \
            f"{name} step {index + 1} highlights eq. ({step.highlight}), not in the " \
            f"{result.derivation.method} derivation"


def _derivation_value(derivation, name: str):
    try:
        return float(np.asarray(derivation.value(name)))
    except (KeyError, TypeError, ValueError):
        return None


@pytest.mark.parametrize("name, index", QUESTIONS)
def test_question_is_answered_by_the_lab(name, index, step_result):
    question = _lesson(name).steps[index].question
    _, result = step_result(name, index)
    expected = expected_answer(question, result)
    assert np.isfinite(expected)
    # The answer is the derivation's own number wherever the derivation has one by that name.
    direct = _derivation_value(result.derivation, question.answer)
    if direct is not None and question.answer not in ("alpha", "beta", "u0", "v0", "theta_deg"):
        assert expected == direct
    # those need the truth, i.e. the lab's result
    if not question.answer.startswith(("error_", "true_")):
        assert expected_answer(question, result.derivation) == expected

    # 4 significant digits where the tolerance allows
    typed = typed_answer(expected, question.tolerance)
    ok, message = check_answer(question, typed, result)
    assert ok, message
    if question.tolerance.accepts(float(f"{expected:.4g}"), expected):
        assert check_answer(question, f"{expected:.4g}", result)[0]

    wrong = 3.0 * expected + (10.0 if abs(expected) < 1 else 0.0) + 1.0
    ok, message = check_answer(question, f"{wrong:.6g}", result)
    assert not ok and question.explain in message
    ok, message = check_answer(question, "about a thousand", result)
    assert not ok and "not a number" in message


def test_answer_names_are_validated():
    text = _minimal(question='[steps.question]\nprompt = "?"\nanswer = "alpah"\ntolerance = "1%"\n'
                             'explain = "."\n')
    with pytest.raises(LessonError,
                       match=r"^x\.toml: step 1 \(A step\): unknown answer name 'alpah'"):
        parse_lesson(text, "x.toml")


def _minimal(setting: str = "", extra: str = "", question: str = "", head: str = "") -> str:
    return (f'title = "T"\nsummary = "S"\n{head}\n[[steps]]\ntitle = "A step"\ntext = "Some $x$."\n'
            f'watch = "w"\n{setting}{extra}{question}')


@pytest.mark.parametrize("text, match", [
    (_minimal(setting='setting = { alpah = 900.0 }\n'), r"unknown state field 'alpah'"),
    (_minimal(setting='setting = { tab = "homewrok" }\n'), r"tab must be one of"),
    (_minimal(setting='setting = { rig_depth = 1.5 }\n'), r"rig_depth is a fraction"),
    (_minimal(setting='setting = { method = "dlt" }\n'), r"method must be one of"),
    (_minimal(setting='setting = { scene = "../etc" }\n'), r"scene must be one of"),
    (_minimal(setting='setting = { alpha = "900" }\n'), r"alpha must be a float"),
    (_minimal(setting='setting = { seed = 1.5 }\n'), r"seed must be a int"),
    (_minimal(setting='setting = { use_file = 1 }\n'), r"use_file must be a bool"),
    (_minimal(setting='setting = { sigma_px = 50.0 }\n'), r"outside the control's range"),
    (_minimal(extra='colour = "red"\n'), r"unknown step key\(s\) colour"),
    (_minimal(extra='highlight = 29\n'),
     r"highlight must be one of the lecture's equation numbers"),
    (_minimal(extra='expect_error = "yes"\n'), r"expect_error must be true or false"),
    (_minimal(extra='expect_error = true\n',
              question='[steps.question]\nprompt = "?"\nanswer = "alpha"\ntolerance = 1\n'
                       'explain = "."\n'),
     r"expects an error has no derivation"),
    (_minimal(question='[steps.question]\nprompt = "?"\nanswer = "alpha"\ntolerance = "one"\n'
                       'explain = "."\n'),
     r"tolerance must be"),
    (_minimal(question='[steps.question]\nprompt = "?"\nanswer = "alpha"\ntolerance = 1\n'
                       'explain = "."\nvalue = 970\n'),
     r"unknown question key\(s\) value"),
    (_minimal(head='author = "me"\n'), r"^x\.toml: unknown lesson key\(s\) author"),
    (_minimal(head='requires = ["tsai"]\n'), r"requires must be a list of"),
    ('title = "T"\nsummary = "S"\n', r"at least one \[\[steps\]\]"),
    ('title = "T"\nsummary = "S"\n[[steps]]\ntitle = "A step"\ntext = "$x"\nwatch = "w"\n',
     r"unmatched \$"),
    ('title = "T"\nsummary = ', r"not valid TOML"),
])
def test_invalid_lessons_are_refused_in_one_line(text, match):
    with pytest.raises(LessonError, match=match) as info:
        parse_lesson(text, "x.toml")
    message = str(info.value)
    assert "\n" not in message and message.startswith("x.toml")


def test_unknown_lesson_names_the_known_ones():
    with pytest.raises(LessonError, match="no lesson 'flat'.*degenerate-rigs"):
        load_lesson("flat")
    assert load_lesson("05-degenerate-rigs").name == "degenerate-rigs"


def test_settings_accumulate_from_the_scene_defaults():
    lesson = load_lesson("degenerate-rigs")
    first = step_setting(lesson, 0)
    assert first.state == LabState.from_scene("two-faces", method="homogeneous", sigma_px=0.5,
                                              normalize=True)
    assert first.tab == "derivation"
    third = step_setting(lesson, 2)
    assert third.state.max_points == 257 and third.state.sigma_px == 0.0 and third.state.normalize
    assert step_setting(lesson, 4).state.max_points == 0


def test_step_setting_applies_rig_depth():
    lesson = load_lesson("degenerate-rigs")
    index = next(i for i, s in enumerate(lesson.steps) if s.setting.get("rig_depth") == 0.01)
    setting = step_setting(lesson, index)
    assert setting.state.rig_depth == 0.01 and not setting.pending


def test_questions_refuse_what_the_derivation_lacks():
    result = compute(LabState.from_scene("two-faces", method="m34"))
    question = Question("?", "sigma_12", Tolerance("relative", 0.01), "Eq. (2).")
    with pytest.raises(QuestionError, match="use the homogeneous method"):
        expected_answer(question, result)
    with pytest.raises(QuestionError, match="refine's covariance"):
        expected_answer(Question("?", "sigma_alpha", Tolerance("relative", 0.01), "."), result)
    failed = compute(LabState.from_scene("plane"))
    with pytest.raises(QuestionError, match="no derivation to answer from: the rig is planar"):
        expected_answer(Question("?", "alpha", Tolerance("relative", 0.01), "."), failed)


def test_truth_answers_need_the_true_camera():
    result = compute(LabState.from_scene("two-faces", sigma_px=0.0))
    error = expected_answer(Question("?", "error_alpha", Tolerance("absolute", 1e-6), "."), result)
    assert error == pytest.approx(result.derivation.estimate.camera.alpha - 970.0, abs=1e-12)
    with pytest.raises(QuestionError, match="synthetic scene"):
        expected_answer(Question("?", "error_alpha", Tolerance("absolute", 1.0), "."),
                        result.derivation)


def test_every_answer_name_has_a_description():
    assert all(q.description for q in ANSWERS.values())
    assert {"smallest_singular_value", "alpha", "m34", "rms_px", "condition_sigma1_over_sigma11",
            "n_equations"} <= set(ANSWERS)


@pytest.mark.parametrize("text, value", [
    ("970.3", 970.3), (" -0.25 ", -0.25), ("1.2e-3", 1.2e-3), ("1.2E-3", 1.2e-3), ("0,5", 0.5),
    ("+3", 3.0), ("\u22120.5", -0.5), ("1.2 x 10^-3", 1.2e-3), ("1.2 \u00d7 10^{-3}", 1.2e-3),
    ("1 024", 1024.0), (".5", 0.5),
])
def test_parse_number_reads_what_students_type(text, value):
    assert parse_number(text) == pytest.approx(value)


@pytest.mark.parametrize("text", ["", "abc", "nan", "inf", "1.2.3", "970 px", "1,2,3", "0x10",
                                  "1e400"])
def test_parse_number_refuses_the_rest(text):
    assert parse_number(text) is None


def test_check_answer_messages():
    result = compute(LabState.from_scene("two-faces", sigma_px=0.0))
    q = Question("How many equations?", "n_equations", Tolerance("absolute", 0.0), "Two per point.")
    assert check_answer(q, "1024", result) == (True, "Right: the lab computes n_equations = 1024.")
    ok, message = check_answer(q, "512", result)
    assert not ok and "too low" in message and message.endswith("Two per point.")
    ok, message = check_answer(q, "", result)
    assert not ok and message == "type a number first"
    relative = Question("alpha?", "alpha", Tolerance("relative", 0.01), ".")
    assert check_answer(relative, "975", result)[0] and not check_answer(relative, "985", result)[0]
