"""The principal point's conditioning warning against a Monte Carlo of real solves (independent
truth).

A camera on the two-faces rig at the scene's distance (520 mm) and at 1e4 and
1e6 mm, its focal length scaled so that the rig fills the image as before:
the spread of homogeneous's u0 over noisy trials is what the first-order
sigma predicts, and the warning speaks exactly when that spread is beyond
2 % of the image.
"""

from __future__ import annotations

import numpy as np
import pytest

from hypothesis import given, settings
from hypothesis import strategies as st

from calib.conditioning import (MAX_FRACTION, SCREEN_FROM_POINTS, principal_point_sigma_px,
                                principal_point_warning)
from calib.methods import solve
from calib.observations import observe
from calib.rotation import pose_from_orbit
from scenes import load_scene

SIGMA_PX = 0.5
TRIALS = 40


def _camera(distance_mm: float):
    rig = load_scene("two-faces")
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], distance_mm,
                           up_world=v["up"], forward_world=v["forward"])
    scale = distance_mm / v["distance_mm"]
    base = rig.default_camera()
    return rig, base.replace(R_cam_world=R, t_cam_world_mm=t, alpha=base.alpha * scale,
                             beta=base.beta * scale)


def _u0_spread(rig, camera) -> tuple[float, object]:
    errors, last = [], None
    for seed in range(TRIALS):
        obs = observe(camera, rig.points_world_mm, sigma_px=SIGMA_PX, seed=seed)
        last = solve("homogeneous", obs.points_world_mm, obs.pixels_px, normalize=True)
        errors.append(last.estimate.camera.u0 - camera.u0)
    return float(np.sqrt(np.mean(np.square(errors)))), last


@pytest.mark.parametrize("distance_mm", [520.0, 1e4])
def test_the_predicted_sigma_of_u0_is_the_spread_of_real_solves(distance_mm):
    rig, camera = _camera(distance_mm)
    spread, _ = _u0_spread(rig, camera)
    sd_u0, _ = principal_point_sigma_px(camera, rig.points_world_mm, SIGMA_PX)
    assert 0.6 < spread / sd_u0 < 1.6, (spread, sd_u0)


def test_a_camera_at_the_scenes_distance_gets_no_warning():
    rig, camera = _camera(520.0)
    _, derivation = _u0_spread(rig, camera)
    est = derivation.estimate
    assert principal_point_warning(est.camera, rig.points_world_mm, est.rms_px / np.sqrt(2)) is None


@pytest.mark.parametrize("distance_mm", [1e6, 1e7])
def test_a_camera_at_a_million_mm_is_warned_of_its_unresolved_principal_point(distance_mm):
    rig, camera = _camera(distance_mm)
    spread, derivation = _u0_spread(rig, camera)
    limit = MAX_FRACTION * max(camera.width_px, camera.height_px)
    assert spread > limit  # the truth: u0 is not measured
    est = derivation.estimate
    line = principal_point_warning(est.camera, rig.points_world_mm, est.rms_px / np.sqrt(2))
    assert line is not None and "principal point is not resolved" in line
    assert "\n" not in line


def test_noise_free_data_fix_the_principal_point_and_are_not_warned():
    """Issue 24: noise-free points of a far camera gave "not resolved" (judged at 0.29 px), false:
    the DLT recovers u0, v0 from them (the truth), so nothing is said."""
    rig, camera = _camera(1e6)
    X = rig.points_world_mm
    d = solve("homogeneous", X, camera.project(X)[0], normalize=True)
    assert (abs(d.estimate.camera.u0 - camera.u0) < 1e-3
            and abs(d.estimate.camera.v0 - camera.v0) < 1e-3)
    assert principal_point_warning(d.estimate.camera, X, d.estimate.rms_px / np.sqrt(2)) is None


@settings(max_examples=40, deadline=None)
@given(distance_mm=st.floats(300.0, 3e6), azimuth_deg=st.floats(-60.0, 60.0),
       sigma_px=st.floats(0.0, 3.0))
def test_the_screened_check_says_what_all_the_points_say(distance_mm, azimuth_deg, sigma_px):
    """The subset screen never hides a warning: its verdict is the whole Jacobian's, over distances
    near and far."""
    rig = load_scene("two-faces")
    # The rig's points three times, 2 mm apart: enough points for the screen to be in play.
    points = np.vstack([rig.points_world_mm + [0.0, 0.0, dz] for dz in (0.0, 2.0, 4.0)])
    assert len(points) >= SCREEN_FROM_POINTS
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], azimuth_deg, v["elevation_deg"], distance_mm,
                           up_world=v["up"], forward_world=v["forward"])
    base = rig.default_camera()
    scale = distance_mm / v["distance_mm"]
    camera = base.replace(R_cam_world=R, t_cam_world_mm=t, alpha=base.alpha * scale,
                          beta=base.beta * scale)
    sd_u0, sd_v0 = principal_point_sigma_px(camera, points, sigma_px)  # every point, no screen
    unresolved = max(sd_u0, sd_v0) > MAX_FRACTION * max(camera.width_px, camera.height_px)
    line = principal_point_warning(camera, points, sigma_px)
    assert (line is not None) == unresolved, (sd_u0, sd_v0, line)


@settings(max_examples=40, deadline=None)
@given(distance_mm=st.floats(300.0, 3e6), azimuth_deg=st.floats(-60.0, 60.0))
def test_the_normal_equations_give_the_svds_variances(distance_mm, azimuth_deg):
    """The 11 x 11 shortcut for (J^T J)^-1's u0, v0 entries agrees with the SVD's pseudo-inverse, or
    defers to it."""
    from calib.conditioning import _jacobian, _principal_point_variances
    from calib.uncertainty import inverse_normal_matrix

    rig = load_scene("two-faces")
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], azimuth_deg, v["elevation_deg"], distance_mm,
                           up_world=v["up"], forward_world=v["forward"])
    camera = rig.default_camera().replace(R_cam_world=R, t_cam_world_mm=t)
    J = _jacobian(camera, rig.points_world_mm)
    variances, rank = _principal_point_variances(J)
    inv, svd_rank = inverse_normal_matrix(J)
    assert rank == svd_rank
    np.testing.assert_allclose(variances, [inv[3, 3], inv[4, 4]], rtol=1e-6)
