"""The teaching moments at realistic settings: each lesson is said where the
student looks (the status).

Truth is the synthetic camera: a moment is expected exactly when the lab's own
ground truth has the property it names (distortion present, a center far from
the true principal point, a planar rig, every visible point used).
"""

from __future__ import annotations

import numpy as np
import pytest

from app.lab.compute import compute
from app.lab.moments import CENTER_FAR_PX, PLANAR_AT_FULL_DEPTH, PLANAR_PLAIN
from app.lab.state import LabState


def _said(result, *words) -> list[str]:
    return [m for m in result.moments if all(w in m for w in words)]


def test_distortion_the_residuals_show_is_not_said_to_be_hidden():
    """Issue 24: kappa -0.2 at 0.5-1 px said "the noise hides it" while 61-71 % of the residuals
    were radial (noise alone 50 +- 1.6 % over 512 points) and alpha 6.6 % off the truth."""
    for sigma in (0.5, 1.0):
        r = compute(LabState.from_scene(kappa1=-0.2, sigma_px=sigma))
        assert not _said(r, "noise hides it")
        (m,) = _said(r, "the residuals show it")
        off = r.derivation.estimate.camera.alpha / r.state.alpha - 1
        assert f"alpha is {off:+.1%} off the truth" in m and abs(off) > 0.05


def test_distortion_hidden_by_noise_is_said_with_what_to_try():
    r = compute(LabState.from_scene(kappa1=-0.05, sigma_px=1.0))  # alpha within 2 % of the truth
    (m,) = _said(r, "noise hides it")
    assert "Lower the noise" in m and "radial" in m
    rms = r.rms_px
    assert f"{rms:.2f} px" in m and f"{np.sqrt(2.0):.2f} px" in m  # RMS against sqrt(2) sigma


def test_no_distortion_no_distortion_sentence_but_the_radial_share():
    r = compute(LabState.from_scene(sigma_px=1.0))
    assert not _said(r, "distortion (kappa")
    (share,) = _said(r, "% radial")
    assert "about 50 %" in share  # what noise alone gives, to compare with


@pytest.mark.parametrize("method", ["homogeneous", "m34"])
def test_the_radial_share_is_shown_for_linear_methods_at_any_noise(method):
    for sigma in (0.0, 0.5, 2.0):
        r = compute(LabState.from_scene(kappa1=-0.2, sigma_px=sigma, method=method))
        assert _said(r, "radial"), (sigma, r.moments)


def test_radial_center_far_from_the_true_principal_point_is_said():
    s = LabState.from_scene(kappa1=-0.2, sigma_px=0.0, method="radial", radial_center="image")
    pp = np.array([s.u0, s.v0])
    center = np.array([s.width_px / 2, s.height_px / 2])
    far = np.linalg.norm(center - pp)
    assert far > CENTER_FAR_PX  # the default camera's principal point is off the image center
    (m,) = _said(compute(s), "distortion center")
    assert f"{far:.1f} px" in m and "biased" in m
    # with distortion the homogeneous (u0, v0) is pulled too: the moment says so,
    # not "choose linear"
    (pulled,) = _said(compute(s.replace(radial_center="linear")), "assumes the distortion center")
    assert "itself pulled" in pulled
    # the done-when of issue 9: on the default camera, the linear center gives alpha within 0.5 %
    default = LabState.from_scene(method="radial", radial_center="linear")
    linear = compute(default)
    assert not _said(linear, "assumes the distortion center")
    assert abs(linear.derivation.estimate.camera.alpha - default.alpha) / default.alpha < 0.005
    assert _said(compute(default.replace(radial_center="image")), "assumes the distortion center")
    given = compute(s.replace(radial_center="given", radial_center_u=s.u0, radial_center_v=s.v0))
    assert not _said(given, "assumes the distortion center")


def test_planar_rig_says_why_in_plain_words_first_then_the_singular_values():
    r = compute(LabState.from_scene(scene="plane"))
    # The plane scene is at full rig depth: raising it cannot help, so it is not advised.
    assert r.error and r.moments[0] == PLANAR_AT_FULL_DEPTH and "rig depth" not in r.moments[0]
    flattened = compute(LabState.from_scene(scene="two-faces", rig_depth=0.0))
    assert flattened.error and flattened.moments[0] == PLANAR_PLAIN
    assert "collapse" in r.moments[1]
    assert any(s.eq == "2" for s in r.failed_steps)  # the derivation up to eq. (2) is kept


def test_too_few_points_advice_depends_on_the_slider():
    r = compute(LabState.from_scene(max_points=5))
    assert _said(r, "Raise 'points used'")
    visible = int(compute(LabState.from_scene()).observations.visible.sum())
    # all there are, with a camera so far that few points remain: never advise the
    # slider at its maximum
    far = LabState.from_scene(max_points=0, alpha=200.0, beta=200.0, distance_mm=4000.0)
    r = compute(far)
    assert not _said(r, "Raise 'points used'"), r.moments
    assert visible > 0


def test_the_principal_point_warning_reaches_the_status():
    from calib.conditioning import principal_point_warning

    for s in (LabState.from_scene(rig_depth=0.1, sigma_px=2.0), LabState.from_scene()):
        r = compute(s)
        expected = principal_point_warning(r.derivation.estimate.camera, r.points_world_mm,
                                           s.sigma_px)
        assert (expected is not None) == bool(_said(r, "principal point is not resolved"))
    assert expected is None  # the default rig resolves it; the flattened one (first) did not


def test_planar_failure_panels_teach_plain_sentence_then_the_collapsed_values():
    import re

    from app.views import derivation_panel, status

    r = compute(LabState.from_scene(scene="plane"))
    html = status.render_html(r)
    assert (html.index(PLANAR_AT_FULL_DEPTH[:30])
            < html.index("The method says"))  # plain words before the jargon
    panel = derivation_panel.render_html(r)
    assert 'data-calib="failure-why"' in panel and 'data-eq="2"' in panel
    rel = np.asarray(next(s.values["singular_values_relative"] for s in r.failed_steps
                          if "singular_values_relative" in s.values))
    n_collapsed = int(np.sum(rel < 1e-6))
    marked = len(re.findall(r'data-calib="collapsed-singular-value"', panel))
    marked += len(re.findall(r'data-collapsed="true"', panel))
    assert marked == 2 * n_collapsed  # in both lists of eq. (2): the values and the relative ones


def test_k_is_shown_to_four_decimals():
    import re

    from app.views import derivation_panel

    r = compute(LabState.from_scene())
    K = next(s.values["K"] for s in r.derivation.steps if "K" in s.values)
    panel = derivation_panel.render_html(r)
    assert f"{K[0, 0]:.4f}" in panel and f"{K[1, 2]:.4f}" in panel
    assert re.search(r"<td>1\.0000</td>", panel)  # K's corner, as the slide prints it


def test_dots_seen_through_a_plate_are_said():
    from calib.observations import facing_away

    for az in (45.0, -135.0):
        r = compute(LabState.from_scene(azimuth_deg=az))
        through = int(np.sum(r.observations.visible & facing_away(r.true_camera,
                                                                  r.rig.points_world_mm,
                                                                  r.rig.normals_world)))
        assert bool(_said(r, "opaque plate")) == (through > 0)
    assert through > 0  # from behind the rig (-135 deg) every dot is on the back of its plate
