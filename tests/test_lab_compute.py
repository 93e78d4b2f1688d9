"""compute(state, data): against synthetic truth, the noise model, the lecture's Oulu figures, and theory."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.lab.compute import compute, random_camera, true_camera
from app.lab.state import RANGES, LabState
from calib.methods import METHODS, method_options
from calib.pointsfile import parse_points, format_points
from scenes import list_scenes, load_scene

EXACT = dict(sigma_px=0.0)


def _row(result, name):
    return next(r for r in result.rows if r.name == name)


@pytest.mark.parametrize("method", ["homogeneous", "m34"])
@pytest.mark.parametrize("scene", ["two-faces", "cloud", "corner"])
def test_noise_free_recovers_the_true_camera(scene, method):
    r = compute(LabState.from_scene(scene, method=method, **EXACT))
    assert r.error is None and r.has_truth
    truth = r.true_camera
    est = r.derivation.estimate.camera
    np.testing.assert_allclose([est.alpha, est.beta, est.u0, est.v0], [truth.alpha, truth.beta, truth.u0, truth.v0],
                               rtol=1e-7)
    np.testing.assert_allclose(est.R_cam_world, truth.R_cam_world, atol=1e-8)
    np.testing.assert_allclose(est.t_cam_world_mm, truth.t_cam_world_mm, atol=1e-5)
    assert r.rms_px < 1e-6
    for row in r.rows:  # the table's truth is the camera's, its errors vanish
        assert row.true is not None and abs(row.abs_error) < 1e-4, row


@settings(max_examples=40, deadline=None)
@given(alpha=st.floats(600, 2000), aspect=st.floats(0.9, 1.1), u0=st.floats(300, 460), v0=st.floats(220, 350),
       az=st.floats(20, 70), el=st.floats(0, 35), roll=st.floats(-30, 30), theta=st.floats(80, 100))
def test_homogeneous_recovers_any_camera_without_noise(alpha, aspect, u0, v0, az, el, roll, theta):
    s = LabState.from_scene("two-faces", alpha=alpha, beta=alpha * aspect, u0=u0, v0=v0, theta_deg=theta,
                            azimuth_deg=az, elevation_deg=el, roll_deg=roll, distance_mm=520 * alpha / 970, **EXACT)
    r = compute(s)
    assert r.error is None, r.error
    est = r.derivation.estimate.camera
    assert est.alpha == pytest.approx(alpha, rel=1e-6)
    assert est.beta == pytest.approx(alpha * aspect, rel=1e-6)
    assert est.theta_deg == pytest.approx(theta, abs=1e-6)
    assert est.u0 == pytest.approx(u0, abs=1e-4) and est.v0 == pytest.approx(v0, abs=1e-4)


def test_rms_matches_the_noise_model():
    # Least squares with p = 11 parameters leaves E|r|^2 = 2 sigma^2 (1 - p / 2n) per point.
    sigma = 1.0
    rms = [compute(LabState.from_scene(sigma_px=sigma, seed=seed)).rms_px for seed in range(8)]
    n = len(load_scene("two-faces").points_world_mm)
    expected = sigma * np.sqrt(2.0 * (1 - 11 / (2 * n)))
    assert np.mean(rms) == pytest.approx(expected, rel=0.03)


def test_more_noise_means_larger_errors():
    errs = []
    for sigma in (0.1, 1.0, 4.0):
        e = [abs(_row(compute(LabState.from_scene(sigma_px=sigma, seed=s)), "alpha").abs_error) for s in range(6)]
        errs.append(np.mean(e))
    assert errs[0] < errs[1] < errs[2]


def test_planar_rig_is_an_error_with_collapsing_singular_values():
    r = compute(LabState.from_scene("plane"))
    assert r.derivation is None and "planar" in r.error
    # Theory: a plane n.X = d gives (n, -d) in each of the m1, m2, m3 blocks, exact null vectors whatever the
    # noise; with exact data the camera's own m is a fourth, with noise it stays at the noise level.
    assert any("3 of them collapse" in m for m in r.moments), r.moments
    exact = compute(LabState.from_scene("plane", sigma_px=0.0))
    assert any("4 of them collapse" in m for m in exact.moments), exact.moments


def test_too_few_points_says_how_many_are_needed():
    r = compute(LabState.from_scene(max_points=5))
    assert r.derivation is None and "at least 6" in r.error
    assert any("at least 6 points; only 5" in m for m in r.moments)
    assert len(r.points_world_mm) == 5


def test_a_linear_method_absorbing_distortion_is_said_and_radial():
    r = compute(LabState.from_scene(kappa1=0.3, sigma_px=0.1))
    (moment,) = [m for m in r.moments if m.startswith("Radial distortion")]
    frac = float(moment.split("(")[2].split("%")[0]) / 100  # "...rays from the image centre (75% of ..."
    assert frac > 0.5
    assert r.rms_px > 3 * np.sqrt(2) * 0.1
    assert not any(m.startswith("Radial distortion") for m in compute(LabState.from_scene(sigma_px=0.1)).moments)


def test_kappa_past_invertibility_is_an_error_with_the_reason():
    r = compute(LabState.from_scene(kappa1=-2.5))
    assert r.derivation is None and "non-invertible" in r.error
    assert any("invertible" in m for m in r.moments)


def test_points_behind_the_camera_are_counted_in_words():
    r = compute(LabState.from_scene("two-faces", distance_mm=60.0))
    assert r.observations.behind.any()
    n = int(r.observations.behind.sum())
    assert any(m.startswith(f"{n} point(s) are behind the camera") for m in r.moments)


def test_v_up_compares_in_the_flipped_frame():
    s = LabState.from_scene(theta_deg=85.0, image_axes="v-up", **EXACT)
    r = compute(s)
    # v' = H - v flips the skew: theta' = 180 - theta, v0' = H - v0.
    assert _row(r, "theta_deg").true == pytest.approx(95.0)
    assert _row(r, "v0").true == pytest.approx(s.height_px - s.v0)
    assert abs(_row(r, "theta_deg").abs_error) < 1e-6 and abs(_row(r, "v0").abs_error) < 1e-4
    assert _row(r, "R_x_deg").true is None
    # The drawing frame stays v-down: the reprojections land on the observed pixels.
    np.testing.assert_allclose(r.reprojected_px, r.observed_px, atol=1e-6)


@pytest.mark.parametrize("method", list(METHODS))
def test_only_the_options_a_method_takes_are_passed(method):
    r = compute(LabState.from_scene(method=method, normalize=True, distortion_terms=1))
    assert set(r.options) <= method_options(method)
    assert set(r.method_options) == set(r.options)
    assert r.error is None, r.error


def test_a_points_file_has_no_truth_but_the_same_derivation():
    # A file made by a known camera: the lab recovers that camera without knowing it.
    s = LabState.from_scene(**EXACT)
    rig = load_scene(s.scene)
    cam = true_camera(s, rig)
    uv, _ = cam.project(rig.points_world_mm)
    data = parse_points(format_points(rig.points_world_mm, uv), source="made.txt")
    r = compute(s.replace(use_file=True, alpha=2000.0), data)
    assert not r.has_truth and r.rig is None and r.source == "points file made.txt"
    assert all(row.true is None and row.estimate is not None for row in r.rows)
    assert r.derivation.estimate.camera.alpha == pytest.approx(cam.alpha, rel=1e-7)
    assert compute(s.replace(use_file=False), data).has_truth  # the switch decides, not the data's presence


@pytest.mark.oulu
def test_oulu_file_gives_the_lectures_K_and_rms(oulu):
    # The lecture: K = [[970.2841, 0.0986, 372.0050], [0, 963.3466, 299.2921]], RMS 0.96 px (v-up frame).
    r = compute(LabState.from_scene(use_file=True, image_axes="v-up"), oulu)
    K = r.derivation.estimate.camera.K
    np.testing.assert_allclose(K[:2], [[970.2841, 0.0986, 372.0050], [0, 963.3466, 299.2921]], atol=6e-5)
    assert round(r.rms_px, 2) == 0.96
    assert len(r.points_world_mm) == 491


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), scene=st.sampled_from(["two-faces", "cloud", "corner"]))
def test_random_camera_sees_the_whole_rig_within_the_sliders(seed, scene):
    s = random_camera(LabState.from_scene(scene, sigma_px=1.25, method="m34"), np.random.default_rng(seed))
    assert (s.sigma_px, s.method, s.scene) == (1.25, "m34", scene)
    for field, r in RANGES.items():
        assert r.min <= getattr(s, field) <= r.max, field
    r = compute(s)
    assert r.observations.visible.all() and r.error is None


@pytest.mark.parametrize("scene", list_scenes())
def test_every_scene_computes_or_says_why(scene):
    r = compute(LabState.from_scene(scene))
    assert (r.derivation is None) == (r.error is not None)
    assert r.compute_ms > 0
