"""The radial method (eqs. 17-28) against synthetic truth, OpenCV and the Oulu data."""

from __future__ import annotations


import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from calib import distortion
from calib.camera import Camera
from calib.decompose_radial import decompose_radial
from calib.errors import CalibError
from calib.methods import radial, solve
from calib.observations import observe
from calib.rotation import pose_from_orbit
from scenes import load_scene
from strategies import scenarios

REL = 1e-6  # the acceptance bound for noise-free data


def _two_faces_camera(*, kappa=(-0.2, 0.05), theta_deg=89.5, roll_deg=0.0) -> Camera:
    v = load_scene("two-faces").view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], v["distance_mm"],
                           roll_deg, v["up"], v["forward"])
    return Camera(alpha=970.0, beta=963.0, u0=372.0, v0=277.0, theta=np.radians(theta_deg),
                  R_cam_world=R, t_cam_world_mm=t, kappa=kappa, center_px=(372.0, 277.0))


def _assert_recovers(est: Camera, truth: Camera, rel: float = REL, kappa_atol: tuple | None = None):
    for name in ("alpha", "beta", "theta"):
        assert getattr(est, name) == pytest.approx(getattr(truth, name), rel=rel), name
    np.testing.assert_allclose(est.R_cam_world, truth.R_cam_world, atol=rel)
    np.testing.assert_allclose(est.t_cam_world_mm, truth.t_cam_world_mm,
                               atol=rel * np.linalg.norm(truth.t_cam_world_mm))
    assert (est.u0, est.v0) == tuple(truth.distortion_center_px)
    np.testing.assert_allclose(est.distortion_center_px, truth.distortion_center_px)
    assert len(est.kappa) == len(truth.kappa)
    if kappa_atol is None:
        np.testing.assert_allclose(est.kappa, truth.kappa, rtol=rel)
    else:
        error = np.abs(np.subtract(est.kappa, truth.kappa))
        assert np.all(error <= kappa_atol), (est.kappa, truth.kappa, kappa_atol)


@pytest.mark.parametrize("kappa", [(-0.2,), (-0.2, 0.05), (-0.2, 0.05, 0.02)],
                         ids=["q1", "q2", "q3"])
@pytest.mark.parametrize("normalize", [False, True])
@pytest.mark.parametrize("roll_deg", [0.0, 180.0])
def test_noise_free_recovers_every_parameter(kappa, normalize, roll_deg):
    truth = _two_faces_camera(kappa=kappa, roll_deg=roll_deg)
    X, uv = observe(truth, load_scene("two-faces").points_world_mm).used()
    d = radial.solve(X, uv, distortion_terms=len(kappa), center=truth.center_px,
                     normalize=normalize)
    _assert_recovers(d.estimate.camera, truth)
    assert d.estimate.rms_px < 1e-9
    # The residuals are those of the full model, Camera.project.
    np.testing.assert_allclose(d.estimate.reprojected_px, d.estimate.camera.project(X)[0])
    assert (d.options["distortion_terms"] == len(kappa)
            and d.summary()["kappa"] == list(d.estimate.camera.kappa))


def test_derivation_shows_each_equation_and_both_signs():
    truth = _two_faces_camera()
    X, uv = observe(truth, load_scene("two-faces").points_world_mm).used()
    d = radial.solve(X, uv, distortion_terms=2, center=truth.center_px)
    for eq in ("19", "20", "21", "22", "23", "24", "25", "26", "27", "28", "17"):
        d.step(eq)
    # The two candidates differ by a turn of pi about the optical axis: r1, r2 flip, r3 does not.
    R_plus, R_minus = d.value("R_epsilon_plus"), d.value("R_epsilon_minus")
    np.testing.assert_allclose(R_minus, np.diag([-1.0, -1.0, 1.0]) @ R_plus, atol=1e-15)
    chosen = {1: R_plus, -1: R_minus}[d.value("epsilon")]
    np.testing.assert_allclose(chosen, truth.R_cam_world, atol=1e-9)
    assert d.value("points_agreeing") == len(X)
    assert d.value("beta_over_alpha") == pytest.approx(963.0 / 970.0, rel=1e-12)


def test_decompose_radial_of_a_true_m_is_exact():
    """Eqs. (21)-(26) on K_c [R | t] (centered K), at any scale and sign: R, t_x, t_y, theta,
    beta / alpha."""
    truth = _two_faces_camera(theta_deg=93.0)
    X = load_scene("two-faces").points_world_mm
    Xh = np.column_stack([X, np.ones(len(X))])
    M_c = truth.replace(u0=0.0, v0=0.0).M
    ideal_centered = (Xh @ M_c[:2].T) / (Xh @ M_c[2])[:, None]
    for scale in (3.7e-5, -2.0):
        dec = decompose_radial(scale * M_c[:2], Xh, ideal_centered)
        np.testing.assert_allclose(dec.R_cam_world, truth.R_cam_world, atol=1e-12)
        assert (dec.tx_mm, dec.ty_mm) == pytest.approx(tuple(truth.t_cam_world_mm[:2]), abs=1e-9)
        assert dec.theta == pytest.approx(truth.theta, rel=1e-12)
        assert dec.beta_over_alpha == pytest.approx(truth.beta / truth.alpha, rel=1e-12)
        assert dec.epsilon == np.sign(scale)


@st.composite
def _distorted(draw):
    """A hypothesis scenario with q kappa terms, each moving the image corner by at
    most 5 % of its radius.

    With |kappa_p r^(2p)| <= 0.05 at the corner radius r, f'(r) = 1 + sum (2p + 1) kappa_p r^(2p)
    stays above 1 - 0.05 (3 + 5 + 7) = 0.25: the model is invertible over the whole image.
    """
    s = draw(scenarios())
    q = draw(st.integers(1, 3))
    cam = s.camera.replace(center_px=(s.camera.u0, s.camera.v0))
    r_corner = cam.corner_radius()
    effects = [draw(st.sampled_from((-1.0, 1.0))) * draw(st.floats(1e-3, 0.05)) for _ in range(q)]
    kappa = tuple(e / r_corner ** (2 * p) for p, e in enumerate(effects, start=1))
    return cam.replace(kappa=kappa), s.points_world_mm, q


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_distorted())
def test_hypothesis_noise_free_random_cameras(case):
    truth, X, q = case
    obs = observe(truth, X)
    X_used, uv = obs.used()
    assume(len(X_used) >= radial.MIN_POINTS)
    d = radial.solve(X_used, uv, distortion_terms=q, center=truth.center_px,
                     image_size_px=(truth.width_px, truth.height_px))
    # kappa_p is seen through its effect kappa_p d^(2p) at the largest radius d the rig reaches (a
    # kappa_3 on a rig that covers a fifth of the image moves its points by ~1e-6 of their radius):
    # compare there.
    x_px = uv - truth.distortion_center_px
    d_max = np.sqrt(distortion.d2_from_centered(x_px, truth.alpha, truth.beta, truth.theta).max())
    effect_atol = 1e-9  # of the radius: ~1e-7 px here
    _assert_recovers(d.estimate.camera, truth,
                     kappa_atol=effect_atol / d_max ** (2 * np.arange(1, q + 1)))
    assert d.estimate.rms_px < 1e-6


def test_too_few_points():
    truth = _two_faces_camera()
    X, uv = observe(truth, load_scene("two-faces").points_world_mm).used()
    with pytest.raises(CalibError, match="radial method needs at least 8 points"):
        radial.solve(X[:7], uv[:7], center=truth.center_px)


def test_planar_rig():
    rig = load_scene("plane")
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], v["distance_mm"])
    cam = Camera(alpha=900.0, beta=900.0, u0=384.0, v0=288.0, R_cam_world=R, t_cam_world_mm=t,
                 kappa=(0.1,))
    X, uv = observe(cam, rig.points_world_mm).used()
    with pytest.raises(CalibError, match="planar"):
        solve("radial", X, uv)


@pytest.mark.parametrize("bad", [0, 4, 2.0, True, "2"])
def test_distortion_terms_out_of_range(bad):
    truth = _two_faces_camera()
    X, uv = observe(truth, load_scene("two-faces").points_world_mm).used()
    with pytest.raises(CalibError, match="must be one of 1, 2, 3") as info:
        radial.solve(X, uv, distortion_terms=bad)
    assert info.value.parameter == "distortion_terms"


def test_center_options_are_checked():
    truth = _two_faces_camera()
    X, uv = observe(truth, load_scene("two-faces").points_world_mm).used()
    with pytest.raises(CalibError, match="not both") as info:
        radial.solve(X, uv, center=(1.0, 2.0), center_from="linear")
    assert info.value.parameter == "center"
    with pytest.raises(CalibError, match="comes from one of image, linear, got 'middle'") as info:
        radial.solve(X, uv, center_from="middle")
    assert info.value.parameter == "center_from"
    with pytest.raises(CalibError, match="two finite numbers") as info:
        radial.solve(X, uv, center=(1.0, np.nan))
    assert info.value.parameter == "center"
    with pytest.raises(CalibError, match="within 1e\\+15 px") as info:
        radial.solve(X, uv, center=(1e16, 0.0))
    assert info.value.parameter == "center"
    with pytest.raises(CalibError, match="does not take the parameter distortion_terms"):
        solve("homogeneous", X, uv, distortion_terms=2)


def test_default_center_is_the_image_center_and_linear_uses_the_homogeneous_estimate():
    truth = _two_faces_camera(kappa=(0.0,))  # no distortion: the linear estimate is exact
    X, uv = observe(truth, load_scene("two-faces").points_world_mm).used()
    d = radial.solve(X, uv, image_size_px=(800, 600))
    assert tuple(d.estimate.camera.center_px) == (400.0, 300.0)
    lin = solve("homogeneous", X, uv).estimate.camera
    d = radial.solve(X, uv, center_from="linear")
    assert d.estimate.camera.center_px == pytest.approx((lin.u0, lin.v0), abs=1e-12)
    # ... and with the true center found, everything else follows.
    assert d.estimate.camera.alpha == pytest.approx(truth.alpha, rel=REL)
    assert d.estimate.camera.kappa[0] == pytest.approx(0.0, abs=1e-9)


def test_error_shrinks_with_the_noise():
    """Same noise pattern, scaled: to first order the error is proportional to sigma, so
    it vanishes with it.

    (At sigma = 1 px the kappa_2 error is no longer linear in sigma on this rig: kappa_2
    is weakly determined.)
    """
    truth = _two_faces_camera()
    X = load_scene("two-faces").points_world_mm
    errors = []
    for sigma_px in (0.3, 0.03, 0.003):
        X_used, uv = observe(truth, X, sigma_px=sigma_px, seed=7).used()
        cam = radial.solve(X_used, uv, distortion_terms=2, center=truth.center_px).estimate.camera
        errors.append(max(abs(cam.alpha / truth.alpha - 1), abs(cam.beta / truth.beta - 1),
                          abs(cam.kappa[0] - truth.kappa[0]), abs(cam.kappa[1] - truth.kappa[1]),
                          np.abs(cam.R_cam_world - truth.R_cam_world).max()))
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    assert all(5 < r < 20 for r in ratios), ratios  # ~10 per decade of sigma
    assert errors[-1] < 1e-3


def test_wrong_image_frame_is_a_clear_error():
    truth = _two_faces_camera()
    X, uv = observe(truth, load_scene("two-faces").points_world_mm).used()
    flipped = uv.copy()
    flipped[:, 1] = truth.height_px - flipped[:, 1]
    with pytest.raises(CalibError, match="v axis points up"):
        radial.solve(X, flipped)


def test_oulu_radial_q2_about_the_image_center(oulu):
    """The issue: the linear focal length is several percent short of the distortion-aware one.

    Second opinion: OpenCV's calibrateCamera with k1, k2, no tangential terms and the principal
    point fixed at the same image center (a different distortion model, d of the ideal point, and a
    full nonlinear refinement; to first order kappa_1 = -k1 and the focal lengths agree).
    """
    cv2 = pytest.importorskip("cv2")
    X, uv = oulu.points_world_mm, oulu.pixels_px
    d = solve("radial", X, uv, distortion_terms=2)
    cam = d.estimate.camera
    lin = solve("homogeneous", X, uv).estimate.camera
    assert tuple(cam.center_px) == (384.0, 288.0)
    assert d.estimate.rms_px < 0.96  # the lecture's RMS of the linear fit
    assert cam.alpha / lin.alpha > 1.03 and cam.beta / lin.beta > 1.03  # "several percent"

    K0 = np.array([[lin.alpha, 0.0, 384.0], [0.0, lin.beta, 288.0], [0.0, 0.0, 1.0]])
    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3
             | cv2.CALIB_FIX_PRINCIPAL_POINT)
    _, K_cv, dist_cv, _, t_cv = cv2.calibrateCamera([X.astype(np.float32)], [uv.astype(np.float32)],
                                                     (768, 576), K0, None, flags=flags)
    assert cam.alpha == pytest.approx(K_cv[0, 0], rel=5e-3)
    assert cam.beta == pytest.approx(K_cv[1, 1], rel=5e-3)
    assert cam.kappa[0] == pytest.approx(-dist_cv.ravel()[0], rel=0.1)
    assert cam.t_cam_world_mm[2] == pytest.approx(t_cv[0].ravel()[2], rel=5e-3)


@pytest.mark.parametrize("n_reflected", [1, 5])
def test_points_on_the_wrong_side_of_the_center_are_named(n_reflected):
    """A point reflected through the center still satisfies eq. (19), but needs lambda < 0:
    stage 1 sees it (epsilon stays right), and when stage 2 then fails, the message says what
    stage 1 saw."""
    truth = _two_faces_camera()
    X, uv = observe(truth, load_scene("two-faces").points_world_mm).used()
    c = np.asarray(truth.center_px)
    far = np.argsort(np.linalg.norm(uv - c, axis=1))[-n_reflected:]
    uv = uv.copy()
    uv[far] = 2 * c - uv[far]
    with pytest.raises(CalibError,
                       match=f"behind the recovered camera.*; {n_reflected} point.*opposite"):
        radial.solve(X, uv, center=truth.center_px)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(q=st.integers(1, 3), rho_scale=st.floats(0.9, 1.1), tz_scale=st.floats(0.9, 1.1),
       seed=st.integers(0, 10**6))
def test_stage2_jacobian_matches_finite_differences(q, rho_scale, tz_scale, seed):
    """Eq. (27)'s Jacobian over (rho, t_z, kappa) against central differences of its residual."""
    truth = _two_faces_camera(kappa=(-0.2, 0.05, 0.02)[:q])
    X = load_scene("two-faces").points_world_mm
    obs = observe(truth, X, sigma_px=0.3, seed=seed)
    X3, uv = obs.used(None)
    Xh = np.column_stack([X3, np.ones(len(X3))])
    x_px = uv - np.asarray(truth.distortion_center_px)
    m12, _ = radial._stage1(Xh, x_px, False)
    dec = decompose_radial(m12, Xh, x_px)
    rho0, tz0 = radial._initial_rho_tz(m12, dec.R_cam_world, Xh, x_px, dec.epsilon)
    eq27 = radial.Eq27(m12, dec.R_cam_world, Xh, x_px, dec.epsilon)
    x = np.concatenate([[rho0 * rho_scale, tz0 * tz_scale], np.array([-0.2, 0.05, 0.02])[:q]])
    J = eq27.jacobian(x)
    for j in range(len(x)):
        step = 1e-6 * max(abs(x[j]), 1.0)
        up, down = x.copy(), x.copy()
        up[j] += step
        down[j] -= step
        fd = (eq27.residual(up) - eq27.residual(down)) / (2 * step)
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())


def test_stage2_says_why_least_squares_stopped():
    """Eq. (28)'s step carries scipy's own status and message, not a copy of them."""
    truth = _two_faces_camera(kappa=(-0.2, 0.05))
    X, uv = observe(truth, load_scene("two-faces").points_world_mm, sigma_px=0.3, seed=4).used()
    d = radial.solve(X, uv)
    assert d.value("converged") is True and d.value("evaluations") > 1
    assert "termination condition is satisfied" in d.value("solver_message")
