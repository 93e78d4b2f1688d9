"""Bench section "photo": render and detect a 768 x 576 photograph of the two-faces rig, and the lab in photo mode.

The lab's photograph (:mod:`app.lab.photo`: blur 0.7 px, noise 2 grey levels,
a 30 % illumination gradient) of the scene's camera with kappa1 = -0.2:
median wall times of :func:`calib.photo.render_photo`, of
:func:`calib.photo.detect_dots`, of both together (the target: at most 50 ms,
so that the Photo view follows the sliders; also as this thread's CPU time,
steadier on a shared machine), and of the lab's whole
``compute`` with ``points_source = "photo"`` (render, detect, match, solve)
beside it with ``"exact"``. Beside the times, the accuracy they must not cost:
on the same photo without noise or blur, the largest distance of a detected
centroid from the exact centroid of its projected disk.

``python -m app.bench.photo --screenshots docs`` takes the Photo view's
screenshots (``docs/photo-1280x720.png``, ``docs/photo-1920x1080.png``, ``docs/photo-view.png``).
"""  # noqa: E501

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["run", "main"]

REPEATS = 25
QUICK_REPEATS = 5
SIZES = ((1280, 720), (1920, 1080))  # the screenshots' windows
TALL_PX = 2600  # a window this tall shows the whole Photo view


def _setting():
    from app.lab.cameras import true_camera
    from app.lab.state import LabState
    from scenes import load_scene

    state = LabState.from_scene("two-faces", kappa1=-0.2, points_source="photo")
    rig = load_scene(state.scene)
    return state, rig, true_camera(state, rig)


def run(quick: bool) -> list[dict]:
    from app.bench import median_times_s
    from app.lab import photo as lab_photo
    from app.lab.compute import compute
    from calib.photo import detect_dots, exact_centroid_px, match_dots, render_photo

    state, rig, camera = _setting()
    repeats = QUICK_REPEATS if quick else REPEATS

    def render():
        return render_photo(camera, rig, dot_radius_mm=lab_photo.DOT_RADIUS_MM,
                            blur_px=lab_photo.BLUR_PX, noise=lab_photo.NOISE_GREY,
                            gradient=lab_photo.GRADIENT, rng=np.random.default_rng(0))

    image = render()
    times = median_times_s({"render": render, "detect": lambda: detect_dots(image),
                            "both": lambda: detect_dots(render())}, repeats=repeats)
    # The CPU time of this thread for both: steadier than the wall time on a machine shared with
    # other jobs.
    cpu = []
    for _ in range(repeats):
        start = time.thread_time()
        detect_dots(render())
        cpu.append(time.thread_time() - start)
    compute_ms = {source: float(np.median([compute(state.replace(points_source=source)).compute_ms
                                           for _ in range(repeats)]))
                  for source in ("photo", "exact")}
    # The accuracy on a clean photo (the tests' tolerance: 0.02 px).
    clean = render_photo(camera, rig, dot_radius_mm=lab_photo.DOT_RADIUS_MM)
    centroids, _ = detect_dots(clean)
    m = match_dots(centroids, rig.points_world_mm, camera, normals_world=rig.normals_world,
                   refit_rounds=0)
    exact = exact_centroid_px(camera, rig.points_world_mm[m.point_index],
                              rig.normals_world[m.point_index], lab_photo.DOT_RADIUS_MM)
    error = float(np.abs(centroids[m.detection_index] - exact).max())
    return [{"case": "768 x 576, two-faces, kappa1 -0.2, the lab's blur/noise/gradient",
             "n": len(centroids),
             "render_s": times["render"], "detect_s": times["detect"], "total_s": times["both"],
             "total_cpu_s": float(np.median(cpu)),
             "target_total_ms": 50.0, "lab_compute_photo_s": compute_ms["photo"] / 1e3,
             "lab_compute_exact_s": compute_ms["exact"] / 1e3,
             "clean_max_centroid_error_px": round(error, 5)}]


def _photo_mode(browser, url: str, width: int, height: int):
    """A lab page at ``width`` x ``height`` with the Photo tab open and the photo's dots chosen."""
    from app.bench.screenshots import open_lab, wait_for, show_panel

    page = open_lab(browser, url, width=width, height=height)
    show_panel(page, "photo")
    page.get_by_label("calibrate from", exact=True).first.click()
    page.get_by_role("option", name="the photo's dots", exact=True).click()
    wait_for(page, "document.querySelector('[data-calib=\"photo-view\"][data-photo=\"on\"]')",
             what="the Photo view")
    return page


def screenshots(out: Path) -> list[Path]:
    """The lab in photo mode in headless Chromium: the window at each of :data:`SIZES` (the Photo
    tab scrolled to the photograph), and the whole Photo view in a tall window
    (``photo-view.png``)."""
    from playwright.sync_api import sync_playwright

    from app.bench.screenshots import launch, visible_rect
    from app.server import LabServer

    out.mkdir(parents=True, exist_ok=True)
    files = []
    server = LabServer(host="127.0.0.1", port=0)
    try:
        with sync_playwright() as p:
            browser = launch(p)
            try:
                for width, height in SIZES:
                    page = _photo_mode(browser, server.url, width, height)
                    page.locator('[data-calib="photo-summary"]').scroll_into_view_if_needed()
                    time.sleep(2.5)  # the 3D canvas and the images settle (software WebGL)
                    files.append(out / f"photo-{width}x{height}.png")
                    page.screenshot(path=str(files[-1]))
                    page.close()
                page = _photo_mode(browser, server.url, *SIZES[-1])
                # the whole view at once
                page.set_viewport_size({"width": SIZES[-1][0], "height": TALL_PX})
                time.sleep(2.5)
                files.append(out / "photo-view.png")
                page.screenshot(path=str(files[-1]),
                                clip=visible_rect(page, '[data-calib="photo-view"]'))
                page.close()
            finally:
                browser.close()
    finally:
        server.stop()
    return files


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--screenshots", metavar="DIR",
                        help="write the Photo view's screenshots there")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    if args.screenshots:
        for f in screenshots(Path(args.screenshots)):
            print(f"wrote {f}")
        return 0
    for row in run(args.quick):
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
