"""The lecture's radial distortion (eqs. 17-18): formulas, round trip, invertibility."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from calib import distortion
from calib.camera import Camera
from calib.errors import CalibError

PROPERTY = settings(max_examples=80, deadline=None)
ALPHA, BETA = 970.0, 963.0
CENTRE = np.array([372.0, 277.0])
WIDTH, HEIGHT = 768, 576


def image_grid(n: int = 15) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, WIDTH, n), np.linspace(0, HEIGHT, n))
    return np.column_stack([u.ravel(), v.ravel()])


def corner_radius(theta: float) -> float:
    cam = Camera(alpha=ALPHA, beta=BETA, theta=theta, u0=CENTRE[0], v0=CENTRE[1],
                 R_cam_world=np.eye(3), t_cam_world_mm=np.zeros(3))
    return cam.corner_radius()


kappas = st.lists(st.floats(-0.4, 0.4), min_size=1, max_size=3).map(tuple)
thetas = st.floats(np.radians(80.0), np.radians(100.0))


@PROPERTY
@given(st.floats(-500, 500), st.floats(-500, 500), thetas)
def test_d2_is_eq_18_in_both_forms(u, v, theta):
    """d^2 = u^2/alpha^2 + v^2/beta^2 + 2uv cos(theta)/(alpha beta) = u_hat^2 + v_hat^2 (the slide's
    derivation)."""
    d2 = distortion.d2_from_centered(np.array([[u, v]]), ALPHA, BETA, theta)[0]
    u_hat = u / ALPHA + v * np.cos(theta) / BETA
    v_hat = v * np.sin(theta) / BETA
    assert d2 == pytest.approx(u_hat**2 + v_hat**2, rel=1e-12, abs=1e-15)
    N = distortion.normalizing_matrix(ALPHA, BETA, theta)
    assert d2 == pytest.approx(np.sum((N @ [u, v]) ** 2), rel=1e-12, abs=1e-15)


def test_normalizing_matrix_inverts_K():
    from calib.camera import intrinsic_matrix

    K = intrinsic_matrix(ALPHA, BETA, np.radians(85.0), 0.0, 0.0)
    assert np.allclose(distortion.normalizing_matrix(ALPHA, BETA, np.radians(85.0)) @ K[:2, :2],
                       np.eye(2))


@PROPERTY
@given(kappas, st.floats(0.0, 3.0))
def test_lambda_is_the_polynomial_of_eq_17(kappa, d2):
    expected = 1.0 + sum(k * d2 ** (p + 1) for p, k in enumerate(kappa))
    assert distortion.lambda_from_d2(np.array([d2]), kappa)[0] == pytest.approx(expected, rel=1e-12)


@PROPERTY
@given(kappas, thetas)
def test_round_trip_to_1e_10_px(kappa, theta):
    """Observed -> ideal (explicit) -> observed (solved) returns the pixel, over the whole image."""
    r_corner = corner_radius(theta)
    assume(distortion.max_invertible_radius(kappa, 10 * r_corner) > r_corner * 1.05)
    observed = image_grid()
    ideal = distortion.undistort(observed, CENTRE, kappa, ALPHA, BETA, theta)
    back = distortion.distort(ideal, CENTRE, kappa, ALPHA, BETA, theta, r_max=r_corner)
    assert np.max(np.abs(back - observed)) < 1e-10


@PROPERTY
@given(kappas, thetas, st.floats(0.05, 1.0))
def test_distorted_point_satisfies_eq_17(kappa, theta, fraction):
    """p - c = (p_ideal - c) / lambda(d^2 of p): on the ray from c, with lambda of the observed
    point."""
    r_corner = corner_radius(theta)
    assume(distortion.max_invertible_radius(kappa, 10 * r_corner) > r_corner * 1.05)
    # reachable ideals
    ideal_in = distortion.undistort(image_grid(7), CENTRE, kappa, ALPHA, BETA, theta)
    ideal = CENTRE + fraction * (ideal_in - CENTRE)
    p = distortion.distort(ideal, CENTRE, kappa, ALPHA, BETA, theta)
    lam = distortion.lambda_from_d2(distortion.d2_from_centered(p - CENTRE, ALPHA, BETA, theta),
                                    kappa)
    assert np.allclose((p - CENTRE) * lam[:, None], ideal - CENTRE, rtol=0, atol=1e-9)


def test_no_kappa_is_the_identity():
    pts = image_grid(5)
    assert np.array_equal(distortion.distort(pts, CENTRE, (), ALPHA, BETA, np.pi / 2), pts)
    assert np.array_equal(distortion.undistort(pts, CENTRE, (0.0,), ALPHA, BETA, np.pi / 2), pts)


def _first_nonincreasing_radius(kappa, r_limit: float, n: int = 200_001) -> float:
    """Dense numerical check: the first r where f(r) = r lambda(r^2) stops increasing (finite
    differences)."""
    r = np.linspace(0.0, r_limit, n)
    f = r * distortion.lambda_from_d2(r * r, kappa)
    bad = np.flatnonzero(np.diff(f) <= 0)
    return float(r[bad[0]]) if bad.size else float(r_limit)


@PROPERTY
@given(st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=3).map(tuple))
def test_max_invertible_radius_against_a_dense_check(kappa):
    r_limit = 3.0
    r_ok = distortion.max_invertible_radius(kappa, r_limit)
    numeric = _first_nonincreasing_radius(kappa, r_limit)
    assert r_ok <= r_limit
    assert r_ok == pytest.approx(numeric, abs=2 * r_limit / 200_000)


@pytest.mark.parametrize("kappa1, root", [(-0.5, np.sqrt(1 / 1.5)), (-2.0, np.sqrt(1 / 6.0))])
def test_max_invertible_radius_closed_form_q1(kappa1, root):
    """q = 1: f'(r) = 1 + 3 kappa1 r^2 vanishes at r = 1 / sqrt(-3 kappa1)."""
    assert distortion.max_invertible_radius((kappa1,), 10.0) == pytest.approx(root, rel=1e-12)
    assert distortion.max_invertible_radius((abs(kappa1),), 10.0) == 10.0


def test_non_invertible_inside_the_image_is_a_calib_error():
    cam = Camera(alpha=ALPHA, beta=BETA, u0=CENTRE[0], v0=CENTRE[1], R_cam_world=np.eye(3),
                 t_cam_world_mm=np.array([0.0, 0.0, 500.0]),
                 kappa=(-2.0,))  # f' = 0 at r = 0.41 < corner 0.51
    with pytest.raises(CalibError, match=r"non-invertible inside the image: .* at normalized "
                                         r"radius 0\.408 < 0\.513 \(the image corner\)"):
        cam.project(np.array([[10.0, 10.0, 0.0]]))


def test_unreachable_ideal_point_is_a_calib_error():
    """Beyond f(r_ok) no observed point maps to the ideal one (kappa1 < 0 without an image
    bound)."""
    far = CENTRE + np.array([[5 * ALPHA, 0.0]])  # normalized ideal radius 5
    with pytest.raises(CalibError, match="cannot produce some points"):
        distortion.distort(far, CENTRE, (-0.3,), ALPHA, BETA, np.pi / 2)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-0.6, 0.6), min_size=1, max_size=3), st.floats(0.01, 1.5))
def test_plain_newton_agrees_with_the_safeguarded_search(kappa, r_top):
    """The fast path (plain Newton) finds the root the bisection-safeguarded search finds, or hands
    over."""
    from calib.distortion import _newton, _safeguarded_newton, max_invertible_radius

    kappa = tuple(kappa)
    assume(any(kappa))  # distort() returns a pinhole camera's points as they are
    r_ok = max_invertible_radius(kappa, 4 * r_top + 10.0)
    f_ok = r_ok * (1 + sum(k * r_ok ** (2 * p) for p, k in enumerate(kappa, start=1)))
    r_ideal = np.linspace(0.0, min(r_top, f_ok * 0.999), 50)
    fast = _newton(r_ideal, kappa, r_ok)
    slow = _safeguarded_newton(r_ideal, kappa, r_ok)
    if fast is not None:
        np.testing.assert_allclose(fast, slow, rtol=1e-13, atol=1e-14)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=3), st.floats(0.05, 3.0))
def test_the_quick_positivity_test_never_hides_a_root(kappa, r_limit):
    """Where the coefficient bound says f' > 0 on [0, r_limit], no root of f' lies there."""
    from calib.distortion import max_invertible_radius

    r = np.linspace(0.0, r_limit, 2001)
    slope = 1 + sum((2 * p + 1) * k * r ** (2 * p) for p, k in enumerate(kappa, start=1))
    r_ok = max_invertible_radius(tuple(kappa), r_limit)
    assert np.all(slope[r < r_ok * (1 - 1e-9)] > -1e-12)
