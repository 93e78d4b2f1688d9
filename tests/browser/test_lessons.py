"""The lesson player in a real headless Chromium: ``serve --lesson degenerate-rigs``.

- The page opens on the lesson (its tab first, "Step 1 of 9"); Next walks it to
  the rig-depth steps (100 %, 30 %, 10 %, 1 %). At each, the derivation panel's
  own DOM (the singular values of eq. 2 and the smallest one's ``data-value``)
  is the derivation of the step's setting computed here, the step of eq. (2)
  is marked in the derivation panel, and the smallest singular values collapse:
  sigma_11 falls at every step toward sigma_12, which stays at the noise level.
- A question answered wrongly is refused with its explanation, then answered
  rightly (the value computed here from the step's setting) is accepted.
"""

from __future__ import annotations

import re
import time

import pytest

from app.bench.screenshots import show_panel

pytestmark = pytest.mark.browser

LESSON = "degenerate-rigs"
TIMEOUT_MS = 90_000


@pytest.fixture(scope="module")
def lab_server():
    from app.server import LabServer

    server = LabServer(host="127.0.0.1", port=0, lesson=LESSON)
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture
def lesson_page(page):
    page.set_default_timeout(TIMEOUT_MS)
    page.locator(f'[data-calib="lesson"][data-lesson="{LESSON}"][data-step="1"]').wait_for()
    return page


def _step(page) -> int:
    return int(page.locator('[data-calib="lesson"]').get_attribute("data-step"))


def _next(page) -> None:
    before = _step(page)
    page.get_by_role("button", name="Next ▶", exact=True).click()
    page.locator(f'[data-calib="lesson"][data-step="{before + 1}"]').wait_for()


def _singular_values(page) -> list[float]:
    """The singular values of eq. (2) as the derivation panel shows them (5 significant digits)."""
    text = page.locator('[data-calib="derivation"] td[data-name="singular_values"]'
                        ).first.inner_text()
    return [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", text)]


def _derivation_for(page, state, timeout_s: float = 90.0) -> list[float]:
    """Open the Derivation tab and wait until it shows the derivation of ``state``; its singular
    values."""
    from app.lab.compute import compute

    want = compute(state).derivation.value("singular_values")
    show_panel(page, "derivation")
    deadline = time.monotonic() + timeout_s
    while True:
        got = _singular_values(page) if page.locator(
            '[data-calib="derivation"] td[data-name="singular_values"]').count() else []
        if len(got) == len(want) and all(abs(g - w) <= 1e-4 * abs(w) + 1e-9
                                         for g, w in zip(got, want)):
            return got
        assert time.monotonic() < deadline, f"the derivation panel shows {got}, not {list(want)}"
        time.sleep(0.2)


def test_the_lesson_opens_and_flattening_the_rig_collapses_the_smallest_singular_values(
        lesson_page):
    from app.lessons import load_lesson, step_setting

    page = lesson_page
    lesson = load_lesson(LESSON)
    n = len(lesson.steps)
    assert page.locator('[data-calib="lesson-position"]').inner_text().strip() == f"Step 1 of {n}"
    depth_steps = [i for i, s in enumerate(lesson.steps)
                   if "rig_depth" in s.setting and not s.expect_error]
    assert len(depth_steps) >= 3
    seen = []
    for i in depth_steps:
        while _step(page) < i + 1:
            _next(page)
        state = step_setting(lesson, i).state
        values = _derivation_for(page, state)
        smallest = float(page.locator('[data-calib="derivation"] '
                                      'td[data-name="smallest_singular_value"]')
                         .first.get_attribute("data-value"))
        assert smallest == pytest.approx(values[-1], rel=1e-4)
        # The lesson marks the derivation's step of eq. (2) (a page-wide rule from the Lessons tab).
        marked = page.locator('[data-calib="derivation"] '
                              f'.cl-step[data-eq="{lesson.steps[i].highlight}"]').first
        assert marked.evaluate("e => getComputedStyle(e).backgroundColor") == "rgb(255, 244, 204)"
        seen.append((state.rig_depth, values[-2], smallest))
        show_panel(page, "lessons")
    depths = [d for d, _, _ in seen]
    assert depths == sorted(depths, reverse=True) and depths[0] == 1.0
    sigma11 = [s11 for _, s11, _ in seen]
    assert all(b < a for a, b in zip(sigma11, sigma11[1:])), seen  # sigma_11 falls at every step
    # ... onto sigma_12, the noise level: their ratio falls from over 100 to about 1.
    assert sigma11[0] / seen[0][2] > 50 and sigma11[-1] / seen[-1][2] < 3, seen


def test_a_question_answered_wrongly_then_rightly(lesson_page, lab_server):
    from app.lab.compute import compute
    from app.lessons import expected_answer, load_lesson, step_setting

    page = lesson_page
    lesson = load_lesson(LESSON)
    i = _step(page) - 1
    question = lesson.steps[i].question
    assert question is not None  # step 1 asks
    truth = expected_answer(question, compute(step_setting(lesson, i).state))
    # this page's lab: the newest
    lab = max(lab_server.labs.values(), key=lambda lab: lab.client.client_id)
    box = page.locator('xpath=//label[normalize-space(.)="your answer"]/ancestor::div'
                       '[contains(@class, "mantine-Flex-root")][1]'
                       ).locator("input, textarea").first
    for text, ok in ((f"{truth * 1.3:.5g}", "false"), (f"{truth:.6g}", "true")):
        box.fill(text)
        deadline = time.monotonic() + 60
        # the server has what was typed (a 50 ms send throttle)
        while lab.lessons.answer.value != text:
            assert time.monotonic() < deadline, "the typed answer did not reach the server"
            time.sleep(0.05)
        page.get_by_role("button", name="Check my answer").click()
        check = page.locator(f'[data-calib="lesson-check"][data-ok="{ok}"]')
        check.wait_for()
        message = check.inner_text()
        if ok == "false":
            assert "too high" in message and question.explain in message
        else:
            assert message.startswith("Right")
