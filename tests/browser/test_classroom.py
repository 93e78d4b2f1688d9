"""The classroom in Debian's Chromium: a lecturer's page and a student's, one class server.

The lecturer types the token, moves alpha and the student's page follows; a
round pools the student's estimate; a hostile name handed in shows as text on
the lecturer's page. Also writes the README's screenshot of the pooled round
when ``CALIB_LAB_SHOTS`` names a folder.
"""

from __future__ import annotations

import os

import pytest

from app.bench.screenshots import open_lab, wait_for

from .test_lab_browser import ALPHA_JS, TIMEOUT_S, _slider_id, poll, set_slider

HOSTILE = "<img src=x onerror=alert(1)>"


@pytest.fixture(scope="module")
def class_server():
    from app.classroom import Classroom
    from app.server import LabServer

    server = LabServer(host="127.0.0.1", port=0, classroom=Classroom())
    try:
        yield server
    finally:
        server.stop()


def _text_box(page, label: str):
    """A text input by its label (viser 1.1.1 does not tie the two for get_by_label)."""
    return page.locator(f'xpath=//label[normalize-space(.)="{label}"]/ancestor::div'
                        f'[contains(@class, "mantine-Flex-root")][1]').locator("input, textarea").first


def _click(page, text: str) -> None:
    page.get_by_role("button", name=text, exact=True).first.click()


def _tab(page, text: str) -> None:
    page.get_by_role("tab", name=text, exact=True).first.click()


def test_lecturer_leads_a_student_follows(browser, class_server):
    student = open_lab(browser, class_server.url, width=1280, height=800)
    lecturer = open_lab(browser, class_server.url, width=1920, height=1080)
    try:
        assert lecturer.locator('[data-calib="class-counts"]').count() == 0  # no token: no lecturer panel
        lecturer.get_by_text("I am the lecturer", exact=True).first.click()
        _text_box(lecturer, "lecturer token").fill(class_server.classroom.token)
        lecturer.wait_for_timeout(300)
        _click(lecturer, "Enter")
        lecturer.get_by_role("tab", name="Lead", exact=True).wait_for(timeout=TIMEOUT_S * 1e3)
        _tab(lecturer, "Lead")
        wait_for(lecturer, "document.querySelector('[data-calib=\"class-counts\"][data-following=\"1\"]') !== null",
                 TIMEOUT_S, "the lecturer panel with one follower")
        lecturer.wait_for_timeout(500)
        assert class_server.classroom.token not in lecturer.content()  # the token left the page
        set_slider(lecturer, "alpha (px)", 1111)
        thumb = f'document.querySelector(\'[id="{_slider_id(student, "alpha (px)")}"] [role="slider"]\')'
        poll(student, f"Number({thumb}.getAttribute('aria-valuenow'))", "x === 1111", "the student's alpha slider")
        poll(student, ALPHA_JS, "Math.abs(x - 1111) < 10", "the student's recovered alpha")
        assert student.locator('[data-calib="class-counts"]').count() == 0

        _tab(lecturer, "Lead")
        _click(lecturer, "Start a class experiment round")
        _tab(lecturer, "Class experiment")
        poll(lecturer, "document.querySelector('[data-calib=\"class-pool\"][data-param=\"alpha\"]')?.dataset.n",
             "x === '1'", "the pooled round")

        _tab(lecturer, "Lead")
        _click(lecturer, "Hand out this homework")
        _tab(student, "Class homework")
        _text_box(student, "your name").fill(HOSTILE)
        student.wait_for_timeout(300)
        _click(student, "Get my problem")
        wait_for(student, "document.querySelector('[data-calib=\"homework-problem\"]') !== null", TIMEOUT_S,
                 "the student's problem")
        _click(student, "Check and hand in")
        _tab(lecturer, "Hand-ins")
        poll(lecturer, "document.querySelector('[data-calib=\"class-homework\"]')?.dataset.rows", "x === '1'",
             "the hand-in in the lecturer's table")
        cell = lecturer.locator('[data-calib="class-homework-row"] td').first
        assert cell.text_content() == HOSTILE  # shown as text
        assert lecturer.locator('[data-calib="class-homework"] img').count() == 0
        shots = os.environ.get("CALIB_LAB_SHOTS")
        if shots:
            _tab(lecturer, "Class experiment")
            lecturer.wait_for_timeout(800)
            lecturer.screenshot(path=os.path.join(shots, "class-lecturer.png"))
            student.screenshot(path=os.path.join(shots, "class-student.png"))
    finally:
        student.close()
        lecturer.close()
