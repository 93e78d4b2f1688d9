"""Screenshots of the lab from a real headless Chromium, for ``docs/``.

    python -m app.bench.screenshots [--out docs] [--width 1920 --height 1080]

Starts a lab server in-process on a free port, opens it in Debian's Chromium
(``/usr/bin/chromium``, software WebGL), waits until the derivation has numbers,
and writes ``lab-derivation.png`` and ``lab-image.png`` (at ``--width`` x
``--height``), then the classroom sizes: ``lab-1280.png`` (1280 x 720),
``lab-1920.png`` (1920 x 1080) and both in presentation mode
(``lab-present-*.png``: presentation mode's stage, the image beside the derivation), and
at 1280 x 720 in presentation mode the derivation alone and the 3D view alone on the stage
(``stage-*.png``). The browser helpers here are shared with ``tests/browser``.

    python -m app.bench.screenshots --class-only [--students 30]

writes ``class-lecturer.png`` (1920 x 1080): a class server whose students are
headless websocket clients (:mod:`app.bench.headless_client`), each lab solving
the lecturer's camera with its own noise when the lecturer (in Chromium) starts
a round; the lecturer's Class experiment tab then pools the students' estimates.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

__all__ = ["CHROMIUM", "LAUNCH_ARGS", "SHOTS", "launch", "open_lab", "wait_for", "visible_rect",
           "set_presentation", "show_panel", "shoot_sizes", "STAGE_SHOTS", "shoot_class",
           "text_box", "lead", "main"]

CHROMIUM = os.environ.get("CALIB_LAB_CHROMIUM", "/usr/bin/chromium")
# What Chromium needs as root in a container without a GPU (see the viser notes).
LAUNCH_ARGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--no-first-run", "--disable-dev-shm-usage"]
# Hides viser's "software WebGL" toast, which would cover part of a screenshot.
HIDE_TOASTS_CSS = ".mantine-Notifications-root { display: none !important; }"
# A loaded 2-core machine can take long to start a browser and render: waits are generous.
READY_TIMEOUT_S = 90.0
# Window height for the derivation's screenshot (the left column then holds eqs. 1-9).
DERIVATION_SHOT_HEIGHT = 3000


def launch(playwright, *, headless: bool = True):
    """Launch the system Chromium (Playwright cannot download browsers here)."""
    return playwright.chromium.launch(executable_path=CHROMIUM, headless=headless, args=LAUNCH_ARGS)


def wait_for(page, js: str, timeout_s: float = READY_TIMEOUT_S, what: str = "the page"):
    """Poll ``js`` (an expression) in the page until it is truthy; returns its value.

    A timeout is a ``TimeoutError`` that says what was awaited.
    """
    from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

    try:
        handle = page.wait_for_function(js, timeout=timeout_s * 1e3, polling=200)
    except PlaywrightTimeoutError:
        raise TimeoutError(f"{what} was not ready after {timeout_s:g} s") from None
    return handle.json_value()


def open_lab(browser, url: str, *, width: int = 1920, height: int = 1080, page=None):
    """A new page (or ``page``) on ``url``, ready: the image view shows a computed result."""
    page = page if page is not None else browser.new_page(
        viewport={"width": width, "height": height})
    page.goto(url, wait_until="domcontentloaded", timeout=READY_TIMEOUT_S * 1e3)
    page.add_style_tag(content=HIDE_TOASTS_CSS)
    wait_for(page, "document.querySelector('[data-calib=\"image-view\"][data-rms]') !== null")
    return page


# The part of an element that is on screen: its box cut by every scrolling ancestor and the window.
_VISIBLE_RECT_JS = """(sel) => {
  const el = document.querySelector(sel);
  let r = el.getBoundingClientRect();
  let box = {l: r.left, t: r.top, r: r.right, b: r.bottom};
  for (let p = el.parentElement; p; p = p.parentElement) {
    const st = getComputedStyle(p);
    if (st.overflowY !== 'visible' || st.overflowX !== 'visible') {
      const q = p.getBoundingClientRect();
      box = {l: Math.max(box.l, q.left), t: Math.max(box.t, q.top), r: Math.min(box.r, q.right),
             b: Math.min(box.b, q.bottom)};
    }
  }
  box = {l: Math.max(box.l, 0), t: Math.max(box.t, 0), r: Math.min(box.r, innerWidth),
         b: Math.min(box.b, innerHeight)};
  return {x: box.l, y: box.t, width: Math.max(1, box.r - box.l),
          height: Math.max(1, box.b - box.t)};
}"""


def visible_rect(page, selector: str) -> dict:
    """{x, y, width, height} of the on-screen part of ``selector`` (CSS pixels)."""
    return page.evaluate(_VISIBLE_RECT_JS, selector)


def _shoot(page, out: Path, selector: str | None = None) -> Path:
    if selector is None:
        page.screenshot(path=str(out))
    else:
        page.screenshot(path=str(out), clip=visible_rect(page, selector))
    return out


# The classroom's sizes: (file suffix, width, height, presentation mode).
SHOTS = (("1280", 1280, 720, False), ("1920", 1920, 1080, False), ("present-1280", 1280, 720, True),
         ("present-1920", 1920, 1080, True))


def set_presentation(page, on: bool) -> None:
    """Tick or clear the page's presentation-mode switch and wait for its CSS."""
    box = page.get_by_label("presentation mode")
    if box.is_checked() != on:
        box.click()
    wait_for(page, "document.querySelector('[data-calib=page-style]')?.dataset.present "
                   f"=== '{str(on).lower()}'",
             what="presentation mode")


def show_panel(page, key: str) -> None:
    """Put the panel ``key`` (app.views.stage: "results", "derivation", ...) on stage and wait for
    it."""
    from app.views.stage import LABELS

    page.get_by_role("button", name=LABELS[key], exact=True).first.click()
    wait_for(page, f"document.querySelector('[data-calib=page-style]')?.dataset.stage === '{key}'",
             what=f"the stage {key}")


# The stage at a projector's size, presentation mode: (file name, stage).
STAGE_SHOTS = (("stage-derivation-1280.png", "derivation"), ("stage-3d-1280.png", "3d"))


def shoot_sizes(browser, url: str, out: Path) -> list[Path]:
    """``lab-<size>.png`` for every entry of :data:`SHOTS` (each mode's own stage), then
    :data:`STAGE_SHOTS`."""
    files = []
    for suffix, width, height, present in SHOTS:
        page = open_lab(browser, url, width=width, height=height)
        try:
            set_presentation(page, present)
            time.sleep(3.0)  # let the 3D canvas draw its first frames (software WebGL)
            files.append(_shoot(page, out / f"lab-{suffix}.png"))
            if present and width == 1280:
                for name, key in STAGE_SHOTS:
                    show_panel(page, key)
                    time.sleep(3.0)
                    files.append(_shoot(page, out / name))
        finally:
            page.close()
    return files


def text_box(page, label: str, under: str = ""):
    """A text input by its label (viser 1.1.1 does not tie the two for ``get_by_label``).

    ``page`` may be a locator, with ``under="."`` to search only inside it.
    """
    return page.locator(f'xpath={under}//label[normalize-space(.)="{label}"]/ancestor::div'
                        f'[contains(@class, "mantine-Flex-root")][1]'
                        ).locator("input, textarea").first


def lead(page, token: str, timeout_s: float = READY_TIMEOUT_S) -> None:
    """Type the lecturer's token in a class page and wait for the lecturer's panel (its Lead
    tab)."""
    page.get_by_text("I am the lecturer", exact=True).first.click()
    text_box(page, "lecturer token").fill(token)
    page.wait_for_timeout(300)  # text boxes: the value arrives before the click
    page.get_by_role("button", name="Enter", exact=True).first.click()
    page.get_by_role("button", name="Class", exact=True).wait_for(timeout=timeout_s * 1e3)
    show_panel(page, "class")  # the lecturer's views are on the stage
    page.get_by_role("tab", name="Lead", exact=True).wait_for(timeout=timeout_s * 1e3)


def shoot_class(browser, out: Path, students: int = 30, sigma_px: float = 1.0) -> Path:
    """``class-lecturer.png``: the lecturer's pooled round over ``students`` headless students'
    estimates."""
    from app.bench.headless_client import HeadlessClient
    from app.classroom import Classroom
    from app.server import LabServer

    classroom = Classroom()
    server = LabServer(host="127.0.0.1", port=0, classroom=classroom)
    clients = []
    try:
        page = open_lab(browser, server.url, width=1920, height=1080)
        clients = [HeadlessClient(server.port) for _ in range(students)]
        lead(page, classroom.token)
        page.get_by_role("tab", name="Lead", exact=True).first.click()
        wait_for(page, "document.querySelector('[data-calib=\"class-counts\"]"
                       f"[data-connected=\"{students}\"]')",
                 what=f"{students} students connected")
        box = page.locator("[data-dock-region=right]").locator(
            'xpath=.//label[normalize-space(.)="noise sigma (px)"]').first
        number = page.locator(f'[id="{box.get_attribute("for")}"] + div input')
        number.fill(f"{sigma_px:g}")
        number.press("Enter")
        lecturer = next(lab for lab in server.labs.values() if lab.lecturer is not None)
        deadline = time.monotonic() + READY_TIMEOUT_S
        while lecturer.session.state.sigma_px != sigma_px or not lecturer.session.wait_idle(1.0):
            if time.monotonic() > deadline:
                raise TimeoutError("the lecturer's noise was not applied")
        page.get_by_role("button", name="Start a class experiment round", exact=True).first.click()
        page.get_by_role("tab", name="Class experiment", exact=True).first.click()
        wait_for(page, "document.querySelector('[data-calib=\"class-pool\"]"
                       "[data-param=\"alpha\"]')?.dataset.n "
                       f"=== '{students}'", READY_TIMEOUT_S * 2,
                 f"the pooled round of {students} students")
        time.sleep(3.0)  # the 3D canvas's frames (software WebGL)
        return _shoot(page, out / "class-lecturer.png")
    finally:
        for c in clients:
            c.close()
        server.stop()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs")
    parser.add_argument("--width", type=int, default=1920)
    parser.add_argument("--height", type=int, default=1080)
    parser.add_argument("--sizes-only", action="store_true",
                        help="only the classroom sizes (lab-<size>.png)")
    parser.add_argument("--class-only", action="store_true",
                        help="only the class's screenshot (class-lecturer.png), with --students "
                             "headless students")
    parser.add_argument("--students", type=int, default=30)
    args = parser.parse_args(argv)
    from playwright.sync_api import sync_playwright

    from app.server import LabServer

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.class_only:
        with sync_playwright() as p:
            browser = launch(p)
            try:
                print(f"wrote {shoot_class(browser, out, args.students)}")
            finally:
                browser.close()
        return 0
    server = LabServer(host="127.0.0.1", port=0)
    files = []
    try:
        with sync_playwright() as p:
            browser = launch(p)
            try:
                files += shoot_sizes(browser, server.url, out)
                if not args.sizes_only:
                    page = open_lab(browser, server.url, width=args.width, height=args.height)
                    show_panel(page, "image")
                    time.sleep(3.0)
                    files.append(_shoot(page, out / "lab-image.png", '[data-calib="image-view"]'))
                    # The derivation is long: a tall window shows more of it at once.
                    show_panel(page, "derivation")
                    page.set_viewport_size({"width": args.width, "height": DERIVATION_SHOT_HEIGHT})
                    time.sleep(2.0)
                    files.append(_shoot(page, out / "lab-derivation.png",
                                        '[data-calib="derivation"]'))
            finally:
                browser.close()
    finally:
        server.stop()
    for f in files:
        print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
