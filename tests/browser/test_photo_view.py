"""The Photo tab in a real headless Chromium: off by default, on with the switch, following the
sliders.

Truth: the page itself (the view's state attributes, the pixels Chromium drew)
and the lab's own compute for the camera the page was set to.
"""

from __future__ import annotations

import cv2
import numpy as np

from app.bench.screenshots import visible_rect, wait_for, show_panel

from .test_lab_browser import TIMEOUT_S, choose, set_slider

VIEW = '[data-calib="photo-view"]'
PHOTO_STATE_JS = f"(document.querySelector('{VIEW}') || {{dataset: {{}}}}).dataset.photo"
IMAGE_HREF_JS = (f"(document.querySelector('{VIEW} image') || {{getAttribute: () => ''}})"
                 ".getAttribute('href')")


def _poll(page, js: str, cond: str, what: str):
    return wait_for(page, f"(() => {{ const x = {js}; return ({cond}) ? x : false; }})()",
                    TIMEOUT_S, what)


def test_the_photo_tab_turns_on_shows_the_photograph_and_follows_alpha(page):
    show_panel(page, "photo")
    assert _poll(page, PHOTO_STATE_JS, "x === 'off'", "the Photo view's line") == "off"
    assert "calibrate from" in page.locator(VIEW).inner_text()

    choose(page, "calibrate from", "the photograph's dots")
    _poll(page, PHOTO_STATE_JS, "x === 'on'", "the Photo view")
    n = int(page.locator(VIEW).get_attribute("data-n"))
    assert n == 512  # the two-faces rig's every dot, found and matched
    # The image view now shows the photo's points: the same count.
    assert int(page.locator('[data-calib="image-view"]').get_attribute("data-n")) == n

    # The photograph is drawn: its region of the screen is not blank.
    page.locator(f"{VIEW} svg").first.scroll_into_view_if_needed()
    rect = visible_rect(page, f'{VIEW} [data-calib="photo-svg"]')
    shot = cv2.imdecode(np.frombuffer(page.screenshot(), np.uint8), cv2.IMREAD_GRAYSCALE)
    x, y, w, h = (int(round(rect[k])) for k in ("x", "y", "width", "height"))
    assert w > 100 and h > 50 and shot[y:y + h, x:x + w].std() > 20

    # A slider moves the camera: a new photograph is sent.
    before = page.evaluate(IMAGE_HREF_JS)
    set_slider(page, "alpha (px)", 1100)
    _poll(page, IMAGE_HREF_JS, f"x && x.length > 100 && x !== {before!r}",
          "a new photograph after alpha")

    choose(page, "calibrate from", "projections + noise")
    _poll(page, PHOTO_STATE_JS, "x === 'off'", "the Photo view off again")
