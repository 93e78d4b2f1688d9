"""The lab in a real headless Chromium: sliders, methods, uploads, two browsers, non-blank views.

Numbers are read from the page's DOM (``data-*`` attributes the views write);
every wait polls with a generous timeout.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from app.bench.screenshots import open_lab, visible_rect, wait_for
from calib.camera import Camera
from calib.pointsfile import format_points
from calib.rotation import pose_from_orbit
from scenes import load_scene

from .conftest import TEST_HEIGHT, TEST_WIDTH

pytestmark = pytest.mark.browser

TIMEOUT_S = 90.0
RMS_JS = "Number(document.querySelector('[data-calib=\"rms\"]').dataset.value)"
# The recovered alpha: the last value called alpha in the derivation (eq. 8, or 15 for m34).
ALPHA_JS = ("(() => { const c = Array.from(document.querySelectorAll('[data-calib=\"derivation\"] "
            "[data-name=\"alpha\"]')).pop(); return c ? Number(c.dataset.value) : NaN; })()")
SOURCE_JS = "document.querySelector('[data-calib=\"derivation\"] h3').textContent"


def _slider_id(page, label: str, region: str = "right") -> str:
    loc = page.locator(f"[data-dock-region={region}]").locator(
        f'xpath=.//label[normalize-space(.)="{label}"]').first
    loc.wait_for(timeout=TIMEOUT_S * 1e3)
    return loc.get_attribute("for")


def set_slider(page, label: str, value: float, region: str = "right") -> None:
    """Type into the number box beside the slider (one callback), as a student can.

    ``region``: the docked region holding it (the controls, or "left": a panel's own slider).
    """
    box = page.locator(f'[id="{_slider_id(page, label, region)}"] + div input')
    box.fill(str(value))
    box.press("Enter")


def poll(page, js: str, cond: str, what: str):
    """Wait until ``cond`` holds for x = the value of ``js``; return x."""
    return wait_for(page, f"(() => {{ const x = {js}; return ({cond}) ? x : false; }})()",
                    TIMEOUT_S, what)


def choose(page, label: str, option: str) -> None:
    page.get_by_label(label, exact=True).first.click()
    page.get_by_role("option", name=option, exact=True).click()


def _region_std(shot_png: bytes, rect: dict) -> float:
    img = cv2.imdecode(np.frombuffer(shot_png, np.uint8), cv2.IMREAD_GRAYSCALE)
    x, y, w, h = (int(round(rect[k])) for k in ("x", "y", "width", "height"))
    return float(img[y:y + h, x:x + w].std())


def test_the_3d_view_and_the_image_view_are_not_blank(page):
    wait_for(page, "document.querySelector('canvas') !== null", TIMEOUT_S)
    canvas = page.locator("canvas").first.bounding_box()
    image = visible_rect(page, '[data-calib="image-view"] svg')
    # The software renderer draws the first frames slowly: poll the pixels, not the clock.
    for _ in range(60):
        shot = page.screenshot()
        if _region_std(shot, canvas) > 5 and _region_std(shot, image) > 5:
            break
        page.wait_for_timeout(1000)
    assert _region_std(shot, canvas) > 5, "the 3D canvas is blank"
    assert _region_std(shot, image) > 5, "the image view is blank"


def test_alpha_follows_the_slider(page):
    a0 = poll(page, ALPHA_JS, "!Number.isNaN(x)", "a recovered alpha")
    assert a0 == pytest.approx(970.0, rel=0.01)
    set_slider(page, "alpha (px)", 1250)
    a1 = poll(page, ALPHA_JS, "Math.abs(x - 1250) < 12", "the recovered alpha to follow")
    assert a1 == pytest.approx(1250.0, rel=0.01)


def test_dragging_alpha_updates_while_it_moves(page):
    poll(page, ALPHA_JS, "!Number.isNaN(x)", "a recovered alpha")
    thumb = page.locator(f'[id="{_slider_id(page, "alpha (px)")}"] [role="slider"]')
    box = thumb.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 11):
        page.mouse.move(x + 8 * i, y)
        page.wait_for_timeout(60)
    # Still holding the button: the lab has already moved on.
    moved = poll(page, ALPHA_JS, "x > 1000", "alpha to change during the drag")
    page.mouse.up()
    final = float(thumb.get_attribute("aria-valuenow"))
    poll(page, ALPHA_JS, f"Math.abs(x - {final}) < 0.02 * {final}",
         "alpha to settle on the last value")
    assert moved > 1000


def test_rms_follows_the_noise(page):
    set_slider(page, "noise sigma (px)", 0)
    assert poll(page, RMS_JS, "x < 1e-6", "an RMS at rounding level") < 1e-6
    set_slider(page, "noise sigma (px)", 3)
    rms = poll(page, RMS_JS, "x > 2", "the RMS to grow")
    assert rms == pytest.approx(3 * math.sqrt(2), rel=0.2)  # sqrt(2) sigma per point for this noise


def test_switching_methods_changes_the_derivation(page):
    poll(page, "document.querySelector('[data-calib=\"derivation\"]').dataset.method",
         "x === 'homogeneous'", "the homogeneous derivation")
    choose(page, "method", "m34")
    poll(page, "document.querySelector('[data-calib=\"derivation\"]').dataset.method",
         "x === 'm34'", "the m34 derivation")
    eqs = page.evaluate("Array.from(document.querySelectorAll('.cl-step')).map(e => e.dataset.eq)")
    assert {"10", "11", "12", "13", "14", "15", "16"} <= set(eqs)
    assert page.locator("math").count() >= 7  # the formulas are MathML


def _points_file(tmp_path, name="made.txt"):
    rig = load_scene("corner")
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], v["distance_mm"],
                           0.0, up_world=v["up"], forward_world=v["forward"])
    cam = Camera(alpha=1100.0, beta=1090.0, u0=380.0, v0=290.0, R_cam_world=R, t_cam_world_mm=t)
    uv, _ = cam.project(rig.points_world_mm)
    path = tmp_path / name
    path.write_text(format_points(rig.points_world_mm, uv))
    return path


def test_uploading_a_file_then_a_broken_one(page, tmp_path):
    good = _points_file(tmp_path)
    page.set_input_files("input[type=file]", str(good))
    poll(page, SOURCE_JS, "x.includes('points file made.txt')", "the file's derivation")
    alpha = poll(page, ALPHA_JS, "Math.abs(x - 1100) < 0.01", "the file's camera")
    rms = page.evaluate(RMS_JS)
    bad = tmp_path / "broken.txt"
    bad.write_text("1 2 3 4 5\n1 2 three 4 5\n")
    page.set_input_files("input[type=file]", str(bad))
    poll(page, "(document.querySelector('[data-calib=\"alert\"]') || {}).textContent || ''",
         "x.includes('broken.txt line 2')", "the message about the bad file")
    # Nothing else is lost: the previous file and its result stay.
    assert "points file made.txt" in page.evaluate(SOURCE_JS)
    assert (page.evaluate(ALPHA_JS) == pytest.approx(alpha)
            and page.evaluate(RMS_JS) == pytest.approx(rms))


def test_two_browsers_have_independent_labs(browser, lab_server):
    a = open_lab(browser, lab_server.url, width=TEST_WIDTH, height=TEST_HEIGHT)
    b = open_lab(browser, lab_server.url, width=TEST_WIDTH, height=TEST_HEIGHT)
    try:
        set_slider(a, "alpha (px)", 1500)
        poll(a, ALPHA_JS, "Math.abs(x - 1500) < 15", "page A's alpha")
        set_slider(b, "noise sigma (px)", 0)
        poll(b, RMS_JS, "x < 1e-6", "page B's noise-free fit")
        assert b.evaluate(ALPHA_JS) == pytest.approx(970.0, rel=1e-6)
        assert a.evaluate(RMS_JS) > 0.1  # A still has its noise
        assert a.evaluate(ALPHA_JS) == pytest.approx(1500.0, rel=0.01)
    finally:
        a.close()
        b.close()
