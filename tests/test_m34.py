"""The m34 method (eqs. 10-16): zero-skew recovery, and what it says when the data has skew."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from calib.methods import solve
from calib.methods.m34 import design_matrix
from calib.validate import homogeneous as to_h
from strategies import scenarios, scene_camera
from test_homogeneous import EXACT_REL, assert_recovers

PROPERTY = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROPERTY
@given(scenarios(skew=False))
def test_noise_free_recovery_without_skew(s):
    d = solve("m34", s.points_world_mm, s.pixels_px)
    assert_recovers(d.estimate.camera, s.camera, d.estimate.M)
    assert d.estimate.M[2, 3] == 1.0  # eq. (12): m34 = 1
    assert d.value("m34") == pytest.approx(s.camera.t_cam_world_mm[2],
                                           rel=EXACT_REL)  # eq. (16): t_z = m34
    assert d.warnings == ()


@PROPERTY
@given(scenarios(skew=False))
def test_agrees_with_homogeneous_without_noise(s):
    """Both exact without noise; homogeneous in Hartley's frame, where it keeps every
    digit (RAW_SVD_REL)."""
    a = solve("m34", s.points_world_mm, s.pixels_px).estimate.camera
    b = solve("homogeneous", s.points_world_mm, s.pixels_px, normalize=True).estimate.camera
    assert np.allclose(a.K, b.K, rtol=0, atol=EXACT_REL * a.alpha)
    assert np.allclose(a.R_cam_world, b.R_cam_world, rtol=0, atol=EXACT_REL)


@PROPERTY
@given(scenarios(skew=True))
def test_skew_is_reported_with_the_implied_theta(s):
    """Eq. (13) has no skew. With skewed data r1 . r2 = -cos(theta), and the warning names theta."""
    theta_deg = s.camera.theta_deg
    d = solve("m34", s.points_world_mm, s.pixels_px)
    implied = d.value("theta_implied_deg")
    assert implied == pytest.approx(theta_deg, rel=EXACT_REL)
    assert d.value("r1_dot_r2") == pytest.approx(-np.cos(s.camera.theta), abs=1e-8)
    if abs(np.cos(s.camera.theta)) > 1e-3:  # the warning's threshold on |r1 . r2|
        (warning,) = [w for w in d.warnings if "no skew" in w]
        assert f"theta = {theta_deg:.4f} deg" in warning
        assert "use the homogeneous method" in warning
    # What m34 can represent: the focal lengths absorb 1 / sin(theta)
    # (alpha' = alpha / sin theta) ...
    cam = d.estimate.camera
    assert cam.theta == np.pi / 2
    assert cam.alpha == pytest.approx(s.camera.alpha / np.sin(s.camera.theta), rel=EXACT_REL)
    assert cam.beta == pytest.approx(s.camera.beta / np.sin(s.camera.theta), rel=EXACT_REL)
    # ... and M is still reproduced exactly: the skew went into a non-orthonormal R.
    assert d.estimate.rms_px < 1e-6


def test_skew_warning_on_the_default_view():
    cam = scene_camera("two-faces", theta=np.radians(80.0))
    from scenes import load_scene

    X = np.array(load_scene("two-faces").points_world_mm)
    d = solve("m34", X, cam.project(X)[0])
    assert any(re.search(r"implies theta = 80\.0000 deg, which eq\. \(13\) cannot represent", w)
               for w in d.warnings)
    assert any("R is not orthonormal" in w for w in d.warnings)


def test_design_matrix_is_eq_12():
    P_i = np.array([10.0, -20.0, 30.0, 1.0])
    u, v = 400.0, 250.0
    A, U = design_matrix(P_i[None], np.array([[u, v]]))
    Px, Py, Pz, _ = P_i
    assert A[0].tolist() == [Px, Py, Pz, 1, 0, 0, 0, 0, -u * Px, -u * Py, -u * Pz]
    assert A[1].tolist() == [0, 0, 0, 0, Px, Py, Pz, 1, -v * Px, -v * Py, -v * Pz]
    assert U.tolist() == [u, v]


def test_least_squares_equals_normal_equations_on_a_well_scaled_system():
    """Eq. (12) m = (K^T K)^-1 K^T U is what lstsq solves (here with the noise the lab uses)."""
    from scenes import load_scene

    X = np.array(load_scene("two-faces").points_world_mm)
    cam = scene_camera("two-faces")
    uv = cam.project(X)[0] + 0.5 * np.random.default_rng(2).standard_normal((len(X), 2))
    d = solve("m34", X, uv)
    A, U = design_matrix(to_h(X), uv)
    scale = np.linalg.norm(A, axis=0)  # column scaling keeps the normal
                                       # equations solvable in doubles
    As = A / scale
    m_normal = np.linalg.solve(As.T @ As, As.T @ U) / scale
    assert np.allclose(d.value("m"), m_normal, rtol=1e-6, atol=0)
    assert [s.eq for s in d.steps] == ["10", "11", "12", "13", "14", "15", "16", "", "1"]
