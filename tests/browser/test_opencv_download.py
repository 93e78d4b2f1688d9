"""The Results tab's OpenCV download in a real browser: the file arrives and carries
the page's estimate.

Truth: the alpha the page's derivation shows, and cv2.FileStorage reading the
downloaded file back.
"""

from __future__ import annotations

import pytest

from app.bench.screenshots import open_lab, wait_for, show_panel
from app.views.opencv_panel import COMPARE_LABEL, DOWNLOAD_LABEL
from calib.opencv import read_opencv

pytestmark = pytest.mark.browser

TIMEOUT_S = 90.0
ALPHA_JS = ("(() => { const c = Array.from(document.querySelectorAll('[data-calib=\"derivation\"] "
            "[data-name=\"alpha\"]')).pop(); return c ? Number(c.dataset.value) : NaN; })()")


def test_the_download_button_sends_the_estimate_as_an_opencv_yml(browser, lab_server, tmp_path):
    page = open_lab(browser, lab_server.url, width=1280, height=720)
    try:
        alpha = wait_for(page, f"(() => {{ const a = {ALPHA_JS}; "
                               "return Number.isFinite(a) ? a : null; })()",
                         TIMEOUT_S, "the derivation's alpha")
        show_panel(page, "results")
        with page.expect_download(timeout=TIMEOUT_S * 1e3) as info:
            page.get_by_role("button", name=DOWNLOAD_LABEL).click()
        download = info.value
        assert download.suggested_filename.endswith(".yml")
        path = tmp_path / download.suggested_filename
        download.save_as(path)
        cal = read_opencv(path)
        assert cal["camera_matrix"][0, 0] == pytest.approx(alpha, rel=1e-6)
        wait_for(page,
                 "document.querySelector('[data-calib=\"opencv\"][data-kind=\"export\"]') !== null",
                 TIMEOUT_S, "the export's words")
        assert "Largest mismatch" in page.locator('[data-calib="opencv"]').last.text_content()
        page.get_by_role("button", name=COMPARE_LABEL).click()
        wait_for(page,
                 "document.querySelector('[data-calib=\"opencv\"][data-kind=\"compare\"]') "
                 "!== null", TIMEOUT_S, "the comparison")
    finally:
        page.close()
