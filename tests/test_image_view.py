"""The image view's automatic residual gain, read back from the SVG it draws.

The residual vectors are the path of class ``cl-m-residual`` (segments
``M x y L x y`` in tenths of an image pixel): their median drawn length must be
about ``AUTO_TARGET_PX`` whatever the noise or the distortion, the legend must
say the gain used, and residuals at rounding level must stay invisible.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from app.lab.compute import compute
from app.lab.state import LabState
from app.views.image_view import AUTO_TARGET_PX, MAX_GAIN, pulling_points, render_svg


def _drawn_lengths_px(html: str) -> np.ndarray:
    path = re.search(r'class="cl-m cl-m-residual"[^>]*d="([^"]*)"', html).group(1)
    v = np.array([[float(x) for x in m]
                  for m in re.findall(r"M(-?\d+) (-?\d+)L(-?\d+) (-?\d+)", path)]) / 10.0
    return np.hypot(v[:, 2] - v[:, 0], v[:, 3] - v[:, 1])


def _gain(html: str) -> float:
    return float(re.search(r'data-gain="([^"]+)"', html).group(1))


@pytest.mark.parametrize("changes", [dict(sigma_px=0.1), dict(sigma_px=1.0), dict(sigma_px=4.0),
                                     dict(sigma_px=0.0, kappa1=-0.2),
                                     dict(sigma_px=2.0, kappa1=-0.2)])
def test_the_median_residual_is_drawn_about_25_px_whatever_the_noise(changes):
    result = compute(LabState.from_scene("two-faces").replace(**changes))
    html = render_svg(result)
    lengths = _drawn_lengths_px(html)
    assert np.median(lengths) == pytest.approx(AUTO_TARGET_PX * result.width_px / 768, rel=0.08)
    # The legend says the gain, and the drawn vectors are the residuals times that gain.
    true = np.median(np.linalg.norm(result.observed_px - result.reprojected_px, axis=1))
    assert np.median(lengths) == pytest.approx(_gain(html) * true, rel=0.03)
    assert f"residuals × {_gain(html):g} (auto)" in html


def test_residuals_at_rounding_level_stay_invisible():
    result = compute(LabState.from_scene("two-faces").replace(sigma_px=0.0))
    html = render_svg(result)
    assert _gain(html) == MAX_GAIN
    assert np.max(_drawn_lengths_px(html)) < 0.5  # under half a pixel: no scribbles of round-off


def test_the_residual_control_multiplies_the_automatic_gain():
    base = LabState.from_scene("two-faces").replace(sigma_px=1.0)
    g1 = _gain(render_svg(compute(base)))
    doubled = render_svg(compute(base.replace(residual_gain=2 * base.residual_gain)))
    assert _gain(doubled) == pytest.approx(2 * g1, rel=0.05)
    assert "(auto × 2)" in doubled


def _ring_centers_px(html: str) -> np.ndarray:
    """The centres of the influence rings: each ring is ``M x y m-r 0a...``, its centre at (x,
    y)."""
    path = re.search(r'class="cl-m cl-m-influence"[^>]*d="([^"]*)"', html).group(1)
    return np.array([[float(x), float(y)]
                     for x, y in re.findall(r"M(-?\d+) (-?\d+)m", path)]) / 10.0


def test_a_failed_method_draws_no_words_over_the_dots():
    result = compute(LabState.from_scene("plane"))
    assert result.derivation is None and result.error
    html = render_svg(result)
    assert "no estimate" not in html.lower()
    assert 'data-calib="rms-svg"' not in html  # nothing on a plate over the image
    assert "cl-m-dot" not in html and "cl-m-influence" not in html
    assert f"observed ({len(result.observed_px)})" in html  # the data is still drawn


def test_a_swapped_pair_of_points_is_ringed_as_pulling_the_fit():
    from calib.pointsfile import parse_points

    base = LabState.from_scene(sigma_px=0.3)
    r0 = compute(base)
    uv = r0.observed_px.copy()
    # two points far apart, swapped
    far = np.argsort(np.linalg.norm(uv - uv.mean(axis=0), axis=1))[-2:]
    uv[far] = uv[far[::-1]]
    text = "\n".join(" ".join(f"{x:.6f}" for x in (*X, *p)) for X, p in zip(r0.points_world_mm, uv))
    result = compute(base.replace(use_file=True), parse_points(text, source="swapped.txt"))
    html = render_svg(result)
    centers = _ring_centers_px(html)
    ringed = [int(np.argmin(np.linalg.norm(uv - c, axis=1))) for c in centers]
    assert set(far.tolist()) & set(ringed)  # the culprit is among the rings
    assert ringed == [int(i) for i in pulling_points(result)]
    assert "pulls the fit most" in html


def test_the_rings_read_the_results_diagnosis():
    import dataclasses

    from calib.influence import PointInfluence

    result = compute(LabState.from_scene(sigma_px=0.5))
    planted = tuple(PointInfluence(i, 1.0, shift) for i, shift in ((7, 3.0), (3, 2.0), (11, 1.0)))
    html = render_svg(dataclasses.replace(result, diagnosis=((), planted)))
    assert re.search(r'cl-m-influence"[^>]*data-points="7 3 11"', html)
    assert np.allclose(_ring_centers_px(html), np.round(result.observed_px[[7, 3, 11]], 1),
                       atol=0.051)


def test_no_rings_where_no_point_pulls_visibly():
    html = render_svg(compute(LabState.from_scene(sigma_px=0.0)))
    assert "cl-m-influence" not in html and "pulls the fit most" not in html


def test_a_drafts_legend_keeps_the_rings_entry_waiting():
    """While a control moves there is no diagnosis: no rings, but their legend entry keeps its
    place."""
    state = LabState.from_scene(sigma_px=0.5)
    full, draft = render_svg(compute(state)), render_svg(compute(state, draft=True))
    assert "cl-m-influence" in full and "cl-m-influence" not in draft
    assert re.search(r"pulls the fit most \(\d\)", full) and "pulls the fit most (…)" in draft
    noise_free = render_svg(compute(LabState.from_scene(sigma_px=0.0), draft=True))
    assert "pulls the fit most" not in noise_free  # none at rest either: nothing to wait for


def test_a_mark_with_a_coordinate_that_is_not_finite_is_left_out():
    from app.views.image_view import _ints

    p = np.array([[1.0, 2.04], [np.nan, 3.0], [4.0, np.inf], [-0.35, 5.0]])
    assert _ints(p) == (10, 20, -4, 50)  # tenths of a pixel, rounded half to even (-3.5 -> -4)
    assert _ints(p[[0, 3]]) == (10, 20, -4, 50)
