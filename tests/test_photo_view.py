"""The Photo view's HTML against independent truth: the photo itself, the true camera, the exact
centroid.

The view draws from ``LabResult.photo``; these tests read back what it drew (the
JPEG decoded by OpenCV, the bias vectors' coordinates, the zoom's outline) and
compare with the true camera's projections and with the exact centroid of the
zoomed dot's projected disk (an integral over the disk).
"""

from __future__ import annotations

import base64
import re

import cv2
import numpy as np
import pytest

from app.lab.compute import compute
from app.lab.photo import DOT_RADIUS_MM
from app.lab.state import LabState
from app.views import photo_view
from app.views.style import esc
from calib.photo import exact_centroid_px


@pytest.fixture(scope="module")
def result():
    return compute(LabState.from_scene("two-faces", points_source="photo", kappa1=-0.2,
                                       method="refine"))


@pytest.fixture(scope="module")
def html(result):
    return photo_view.render_html(result)


def _paths(html: str, color: str) -> list[str]:
    return re.findall(rf'd="([^"]*)" stroke="{re.escape(color)}"', html)


def test_without_a_photo_it_says_how_to_turn_it_on():
    text = photo_view.render_html(compute(LabState.from_scene("two-faces")))
    assert ('data-photo="off"' in text and "calibrate from" in text
            and esc(photo_view.SOURCES["photo"]) in text)
    assert "<img" not in text and "base64" not in text


def test_a_rig_without_plates_says_why_there_is_no_photo():
    r = compute(LabState.from_scene("cloud", points_source="photo"))
    text = photo_view.render_html(r)
    assert 'data-photo="error"' in text and "plate" in text
    assert r.error is not None  # and the method says it got no points


def test_the_image_is_the_photograph_downscaled(result, html):
    uri = re.search(r'href="data:image/jpeg;base64,([^"]+)"', html).group(1)
    shown = cv2.imdecode(np.frombuffer(base64.b64decode(uri), np.uint8), cv2.IMREAD_GRAYSCALE)
    H, W = result.photo.image.shape
    assert (shown.shape[1] == photo_view.MAX_WIDTH_PX
            and abs(shown.shape[0] - H * shown.shape[1] / W) <= 1)
    truth = cv2.resize(result.photo.image, shown.shape[::-1], interpolation=cv2.INTER_AREA)
    assert np.abs(shown.astype(float) - truth).mean() < 3.0  # JPEG's loss only


def test_the_bias_vectors_start_at_the_projected_centers_and_show_centroid_minus_center(
        result, html):
    gain = float(re.search(r'data-gain="([^"]+)"', html).group(1))
    (d,) = _paths(html, photo_view.BIAS_COLOR)
    # tenths of a pixel
    seg = np.array(re.findall(r"M(-?\d+) (-?\d+)L(-?\d+) (-?\d+)", d), float) / 10.0
    photo, camera = result.photo, result.true_camera
    center = camera.project(result.rig.points_world_mm[photo.used])[0]
    assert len(seg) == len(photo.used)
    assert np.abs(seg[:, :2] - center).max() <= 0.051
    drawn_bias = (seg[:, 2:] - seg[:, :2]) / gain
    assert np.abs(drawn_bias - (photo.pixels_px - center)).max() <= 0.11 / gain
    # The magnification makes the larger vectors visible (~20 image pixels), and is a round number.
    length = np.linalg.norm(seg[:, 2:] - seg[:, :2], axis=1)
    assert 8.0 <= np.percentile(length, 90) <= 20.5
    mantissa = gain / 10 ** np.floor(np.log10(gain))
    assert any(np.isclose(mantissa, m) for m in (1, 2, 5))


def test_the_zoom_outlines_the_projected_disk_and_marks_the_exact_centroid(result, html):
    zoom = result.photo.zoom
    ring = re.search(r'data-calib="photo-zoom".*?<polygon points="([^"]+)"', html).group(1)
    rim = np.array([p.split(",") for p in ring.split()], float)
    # The outline's area centroid (shoelace) is the exact centroid of the dot's projected disk.
    x, y = rim[:, 0], rim[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    centroid = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * area)
    X = result.rig.points_world_mm[zoom.point:zoom.point + 1]
    n = result.rig.normals_world[zoom.point:zoom.point + 1]
    exact = exact_centroid_px(result.true_camera, X, n, DOT_RADIUS_MM)[0]
    assert np.abs(centroid - exact).max() < 2e-3
    # Its figures: detected and exact centroid minus the projected center, as drawn.
    center = result.true_camera.project(X)[0][0]
    shown = [float(v) for v in
             re.findall(r'class="cl-num">([-+]\d+\.\d+), ([-+]\d+\.\d+)', html)[1]]
    assert np.allclose(shown, exact - center, atol=1e-3)
    # It is the dot with the largest bias.
    assert zoom.point == result.photo.used[np.argmax(np.linalg.norm(result.photo.bias_px, axis=1))]


def test_detections_and_refusals_are_drawn(result, html):
    # the photo's (the zoom's cross has the same colour)
    dots = _paths(html, photo_view.DETECTED_COLOR)[0]
    assert dots.count("h0") == result.photo.n_detected
    assert "Refused blobs:" in html and f"× refused ({result.photo.n_rejected})" in html


@pytest.mark.parametrize("typical", [1e-3, 0.04, 0.3, 7.0])
def test_the_gain_is_round_and_draws_vectors_about_20_px(typical):
    bias = np.full((10, 2), typical / np.sqrt(2))
    gain = photo_view.bias_gain(bias, 768)
    assert 8.0 <= gain * typical <= 20.0 + 1e-9
