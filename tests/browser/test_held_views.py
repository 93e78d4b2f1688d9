"""While a control moves, in a real headless Chromium at 1280 x 380: what a draft holds is
explained in view.

Refine's influence lists wait for the control to rest (``app.lab.session``): they
are dimmed under one line. Scrolled down the Results panel past the lists' top
(a window low enough that the panel on stage scrolls), the line stays at the top
of the panel; the image's legend keeps its entry for the rings, waiting, so the
panel does not change height when a drag starts.
"""

from __future__ import annotations

import threading

import pytest

from app.bench.screenshots import open_lab, wait_for, show_panel
from app.views.html_view import HELD_NOTE

pytestmark = pytest.mark.browser

TIMEOUT_MS = 90_000

# The held note's and the held view's rectangles against their scroll area's, after the view's last
# row was scrolled into view at the area's bottom.
_SCROLLED_JS = """() => {
  const held = document.querySelector('[data-calib="held"]');
  const rows = held.querySelectorAll('.cl-held-body tr');
  rows[rows.length - 1].scrollIntoView({block: 'end'});
  const area = held.closest('.mantine-ScrollArea-viewport').getBoundingClientRect();
  const note = held.querySelector('.cl-held-note span').getBoundingClientRect();
  return {area_top: area.top, area_bottom: area.bottom, note_top: note.top, note_bottom: note.bottom,
          held_top: held.getBoundingClientRect().top};
}"""  # noqa: E501

# The image legend's first line: its height (px) and its words.
_LEGEND_JS = """() => {
  const el = document.querySelector('[data-calib="image-view"] .cl-legend-marks');
  return [el.getBoundingClientRect().height, el.innerText];
}"""


def test_the_held_line_stays_in_view_and_the_legend_keeps_its_place(browser, lab_server):
    page = open_lab(browser, lab_server.url + "?method=refine&sigma_px=0.5", width=1280, height=380)
    page.set_default_timeout(TIMEOUT_MS)
    stop = threading.Event()
    try:
        show_panel(page, "image")
        lab = list(lab_server.labs.values())[-1]
        assert lab.session.wait_idle(60)
        rest_height, rest_text = page.evaluate(_LEGEND_JS)
        show_panel(page, "results")
        wait_for(page, "document.querySelector('[data-calib=\"influence\"]') !== null",
                 what="the influence lists")
        assert "pulls the fit most (" in rest_text and "(…)" not in rest_text

        def drag() -> None:
            k = 0
            while not stop.is_set():
                lab.update(alpha=980.0 + k)
                k += 1
                stop.wait(0.04)

        mover = threading.Thread(target=drag, daemon=True)
        mover.start()
        wait_for(page, "document.querySelector('[data-calib=\"held\"]') !== null",
                 what="a held view")
        assert HELD_NOTE in page.locator('[data-calib="held"]').first.inner_text()
        box = page.evaluate(_SCROLLED_JS)
        # the view's top (and the line's place in it) is scrolled away
        assert box["held_top"] < box["area_top"]
        assert (box["area_top"] - 1 <= box["note_top"]
                and box["note_bottom"] <= box["area_bottom"] + 1), box
        show_panel(page, "image")
        wait_for(page, f"({_LEGEND_JS})()[1].includes('(…)')", what="the legend's waiting entry")
        assert page.evaluate(_LEGEND_JS)[0] == rest_height
    finally:
        stop.set()
        page.close()
