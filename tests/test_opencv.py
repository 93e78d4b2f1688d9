"""OpenCV as a second opinion.

- ``cv2.decomposeProjectionMatrix`` (an RQ decomposition) splits our M into
  the same K, R and t as eqs. (5)-(9), with noise too: for any M with
  det A > 0 the lecture's decomposition *is* the RQ decomposition.
- ``cv2.calibrateCamera`` on a 3D rig (it needs ``CALIB_USE_INTRINSIC_GUESS``
  there; distortion fixed at zero) minimises the pixel error over a
  zero-skew pinhole camera: the geometric optimum of that 10-parameter model.
  The linear estimate approaches it as the noise shrinks, the gap in
  proportion to sigma.

On the RMS: the linear estimate has 11 parameters (skew included) and OpenCV's
model 10, so at small noise the linear RMS is often a little *below*
OpenCV's (two-faces, sigma 0.1 px: 0.13262 against 0.13276) although the
linear method is not optimal. The true statements, tested here: the linear
RMS is at least that of the 11-parameter optimum (found by
``scipy.optimize.least_squares`` on M); so is OpenCV's (its model is a subset);
and OpenCV's is a minimum of its own model (every nudge raises it).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

from calib.methods import solve
from calib.rotation import rotvec_from_matrix
from scenes import load_scene
from strategies import scenarios, scene_camera

# A 3D rig needs the intrinsic guess; the lecture's linear model has no distortion.
CALIB_FLAGS = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2
               | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST)
# Converge to rounding, so that OpenCV's answer is the optimum and not its stopping point.
CALIB_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 500, 1e-16)
# Noise levels, each twice the last, for the "gap proportional to sigma" check (small enough
# that second-order terms are a few percent).
SIGMAS_PX = (0.025, 0.05, 0.1, 0.2)


@pytest.fixture(scope="module", autouse=True)
def one_opencv_thread():
    """OpenCV's default engine sums per-view terms in parallel; one thread makes the runs
    repeatable."""
    before = cv2.getNumThreads()
    cv2.setNumThreads(1)
    yield
    cv2.setNumThreads(before)


def _unit_sign(m):
    m = np.asarray(m, float).ravel()
    return m / np.linalg.norm(m) * np.sign(m[np.argmax(np.abs(m))])


def opencv_decompose(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K (K[2, 2] = 1), R and t from ``cv2.decomposeProjectionMatrix``.

    OpenCV returns K unnormalised (K[2, 2] = the scale of M) and the camera
    center C in homogeneous coordinates; t = -R C / w.
    """
    K, R, C_h, *_ = cv2.decomposeProjectionMatrix(np.asarray(M, float))
    C = C_h[:3, 0] / C_h[3, 0]
    return K / K[2, 2], R, -R @ C


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(skew=True), st.floats(0.0, 2.0), st.integers(0, 2**32 - 1))
def test_decompose_projection_matrix_agrees(s, sigma_px, seed):
    noisy = s.pixels_px + sigma_px * np.random.default_rng(seed).standard_normal(s.pixels_px.shape)
    d = solve("homogeneous", s.points_world_mm, noisy)
    cam = d.estimate.camera
    rho_M = d.value("rho") * d.estimate.M  # = K [R | t], with the rig in front
    # RQ and eqs. (5)-(9) coincide when det(rho A) > 0. A few noisy points seen small
    # (12 points in 120 px, 2 px noise) can flip it; then eq. (9) warns, tested below.
    assume(np.linalg.det(rho_M[:, :3]) > 0)
    K, R, t = opencv_decompose(rho_M)
    assert np.allclose(K, cam.K, rtol=0, atol=1e-9 * cam.alpha)
    assert np.allclose(R, cam.R_cam_world, rtol=0, atol=1e-9)
    assert np.allclose(t, cam.t_cam_world_mm, rtol=0,
                       atol=1e-9 * np.linalg.norm(cam.t_cam_world_mm))


def test_decompose_projection_matrix_keeps_the_sign_of_the_scale():
    """OpenCV does not choose epsilon (eq. 5): for -M its K[2, 2] < 0 and R is turned 180 deg about
    z.

    That is why the comparison above passes rho M, whose sign puts the rig in front.
    """
    cam = scene_camera("two-faces", theta=np.radians(85.0))
    K, R, *_ = cv2.decomposeProjectionMatrix(-cam.M)
    assert K[2, 2] == pytest.approx(-1.0)
    assert np.allclose(K, cam.K @ np.diag([1.0, 1.0, -1.0]), atol=1e-9)
    assert np.allclose(R, np.diag([-1.0, -1.0, 1.0]) @ cam.R_cam_world, atol=1e-12)


def test_negative_det_A_is_warned_not_decomposed_silently():
    """When det(rho A) < 0 no K [R | t] with a rotation R gives rho M; the decomposition says so."""
    cam = scene_camera("two-faces")
    flipped = np.diag([1.0, -1.0, 1.0]) @ cam.M  # v -> -v: a left-handed image frame
    d = solve("homogeneous", load_scene("two-faces").points_world_mm,
              cam.project(load_scene("two-faces").points_world_mm)[0] * [1.0, -1.0])
    assert np.linalg.det(d.value("rho") * d.estimate.M[:, :3]) < 0
    assert np.allclose(_unit_sign(d.estimate.M), _unit_sign(flipped), atol=1e-9)
    assert any("does not reproduce the scaled M" in w for w in d.warnings)


def opencv_calibrate(X, uv, K_guess, image_size_px):
    """The geometric optimum of OpenCV's zero-skew pinhole model from one view of a 3D rig."""
    K0 = np.array(K_guess, dtype=float)
    K0[0, 1] = 0.0  # OpenCV's model has no skew (and refuses a guess with one)
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera([X], [uv], image_size_px, K0, np.zeros(5),
                                                     flags=CALIB_FLAGS, criteria=CALIB_CRITERIA)
    assert not np.any(dist)
    return rms, K, rvecs[0].ravel(), tvecs[0].ravel()


def rms_px(X, uv, K, rvec, tvec) -> float:
    proj, _ = cv2.projectPoints(X, rvec, tvec, K, np.zeros(5))
    return float(np.sqrt(np.mean(np.sum((proj[:, 0] - uv) ** 2, axis=1))))


def optimum_11_rms_px(X, uv, M0) -> float:
    """RMS of the best M of all (11 parameters, skew included), from M0, by Levenberg-Marquardt."""
    Xh = np.column_stack([X, np.ones(len(X))])
    m0 = _unit_sign(M0)
    k = int(np.argmax(np.abs(m0)))  # hold the largest entry: M is defined up to scale

    def residuals(p):
        h = Xh @ np.insert(p, k, m0[k]).reshape(3, 4).T
        return (h[:, :2] / h[:, 2:3] - uv).ravel()

    fit = least_squares(residuals, np.delete(m0, k), method="lm", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15)
    return float(np.sqrt(np.mean(np.sum(fit.fun.reshape(-1, 2) ** 2, axis=1))))


def parameter_gap(cam, K, rvec, tvec) -> float:
    """Largest relative difference: focal lengths, principal point (in focal lengths), rotation
    (rad), t."""
    R = cv2.Rodrigues(rvec)[0]
    return max(abs(cam.alpha - K[0, 0]) / K[0, 0], abs(cam.beta - K[1, 1]) / K[1, 1],
               abs(cam.u0 - K[0, 2]) / K[0, 0], abs(cam.v0 - K[1, 2]) / K[1, 1],
               float(np.linalg.norm(rotvec_from_matrix(cam.R_cam_world @ R.T))),
               float(np.linalg.norm(cam.t_cam_world_mm - tvec) / np.linalg.norm(tvec)))


@pytest.fixture(scope="module", params=["two-faces", "corner", "cloud"])
def sweep(request):
    """Linear and OpenCV estimates on one noise draw, scaled to each sigma (so the gap is linear in
    it)."""
    cam = scene_camera(request.param)
    X = np.array(load_scene(request.param).points_world_mm)
    ideal = cam.project(X)[0]
    z = np.random.default_rng(7).standard_normal(ideal.shape)
    rows = []
    for sigma in (0.0,) + SIGMAS_PX:
        uv = ideal + sigma * z
        d = solve("homogeneous", X, uv)
        rms, K, rvec, tvec = opencv_calibrate(X, uv, d.estimate.camera.K,
                                              (cam.width_px, cam.height_px))
        rows.append({"sigma": sigma, "X": X, "uv": uv, "linear": d, "cv_rms": rms, "K": K,
                     "rvec": rvec, "tvec": tvec,
                     "gap": parameter_gap(d.estimate.camera, K, rvec, tvec)})
    return request.param, cam, rows


def test_both_exact_without_noise(sweep):
    _, cam, rows = sweep
    row = rows[0]
    # The plain SVD of P on raw coordinates (the slide) loses digits to P's column range: ~2e-9 px
    # here.
    assert row["cv_rms"] < 1e-9 and row["linear"].estimate.rms_px < 1e-8
    assert row["K"][0, 0] == pytest.approx(cam.alpha, rel=1e-9)
    assert row["gap"] < 1e-9


def test_linear_approaches_opencv_in_proportion_to_sigma(sweep):
    name, _, rows = sweep
    gaps = np.array([r["gap"] for r in rows[1:]])
    ratios = gaps[1:] / gaps[:-1]  # each sigma is twice the last
    assert np.all((ratios > 1.7) & (ratios < 2.3)), (name, gaps, ratios)


def test_rms_order(sweep):
    """optimum(11) <= linear, optimum(11) <= OpenCV (a 10-parameter subset), OpenCV <= linear
    without skew."""
    for r in sweep[2][1:]:
        d = r["linear"]
        best = optimum_11_rms_px(r["X"], r["uv"], d.estimate.M)
        assert best <= d.estimate.rms_px * (1 + 1e-9)
        assert best <= r["cv_rms"] * (1 + 1e-9)
        lin = d.estimate.camera
        rvec = rotvec_from_matrix(lin.R_cam_world)
        K_no_skew = lin.K.copy()
        K_no_skew[0, 1] = 0.0
        assert r["cv_rms"] <= rms_px(r["X"], r["uv"], K_no_skew, rvec, lin.t_cam_world_mm)
        # OpenCV's own figure is the RMS of its reprojections (per point, Euclidean, as ours).
        assert r["cv_rms"] == pytest.approx(rms_px(r["X"], r["uv"], r["K"], r["rvec"], r["tvec"]),
                                            rel=1e-9)


def test_opencv_is_a_minimum_of_its_model(sweep):
    """Nudging any of fx, fy, cx, cy, the rotation or the translation raises OpenCV's RMS."""
    r = sweep[2][-1]
    X, uv, K, rvec, tvec = r["X"], r["uv"], r["K"], r["rvec"], r["tvec"]
    base = rms_px(X, uv, K, rvec, tvec)
    # px for K, mrad-ish for the rotation, um-ish for t: well above rounding, well inside the bowl
    step = 1e-3
    for which, index in [("K", (0, 0)), ("K", (1, 1)), ("K", (0, 2)), ("K", (1, 2))] + \
            [("r", i) for i in range(3)] + [("t", i) for i in range(3)]:
        for sign in (1.0, -1.0):
            K2, r2, t2 = K.copy(), rvec.copy(), tvec.copy()
            target = {"K": K2, "r": r2, "t": t2}[which]
            target[index] += sign * step * (1e-3 if which == "r" else 1.0)
            assert rms_px(X, uv, K2, r2, t2) > base, (which, index, sign)
