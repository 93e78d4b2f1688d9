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
from app.views.image_view import AUTO_TARGET_PX, MAX_GAIN, render_svg


def _drawn_lengths_px(html: str) -> np.ndarray:
    path = re.search(r'class="cl-m cl-m-residual"[^>]*d="([^"]*)"', html).group(1)
    v = np.array([[float(x) for x in m] for m in re.findall(r"M(-?\d+) (-?\d+)L(-?\d+) (-?\d+)", path)]) / 10.0
    return np.hypot(v[:, 2] - v[:, 0], v[:, 3] - v[:, 1])


def _gain(html: str) -> float:
    return float(re.search(r'data-gain="([^"]+)"', html).group(1))


@pytest.mark.parametrize("changes", [dict(sigma_px=0.1), dict(sigma_px=1.0), dict(sigma_px=4.0),
                                     dict(sigma_px=0.0, kappa1=-0.2), dict(sigma_px=2.0, kappa1=-0.2)])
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
