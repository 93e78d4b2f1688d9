"""The lab's setting in the address and local storage, in a real browser: a link opens it, a
reload keeps it."""

from __future__ import annotations

import pytest

from app.bench.screenshots import HIDE_TOASTS_CSS, wait_for

pytestmark = pytest.mark.browser

TIMEOUT_S = 90.0
ALPHA_JS = ("(() => { const c = Array.from(document.querySelectorAll('[data-calib=\"derivation\"] "
            "[data-name=\"alpha\"]')).pop(); return c ? Number(c.dataset.value) : NaN; })()")
METHOD_JS = ("(document.querySelector('[data-calib=\"derivation\"] [data-calib=\"method\"]') "
             "|| {}).textContent")


def _open(browser_page, url: str) -> None:
    browser_page.goto(url, wait_until="domcontentloaded", timeout=TIMEOUT_S * 1e3)
    browser_page.add_style_tag(content=HIDE_TOASTS_CSS)


def test_a_link_opens_its_setting_and_a_reload_keeps_it(browser, lab_server):
    context = browser.new_context(viewport={"width": 1280, "height": 720})
    page = context.new_page()
    try:
        _open(page, lab_server.url + "/?scene=two-faces&alpha=1234&method=m34&sigma_px=0")
        wait_for(page, f"(() => {{ const a = {ALPHA_JS}; return Math.abs(a - 1234) < 1e-3 && "
                       f"{METHOD_JS} === 'm34'; }})()", TIMEOUT_S, "the link's setting")
        # the address now holds the lab's own text of it, and local storage too
        stored = page.evaluate("localStorage.getItem('calib-lab-setting')")
        assert "alpha=1234" in stored and "method=m34" in stored and page.url.endswith("?" + stored)
        # a reload of the bare address: local storage brings the setting back
        _open(page, lab_server.url + "/")
        wait_for(page, f"(() => {{ const a = {ALPHA_JS}; return Math.abs(a - 1234) < 1e-3; }})()",
                 TIMEOUT_S, "the stored setting after a reload")
        assert page.evaluate(METHOD_JS) == "m34"
    finally:
        context.close()


def test_a_bad_link_says_so_and_the_lab_runs(browser, lab_server):
    context = browser.new_context(viewport={"width": 1280, "height": 720})
    page = context.new_page()
    try:
        _open(page, lab_server.url + "/?alpha=many&wings=2")
        wait_for(page, "(document.querySelector('[data-calib=\"alert\"]') || {}).textContent || ''",
                 TIMEOUT_S, "the message about the bad setting")
        wait_for(page, f"(() => {{ const a = {ALPHA_JS}; return Math.abs(a - 970) < 20; }})()",
                 TIMEOUT_S, "the default lab")
    finally:
        context.close()
