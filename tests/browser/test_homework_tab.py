"""The Homework tab in a real headless Chromium, inside the whole lab.

Uses the browser fixtures of ``tests/browser/conftest.py`` (Debian's Chromium
and a lab page); the lab server here is built with a recording ``homework``
builder so that the test can wait until the server has received what was
typed. A student draws a problem, types the key's answers into the boxes,
checks, sees "All correct"; a box with text gets a message while the other
boxes keep their values; the worked key shows its steps with MathML; a
pasted answer with theta in degrees is named as that mistake.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.bench.screenshots import show_panel

pytestmark = pytest.mark.browser

TIMEOUT_MS = 90_000


@pytest.fixture(scope="module")
def homework_tabs():
    """Every Homework tab built by the server below, in order (one per browser)."""
    return []


@pytest.fixture(scope="module")
def lab_server(homework_tabs):
    """The lab, as conftest's, with a homework builder that records each browser's tab."""
    from app.server import LabServer
    from app.views import homework_tab

    def build(gui):
        homework_tabs.append(homework_tab.build(gui))

    server = LabServer(host="127.0.0.1", port=0, homework=build)
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture(scope="module")
def lab_page(browser, lab_server):
    """One lab page for the module (opening the lab is the slow part); each test
    sets kind and seed."""
    from app.bench.screenshots import open_lab

    page = open_lab(browser, lab_server.url)
    try:
        yield page
    finally:
        page.close()


@pytest.fixture
def hw(lab_page, homework_tabs):
    """(the Homework tab's panel in the page, its server-side HomeworkTab)."""
    page = lab_page
    page.set_default_timeout(TIMEOUT_MS)
    show_panel(page, "homework")
    # The innermost scroll area holding the problem: the Homework tab's content
    # (ancestors come first).
    panel = page.locator(".mantine-ScrollArea-viewport").filter(
        has=page.locator('[data-calib="homework-problem"]')).last
    panel.wait_for()
    return panel, homework_tabs[-1]


def _box(panel, label: str):
    """The input of the GUI row labelled ``label`` in the Homework tab.

    Within the tab: the lab's controls have boxes of the same names (alpha (px), seed). And by
    the row, not ``get_by_label``: viser 1.1.1 links a number box to its label but not a text
    box (its ``<label for>`` names an id the input does not have).
    """
    return panel.locator(f'xpath=.//label[normalize-space(.)="{label}"]/ancestor::div'
                         '[contains(@class, '
                         '"mantine-Flex-root")][1]').locator("input, textarea").first


def _fill(panel, label: str, text: str) -> None:
    box = _box(panel, label)
    box.fill(text)
    if label != "or paste answers":  # Enter in a multi-line box is a new line
        box.press("Enter")


def _wait_until(condition, timeout_s: float = TIMEOUT_MS / 1000) -> None:
    """The browser sends a typed text a little later (it debounces): wait until
    the server has it."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("the server never received what was typed")
        time.sleep(0.05)


def _draw(panel, tab, kind: str, seed: int) -> None:
    """Choose the kind and the seed, press New problem, wait for that problem."""
    if tab.kind.value != kind:
        _box(panel, "kind").click()
        panel.page.get_by_role("option", name=kind, exact=True).click()
    _fill(panel, "seed", str(seed))
    _wait_until(lambda: tab.seed.value == seed and tab.kind.value == kind)
    panel.get_by_role("button", name="New problem").click()
    panel.locator(f'[data-calib="homework-problem"][data-problem="{kind}-{seed}"]').wait_for()


def _answers_text(key) -> dict[str, str]:
    return {name: ", ".join(repr(float(x)) for x in np.ravel(value))
            for name, value in key.values.items()}


def test_draw_type_check_all_correct_and_show_the_key(hw):
    from app.views.homework_tab import problem_for as new_problem
    from calib.homework import items_of, key_for

    panel, tab = hw
    _draw(panel, tab, "decompose-m34", 42)
    problem = new_problem("decompose-m34", 42)
    given = panel.locator('[data-calib="homework-given"]').inner_text()
    assert f"m14 = {problem.given['m14']:.10g}" in given  # the given numbers are shown, readable
    stated = panel.locator('[data-calib="homework-problem"]')
    assert stated.locator("math").count() >= 1 + len(problem.given)  # eq. (14)
                                                                     # and the givens, typeset

    key = key_for(problem)
    answers = _answers_text(key)
    labels = {it.name: f"{it.name} ({it.unit})" if it.unit else it.name
              for it in items_of("decompose-m34")}
    for name, text in answers.items():
        typed = text if name != "alpha" else "about 1000"
        _fill(panel, labels[name], typed)
        # One box at a time, at a person's pace: viser 1.1.1 sends GUI updates through one 50 ms
        # throttle per panel, latest message wins, so a box edited within 50 ms of another's last
        # change can overwrite that change before it is sent.
        _wait_until(lambda: tab.boxes[name].value == typed)
    panel.get_by_role("button", name="Check").click()
    error = panel.locator('[data-calib="homework-input-error"]')
    error.wait_for()
    assert "the alpha box: 'about 1000' is not a number" in error.inner_text()
    assert panel.locator('[data-calib="homework-feedback"]').get_attribute("data-correct") == "10"
    assert _box(panel, labels["beta"]).input_value() == answers["beta"]  # nothing lost

    _fill(panel, labels["alpha"], answers["alpha"])
    _wait_until(lambda: tab.boxes["alpha"].value == answers["alpha"])
    panel.get_by_role("button", name="Check").click()
    panel.locator('[data-calib="homework-feedback"][data-all-correct="true"]').wait_for()
    assert "All correct: 11/11." in panel.locator('[data-calib="homework-feedback"]').inner_text()

    panel.get_by_role("button", name="Show the worked key").click()
    shown = panel.locator('[data-calib="homework-key"]')
    shown.wait_for()
    assert shown.get_attribute("data-steps") == str(len(key.steps))
    assert shown.locator("math").count() >= 4  # eqs. (13)-(16) as MathML
    assert "m34 from |r3| = 1" in shown.inner_text()


def test_a_usual_mistake_is_named_in_the_page(hw):
    from app.views.homework_tab import problem_for as new_problem
    from calib.homework import key_for

    panel, tab = hw
    _draw(panel, tab, "decompose-homogeneous", 3)
    key = key_for(new_problem("decompose-homogeneous", 3))
    # Paste a whole answer, theta in degrees: the feedback names the mistake and eq. (8).
    answers = _answers_text(key)
    answers["theta"] = repr(float(np.degrees(key.values["theta"])))
    pasted = "\n".join(f"{k},{v}" for k, v in answers.items())
    _fill(panel, "or paste answers", pasted)
    _wait_until(lambda: tab.paste.value == pasted)
    panel.get_by_role("button", name="Check").click()
    mistake = panel.locator('[data-mistake="theta_in_degrees"]')
    mistake.wait_for()
    assert "eq. 8" in mistake.inner_text() and "radians" in mistake.inner_text()
    assert panel.locator('[data-item="theta"]').get_attribute("data-status") == "wrong"
    verdict = panel.locator('[data-item="theta"]').inner_text()
    assert ("degrees where radians are asked" in verdict
            and "theta_in_degrees" not in verdict)  # plain words
    assert _box(panel, "theta (rad)").input_value() == answers["theta"]
