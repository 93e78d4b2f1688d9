"""The covariance of calib.uncertainty and the sigma table of the refine method."""

from __future__ import annotations

import numpy as np
import pytest

from calib.camera import Camera
from calib.methods import refine, solve
from calib.rotation import pose_from_orbit
from calib.uncertainty import covariance_from_jacobian, inverse_normal_matrix, predicted_covariance
from scenes import load_scene


def _camera() -> Camera:
    v = load_scene("two-faces").view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], v["distance_mm"],
                           10.0, v["up"], v["forward"])
    return Camera(alpha=970.0, beta=963.0, u0=380.0, v0=270.0, theta=np.radians(89.8),
                  R_cam_world=R, t_cam_world_mm=t, kappa=(-0.2, 0.05))


def test_straight_line_fit_closed_form():
    """y = a + b x: Var(b) = s^2 / sum (x - xbar)^2 and
    Var(a) = s^2 sum x^2 / (n sum (x - xbar)^2)."""
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1000, 50)  # badly scaled columns on purpose
    y = 3.0 + 0.01 * x + rng.standard_normal(50)
    J = np.column_stack([np.ones_like(x), x])
    coef, *_ = np.linalg.lstsq(J, y, rcond=None)
    r = J @ coef - y
    cov = covariance_from_jacobian(J, r)
    s2 = r @ r / 48
    sxx = np.sum((x - x.mean()) ** 2)
    assert cov.dof == 48 and cov.rank == 2
    assert cov.sigma_px == pytest.approx(np.sqrt(s2), rel=1e-12)
    assert cov.covariance[1, 1] == pytest.approx(s2 / sxx, rel=1e-10)
    assert cov.covariance[0, 0] == pytest.approx(s2 * np.sum(x**2) / (50 * sxx), rel=1e-10)
    assert cov.covariance[0, 1] == pytest.approx(-s2 * x.mean() / sxx, rel=1e-10)


def test_rank_deficient_and_stacked():
    """A repeated column is reported by the rank; a stack gives each member's inverse."""
    rng = np.random.default_rng(1)
    J = rng.standard_normal((20, 3))
    J[:, 2] = 2.0 * J[:, 1]
    assert inverse_normal_matrix(J)[1] == 2
    stack = rng.standard_normal((4, 30, 5))
    inv, rank = inverse_normal_matrix(stack)
    np.testing.assert_array_equal(rank, 5)
    for k in range(4):
        np.testing.assert_allclose(inv[k], np.linalg.inv(stack[k].T @ stack[k]), rtol=1e-10)
    np.testing.assert_allclose(predicted_covariance(stack, np.full(4, 0.5)), 0.25 * inv, rtol=1e-14)


def test_refine_sigma_table():
    truth = _camera()
    X = load_scene("two-faces").points_world_mm
    sigma_px = 0.3
    uv = truth.project(X)[0] + sigma_px * np.random.default_rng(2).standard_normal((len(X), 2))
    d = solve("refine", X, uv)
    est = d.estimate
    names = refine.parameter_names(2)
    assert est.sigma_names == names
    assert set(est.sigma) == set(names) | {"theta_deg"}
    assert est.sigma["theta_deg"] == pytest.approx(np.degrees(est.sigma["theta"]))
    assert est.covariance.shape == (len(names), len(names))
    np.testing.assert_allclose(est.covariance, est.covariance.T, rtol=1e-12, atol=0)
    assert np.linalg.eigvalsh(est.covariance).min() > 0
    np.testing.assert_allclose(np.sqrt(np.diag(est.covariance)), [est.sigma[n] for n in names])
    # The estimated noise per coordinate is the one put in (2n - p = 1011 degrees of freedom:
    # ~2% scatter).
    assert d.value("sigma_px") == pytest.approx(sigma_px, rel=0.1)
    # The truth lies within a few standard deviations of the estimate.
    x_true = refine.params_from_camera(truth, 2)
    x_est = refine.params_from_camera(est.camera, 2)
    z = (x_est - x_true) / np.array([est.sigma[n] for n in names])
    assert np.all(np.abs(z) < 5), dict(zip(names, np.round(z, 2)))
    summary = d.summary()
    assert set(summary["sigma"]) == set(est.sigma)


def test_sigma_scales_with_the_noise():
    """Same noise pattern, twice the size: the same fit direction, twice the estimated sigma
    (to first order)."""
    truth = _camera()
    X = load_scene("two-faces").points_world_mm
    z = np.random.default_rng(5).standard_normal((len(X), 2))
    ideal = truth.project(X)[0]
    small = solve("refine", X, ideal + 0.05 * z).estimate.sigma
    large = solve("refine", X, ideal + 0.1 * z).estimate.sigma
    for name in ("alpha", "u0", "tz", "kappa1"):
        assert large[name] / small[name] == pytest.approx(2.0, rel=0.01), name


def test_a_jacobian_lapack_cannot_decompose_is_undetermined_not_an_exception():
    """A fit run off to a camera at 1e17 px left NaN in J: SVD did not converge (a
    traceback) before."""
    J = np.random.default_rng(0).standard_normal((3, 20, 4))
    J[1, 5, 2] = np.nan
    inv, rank = inverse_normal_matrix(J)
    assert rank.tolist() == [4, 0, 4] and np.isnan(inv[1]).all() and np.isfinite(inv[[0, 2]]).all()
    np.testing.assert_allclose(inv[0], np.linalg.inv(J[0].T @ J[0]), rtol=1e-10)
    inv2, rank2 = inverse_normal_matrix(J[1])
    assert rank2 == 0 and np.isnan(inv2).all()
