"""Screenshots of a lesson step and of refine's two maps, from headless Chromium.

``python -m app.bench.lesson_screenshots --out docs`` writes, at 1280 x 720 and
1920 x 1080: ``lesson-WxH.png`` (the whole page on ``serve --lesson
degenerate-rigs``, at the step that flattens the rig to 30 %) and
``maps-WxH.png`` (the Results tab's instruments with the method refine); and
``maps.png``, the two maps alone (the same HTML on a page of its own).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from app.bench.screenshots import launch, open_lab, show_panel

LESSON = "degenerate-rigs"
SIZES = ((1280, 720), (1920, 1080))


def _lab(server):
    return max(server.labs.values(), key=lambda lab: lab.client.client_id)


def _to_step(page, step: int) -> None:
    page.locator('[data-calib="lesson"][data-step="1"]').wait_for(timeout=90_000)
    for k in range(2, step + 1):
        page.get_by_role("button", name="Next ▶", exact=True).click()
        page.locator(f'[data-calib="lesson"][data-step="{k}"]').wait_for(timeout=90_000)


def _maps_alone(browser, result, path: Path) -> Path:
    """The instruments' HTML of ``result`` on a page of its own, with the lab's CSS (the
    two maps in full)."""
    from app.views import instruments_view
    from app.views.style import PAGE_CSS

    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.set_content(f"<style>{PAGE_CSS} body {{ margin: 12px; max-width: 760px; }}</style>"
                     f"{instruments_view.render_html(result)}")
    page.locator('[data-calib="instruments"]').screenshot(path=str(path))
    page.close()
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs")
    parser.add_argument("--step", type=int, default=6, help="the lesson's step to show (1-based)")
    args = parser.parse_args(argv)
    from playwright.sync_api import sync_playwright

    from app.server import LabServer

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    server = LabServer(host="127.0.0.1", port=0, lesson=LESSON)
    files = []
    try:
        with sync_playwright() as p:
            browser = launch(p)
            try:
                for w, h in SIZES:
                    page = open_lab(browser, server.url, width=w, height=h)
                    _to_step(page, args.step)
                    time.sleep(3.0)  # the 3D canvas's first frames (software WebGL)
                    files.append(out / f"lesson-{w}x{h}.png")
                    page.screenshot(path=str(files[-1]))
                    lab = _lab(server)
                    lab.session.submit(
                        lambda: lab.apply_state(lab.session.state.replace(method="refine")))
                    show_panel(page, "results")
                    page.locator('[data-calib="instruments"][data-available="true"]').wait_for(
                        timeout=90_000)
                    page.locator('[data-calib="instruments"] h3').first.scroll_into_view_if_needed()
                    time.sleep(1.0)
                    files.append(out / f"maps-{w}x{h}.png")
                    page.screenshot(path=str(files[-1]))
                    if (w, h) == SIZES[-1]:
                        files.append(_maps_alone(browser, lab.session.last_result,
                                                 out / "maps.png"))
                    page.close()
            finally:
                browser.close()
    finally:
        server.stop()
    for f in files:
        print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
