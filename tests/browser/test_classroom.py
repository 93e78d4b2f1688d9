"""The classroom in Debian's Chromium: a lecturer's page and a student's, one class server.

The lecturer types the token, moves alpha and the student's page follows; a
round pools the student's estimate; a hostile name handed in shows as text on
the lecturer's page. A real ``calib-lab serve --class --class-dir``
killed with SIGKILL and started again still shows every hand-in. The
followers' 3D view is the class's shared scene,
gated per browser: a probe drawn in it shows on every follower's canvas (also
one that joined after the probe was made) and on no other, and "explore on
my own" swaps it for the student's own scene. With ``CALIB_LAB_SHOTS``
naming a folder, the pages are saved there (the README's screenshot of a
pooled round of 30 students: ``python -m app.bench.screenshots --class-only``).
"""

from __future__ import annotations

import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.bench.screenshots import lead, open_lab, show_panel, text_box, wait_for
from waiting import holds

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


def _click(page, text: str) -> None:
    page.get_by_role("button", name=text, exact=True).first.click()


def _tab(page, text: str) -> None:
    page.get_by_role("tab", name=text, exact=True).first.click()


def _canvas(page) -> np.ndarray:
    """The 3D view's pixels (BGR)."""
    png = page.screenshot(clip=page.locator("canvas[data-engine]").bounding_box())
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR).astype(int)


# The probe's colour, lit by the scene's lights: red and blue alike and high, no green (nothing
# else is so).
_PROBE = (255, 0, 255)


def _probe_share(page) -> float:
    b, g, r = np.moveaxis(_canvas(page), -1, 0)
    return float(np.mean((r > 90) & (b > 90) & (g < 50) & (np.abs(r - b) < 50)))


def _wait_canvas(page, cond, what: str):
    """Poll the canvas until ``cond(pixels)`` holds (software WebGL draws late); the last pixels."""
    for _ in range(int(TIMEOUT_S)):
        pixels = _canvas(page)
        if cond(pixels):
            return pixels
        page.wait_for_timeout(1000)
    raise AssertionError(f"{what}: not seen on the canvas after {TIMEOUT_S:g} s")


def _probe_shown(page, shown: bool, what: str) -> None:
    for _ in range(int(TIMEOUT_S)):
        if (_probe_share(page) > 1e-3) == shown:
            return
        page.wait_for_timeout(1000)
    raise AssertionError(f"{what}: the class's probe is {'not ' if shown else ''}on the canvas")


def _settled(page) -> np.ndarray:
    """The canvas once two looks a second apart agree (the scene's messages have all been drawn)."""
    last = _canvas(page)
    for _ in range(int(TIMEOUT_S)):
        page.wait_for_timeout(1000)
        now = _canvas(page)
        if _moved(last, now) < 1e-4:
            return now
        last = now
    return last


def _server_idle(server) -> None:
    """Every lab's worker and the class's broadcast idle: what the pages will draw has all been
    sent."""
    for lab in list(server.labs.values()):
        assert lab.session.wait_idle(TIMEOUT_S)
    assert server.classroom.broadcast.wait_idle(TIMEOUT_S)


def _moved(a: np.ndarray, b: np.ndarray, shift: int = 0) -> float:
    """The share of pixels that changed between two canvases; with ``shift``, a nudge of the view
    forgiven.

    With ``shift`` a pixel counts as changed only when no pixel of ``b`` within ``shift`` px of it
    matches: for "this view did not change", where the page's layout can nudge the canvas by a pixel
    (one run in four: 1.6 % of an unchanged view's pixels, its grid lines and label edges, moved).
    """
    diff = np.abs(a - b).max(axis=-1)
    for dy in range(-shift, shift + 1):
        for dx in range(-shift, shift + 1):
            if dy or dx:
                diff = np.minimum(diff, np.abs(a - np.roll(b, (dy, dx), axis=(0, 1))).max(axis=-1))
    inner = diff[shift:-shift, shift:-shift] if shift else diff
    return float(np.mean(inner > 40))


def test_lecturer_leads_a_student_follows(browser, class_server):
    student = open_lab(browser, class_server.url, width=1280, height=800)
    lecturer = open_lab(browser, class_server.url, width=1920, height=1080)
    try:
        # no token: no lecturer panel
        assert lecturer.locator('[data-calib="class-counts"]').count() == 0
        lead(lecturer, class_server.classroom.token, TIMEOUT_S)
        _tab(lecturer, "Lead")
        wait_for(lecturer,
                 "document.querySelector('[data-calib=\"class-counts\"][data-following=\"1\"]') "
                 "!== null",
                 TIMEOUT_S, "the lecturer panel with one follower")
        lecturer.wait_for_timeout(500)
        assert class_server.classroom.token not in lecturer.content()  # the token left the page
        set_slider(lecturer, "alpha (px)", 1111)
        thumb = (f'document.querySelector(\'[id="{_slider_id(student, "alpha (px)")}"] '
                 '[role="slider"]\')')
        poll(student, f"Number({thumb}.getAttribute('aria-valuenow'))", "x === 1111",
             "the student's alpha slider")
        poll(student, ALPHA_JS, "Math.abs(x - 1111) < 10", "the student's recovered alpha")
        assert student.locator('[data-calib="class-counts"]').count() == 0

        _tab(lecturer, "Lead")
        _click(lecturer, "Start a class experiment round")
        _tab(lecturer, "Class experiment")
        poll(lecturer,
             "document.querySelector('[data-calib=\"class-pool\"][data-param=\"alpha\"]')?.dataset.n",
             "x === '1'", "the pooled round")

        _hand_out_and_get_a_problem(lecturer, student, HOSTILE)
        _click(student, "Check and hand in")
        _tab(lecturer, "Hand-ins")
        poll(lecturer, "document.querySelector('[data-calib=\"class-homework\"]')?.dataset.rows",
             "x === '1'", "the hand-in in the lecturer's table")
        cell = lecturer.locator('[data-calib="class-homework-row"] td').first
        assert cell.text_content() == HOSTILE  # shown as text
        assert lecturer.locator('[data-calib="class-homework"] img').count() == 0
        shots = os.environ.get("CALIB_LAB_SHOTS")
        if shots:
            _tab(lecturer, "Class experiment")
            lecturer.wait_for_timeout(800)
            lecturer.screenshot(path=os.path.join(shots, "class-lecturer-1-student.png"))
            student.screenshot(path=os.path.join(shots, "class-student.png"))
    finally:
        student.close()
        lecturer.close()


def test_followers_see_the_class_scene_through_their_own_gate(browser, class_server):
    cls = class_server.classroom
    student = open_lab(browser, class_server.url, width=1280, height=720)
    lecturer = open_lab(browser, class_server.url, width=1280, height=720)
    late = None
    try:
        lead(lecturer, cls.token, TIMEOUT_S)
        set_slider(lecturer, "alpha (px)", 1100)
        thumb = (f'document.querySelector(\'[id="{_slider_id(student, "alpha (px)")}"] '
                 '[role="slider"]\')')
        poll(student, f"Number({thumb}.getAttribute('aria-valuenow'))", "x === 1100",
             "the student's alpha")
        assert cls.broadcast.wait_idle(TIMEOUT_S)
        # A probe in the class's shared scene (the server's scene), in the true camera's pyramid
        # (framed in every follower's view): only a browser whose gate is open draws it.
        target = (np.asarray(cls.scene.nodes["pyramid_true"].points, float)
                  .reshape(-1, 3).mean(axis=0))
        probe = class_server.server.scene.add_icosphere(cls.scene.name("probe"), radius=0.06,
                                                        color=_PROBE, position=tuple(target))
        # A browser that joins now gets the shared nodes before its own gate frame exists.
        late = open_lab(browser, class_server.url, width=1920, height=1080)
        for page, what in ((student, "a follower"), (late, "a follower who joined late")):
            _probe_shown(page, True, what)
        _probe_shown(lecturer, False, "the lecturer (own scene)")
        shots = os.environ.get("CALIB_LAB_SHOTS")
        probe.remove()
        _probe_shown(student, False, "the probe removed")
        if shots:  # the class's scene as a solo lab shows its own: the rig and both cameras
            _settled(student)
            student.screenshot(path=os.path.join(shots, "class-follower-1280.png"))
            _settled(late)
            late.screenshot(path=os.path.join(shots, "class-follower-1920.png"))

        # The lecturer turns the camera: the followers' views move with it.
        before = _settled(student)
        set_slider(lecturer, "azimuth (deg)", -30)
        _wait_canvas(student, lambda px: _moved(before, px) > 0.01,
                     "the lecturer's new pose on a follower")

        # Explore on my own: the student's own scene; its own change shows, the lecturer's next
        # does not.
        probe = class_server.server.scene.add_icosphere(cls.scene.name("probe"), radius=0.06,
                                                        color=_PROBE, position=tuple(target))
        _probe_shown(student, True, "a follower, before exploring")
        _click(student, "Explore on my own")
        _probe_shown(student, False, "a student exploring on their own")
        probe.remove()
        _probe_shown(late, False, "the probe removed")
        own = _settled(student)
        set_slider(student, "azimuth (deg)", 60)
        _wait_canvas(student, lambda px: _moved(own, px) > 0.01, "the student's own pose")
        # the student's own update all sent (on a loaded machine it comes in parts)
        _server_idle(class_server)
        own = _settled(student)
        others = _settled(late)
        set_slider(lecturer, "azimuth (deg)", 10)
        _wait_canvas(late, lambda px: _moved(others, px) > 0.01,
                     "the lecturer's pose on a follower")
        student.wait_for_timeout(1500)
        assert _moved(own, _settled(student), shift=2) < 0.002, (
            "the lecturer's change moved a detached student's view")

        _click(student, "Back to the lecturer")
        _wait_canvas(student, lambda px: _moved(own, px) > 0.01, "the lecturer's view again")
        thumb = (f'document.querySelector(\'[id="{_slider_id(student, "azimuth (deg)")}"] '
                 '[role="slider"]\')')
        poll(student, f"Number({thumb}.getAttribute('aria-valuenow'))", "x === 10",
             "the student's azimuth, back")
    finally:
        for page in (student, lecturer, late):
            if page is not None:
                page.close()


_REPO = Path(__file__).resolve().parents[2]


def _serve(folder: Path, port: int):
    """``calib-lab serve --class --class-dir folder --port port`` (this tree's), its address and
    token."""
    proc = subprocess.Popen([sys.executable, "-m", "app.cli.main", "serve", "--class",
                             "--class-dir", str(folder), "--port", str(port)], cwd=_REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    url = token = None
    while token is None:
        try:
            line = lines.get(timeout=TIMEOUT_S)
        except queue.Empty:
            proc.kill()
            raise AssertionError("calib-lab serve --class printed no lecturer token") from None
        found = re.search(r"lecturer opens:\s+(\S+)\s+and types the lecturer token (\S+)", line)
        if found:
            url, token = found.groups()
    return proc, url, token


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _handins(page) -> str:
    _tab(page, "Hand-ins")
    return poll(page, "document.querySelector('[data-calib=\"class-homework\"]')?.dataset.rows",
                "Number(x) > 0", "the hand-ins in the lecturer's table")


def _hand_out_and_get_a_problem(lecturer, student, name: str) -> None:
    """The lecturer hands out the homework; the student claims ``name`` and gets a problem."""
    show_panel(lecturer, "class")
    _tab(lecturer, "Lead")
    _click(lecturer, "Hand out this homework")
    _tab(student, "Class homework")
    text_box(student, "your name").fill(name)
    student.wait_for_timeout(300)
    _click(student, "Get my problem")
    _shown(student, "homework-problem", "the student's problem", CLASS_TAB)


# The Class homework tab (the nearest box around its own identity line and a feedback): the
# lab's own Homework panel, on the stage, holds elements of
# the same names (every panel stays in the page).
CLASS_TAB = ("(() => { let a = document.querySelector('[data-calib=class-identity]');"
             " while (a && !a.querySelector('[data-calib=homework-feedback]')) a = a.parentElement;"
             " return a; })()")


def _shown(page, calib: str, what: str, root: str = "document") -> None:
    """Wait for the element ``data-calib=calib`` in ``page`` (under ``root``, a JS expression)."""
    wait_for(page, f"({root})?.querySelector('[data-calib=\"{calib}\"]') != null", TIMEOUT_S, what)


def _text_of(page, calib: str, has: str, what: str, root: str = "document") -> None:
    """Wait until the text of the element ``data-calib=calib`` (under ``root``) holds ``has``."""
    poll(page, f"({root})?.querySelector('[data-calib=\"{calib}\"]')?.textContent",
         f"x && x.includes({has!r})", what)


def test_a_killed_and_restarted_class_server_still_has_every_submission(browser, tmp_path):
    folder, port = tmp_path / "class", _free_port()
    proc, url, token = _serve(folder, port)
    pages = []
    try:
        lecturer = open_lab(browser, url, width=1280, height=720)
        student = open_lab(browser, url, width=1280, height=720)
        pages += [lecturer, student]
        lead(lecturer, token, TIMEOUT_S)
        _hand_out_and_get_a_problem(lecturer, student, "Ada Lovelace")
        _click(student, "Check and hand in")
        assert _handins(lecturer) == "1"
        before = lecturer.locator('[data-calib="class-homework-row"]').first.text_content()
    finally:
        # no shutdown of any kind: what was handed in must be on disk already
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        for page in pages:
            page.close()
    proc, url, token = _serve(folder, port)
    try:
        lecturer = open_lab(browser, url, width=1280, height=720)
        try:
            lead(lecturer, token, TIMEOUT_S)
            assert _handins(lecturer) == "1"
            row = lecturer.locator('[data-calib="class-homework-row"]').first.text_content()
            assert "Ada Lovelace" in row and row == before  # the same name, score and mistakes
        finally:
            lecturer.close()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)


def _follow_state(page) -> dict:
    return page.evaluate("(() => { const e = document.querySelector("
                         "'[data-calib=\"follow-state\"]');"
                         " return e ? {...e.dataset, text: e.textContent} : null; })()")


def _security(locator) -> str:
    return locator.evaluate("e => getComputedStyle(e).webkitTextSecurity")


def test_a_second_lecturer_page_is_announced_to_both_and_a_taken_name_is_refused(
        browser, class_server):
    """Two lecturer pages: each told of the other; the token box shows dots; two Annas are one."""
    cls = class_server.classroom
    first, second, anna, other = (open_lab(browser, class_server.url, width=1280, height=800)
                                  for _ in range(4))
    try:
        first.get_by_text("I am the lecturer", exact=True).first.click()
        assert _security(text_box(first, "lecturer token")) == "disc"  # dots on a projector
        masked = first.evaluate("Array.from(document.querySelectorAll('input')).filter("
                                "e => getComputedStyle(e).webkitTextSecurity === 'disc').length")
        assert masked == 1  # that box only
        first.get_by_text("I am the lecturer", exact=True).first.click()  # folded: lead() opens it
        lead(first, cls.token, TIMEOUT_S)
        lead(second, cls.token, TIMEOUT_S)
        lost = "Another page took the lead"
        _text_of(first, "follow-state", lost, "the first page told it lost the lead")
        assert "You take the lead from another page" in _follow_state(second)["text"]
        _click(first, "Take back the lead")
        _text_of(second, "follow-state", lost, "the second page told it lost the lead")
        assert _follow_state(first)["lecturer"] == "true"
        assert cls.lecturer_id is not None and cls.roster.is_lecturer(cls.lecturer_id)

        _tab(first, "Lead")
        _click(first, "Hand out this homework")
        for page, typed in ((anna, "Anna"), (other, "ANNA")):
            _tab(page, "Class homework")
            text_box(page, "your name").fill(typed)
            page.wait_for_timeout(300)
            _click(page, "Get my problem")
        _shown(anna, "class-code", "Anna's code")
        _text_of(other, "homework-feedback", "is taken in this class", "the second Anna refused",
                 CLASS_TAB)
        assert other.evaluate(f"({CLASS_TAB}).querySelectorAll('[data-calib=homework-problem]')"
                              ".length") == 0
        code = anna.locator('[data-calib="class-code"]').first.text_content()
        text_box(other, "your name").fill("anna")
        text_box(other, "your code").fill(code)
        other.wait_for_timeout(300)
        _click(other, "Get my problem")  # Anna on her second device: her own problem, resumed
        _shown(other, "homework-problem", "Anna's problem on her second device", CLASS_TAB)
        ids = [p.evaluate(f"({CLASS_TAB}).querySelector('[data-calib=homework-problem]')"
                          ".dataset.problem") for p in (anna, other)]
        assert ids[0] == ids[1]
    finally:
        for page in (first, second, anna, other):
            page.close()


def test_a_followers_next_detaches_it_and_a_partial_hand_in_scores_alike(browser, class_server):
    """Next in a follower's Lessons makes it explore on its own; 10/11 on the page and the table."""
    from calib.homework import key_for
    from calib.homework.render import format_value

    cls = class_server.classroom
    lecturer = open_lab(browser, class_server.url, width=1280, height=800)
    student = open_lab(browser, class_server.url, width=1280, height=800)
    try:
        lead(lecturer, cls.token, TIMEOUT_S)
        show_panel(lecturer, "lessons")
        _click(lecturer, "Open the lesson")
        show_panel(student, "lessons")
        student.get_by_role("button", name="Next ▶", exact=True).wait_for(timeout=TIMEOUT_S * 1e3)
        assert _follow_state(student)["following"] == "true"
        _server_idle(class_server)
        student.get_by_role("button", name="Next ▶", exact=True).click()
        poll(student, "document.querySelector('[data-calib=\"follow-state\"]')?.dataset.following",
             "x === 'false'", "the follower detached by its own Next")
        lab = next(v for v in class_server.labs.values()
                   if v.lecturer is None and v.client_id != cls.lecturer_id)
        assert holds(lambda: lab.lessons.player.where()[1] == 1, TIMEOUT_S)

        _hand_out_and_get_a_problem(lecturer, student, "Émile")
        key = key_for(lab.problem)
        pasted = "\n".join(f"{n} = {format_value(v, 12)}".replace("\n", " ")
                           for n, v in key.values.items() if n != "alpha")  # the key's format
        text_box(student.locator("[data-dock-region=right]"), "or paste answers", ".").fill(pasted)
        student.wait_for_timeout(300)
        _click(student, "Check and hand in")
        feedback = f"({CLASS_TAB}).querySelector('[data-calib=homework-feedback]')"
        poll(student, f"{feedback}?.dataset.correct", "x === '10'",
             "10 of 11 on the student's page")
        assert "Not answered yet: alpha" in student.evaluate(f"{feedback}.textContent")
        _tab(lecturer, "Hand-ins")
        rows = "document.querySelectorAll('[data-calib=\"class-homework-row\"]')"
        poll(lecturer, f"Array.from({rows}).map(e => e.textContent).find(t => t.includes('Émile'))",
             "x && x.includes('10/11') && x.includes('not answered: alpha')",
             "10/11 in the lecturer's table")
    finally:
        student.close()
        lecturer.close()
