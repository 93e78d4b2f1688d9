"""The Board tab in a real Chromium: a board in N poses, then the 13 photographs uploaded in the
page, the views, the derivation and the worst view; hostile images get one line each."""

from __future__ import annotations

import struct
import zlib

import pytest

from app.bench.screenshots import show_panel, wait_for
from tests.conftest import DATA_DIR

from .test_lab_browser import set_slider

PHOTOS_DIR = DATA_DIR / "opencv-chessboard"
TIMEOUT_S = 90.0
STATUS = "document.querySelector('[data-calib=\"board-status\"]')"


def _status(page, cond: str, what: str):
    wait_for(page, f"(() => {{ const s = {STATUS}; return !!s && ({cond}); }})()", TIMEOUT_S, what)


def _choose(page, label: str, option: str) -> None:
    page.get_by_label(label, exact=True).first.click()
    page.get_by_role("option", name=option, exact=True).click()


def _hostile_png() -> bytes:
    ihdr = struct.pack(">IIBBBBB", 30000, 30000, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    return (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk
            + struct.pack(">I", zlib.crc32(chunk)) + b"\0" * 3000)


def test_board_in_poses_then_photographs_uploaded_then_hostile_ones(page, tmp_path):
    files = sorted(PHOTOS_DIR.glob("left*.jpg"))
    if len(files) != 13:
        pytest.skip(f"OpenCV's chessboard photographs not found at {PHOTOS_DIR} (CALIB_LAB_DATA)")
    show_panel(page, "board")
    # Synthetic: one view fails with the rank, in one line.
    page.get_by_label("parallel boards", exact=True).first.click()
    _status(page, "s.dataset.failed === 'true'", "the parallel boards refused")
    assert "tilt" in page.locator('[data-calib="board-error"]').first.text_content()
    page.get_by_label("parallel boards", exact=True).first.click()
    _status(page, "s.dataset.views === '5'", "five synthetic views solved")
    # Photographs, uploaded in the page one at a time.
    _choose(page, "boards from", "photographs")
    wait_for(page, "document.querySelector('input[type=file][accept=\"image/*\"]') !== null",
             TIMEOUT_S, "the photographs' upload button")
    upload = page.locator('input[type=file][accept="image/*"]')
    for k, f in enumerate(files, start=1):
        upload.set_input_files(str(f))
        if k >= 2:
            _status(page, f"s.dataset.views === '{k}'", f"{k} photographs solved")
    _status(page, "s.dataset.worst === 'left02.jpg'", "the worst view named")
    rms = float(page.locator('[data-calib="board-status"]').first.get_attribute("data-rms"))
    assert rms == pytest.approx(0.4087, abs=0.001)
    steps = int(page.locator('[data-calib="board-derivation"]').first.get_attribute("data-steps"))
    assert steps > 20
    assert page.locator('[data-calib="board-derivation"] [data-eq="Z9"]').count() == 1
    assert page.locator('[data-calib="board-image"] svg image').count() == 1  # the photograph
    # Hostile files: one line each, and the lab goes on with its 13 views.
    (tmp_path / "huge.png").write_bytes(_hostile_png())
    (tmp_path / "cut.jpg").write_bytes(files[0].read_bytes()[:1500])
    (tmp_path / "notes.png").write_text("not an image at all")
    for name in ("huge.png", "cut.jpg", "notes.png"):
        upload.set_input_files(str(tmp_path / name))
    wait_for(page, "document.querySelectorAll('[data-calib=\"board-left-out\"]').length === 3",
             TIMEOUT_S, "three photographs left out")
    lines = [x.text_content() for x in page.locator('[data-calib="board-left-out"]').all()]
    assert any("30000 x 30000" in x for x in lines)
    assert any("notes.png" in x and "not an image" in x for x in lines)
    assert any("cut.jpg" in x for x in lines)
    assert page.locator('[data-calib="board-status"]').first.get_attribute("data-views") == "13"
    # The picker shows one view at a time: the second, the worst.
    image = "document.querySelector('[data-calib=\"board-image\"]')"
    assert page.evaluate(f"{image}.dataset.view") == "left01.jpg"
    set_slider(page, "view shown", 2, region="left")
    wait_for(page, f"{image}.dataset.view === 'left02.jpg'", TIMEOUT_S, "the second view shown")
    assert "1.22" in page.locator('[data-calib="board-image"]').first.text_content()
    # The camera and the boards in the 3D view: the lab keeps going.
    page.get_by_label("boards in the 3D view", exact=True).first.click()
    _status(page, "s.dataset.views === '13'", "the lab after the 3D view")


def test_the_lesson_steps_set_the_board_and_check_answers_against_the_live_derivation(
        page, lab_server):
    import time

    show_panel(page, "board")
    _choose(page, "lesson step", "1. One view of a board: the lecture's planar rig")
    _status(page, "s.dataset.failed === 'true'", "one view refused")
    assert "rank 2" in page.locator('[data-calib="board-error"]').first.text_content()
    _choose(page, "lesson step", "2. Two views: K with zero skew")
    _status(page, "s.dataset.views === '2'", "two views solved")
    lab = max(lab_server.labs.values(), key=lambda lab: lab.client.client_id)  # this page's
    row = page.locator('xpath=//label[normalize-space(.)="board answer"]/ancestor::div'
                       '[contains(@class, "mantine-Flex-root")][1]')
    box = row.locator("input, textarea").first
    for text, ok in (("4", "false"), ("5", "true")):
        box.fill(text)
        deadline = time.monotonic() + 60
        while lab.board.controls["answer"].value != text:  # through viser's 50 ms send throttle
            assert time.monotonic() < deadline, "the typed answer did not reach the server"
            time.sleep(0.05)
        page.get_by_role("button", name="Check the answer").click()
        page.locator(f'[data-calib="board-lesson-check"][data-ok="{ok}"]').first.wait_for(
            timeout=TIMEOUT_S * 1e3)
