"""A lab server in-process on a free port, and Debian's headless Chromium driven by Playwright.

Fixtures always shut the browser and the server down. Every wait is a poll
with a generous timeout (a loaded 2-core machine); nothing asserts on timing.
"""

from __future__ import annotations

import os

import pytest

from app.bench.screenshots import CHROMIUM, HIDE_TOASTS_CSS, launch, open_lab

# A smaller window than a projector's: software WebGL redraws every pixel on the CPU.
TEST_WIDTH, TEST_HEIGHT = 1280, 800


def pytest_collection_modifyitems(items):
    for item in items:
        if "tests/browser/" in str(item.fspath).replace(os.sep, "/"):
            item.add_marker(pytest.mark.browser)


@pytest.fixture(scope="module")
def lab_server():
    from app.server import LabServer

    server = LabServer(host="127.0.0.1", port=0)
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"no Chromium at {CHROMIUM} "
                    "(apt-get install chromium, or set CALIB_LAB_CHROMIUM)")
    sync_api = pytest.importorskip("playwright.sync_api")
    pw = sync_api.sync_playwright().start()
    try:
        b = launch(pw)
        try:
            yield b
        finally:
            b.close()
    finally:
        pw.stop()


@pytest.fixture
def page(browser, lab_server):
    p = open_lab(browser, lab_server.url, width=TEST_WIDTH, height=TEST_HEIGHT)
    try:
        yield p
    finally:
        p.close()


__all__ = ["HIDE_TOASTS_CSS", "TEST_WIDTH", "TEST_HEIGHT"]
