"""The Experiment panel's tick labels as the back row sees them: >= 12 px, >= 18 px presenting.

The figure is an image scaled to its panel: a tick label's height on the screen is its size in
the figure (``calib.study.plot.tick_size_pt`` at the figure's DPI) times the scale the page
draws the image at, read from the image's box against its natural width.
"""

from __future__ import annotations

import pytest

from app.bench.screenshots import open_lab, show_panel, wait_for
from calib.study.plot import DPI, tick_size_pt

pytestmark = pytest.mark.browser

_IMAGE_JS = """() => {
  const img = [...document.querySelectorAll('img')].filter(e => e.offsetParent !== null
      && e.naturalWidth > 300).sort((a, b) => b.naturalWidth - a.naturalWidth)[0];
  return img ? [img.getBoundingClientRect().width, img.naturalWidth,
                img.getBoundingClientRect().bottom, img.src.length, img.src.slice(-200)] : null;
}"""


def _tick_px(page, present: bool) -> tuple[float, float, str]:
    shown_px, natural_px, bottom, _, src = page.evaluate(_IMAGE_JS)
    return tick_size_pt(present=present) * DPI / 72 * shown_px / natural_px, bottom, src


def test_the_experiments_ticks_are_read_from_the_back_row(browser, lab_server):
    """12 px or more normally; presentation mode swaps in its own figure, ticks 18 px or more."""
    context = browser.new_context(viewport={"width": 1280, "height": 720})
    page = open_lab(browser, lab_server.url + "/", page=context.new_page())
    try:
        show_panel(page, "experiment")
        page.get_by_role("button", name="Run experiment", exact=True).first.click()
        wait_for(page, "document.querySelector('[data-calib=experiment-status]')?.dataset.state"
                       " === 'done'", timeout_s=240, what="the experiment")
        page.wait_for_timeout(800)
        normal_px, bottom, normal_src = _tick_px(page, present=False)
        assert normal_px >= 12.0 and bottom <= 721, (normal_px, bottom)
        page.get_by_label("presentation mode").click()
        wait_for(page, "document.querySelector('[data-calib=page-style]')?.dataset.present"
                       " === 'true'", what="presentation mode")
        show_panel(page, "experiment")
        page.wait_for_timeout(800)
        present_px, bottom, present_src = _tick_px(page, present=True)
        assert present_src != normal_src  # presentation mode's own figure is shown
        assert present_px >= 18.0 and bottom <= 721, (present_px, bottom)
    finally:
        context.close()
