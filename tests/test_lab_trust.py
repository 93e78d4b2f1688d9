"""Issue 24 item 7 in the lab: "points used" spread over every face, refine's robust loss.

Truth: the scene's own camera (noise-free where the lecture's count is the point).
"""

from __future__ import annotations

import numpy as np
import pytest

from app.lab.compute import compute
from app.lab.state import LabState


@pytest.mark.parametrize("n", [6, 7, 9, 12, 16, 40, 200])
def test_points_used_show_the_lectures_n_of_six_on_the_two_faces_rig(n):
    """6-16 points said "collinear" and 17-256 "planar" on the two-faces rig (the first n lie
    on one face). Spread over the rig, any n >= 6 recovers the camera without noise."""
    state = LabState.from_scene("two-faces", sigma_px=0.0, max_points=n)
    result = compute(state)
    assert result.error is None, result.error
    assert len(result.points_world_mm) == n
    X = result.points_world_mm
    s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    assert s[2] > 0.05 * s[0]  # off one face: both faces are in use
    cam = result.derivation.estimate.camera
    assert cam.alpha == pytest.approx(state.alpha, rel=1e-6)
    assert cam.u0 == pytest.approx(state.u0, abs=1e-4)


def test_the_degenerate_rigs_lesson_keeps_its_plane_plus_one_dot():
    """Lesson 05's setting names the rig's order: one face and one dot, refused as before."""
    state = LabState.from_scene("two-faces", sigma_px=0.0, max_points=257, points_order="first")
    result = compute(state)
    assert result.derivation is None and "not unique" in result.error


def test_the_page_offers_refines_robust_loss_and_suggests_it():
    state = LabState.from_scene("two-faces", method="refine", outlier_fraction=0.05, seed=0)
    plain = compute(state)
    said = [m for m in plain.moments if "robust loss" in m]
    assert said, plain.moments
    robust = compute(state.replace(loss="huber"))
    assert robust.options.get("loss") == "huber"
    error = [abs(r.derivation.estimate.camera.alpha / state.alpha - 1) for r in (plain, robust)]
    assert error[1] < error[0]
    assert not any("robust loss" in m for m in robust.moments)


def test_radial_at_its_default_center_works_on_the_default_scene():
    """Radial's default looked broken (RMS 0.974 against homogeneous's 0.683, the image center
    16 px off). Its default center is now the scene's principal point; 'image' keeps the lesson."""
    state = LabState.from_scene("two-faces", method="radial")
    radial = compute(state)
    linear = compute(state.replace(method="homogeneous"))
    assert abs(radial.derivation.estimate.camera.alpha / state.alpha - 1) < 0.005
    assert radial.derivation.estimate.rms_px < 1.05 * linear.derivation.estimate.rms_px
    assert not any("assumes the distortion center" in m for m in radial.moments)
    wrong = compute(state.replace(radial_center="image"))
    assert any("assumes the distortion center" in m for m in wrong.moments)


def test_a_flattened_rig_far_off_is_warned_with_its_cause():
    """Rig depth 5 %: alpha +19 % at RMS 0.70 px, with no warning. Now the judgement says it."""
    state = LabState.from_scene("two-faces", rig_depth=0.05, sigma_px=0.5)
    r = compute(state)
    cam = r.derivation.estimate.camera
    assert abs(cam.alpha / state.alpha - 1) > 0.1  # the truth: far off
    assert any("the points do not fix" in m and "thick against" in m for m in r.moments)


@pytest.mark.oulu
def test_an_uploaded_oulu_file_is_offered_the_figure_1_17_lesson(oulu):
    """Only --data at start was offered it; an upload under any name now is (its points say)."""
    from types import SimpleNamespace

    from app.lessons import list_lessons
    from app.views.lessons_tab import LessonPlayer, LessonsHandles, offer, oulu_file
    from calib.pointsfile import parse_points

    h = LessonsHandles(LessonPlayer(list_lessons(have=set())), *(SimpleNamespace(
        options=None, content="") for _ in range(9)))
    assert "figure-1-17" not in h.player.names()
    upload = parse_points(oulu_file().read_text(), source="my_upload.txt")
    assert offer(h, upload) and "figure-1-17" in h.player.names()
    assert h.choose.options == h.player.names() and "Figure 1.17" in h.view.content
    assert not offer(h, upload)  # nothing new the second time


@pytest.mark.oulu
def test_data_mode_in_the_lectures_axes_is_presented_as_success(oulu):
    """v-up reproduced the lecture's K, then a long mirror warning citing command-line flags."""
    result = compute(LabState.from_scene(use_file=True, image_axes="v-up"), oulu)
    cam = result.derivation.estimate.camera
    assert cam.alpha == pytest.approx(970.28, abs=0.01)  # the lecture's K (Figure 1.17)
    (said,) = [m for m in result.moments if m.startswith("As in the lecture")]
    assert f"alpha {cam.alpha:.2f}" in said
    assert not any("--mirror-world" in m or "--image-axes" in m for m in result.moments)
    down = compute(LabState.from_scene(use_file=True, image_axes="v-down"), oulu)
    assert not any(m.startswith("As in the lecture") for m in down.moments)


def test_a_fixed_residual_scale_shows_noise_as_it_is():
    """The automatic gain drew 0.1 px and 3 px of noise alike; the fixed scale draws them
    30 times apart (the residual vectors' drawn length, measured in the SVG)."""
    import re

    from app.views.image_view import render_svg

    def drawn(sigma, scale):
        state = LabState.from_scene("two-faces", sigma_px=sigma, residual_scale=scale)
        svg = render_svg(compute(state))
        path = re.search(r'class="cl-m cl-m-residual"[^>]* d="([^"]*)"', svg).group(1)
        segments = re.findall(r"M(-?\d+) (-?\d+)L(-?\d+) (-?\d+)", path)
        lengths = [np.hypot(int(x2) - int(x1), int(y2) - int(y1)) for x1, y1, x2, y2 in segments]
        return float(np.median(lengths)) if lengths else 0.0

    auto = drawn(3.0, "auto") / drawn(0.1, "auto")
    fixed = drawn(3.0, "fixed") / drawn(0.1, "fixed")
    assert auto < 2 and 15 < fixed < 60, (auto, fixed)


def test_the_page_takes_the_size_its_data_comes_with():
    """3000 x 3000 data: the page offered at most 1920 x 1080 and its image view was empty.
    The lab now takes the file's stated size, or its points' extent, and computes there."""
    from app.lab.state import data_size_fields
    from calib.pointsfile import parse_points

    rng = np.random.default_rng(0)
    X = rng.uniform(-50, 50, (26, 3))
    uv = rng.uniform(100, 2900, (26, 2))
    text = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in np.column_stack([X, uv]))
    data = parse_points(text, source="big.txt")
    fields = data_size_fields(data)
    assert fields["width_px"] > uv[:, 0].max() and fields["height_px"] > uv[:, 1].max()  # extent
    stated = parse_points("# image size: 3000 x 3000\n" + text, source="big.txt")
    assert data_size_fields(stated) == {"width_px": 3000, "height_px": 3000}
    state = LabState.from_scene(use_file=True, **data_size_fields(stated))
    result = compute(state, stated)
    assert result.derivation.estimate.camera.width_px == 3000
