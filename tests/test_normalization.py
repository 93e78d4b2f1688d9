"""Hartley normalization (calib/normalization.py) and the ``normalize`` option of the three linear
solves."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from calib import normalization as hartley
from calib.camera import Camera
from calib.methods import homogeneous, m34, radial, solve
from calib.observations import observe
from calib.rotation import pose_from_orbit
from scenes import load_scene
from strategies import scenarios

TOL = 1e-8  # the acceptance bound: normalization leaves noise-free answers unchanged
PLAIN_GAIN = 1e3  # the raw solve's error over eps sigma_1 / sigma_11 (at most 325 measured)


def _points(dim):
    return arrays(np.float64, st.tuples(st.integers(3, 40), st.just(dim)),
                  elements=st.floats(-1e4, 1e4, allow_nan=False)).filter(
        lambda X: np.linalg.norm(X - X.mean(axis=0), axis=1).mean() > 1e-3)


@settings(max_examples=60, deadline=None)
@given(_points(3), _points(2))
def test_similarities_put_the_data_in_hartleys_frame(X, uv):
    Xn = hartley.apply(hartley.similarity_3d(X), X)
    uvn = hartley.apply(hartley.similarity_2d(uv), uv)
    np.testing.assert_allclose(Xn.mean(axis=0), 0, atol=1e-9)
    np.testing.assert_allclose(uvn.mean(axis=0), 0, atol=1e-9)
    assert np.linalg.norm(Xn, axis=1).mean() == pytest.approx(np.sqrt(3.0), rel=1e-9)
    assert np.linalg.norm(uvn, axis=1).mean() == pytest.approx(np.sqrt(2.0), rel=1e-9)
    # The pure scale keeps 0 where it is (the distortion center of the radial method).
    T = hartley.scaling_2d(uv)
    np.testing.assert_array_equal(T[:2, 2], 0.0)
    assert (np.linalg.norm(hartley.apply(T, uv), axis=1).mean()
            == pytest.approx(np.sqrt(2.0), rel=1e-9))


@settings(max_examples=50, deadline=None)
@given(scenarios())
def test_denormalize_inverts_the_change_of_frames(s):
    """M' = T_px M T_world^-1 projects normalized points to normalized pixels; denormalize gives M
    back."""
    M = s.camera.M
    norm = hartley.normalize(s.points_world_mm, s.pixels_px)
    M_normalized = norm.T_px @ M @ np.linalg.inv(norm.T_world)
    h = norm.points_h @ M_normalized.T
    np.testing.assert_allclose(h[:, :2] / h[:, 2:], norm.pixels, atol=1e-9)
    np.testing.assert_allclose(hartley.denormalize(M_normalized, norm.T_px, norm.T_world), M,
                               atol=1e-10 * np.abs(M).max())


def test_condition_number_agrees_with_numpy():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((30, 11)) * np.logspace(0, 5, 11)
    assert hartley.condition_number(A, rank=11) == pytest.approx(np.linalg.cond(A), rel=1e-12)


def _same_camera(a: Camera, b: Camera, rel=TOL):
    for name in ("alpha", "beta", "theta", "u0", "v0"):
        assert getattr(a, name) == pytest.approx(getattr(b, name), rel=rel), name
    np.testing.assert_allclose(a.R_cam_world, b.R_cam_world, atol=rel)
    np.testing.assert_allclose(a.t_cam_world_mm, b.t_cam_world_mm,
                               atol=rel * np.linalg.norm(b.t_cam_world_mm))


@settings(max_examples=50, deadline=None)
@given(scenarios())
def test_homogeneous_noise_free_unchanged(s):
    plain = homogeneous.solve(s.points_world_mm, s.pixels_px)
    normalized = homogeneous.solve(s.points_world_mm, s.pixels_px, normalize=True)
    # The raw P's SVD (the slide's) gives its null vector to about eps sigma_1 / sigma_11 (the gap
    # to the next singular value: Wedin's bound), and the camera follows: over 1,500 noise-free
    # scenarios the two agreed within 325 times that (and within 2.5e-8 at worst, 4e-13
    # normalized). A far camera's P is that much worse conditioned, so the bound scales with it.
    sigma = np.asarray(plain.value("singular_values"))
    plain_accuracy = PLAIN_GAIN * np.finfo(float).eps * sigma[0] / sigma[-2]
    _same_camera(normalized.estimate.camera, plain.estimate.camera, rel=max(TOL, plain_accuracy))
    _same_camera(normalized.estimate.camera, s.camera, rel=1e-6)
    M = normalized.estimate.M
    assert np.linalg.norm(M) == pytest.approx(1.0, rel=1e-14)  # unit norm, as without
    np.testing.assert_allclose(M, plain.estimate.M, atol=TOL)


@settings(max_examples=50, deadline=None)
@given(scenarios(skew=False))
def test_m34_noise_free_unchanged_and_m34_is_one(s):
    plain = m34.solve(s.points_world_mm, s.pixels_px)
    normalized = m34.solve(s.points_world_mm, s.pixels_px, normalize=True)
    M = normalized.estimate.M
    assert M[2, 3] == 1.0  # m34 = 1 in the original frame, not only in the normalized one
    np.testing.assert_allclose(M, plain.estimate.M, rtol=0,
                               atol=TOL * np.abs(plain.estimate.M).max())
    _same_camera(normalized.estimate.camera, plain.estimate.camera)
    # ... and decomposed by eqs. (13)-(16): their m34 is the recovered t_z.
    assert normalized.value("m34") == pytest.approx(normalized.estimate.camera.t_cam_world_mm[2],
                                                    rel=1e-12)
    assert normalized.value("M_normalized")[2, 3] == 1.0


@settings(max_examples=30, deadline=None)
@given(scenarios(), st.integers(1, 3))
def test_radial_noise_free_unchanged(s, q):
    c = (s.camera.u0, s.camera.v0)
    plain = radial.solve(s.points_world_mm, s.pixels_px, distortion_terms=q, center=c)
    normalized = radial.solve(s.points_world_mm, s.pixels_px, distortion_terms=q, center=c,
                              normalize=True)
    _same_camera(normalized.estimate.camera, plain.estimate.camera)
    # kappa_p matters through kappa_p d^(2p): compare each term at the image corner's radius, where
    # it is largest (a far camera sees d ~ 0.2, and kappa3 then moves the image by ~1e-7 px per
    # 1e-6).
    r = plain.estimate.camera.corner_radius()
    powers = r ** (2 * np.arange(1, q + 1))
    np.testing.assert_allclose(np.array(normalized.estimate.camera.kappa) * powers,
                               np.array(plain.estimate.camera.kappa) * powers, rtol=0, atol=1e-6)


def test_m34_normalized_fixes_the_centroid_depth_not_the_origins():
    """With noise, m34 = 1 fixes the depth of the world origin, so moving the origin changes the
    answer; normalized, m34' = 1 fixes that of the rig's centroid, so it does not (up to
    rounding)."""
    rig = load_scene("corner")
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], v["distance_mm"])
    cam = Camera(alpha=900.0, beta=880.0, u0=380.0, v0=290.0, R_cam_world=R, t_cam_world_mm=t)
    X, uv = observe(cam, rig.points_world_mm, sigma_px=0.5, seed=4).used()
    shift_mm = np.array([200.0, -150.0, 100.0])  # the same rig, the world origin elsewhere
    a = m34.solve(X, uv, normalize=True).estimate.camera
    b = m34.solve(X + shift_mm, uv, normalize=True).estimate.camera
    for name in ("alpha", "beta", "u0", "v0"):
        assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-9), name
    a0 = m34.solve(X, uv).estimate.camera
    b0 = m34.solve(X + shift_mm, uv).estimate.camera
    assert abs(b0.alpha - a0.alpha) > 1e-6 * a0.alpha


def test_default_has_no_normalization_step(oulu):
    for method in ("homogeneous", "m34", "radial"):
        d = solve(method, oulu.points_world_mm, oulu.pixels_px)
        assert not any("Hartley" in s.title for s in d.steps)
        assert "normalize" not in d.options or d.options["normalize"] is False


@pytest.mark.parametrize("method, at_least", [("homogeneous", 1e4), ("m34", 1e4), ("radial", 1e2)])
def test_oulu_condition_drops_by_orders_of_magnitude(oulu, method, at_least):
    X, uv = oulu.points_world_mm, oulu.pixels_px
    d = solve(method, X, uv, normalize=True)
    step = next(s for s in d.steps if s.title.startswith("Hartley normalization"))
    before, after = step.values["condition_before"], step.values["condition_after"]
    assert before / after > at_least, (before, after)
    assert after < 10  # Hartley's frame makes every column of order 1
    # The answer on real (noisy) data moves only by what the different algebraic error allows.
    plain = solve(method, X, uv).estimate.camera
    assert d.estimate.camera.alpha == pytest.approx(plain.alpha, rel=1e-3)
    if method == "m34":  # the un-normalized system is full rank: a second opinion from numpy
        assert before == pytest.approx(
            np.linalg.cond(m34.design_matrix(np.column_stack([X, np.ones(len(X))]), uv)[0]),
            rel=1e-9)
