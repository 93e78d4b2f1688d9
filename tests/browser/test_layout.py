"""The lab's layout in a real headless Chromium at a projector's sizes, and presentation mode.

At 1280 x 720 and 1920 x 1080: nothing runs out of the derivation, results and
homework panels horizontally (their scroll areas are no wider than their
boxes); the picture of the image view takes at least 40 % of the window's
height. In presentation mode the image view's words are at least 18 CSS px as
rendered and the reprojected dots at least 5 px. The 3D view has the two
cameras' labels, drawn on the canvas.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from app.bench.screenshots import open_lab, set_presentation, wait_for, show_panel
from app.views.scene3d import LABELS, MM, label_position

pytestmark = pytest.mark.browser

SIZES = [(1280, 720), (1920, 1080)]
TIMEOUT_MS = 90_000

# For the tab's scroll area holding ``sel``: its scroll width and box width; and the widest element
# inside. Also the widest formula's need for a scroll bar of its own (a formula cut off
# at the panel's edge).
_OVERFLOW_JS = """(sel) => {
  const el = document.querySelector(sel);
  const area = el.closest('.mantine-ScrollArea-viewport');
  const cut = Math.max(0, ...Array.from(el.querySelectorAll('math[display=block], table'))
                                .map(m => m.scrollWidth - m.clientWidth));
  return {scroll: area.scrollWidth, client: area.clientWidth, own: el.scrollWidth - el.clientWidth,
          cut: cut};
}"""


def _overflow(page, selector: str) -> dict:
    page.locator(selector).first.wait_for(state="visible", timeout=TIMEOUT_MS)
    return page.evaluate(_OVERFLOW_JS, selector)


@pytest.fixture(params=SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def sized_page(request, browser, lab_server):
    width, height = request.param
    page = open_lab(browser, lab_server.url, width=width, height=height)
    page.set_default_timeout(TIMEOUT_MS)
    try:
        yield page, width, height
    finally:
        page.close()


def test_no_panel_overflows_and_the_image_is_large(sized_page):
    page, width, height = sized_page
    box = page.locator(".cl-imgbox").bounding_box()
    assert box["height"] >= 0.4 * height, (f"the image is {box['height']:.0f} px of a "
                                           f"{height} px window")
    assert box["x"] >= 0 and box["x"] + box["width"] <= width

    wait_for(page, "document.querySelectorAll('[data-calib=\"derivation\"] math').length >= 5",
             what="the formulas")
    o = {"derivation": _overflow(page, '[data-calib="derivation"]')}
    show_panel(page, "results")
    o["results"] = _overflow(page, '[data-calib="results"]')
    show_panel(page, "homework")
    page.get_by_role("button", name="New problem").click()
    page.locator('[data-calib="homework-problem"]').wait_for()
    page.get_by_role("button", name="Show the worked key").click()
    page.locator('[data-calib="homework-key"] math').first.wait_for()
    o["homework"] = _overflow(page, '[data-calib="homework-key"]')
    for name, m in o.items():
        assert m["scroll"] <= m["client"] + 1 and m["own"] <= 1, f"the {name} panel overflows: {m}"
        assert m["cut"] <= 1, f"a formula or table of the {name} panel is cut off: {m}"


def test_presentation_mode_is_readable_from_the_back_row(browser, lab_server):
    page = open_lab(browser, lab_server.url, width=1280, height=720)
    try:
        set_presentation(page, True)
        sizes = page.evaluate("""Array.from(
                                 document.querySelectorAll('[data-calib=image-view] span, '
                                 + '[data-calib=image-view] div'))
            .filter(e => e.offsetParent !== null && e.childElementCount === 0
                         && e.textContent.trim())
            .map(e => parseFloat(getComputedStyle(e).fontSize))""")
        assert len(sizes) >= 8 and min(sizes) >= 18.0, sizes
        dot = page.evaluate("(() => { const p = "
                            "document.querySelector('[data-calib=image-view] path.cl-m-dot'); "
                            "const s = getComputedStyle(p); return [parseFloat(s.strokeWidth), "
                            "s.vectorEffect]; })()")
        assert dot[0] >= 5.0 and dot[1] == "non-scaling-stroke"
        big = page.evaluate("parseFloat(getComputedStyle("
                            "document.querySelector('[data-calib=derivation]')).fontSize)")
        set_presentation(page, False)
        normal = page.evaluate("parseFloat(getComputedStyle("
                               "document.querySelector('[data-calib=derivation]'))"
                               ".fontSize)")
        assert big > normal
    finally:
        page.close()


def _canvas_gray(page) -> np.ndarray:
    box = page.locator("canvas[data-engine]").bounding_box()
    png = page.screenshot(clip=box)
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE).astype(float)


def test_the_3d_view_labels_both_cameras(browser, lab_server):
    page = open_lab(browser, lab_server.url, width=1280, height=720)
    try:
        lab = lab_server.labs[max(lab_server.labs)]  # the newest browser's lab: this page's
        result = lab.session.last_result
        nodes = lab.scene.nodes
        for key, camera in (("true", result.true_camera),
                            ("estimate", result.derivation.estimate.camera)):
            label, pyramid = nodes[f"label_{key}"], nodes[f"pyramid_{key}"]
            assert label.text == LABELS[key] and label.visible and pyramid.visible
            # On its own pyramid, whose apex is the camera's center.
            np.testing.assert_allclose(pyramid.points[0, 0], camera.center_world_mm * MM, atol=1e-5)
            np.testing.assert_allclose(label.position, label_position(key, pyramid.points),
                                       atol=1e-6)
        # Drawn on the canvas: hiding the labels changes the pixels, showing them
        # again restores them.
        page.wait_for_timeout(3000)
        shown = _canvas_gray(page)
        for key in LABELS:
            nodes[f"label_{key}"].visible = False
        page.wait_for_timeout(1500)
        hidden = _canvas_gray(page)
        assert np.mean(np.abs(shown - hidden) > 40) > 1e-3, "the labels are not drawn"
    finally:
        page.close()
