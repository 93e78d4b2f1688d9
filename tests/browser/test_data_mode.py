"""Data mode in a real browser at 1280 x 720: a file disables the synthetic controls, dropping it
restores them.

The file is a semicolon CSV (decimal commas, a header), as a spreadsheet
exports it, made by projecting the stored rig with a known camera: the page's
recovered alpha is compared with that camera's.
"""

from __future__ import annotations

import pytest

from app.bench.screenshots import open_lab, wait_for
from app.controls import DATA_MODE_NOTE
from calib.camera import Camera
from calib.rotation import pose_from_orbit
from scenes import load_scene

pytestmark = pytest.mark.browser

TIMEOUT_S = 90.0
WIDTH, HEIGHT = 1280, 720
ALPHA_JS = ("(() => { const c = Array.from(document.querySelectorAll('[data-calib=\"derivation\"] "
            "[data-name=\"alpha\"]')).pop(); return c ? Number(c.dataset.value) : NaN; })()")
# Labels of synthetic-only sliders (their number boxes are disabled in data mode) and of one that
# stays.
SYNTHETIC = ("alpha (px)", "noise sigma (px)", "kappa1", "rig depth (%)", "distance (mm)")
STAYS = "residual gain (20 = auto)"


def _semicolon_csv(tmp_path, alpha: float = 1100.0):
    rig = load_scene("two-faces")
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], v["distance_mm"],
                           0.0, up_world=v["up"], forward_world=v["forward"])
    cam = Camera(alpha=alpha, beta=1090.0, u0=380.0, v0=290.0, R_cam_world=R, t_cam_world_mm=t)
    uv, _ = cam.project(rig.points_world_mm)
    rows = ["X;Y;Z;u;v"] + [";".join(f"{x:.6f}".replace(".", ",") for x in (*X, *p))
                            for X, p in zip(rig.points_world_mm, uv)]
    path = tmp_path / "sheet.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


def _disabled_js(label: str) -> str:
    """Whether the slider labelled ``label`` is disabled: its track, and its number box out of
    reach."""
    return (f"(() => {{ const l = "
            f"Array.from(document.querySelectorAll('[data-dock-region=right] label')).find(e => "
            f"e.textContent.trim() === {label!r}); if (!l) return null; "
            f"const r = document.getElementById(l.htmlFor); if (!r) return null; "
            f"const box = r.nextElementSibling && r.nextElementSibling.querySelector('input'); "
            f"const unreachable = !box || box.disabled || "
            f"getComputedStyle(box).pointerEvents === 'none'; "
            f"const thumb = r.querySelector('[role=slider]'); "
            f"return thumb.getAttribute('aria-disabled') === 'true' && unreachable; }})()")


def _all(page, labels, want: bool) -> None:
    js = "[" + ",".join(_disabled_js(x) for x in labels) + "]"
    wait_for(page, f"(() => {{ const d = {js}; "
                   f"return d.every(x => x === {str(want).lower()}); }})()",
             TIMEOUT_S, f"synthetic controls {'disabled' if want else 'enabled'}")


def test_a_file_disables_the_synthetic_controls_and_dropping_it_restores_them(
        browser, lab_server, tmp_path):
    page = open_lab(browser, lab_server.url, width=WIDTH, height=HEIGHT)
    try:
        _all(page, SYNTHETIC, False)
        page.set_input_files("input[type=file]", str(_semicolon_csv(tmp_path)))
        wait_for(page, f"(() => {{ const a = {ALPHA_JS}; return Math.abs(a - 1100) < 0.01; }})()",
                 TIMEOUT_S, "the file's camera")
        _all(page, SYNTHETIC, True)
        assert page.evaluate(_disabled_js(STAYS)) is False  # the display is not the camera's
        note = DATA_MODE_NOTE.split("**")[1]
        assert page.get_by_text(note).first.is_visible()
        status = page.locator('[data-calib="data-mode"]').first
        assert "sheet.csv" in status.text_content()
        page.get_by_label("use the points file", exact=True).first.click()
        _all(page, SYNTHETIC, False)
        wait_for(page, f"(() => {{ const a = {ALPHA_JS}; return Math.abs(a - 970) < 10; }})()",
                 TIMEOUT_S, "the synthetic camera again")
        assert page.locator('[data-calib="data-mode"]').count() == 0
        assert not page.get_by_text(note).first.is_visible()
    finally:
        page.close()
