"""calib.instruments against independent truth: Monte Carlo reprojections, sampled correlations."""

from __future__ import annotations

import numpy as np
import pytest

from calib.camera import Camera
from calib.instruments import (back_project, correlation_matrix, image_grid,
                               projection_uncertainty_map, rig_depth_mm)
from calib.methods import refine
from calib.observations import observe
from calib.rotation import pose_from_orbit
from calib.uncertainty import predicted_covariance
from scenes import load_scene

SIGMA_PX = 0.5
Q = 1                # one kappa term, estimated
TRIALS = 300         # the sample semi-axis is then within ~4 % (1 / sqrt(2 T)) of its expectation
MAP_TOLERANCE = 0.15


@pytest.fixture(scope="module")
def setup():
    """The two-faces rig (every fourth dot), its default camera with kappa1 = -0.1, a 6 x 8 grid."""
    rig = load_scene("two-faces")
    camera = rig.default_camera(kappa=(-0.1,))
    X = rig.points_world_mm[::4]
    truth = refine.params_from_camera(camera, Q)
    grid, _ = image_grid(camera.width_px, camera.height_px, 96.0)
    return rig, camera, X, truth, grid


@pytest.fixture(scope="module")
def monte_carlo(setup):
    """One sigma (semi-major axis) of the reprojections of fixed world points over refine's trials.

    The points are those seen at the grid pixels at the rig's depth by the true
    camera; each trial draws new noise, refines from the linear start, and
    reprojects the same points with its estimate.
    """
    _, camera, X, truth, grid = setup
    Xg = back_project(truth, Q, grid, rig_depth_mm(truth, X))
    reprojections, first = [], None
    for seed in range(TRIALS):
        Xu, uv = observe(camera, X, sigma_px=SIGMA_PX, seed=seed).used()
        derivation = refine.solve(Xu, uv, distortion_terms=Q)
        first = first or derivation
        params = refine.params_from_camera(derivation.estimate.camera, Q)
        reprojections.append(refine.model_and_jacobian(params, Xg, Q, jacobian=False)[0])
    dev = np.array(reprojections) - np.mean(reprojections, axis=0)
    cov = np.einsum("tgi,tgj->gij", dev, dev) / (TRIALS - 1)
    return np.sqrt(np.linalg.eigvalsh(cov)[:, -1]), first


def test_back_project_inverts_the_model(setup):
    rig, camera, X, truth, grid = setup
    depth = np.linspace(300.0, 900.0, len(grid))
    Xw = back_project(truth, Q, grid, depth)
    pixels, _ = refine.model_and_jacobian(truth, Xw, Q, jacobian=False)
    np.testing.assert_allclose(pixels, grid, atol=1e-9)
    np.testing.assert_allclose(camera.to_camera(Xw)[:, 2], depth, rtol=1e-12)
    # the library's own projection agrees
    np.testing.assert_allclose(camera.project(Xw)[0], grid, atol=1e-6)


def test_uncertainty_map_matches_monte_carlo_at_the_truth(setup, monte_carlo):
    """The Cramer-Rao covariance at the truth, propagated, against the spread of refine's
    reprojections."""
    _, _, X, truth, grid = setup
    mc, _ = monte_carlo
    _, J = refine.model_and_jacobian(truth, X, Q)
    C = predicted_covariance(J.reshape(2 * len(X), -1), SIGMA_PX)
    predicted = projection_uncertainty_map(truth, C, Q, rig_depth_mm(truth, X), grid)
    ratio = predicted / mc
    assert np.all(np.abs(ratio - 1.0) < MAP_TOLERANCE), (ratio.min(), ratio.max())
    # the map has structure: small where the rig was seen
    assert predicted.max() > 3.0 * predicted.min()


def test_uncertainty_map_from_an_estimate_matches_monte_carlo(setup, monte_carlo):
    """What the lab shows: refine's own estimate and covariance (free parameters by name)."""
    _, _, X, _, grid = setup
    mc, derivation = monte_carlo
    est = derivation.estimate
    params = refine.params_from_camera(est.camera, Q)
    shown = projection_uncertainty_map(params, est.covariance, Q, rig_depth_mm(params, X), grid,
                                       names=est.sigma_names)
    ratio = shown / mc
    assert np.all(np.abs(ratio - 1.0) < MAP_TOLERANCE), (ratio.min(), ratio.max())


def test_uncertainty_map_modes_and_fixed_parameters(setup):
    _, _, X, truth, grid = setup
    _, J = refine.model_and_jacobian(truth, X, Q)
    C = predicted_covariance(J.reshape(2 * len(X), -1), SIGMA_PX)
    depth = rig_depth_mm(truth, X)
    worst = projection_uncertainty_map(truth, C, Q, depth, grid, mode="max")
    rms = projection_uncertainty_map(truth, C, Q, depth, grid, mode="rms")
    assert np.all(rms <= worst + 1e-12) and np.all(worst <= np.sqrt(2.0) * rms + 1e-12)
    # Only the intrinsics uncertain (a sub-covariance by name): never more than with every
    # parameter.
    names = refine.parameter_names(Q)[:5]
    part = projection_uncertainty_map(truth, C[:5, :5], Q, depth, grid, names=names)
    assert np.all(part > 0) and not np.allclose(part, worst)
    with pytest.raises(ValueError, match="mode"):
        projection_uncertainty_map(truth, C, Q, depth, grid, mode="mean")
    with pytest.raises(ValueError, match="unknown parameter"):
        projection_uncertainty_map(truth, C[:1, :1], Q, depth, grid, names=("gamma",))


def test_correlation_matrix_against_sampled_correlations(rng):
    A = rng.normal(size=(5, 5))
    C = A @ A.T + 0.1 * np.eye(5)
    corr = correlation_matrix(C)
    np.testing.assert_allclose(np.diag(corr), 1.0)
    np.testing.assert_allclose(corr, corr.T)
    samples = rng.multivariate_normal(np.zeros(5), C, size=200_000)
    np.testing.assert_allclose(corr, np.corrcoef(samples.T), atol=0.01)
    D = np.diag(rng.uniform(0.1, 10.0, 5))  # a change of units leaves correlations alone
    np.testing.assert_allclose(correlation_matrix(D @ C @ D), corr, atol=1e-12)


def test_correlation_matrix_zero_variance_is_nan():
    corr = correlation_matrix(np.diag([1.0, 0.0, 4.0]))
    assert np.isnan(corr[1]).all() and np.isnan(corr[:, 1]).all()
    assert corr[0, 0] == 1.0 and corr[2, 2] == 1.0 and corr[0, 2] == 0.0
    with pytest.raises(ValueError, match="square"):
        correlation_matrix(np.zeros((2, 3)))


def _alpha_tz_correlation(distance_mm: float) -> float:
    """corr(alpha, t_z) of refine's covariance at the truth, the camera at ``distance_mm``.

    The focal lengths grow with the distance (a dolly zoom), so that the rig
    fills the same part of the image while the view tends to orthographic.
    """
    rig = load_scene("two-faces")
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], distance_mm, 0.0,
                           up_world=v["up"], forward_world=v["forward"])
    zoom = distance_mm / v["distance_mm"]
    intr = rig.intrinsics
    camera = Camera(alpha=intr["alpha"] * zoom, beta=intr["beta"] * zoom, u0=intr["u0"],
                    v0=intr["v0"], R_cam_world=R, t_cam_world_mm=t, width_px=intr["width_px"],
                    height_px=intr["height_px"])
    q = 2
    x = refine.params_from_camera(camera, q)
    _, J = refine.model_and_jacobian(x, rig.points_world_mm, q)
    corr = correlation_matrix(predicted_covariance(J.reshape(-1, 11 + q), SIGMA_PX))
    names = refine.parameter_names(q)
    np.testing.assert_allclose(np.diag(corr), 1.0)
    return float(corr[names.index("alpha"), names.index("tz")])


def test_alpha_tz_correlation_grows_as_the_camera_moves_away():
    """The orthographic limit: far away only alpha / t_z is seen, so corr(alpha, t_z) -> 1."""
    rho = [_alpha_tz_correlation(d) for d in (520.0, 1040.0, 2080.0, 4000.0)]
    gaps = 1.0 - np.array(rho)
    assert np.all(gaps > 0) and np.all(np.diff(gaps) < 0), rho
    assert gaps[-1] < 0.1 * gaps[0], rho
