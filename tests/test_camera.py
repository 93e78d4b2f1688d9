"""The camera model: K (eq. 4), M = K [R | t], projection (eq. 1) with and without distortion."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings

from calib import distortion
from calib.camera import Camera, intrinsic_matrix
from strategies import scenarios, scene_camera

PROPERTY = settings(max_examples=60, deadline=None)


def test_K_is_eq_4():
    theta = np.radians(80.0)
    K = intrinsic_matrix(900.0, 800.0, theta, 380.0, 290.0)
    assert K[0].tolist() == pytest.approx([900.0, -900.0 / np.tan(theta), 380.0])
    assert K[1].tolist() == pytest.approx([0.0, 800.0 / np.sin(theta), 290.0])
    assert K[2].tolist() == [0.0, 0.0, 1.0]
    assert (intrinsic_matrix(900.0, 800.0, np.pi / 2, 380.0, 290.0)[0, 1]
            == pytest.approx(0.0, abs=1e-12))


@PROPERTY
@given(scenarios(skew=True))
def test_projection_is_eq_1(s):
    """u = m1.P / m3.P, v = m2.P / m3.P, and also K applied to the camera-frame point divided by
    z."""
    cam, X = s.camera, s.points_world_mm
    pixels, depth = cam.project_ideal(X)
    Xh = np.column_stack([X, np.ones(len(X))])
    m1, m2, m3 = cam.M
    assert np.allclose(pixels[:, 0], (Xh @ m1) / (Xh @ m3), rtol=1e-12)
    assert np.allclose(pixels[:, 1], (Xh @ m2) / (Xh @ m3), rtol=1e-12)
    Xc = cam.to_camera(X)
    assert np.allclose(depth, Xc[:, 2])
    assert np.allclose(pixels, (Xc @ cam.K.T)[:, :2] / Xc[:, 2:3], rtol=1e-12)


@PROPERTY
@given(scenarios(skew=True))
def test_optical_center_is_the_null_vector_of_M(s):
    C = s.camera.center_world_mm
    assert np.allclose(s.camera.M @ np.append(C, 1.0), 0.0,
                       atol=1e-9 * np.abs(s.camera.M).max() * np.linalg.norm(C))
    assert np.allclose(s.camera.to_camera(C[None])[0], 0.0, atol=1e-9 * np.linalg.norm(C))


def test_depth_sign_behind_the_camera():
    cam = Camera(alpha=900.0, beta=900.0, u0=384.0, v0=288.0, R_cam_world=np.eye(3),
                 t_cam_world_mm=np.array([0.0, 0.0, 500.0]))
    _, depth = cam.project_ideal(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -500.0],
                                           [0.0, 0.0, -800.0]]))
    assert depth.tolist() == [500.0, 0.0, -300.0]
    pixels, depth = cam.replace(kappa=(0.05,)).project(np.array([[0.0, 0.0, -800.0],
                                                                 [10.0, 0.0, 0.0]]))
    # no distortion solve behind the camera
    assert np.isnan(pixels[0]).all() and np.isfinite(pixels[1]).all()


def test_axes_x_right_y_down():
    """A point to the camera's right (+x) has larger u, below (+y) larger v: image origin
    top-left."""
    cam = Camera(alpha=900.0, beta=900.0, u0=384.0, v0=288.0, R_cam_world=np.eye(3),
                 t_cam_world_mm=np.array([0.0, 0.0, 500.0]))
    (c, right, down), _ = cam.project(np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0],
                                                [0.0, 10.0, 0.0]]))
    assert right[0] > c[0] and right[1] == c[1]
    assert down[1] > c[1] and down[0] == c[0]


def test_project_with_kappa_is_distort_of_the_ideal():
    cam = scene_camera("two-faces", kappa=(-0.2, 0.05), center_px=(380.0, 280.0))
    from scenes import load_scene

    X = np.array(load_scene("two-faces").points_world_mm)
    ideal, _ = cam.project_ideal(X)
    observed, _ = cam.project(X)
    assert np.allclose(observed, distortion.distort(ideal, (380.0, 280.0), cam.kappa, cam.alpha,
                                                    cam.beta, cam.theta), atol=1e-9)
    # Barrel (kappa1 < 0 in eq. 17 with lambda of the observed point): points move away from the
    # center.
    r_obs = np.linalg.norm(observed - [380.0, 280.0], axis=1)
    r_ideal = np.linalg.norm(ideal - [380.0, 280.0], axis=1)
    assert np.all(r_obs >= r_ideal - 1e-9)


def test_distortion_center_defaults_to_principal_point():
    cam = scene_camera("cloud")
    assert cam.distortion_center_px.tolist() == [cam.u0, cam.v0]
    assert cam.replace(center_px=(1.0, 2.0)).distortion_center_px.tolist() == [1.0, 2.0]


def test_replace_and_validation():
    cam = scene_camera("corner")
    other = cam.replace(alpha=1234.0)
    assert other.alpha == 1234.0 and cam.alpha != 1234.0
    assert other.K[0, 0] == 1234.0
    with pytest.raises(ValueError, match="at most three kappa"):
        cam.replace(kappa=(0.1, 0.1, 0.1, 0.1))
    assert cam.replace(theta=np.radians(88.0)).theta_deg == pytest.approx(88.0)


def test_to_dict_is_json_and_consistent():
    cam = scene_camera("two-faces", theta=np.radians(89.0), kappa=(0.01,))
    d = json.loads(json.dumps(cam.to_dict()))
    assert np.allclose(d["K"], cam.K) and np.allclose(d["M"], cam.M)
    assert d["theta_deg"] == pytest.approx(89.0) and d["kappa"] == [0.01]
    assert set(cam.parameters()) == {"alpha", "beta", "theta", "u0", "v0", "tx", "ty", "tz",
                                     "kappa1"}


def test_corner_radius_is_eq_18_at_the_farthest_corner():
    cam = Camera(alpha=970.0, beta=963.0, u0=372.0, v0=277.0, R_cam_world=np.eye(3),
                 t_cam_world_mm=np.zeros(3))
    corners = np.array([[0, 0], [768, 0], [0, 576], [768, 576]]) - [372.0, 277.0]
    expected = np.sqrt(np.max(corners[:, 0] ** 2 / 970.0**2 + corners[:, 1] ** 2 / 963.0**2))
    assert cam.corner_radius() == pytest.approx(expected, rel=1e-12)
