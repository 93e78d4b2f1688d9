"""Rotations: Rodrigues, Euler angles for tables, and the orbit camera."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from calib.rotation import (cross_matrix, euler_xyz_deg_from_matrix, left_jacobian,
                            matrix_from_rotvec, orthonormality_error, pose_from_orbit,
                            rotvec_from_matrix)

PROPERTY = settings(max_examples=80, deadline=None)
rotvecs = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.array)
unit_vectors = st.lists(st.floats(-1, 1), min_size=3, max_size=3).map(np.array).filter(
    lambda v: np.linalg.norm(v) > 0.1).map(lambda v: v / np.linalg.norm(v))


@PROPERTY
@given(rotvecs)
def test_rodrigues_matches_scipy_and_round_trips(w):
    R = matrix_from_rotvec(w)
    assert np.allclose(R, Rotation.from_rotvec(w).as_matrix(), atol=1e-12)
    assert orthonormality_error(R) < 1e-12 and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(matrix_from_rotvec(rotvec_from_matrix(R)), R, atol=1e-12)


def test_rodrigues_small_angle():
    w = np.array([1e-14, -2e-14, 3e-14])
    assert np.allclose(matrix_from_rotvec(w), Rotation.from_rotvec(w).as_matrix(), atol=1e-15)


@PROPERTY
@given(st.floats(-170, 170), st.floats(-80, 80), st.floats(-170, 170))
def test_euler_xyz_is_Rz_Ry_Rx(a, b, c):
    R = Rotation.from_euler("xyz", [a, b, c], degrees=True).as_matrix()
    assert np.allclose(euler_xyz_deg_from_matrix(R), [a, b, c], atol=1e-8)
    # A slightly non-orthonormal linear estimate: angles of its nearest rotation.
    assert np.allclose(euler_xyz_deg_from_matrix(R + 1e-7 * np.eye(3)), [a, b, c], atol=1e-4)


@PROPERTY
@given(st.floats(0, 360), st.floats(-85, 85), st.floats(100, 5000), st.floats(-180, 180),
       unit_vectors, unit_vectors)
def test_orbit_camera_looks_at_the_target(az, el, distance, roll, up, other):
    forward = np.cross(up, other)
    if np.linalg.norm(forward) < 1e-3:
        return
    target = np.array([10.0, -20.0, 30.0])
    R, t = pose_from_orbit(target, az, el, distance, roll, up_world=up, forward_world=forward)
    assert orthonormality_error(R) < 1e-12 and np.linalg.det(R) == pytest.approx(1.0)
    # The target is on the optical axis at the orbit distance.
    assert np.allclose(R @ target + t, [0.0, 0.0, distance], atol=1e-9 * distance)
    center = -R.T @ t
    e1 = forward / np.linalg.norm(forward)
    e1 = e1 - (e1 @ up) * up
    e1 /= np.linalg.norm(e1)
    direction = (center - target) / distance
    assert direction @ up == pytest.approx(np.sin(np.radians(el)), abs=1e-9)
    assert direction @ e1 == pytest.approx(np.cos(np.radians(el)) * np.cos(np.radians(az)),
                                           abs=1e-9)


@PROPERTY
@given(st.floats(0, 360), st.floats(-80, 80))
def test_without_roll_up_is_up_in_the_image(az, el):
    """Roll 0: the camera's x axis is horizontal and its y axis (image down) points away from up."""
    up = np.array([0.0, 0.0, 1.0])
    R, _ = pose_from_orbit(np.zeros(3), az, el, 1000.0)
    assert R[0] @ up == pytest.approx(0.0, abs=1e-12)
    assert R[1] @ up < 0


def test_roll_turns_about_the_optical_axis():
    R0, t0 = pose_from_orbit(np.zeros(3), 30, 20, 800)
    R1, t1 = pose_from_orbit(np.zeros(3), 30, 20, 800, roll_deg=90)
    assert np.allclose(R1[2], R0[2]) and np.allclose(t1, t0 * [0, 0, 1] + [t0[1], -t0[0], 0],
                                                     atol=1e-9)
    assert np.allclose(R1[0], R0[1]) and np.allclose(R1[1], -R0[0])


def test_looking_straight_down_the_up_axis_is_defined():
    R, t = pose_from_orbit(np.zeros(3), 0, 90, 500)
    assert orthonormality_error(R) < 1e-12
    assert np.allclose(R @ np.zeros(3) + t, [0, 0, 500])


def test_orthonormality_error():
    assert orthonormality_error(np.eye(3)) == 0.0
    assert orthonormality_error(np.diag([1.0, 1.0, 1.01])) == pytest.approx(0.0201)


@PROPERTY
@given(rotvecs)
def test_matrix_from_rotvec_on_a_stack_is_each_alone(w):
    """Rodrigues on a stack (..., 3), small angles among them, is each vector's own rotation."""
    stack = np.stack([w, w * 1e-4, -w, np.zeros(3)])
    R = matrix_from_rotvec(stack)
    for k, v in enumerate(stack):
        np.testing.assert_allclose(R[k], Rotation.from_rotvec(v).as_matrix(), atol=1e-12)


def test_cross_matrix_is_the_cross_product():
    rng = np.random.default_rng(8)
    v, a = rng.standard_normal((6, 3)), rng.standard_normal((6, 3))
    np.testing.assert_allclose(np.einsum("tij,tj->ti", cross_matrix(v), a), np.cross(v, a),
                               rtol=1e-15, atol=1e-15)


def test_left_jacobian_near_zero_and_large_angles():
    """J_l's series branch and closed form agree across the switch; at 170 degrees, against
    differences.

    exp([w + h e_j]) exp([w])^T = exp([h J_l(w) e_j]) to first order in h.
    """
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    below = left_jacobian(axis * 1e-3 * (1 - 1e-15))
    above = left_jacobian(axis * 1e-3 * (1 + 1e-15))
    np.testing.assert_allclose(below, above, rtol=0, atol=1e-15)
    w = axis * np.radians(170.0)
    h = 1e-6
    fd = np.column_stack([
        (Rotation.from_rotvec(w + h * e) * Rotation.from_rotvec(w - h * e).inv()).as_rotvec()
        / (2 * h)
        for e in np.eye(3)])
    np.testing.assert_allclose(left_jacobian(w), fd, atol=1e-8)
    np.testing.assert_allclose(left_jacobian(np.stack([w, axis * 1e-4]))[0], left_jacobian(w))
