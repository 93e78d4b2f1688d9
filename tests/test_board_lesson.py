"""The board lesson: every step's setting does what its text says, and its question is answered
by the live derivation (the lab's value passes, a wrong one does not)."""

from __future__ import annotations

import pytest

from app.lab.board import compute_board
from app.lessons.board_lesson import BOARD_ANSWERS, load_board_lesson, setting_of
from app.lessons.loader import LessonError
from app.lessons.questions import check_answer, expected_answer, typed_answer

LESSON = load_board_lesson()


@pytest.mark.parametrize("index", range(len(LESSON.steps)))
def test_each_step_fails_or_answers_as_it_says(index):
    step = LESSON.steps[index]
    r = compute_board(setting_of(LESSON, index))
    assert (r.derivation is None) == step.expect_error, r.error
    if step.question is None:
        return
    q = step.question
    value = expected_answer(q, r, BOARD_ANSWERS)
    ok, message = check_answer(q, typed_answer(value, q.tolerance), r, BOARD_ANSWERS)
    assert ok, message
    wrong = value * 1.5 + 1.0
    assert not check_answer(q, f"{wrong:.6g}", r, BOARD_ANSWERS)[0]


def test_the_story_one_view_rank_two_parallel_rank_two_two_views_zero_skew():
    one = compute_board(setting_of(LESSON, 0))
    assert "rank 2" in one.error
    two = compute_board(setting_of(LESSON, 1))
    assert any("zero skew" in w for w in two.derivation.warnings)
    assert expected_answer(LESSON.steps[1].question, two, BOARD_ANSWERS) == 5
    parallel = compute_board(setting_of(LESSON, 3))
    assert "rank 2 < 5" in parallel.error and "parallel" in parallel.error
    near = compute_board(setting_of(LESSON, 4))
    ten = compute_board(setting_of(LESSON, 5))
    # Tilts near zero: the closed form is far worse than with 30-degree tilts.
    assert abs(near.derivation.estimate.linear_K[0, 0] - 800) > \
        5 * abs(ten.derivation.estimate.linear_K[0, 0] - 800)


def test_a_bad_board_lesson_is_refused(tmp_path):
    bad = tmp_path / "10-bad.toml"
    bad.write_text('title = "t"\nsummary = "s"\n[[steps]]\ntitle = "a"\ntext = "b"\n'
                   'watch = "c"\nsetting = { n_viewz = 3 }\n')
    with pytest.raises(LessonError, match="unknown setting n_viewz"):
        load_board_lesson(bad)
    bad.write_text('title = "t"\nsummary = "s"\n[[steps]]\ntitle = "a"\ntext = "b"\n'
                   'watch = "c"\n[steps.question]\nprompt = "p"\nanswer = "alpha"\n'
                   'tolerance = "1%"\nexplain = "e"\n')
    # "alpha" is a lab's answer, not the board's: the board's own table is named
    with pytest.raises(LessonError, match=r"unknown answer name 'alpha' .*BOARD_ANSWERS"):
        load_board_lesson(bad)
