"""The Homework tab in a real headless Chromium.

Self-contained: its own viser server builds the tab on each browser's own
``client.gui`` inside a "Homework" tab, as the lab does (see
/work/shared/notes/viser-1.1.1.md for the launch flags). A student draws a
problem, types the key's answers into the boxes, checks, sees "All correct";
a box with text gets a message while the other boxes keep their values; the
worked key shows its steps with MathML.
"""

from __future__ import annotations

import shutil
import time

import numpy as np
import pytest

pytestmark = pytest.mark.browser

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
LAUNCH_ARGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--no-first-run"]
HIDE_TOASTS = ".mantine-Notifications-root { display: none !important; }"
TIMEOUT_MS = 30_000


@pytest.fixture(scope="module")
def homework_server():
    viser = pytest.importorskip("viser")
    from app.views import homework_tab

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    tabs = {}

    @server.on_client_connect
    def _(client):
        with client.gui.add_tab_group().add_tab("Homework"):
            tabs[client.client_id] = homework_tab.build(client.gui)

    yield server, tabs
    server.stop()


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api")
    if not shutil.which(CHROMIUM):
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=LAUNCH_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser, homework_server):
    server, _ = homework_server
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(f"http://127.0.0.1:{server.get_port()}")
    page.add_style_tag(content=HIDE_TOASTS)
    page.get_by_role("button", name="New problem").wait_for()
    yield page
    page.close()


def _box(page, label: str):
    """The input of the GUI row labelled ``label``.

    viser 1.1.1 links a number box to its label (``get_by_label`` works) but
    not a text box (its ``<label for>`` names an id the input does not have),
    so the input is found in the label's row.
    """
    row = page.locator(f'xpath=//label[normalize-space(.)="{label}"]/ancestor::div[contains(@class, "mantine-Flex-root")][1]')
    return row.locator("input, textarea").first


def _fill(page, label: str, text: str) -> None:
    box = _box(page, label)
    box.fill(text)
    if label != "or paste answers":  # Enter in a multi-line box is a new line
        box.press("Enter")


def _wait_until(condition, timeout_s: float = TIMEOUT_MS / 1000) -> None:
    """The browser sends a typed text a little later (it debounces): wait until the server has it."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("the server never received what was typed")
        time.sleep(0.05)


def _tab(homework_server):
    """The server-side tab of the newest browser."""
    _, tabs = homework_server
    return tabs[max(tabs)]


def _answers_text(key) -> dict[str, str]:
    return {name: ", ".join(repr(float(x)) for x in np.ravel(value)) for name, value in key.values.items()}


def test_draw_type_check_all_correct_and_show_the_key(page, homework_server):
    from calib.homework import items_of, key_for, new_problem

    _fill(page, "seed", "42")
    _wait_until(lambda: _tab(homework_server).seed.value == 42)
    page.get_by_role("button", name="New problem").click()
    problem_box = page.locator('[data-calib="homework-problem"][data-problem="decompose-m34-42"]')
    problem_box.wait_for()
    problem = new_problem("decompose-m34", 42)
    given = page.locator('[data-calib="homework-given"]').inner_text()
    assert f"m14 = {problem.given['m14']:.10g}" in given  # the given numbers are shown, readable

    key = key_for(problem)
    answers = _answers_text(key)
    labels = {it.name: f"{it.name} ({it.unit})" if it.unit else it.name for it in items_of("decompose-m34")}
    tab = _tab(homework_server)
    for name, text in answers.items():
        typed = text if name != "alpha" else "about a thousand"
        _fill(page, labels[name], typed)
        # One box at a time, at a person's pace: viser 1.1.1 sends GUI updates through one 50 ms
        # throttle per panel, latest message wins, so a box edited within 50 ms of another's last
        # change can overwrite that change before it is sent.
        _wait_until(lambda: tab.boxes[name].value == typed)
    page.get_by_role("button", name="Check").click()
    error = page.locator('[data-calib="homework-input-error"]')
    error.wait_for()
    assert "the alpha box must be a number" in error.inner_text()
    assert page.locator('[data-calib="homework-feedback"]').get_attribute("data-correct") == "10"
    assert _box(page, labels["beta"]).input_value() == answers["beta"]  # nothing lost

    _fill(page, labels["alpha"], answers["alpha"])
    _wait_until(lambda: tab.boxes["alpha"].value == answers["alpha"])
    page.get_by_role("button", name="Check").click()
    page.locator('[data-calib="homework-feedback"][data-all-correct="true"]').wait_for()
    assert "All correct: 11/11." in page.locator('[data-calib="homework-feedback"]').inner_text()

    page.get_by_role("button", name="Show the worked key").click()
    shown = page.locator('[data-calib="homework-key"]')
    shown.wait_for()
    assert shown.get_attribute("data-steps") == str(len(key.steps))
    assert shown.locator("math").count() >= 4  # eqs. (13)-(16) as MathML
    assert "m34 from |r3| = 1" in shown.inner_text()


def test_a_usual_mistake_is_named_in_the_page(page, homework_server):
    from calib.homework import key_for, new_problem

    page.get_by_label("kind").click()
    page.get_by_role("option", name="decompose-homogeneous").click()
    _fill(page, "seed", "3")
    tab = _tab(homework_server)
    _wait_until(lambda: tab.seed.value == 3 and tab.kind.value == "decompose-homogeneous")
    page.get_by_role("button", name="New problem").click()
    page.locator('[data-calib="homework-problem"][data-problem="decompose-homogeneous-3"]').wait_for()
    key = key_for(new_problem("decompose-homogeneous", 3))
    # Paste a whole answer, theta in degrees: the feedback names the mistake and eq. (8).
    answers = _answers_text(key)
    answers["theta"] = repr(float(np.degrees(key.values["theta"])))
    pasted = "\n".join(f"{k},{v}" for k, v in answers.items())
    _fill(page, "or paste answers", pasted)
    _wait_until(lambda: tab.paste.value == pasted)
    page.get_by_role("button", name="Check").click()
    mistake = page.locator('[data-mistake="theta_in_degrees"]')
    mistake.wait_for()
    assert "eq. 8" in mistake.inner_text() and "radians" in mistake.inner_text()
    assert page.locator('[data-item="theta"]').get_attribute("data-status") == "wrong"
    assert _box(page, "theta (rad)").input_value() == answers["theta"]
