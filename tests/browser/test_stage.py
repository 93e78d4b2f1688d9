"""The projector's stage in a real headless Chromium, at 1280 x 720, 1366 x 768 and 1920 x 1080.

One page per size and mode (normal, presentation), the methods switched in it:

- with the derivation on stage, at least three complete formulas before any
  scrolling (MathML elements whose whole box lies inside the window and inside
  every ancestor that clips), for every method; no MathML element anywhere is
  cut by an ancestor that hides overflow without scrolling, nor by its own
  scroll box (a formula is shrunk to fit, never cut);
- the image view's box is the same before and after every panel was on stage;
- a lesson's step text lies inside the window with the lesson on stage;
- presentation mode and the staged panel survive a reload; a key puts a panel on stage;
- the Hand-ins sort by a click on a heading and keep that order when sent anew;
- in presentation mode at 1280 x 720, control labels, panel names, buttons and
  the 3D labels are at least 20 px (the 3D labels are drawn on the canvas: their
  size is viser's screen em, 12 CSS px, times the label's scale).
"""

from __future__ import annotations

import pytest

from app.bench.screenshots import open_lab, wait_for
from app.views import stage

pytestmark = pytest.mark.browser

SIZES = [(1280, 720), (1366, 768), (1920, 1080)]
METHODS = ("homogeneous", "m34", "radial", "refine")
TIMEOUT_MS = 90_000
# viser 1.1.1's client: a screen-sized label's em is 12 CSS px times its font_screen_scale
# (client/src/label/LabelRenderer.tsx, SCREEN_EM_CSS_PX).
VISER_LABEL_EM_PX = 12.0

# Every MathML element: its box, whether it lies inside the window and every clipping ancestor
# (complete), and whether an ancestor that hides overflow without scrolling cuts it (or it cuts
# itself).
_FORMULAS_JS = """() => {
  const out = [];
  for (const m of document.querySelectorAll('math')) {
    if (m.offsetParent === null && getComputedStyle(m).position !== 'fixed') continue;
    const r = m.getBoundingClientRect();
    if (r.width === 0 && r.height === 0) continue;
    let inside = r.left >= -0.5 && r.top >= -0.5 && r.right <= innerWidth + 0.5 \
&& r.bottom <= innerHeight + 0.5;
    let cut = m.parentElement.closest('math') === null && m.scrollWidth > m.clientWidth + 1
              && getComputedStyle(m).display !== 'inline';
    let nearest = true;
    for (let p = m.parentElement; p; p = p.parentElement) {
      const st = getComputedStyle(p);
      if (st.overflowX === 'visible' && st.overflowY === 'visible') continue;
      const q = p.getBoundingClientRect();
      const within = r.left >= q.left - 0.5 && r.right <= q.right + 0.5 && r.top >= q.top - 0.5
                     && r.bottom <= q.bottom + 0.5;
      inside = inside && within;
      const scrolls = /(auto|scroll)/.test(st.overflowX + st.overflowY);
      if (nearest && !within && !scrolls) cut = true;
      nearest = false;
    }
    out.push({inside, cut, text: m.textContent.slice(0, 40)});
  }
  return out;
}"""

_FONT_JS = """(sel) => Array.from(document.querySelectorAll(sel))
  .filter(e => e.offsetParent !== null && e.textContent.trim() \
&& e.getBoundingClientRect().width > 0)
  .map(e => [e.textContent.trim().slice(0, 30), parseFloat(getComputedStyle(e).fontSize)])"""


def _box(page, selector: str) -> dict:
    page.locator(selector).first.wait_for(state="visible")
    return page.locator(selector).first.bounding_box()


def _lab(lab_server):
    return lab_server.labs[max(lab_server.labs)]  # the newest browser's: this page's


def _stage(page, key: str) -> None:
    page.get_by_role("button", name=stage.LABELS[key], exact=True).first.click()
    wait_for(page, f"document.querySelector('[data-calib=page-style]')?.dataset.stage === '{key}'",
             what=f"the stage {key}")
    page.wait_for_timeout(400)  # the formulas are fitted on the next frame


def _method(page, lab, method: str) -> None:
    lab.update(method=method)
    wait_for(page, f"document.querySelector('[data-calib=derivation][data-method={method}]')"
             " !== null",
             what=f"the derivation of {method}")
    page.wait_for_timeout(600)


@pytest.fixture(params=[(w, h, present) for w, h in SIZES for present in (False, True)],
                ids=lambda p: f"{p[0]}x{p[1]}-{'present' if p[2] else 'normal'}")
def staged(request, browser, lab_server):
    width, height, present = request.param
    context = browser.new_context(viewport={"width": width, "height": height})
    page = open_lab(browser, lab_server.url + "/", page=context.new_page())
    page.set_default_timeout(TIMEOUT_MS)
    page.evaluate("localStorage.clear()")
    if present:
        page.get_by_label("presentation mode").click()
        wait_for(page, "document.querySelector('[data-calib=page-style]')?.dataset.present"
                 " === 'true'",
                 what="presentation mode")
    try:
        yield page, width, height, present
    finally:
        context.close()


def test_the_stage_at_a_projectors_size(staged, lab_server):
    page, width, height, present = staged
    lab = _lab(lab_server)
    first = lab.stage
    assert first == stage.default(present)
    _stage(page, first)
    image_before = _box(page, ".cl-imgbox")

    # The derivation on stage: three whole formulas in sight for every method, none cut anywhere.
    _stage(page, "derivation")
    for method in METHODS:
        _method(page, lab, method)
        formulas = page.evaluate(_FORMULAS_JS)
        whole = [f for f in formulas if f["inside"]]
        assert len(whole) >= 3, f"{method}: {len(whole)} whole formulas in sight: {formulas[:6]}"
        cut = [f for f in formulas if f["cut"]]
        assert not cut, f"{method}: formulas cut off: {cut}"
    _method(page, lab, "homogeneous")

    # Every panel on stage in turn, then the first stage again: the image view has its box back.
    for key in lab.stages:
        _stage(page, key)
        assert not [f for f in page.evaluate(_FORMULAS_JS)
                    if f["cut"]], f"a formula is cut on stage {key}"
    _stage(page, first)
    assert _box(page, ".cl-imgbox") == pytest.approx(image_before, abs=1.0)

    # A lesson on stage: its step's text in the window.
    _stage(page, "lessons")
    page.get_by_role("button", name="Open the lesson", exact=True).click()
    page.locator('[data-calib="lesson"][data-step="1"]').wait_for()
    text = _box(page, '[data-calib="lesson-step-title"] + *')
    assert (text["y"] >= 0 and text["y"] + text["height"] <= height
            and text["x"] + text["width"] <= width), text

    # Presentation mode and the stage come back after a reload.
    _stage(page, "results")
    wait_for(page, "location.search.includes('stage=results')", what="the stage in the address")
    page.reload(wait_until="domcontentloaded")
    wait_for(page, "document.querySelector('[data-calib=page-style]')?.dataset.stage === 'results'",
             what="the stage after the reload")
    assert page.get_by_label("presentation mode").is_checked() == present
    assert page.locator('[data-calib="results"]').first.is_visible()
    assert not page.locator(".cl-imgbox").first.is_visible()


def test_presentation_words_reach_the_back_row(browser, lab_server):
    context = browser.new_context(viewport={"width": 1280, "height": 720})
    page = open_lab(browser, lab_server.url + "/", page=context.new_page())
    try:
        page.get_by_label("presentation mode").click()
        wait_for(page, "document.querySelector('[data-calib=page-style]')?.dataset.present"
                 " === 'true'",
                 what="presentation mode")
        page.wait_for_timeout(500)
        for what, sel in (("control labels", "[data-dock-region=right] label"),
                          ("control values", "[data-dock-region=right] input"),
                          ("panel names", "[data-dock-tab]"),
                          ("buttons", "[data-dock-region=right] button .mantine-Button-label")):
            sizes = page.evaluate(_FONT_JS, sel)
            if what == "control values":
                sizes = page.evaluate("""(sel) => Array.from(document.querySelectorAll(sel))
                    .filter(e => e.offsetParent !== null)\
.map(e => [e.value, parseFloat(getComputedStyle(e).fontSize)])""",
                                      sel)
            assert len(sizes) >= 2, f"no {what} found"
            small = [s for s in sizes if s[1] < 20.0]
            assert not small, f"{what} under 20 px: {small}"
        lab = _lab(lab_server)
        for key in ("true", "estimate"):
            assert lab.scene.nodes[f"label_{key}"].font_screen_scale * VISER_LABEL_EM_PX >= 20.0
        # One key away: 5 puts the 3D view on stage (its button is the fifth), 4 the derivation.
        for press, key in (("5", "3d"), ("4", "derivation")):
            page.keyboard.press(press)  # the focus is still on the presentation-mode box
            wait_for(page, f"document.querySelector('[data-calib=page-style]')?.dataset.stage"
                     f" === '{key}'",
                     what=f"key {press}")
    finally:
        context.close()


def test_the_hand_ins_sort_by_a_heading_and_keep_their_order_when_sent_anew(browser, lab_server):
    from app.classroom.lecturer_panel import homework_html
    from calib.homework.grade import GradeRow

    rows = [GradeRow(name, f"{name}.json", f"p{i}", "dlt", None, "")
            for i, name in enumerate(("Cleo", "Ada", "Bo"))]
    page = open_lab(browser, lab_server.url + "/", width=1280, height=720)
    try:
        lab = _lab(lab_server)
        with lab.stage_panel("class").add_tab("Hand-ins"):  # as the lecturer's views are made
            table = lab.client.gui.add_html(homework_html(rows, missing=("Dan",)))
        _stage(page, "class")
        box = _box(page, "table[data-sortable=hand-ins]")
        assert box["width"] >= 0.6 * 1280  # the class's table has the stage's width
        names_js = ("Array.from(document.querySelectorAll("
                    "'table[data-sortable=hand-ins] tr[data-sort-row]'))"
                    ".map(r => r.cells[0].textContent)")
        wait_for(page, f"{names_js}.length === 4", what="the table")
        # as sent: the missing one last
        assert page.evaluate(names_js) == ["Cleo", "Ada", "Bo", "Dan"]
        page.locator("table[data-sortable=hand-ins] th", has_text="name").click()
        wait_for(page, f"{names_js}.join() === 'Ada,Bo,Cleo,Dan'", what="sorted by name")
        page.locator("table[data-sortable=hand-ins] th", has_text="name").click()
        wait_for(page, f"{names_js}.join() === 'Dan,Cleo,Bo,Ada'",
                 what="sorted by name the other way")
        table.content = homework_html(rows + [GradeRow("Eve", "e.json", "p9", "dlt", None, "")],
                                      missing=("Dan",))
        wait_for(page, f"{names_js}.join() === 'Eve,Dan,Cleo,Bo,Ada'",
                 what="the order kept for a new table")
    finally:
        page.close()
