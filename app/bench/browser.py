"""Bench section ``browser``: how often the 3D view redraws while a slider is dragged.

A real :class:`app.server.LabServer`, Debian's headless Chromium (software
WebGL: SwiftShader, as a classroom PC without a good GPU) at 1280 x 720. The
mouse drags the alpha slider back and forth for a few seconds; an init script
counts the animation frames in which the page issued WebGL draw calls (viser
renders on demand, so every such frame is one redraw of the 3D view) and the
long tasks (over 50 ms) the main thread ran. Reported: redraws per second
while dragging, the longest task, the canvas's size. Target: at least 10
redraws per second at 1280 x 720.

Skipped (one row saying so) without Chromium or Playwright.
"""

from __future__ import annotations

import os
import time

__all__ = ["run", "measure", "COUNTER_JS", "TARGET_REDRAWS_PER_SEC"]

TARGET_REDRAWS_PER_SEC = 10.0
SIZE = (1280, 720)

# Runs before the page's own scripts: every draw call marks the frame; a requestAnimationFrame
# loop of ours counts the frames so marked. PerformanceObserver records long tasks.
COUNTER_JS = """(() => {
  const w = window;
  w.__clDraws = 0; w.__clFrames = 0; w.__clLong = []; let drew = false;
  for (const proto of [w.WebGLRenderingContext && WebGLRenderingContext.prototype,
                       w.WebGL2RenderingContext && WebGL2RenderingContext.prototype]) {
    if (!proto) continue;
    for (const name of ['drawArrays', 'drawElements', 'drawArraysInstanced', 'drawElementsInstanced']) {
      const f = proto[name];
      if (!f) continue;
      proto[name] = function (...args) { drew = true; w.__clDraws++; return f.apply(this, args); };
    }
  }
  const tick = () => { if (drew) { w.__clFrames++; drew = false; } requestAnimationFrame(tick); };
  requestAnimationFrame(tick);
  try {
    new PerformanceObserver((list) => { for (const e of list.getEntries()) w.__clLong.push(e.duration); })
      .observe({entryTypes: ['longtask']});
  } catch (e) {}
})();"""  # noqa: E501

_READ_JS = "({frames: window.__clFrames, draws: window.__clDraws, long: window.__clLong.slice()})"


def _alpha_thumb(page):
    label = page.locator("[data-dock-region=right]").locator(
        'xpath=.//label[normalize-space(.)="alpha (px)"]').first
    label.wait_for(timeout=90_000)
    return page.locator(f'[id="{label.get_attribute("for")}"] [role="slider"]')


def measure(page, *, seconds: float = 4.0, step_px: float = 6.0) -> dict:
    """Drag the alpha slider for ``seconds``; redraws per second of the 3D view and the long tasks.

    The mouse moves ``step_px`` every 40 ms, back and forth over 20 steps, holding the button.
    """
    thumb = _alpha_thumb(page)
    thumb.scroll_into_view_if_needed()
    box = thumb.bounding_box()
    x0, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x0, y)
    page.mouse.down()
    before = page.evaluate(_READ_JS)
    start = time.perf_counter()
    i = 0
    while time.perf_counter() - start < seconds:
        k = i % 40
        page.mouse.move(x0 + step_px * (k if k < 20 else 40 - k), y)
        page.wait_for_timeout(40)
        i += 1
    after = page.evaluate(_READ_JS)
    elapsed = time.perf_counter() - start
    page.mouse.up()
    longs = after["long"][len(before["long"]):]
    canvas = page.evaluate("(() => { const c = document.querySelector('canvas[data-engine]'); "
                           "return c ? [c.width, c.height] : [0, 0]; })()")
    return {"redraws_per_sec": (after["frames"] - before["frames"]) / elapsed,
            "draw_calls_per_frame": (after["draws"] - before["draws"])
            / max(1, after["frames"] - before["frames"]),
            "long_tasks": len(longs), "longest_task_ms": max(longs, default=0.0),
            "canvas_px": f"{canvas[0]}x{canvas[1]}"}


def run(quick: bool) -> list[dict]:
    from .screenshots import CHROMIUM, launch, open_lab

    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return [{"case": "3D redraws while dragging", "n": 0, "note": "skipped: no playwright"}]
    if not os.path.exists(CHROMIUM):
        return [{"case": "3D redraws while dragging", "n": 0,
                 "note": f"skipped: no Chromium at {CHROMIUM}"}]
    from app.server import LabServer

    server = LabServer(host="127.0.0.1", port=0)
    rows = []
    try:
        with sync_playwright() as p:
            browser = launch(p)
            try:
                for present in (False, True):
                    page = browser.new_page(viewport={"width": SIZE[0], "height": SIZE[1]})
                    page.add_init_script(COUNTER_JS)
                    page = open_lab(browser, server.url, width=SIZE[0], height=SIZE[1], page=page)
                    if present:
                        page.get_by_label("presentation mode").check()
                    page.wait_for_timeout(3000)  # the first frames of software WebGL
                    m = measure(page, seconds=3.0 if quick else 6.0)
                    page.close()
                    rows.append({"case": f"3D redraws while dragging, {SIZE[0]}x{SIZE[1]}"
                                         + (", presentation" if present else ""),
                                 "n": 1, **m, "target_per_sec": TARGET_REDRAWS_PER_SEC,
                                 "load": os.getloadavg()[0]})
            finally:
                browser.close()
    finally:
        server.stop()
    return rows
