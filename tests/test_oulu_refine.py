"""The refine method on the Oulu data (lecture Figure 1.17), with OpenCV as the second opinion.

The pixels are used as in the file (v down). Figures measured here are printed
(``pytest -s``) for the report.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calib.methods import METHODS, solve

pytestmark = pytest.mark.oulu

RMS_TWO_KAPPA_MAX_PX = 0.0715  # the target for refine with kappa1, kappa2
OPENCV_K1K2_RMS_PX = 0.073  # about what OpenCV's k1, k2 model reaches (issue 3)
MAX_SLOPE_T = 3.0  # |t| of an insignificant regression slope
LINEAR_SLOPE_T = 9.0  # the linear start's residuals do show the trend: the measure can fail
RADIAL_BINS = 5
MAX_BIN_MEAN_PX = 0.03  # radial residual per radius bin; the linear start has ~0.5 px
# Terminate OpenCV's Levenberg-Marquardt on the iteration count, not its default epsilon,
# so that both optimizers reach the same minimum to rounding.
CV_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 300, 1e-15)


def _rms_per_point(residuals_px: np.ndarray) -> float:
    """Ours: sqrt(mean |r_i|^2), Euclidean per point."""
    return float(np.sqrt(np.mean(np.sum(residuals_px**2, axis=1))))


def _rms_per_coordinate(residuals_px: np.ndarray) -> float:
    """sqrt(sum r^2 / 2n): the other definition, smaller by sqrt(2)."""
    return float(np.sqrt(np.mean(residuals_px**2)))


def _opencv(X, uv, K0, *, distortion: bool):
    """cv2.calibrateCamera on one 3D view: USE_INTRINSIC_GUESS, zero tangential, fixed k3 (and k1,
    k2 if not)."""
    flags = cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3
    if not distortion:
        flags |= cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2
    K0 = np.array(K0, dtype=float)
    K0[0, 1] = 0.0  # OpenCV's model has no skew
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera([X.reshape(-1, 1, 3)], [uv.reshape(-1, 1, 2)],
                                                     (768, 576), K0, np.zeros(5), flags=flags,
                                                     criteria=CV_CRITERIA)
    projected, _ = cv2.projectPoints(X.reshape(-1, 1, 3), rvecs[0], tvecs[0], K, dist)
    return float(rms), K, dist.ravel(), uv - projected.reshape(-1, 2)


@pytest.fixture(scope="module")
def data(oulu):
    return oulu.points_world_mm, oulu.pixels_px


@pytest.fixture(scope="module")
def refined(data, oulu):
    X, uv = data
    return solve("refine", X, uv, labels=oulu.labels, distortion_terms=2)


def _slope_t(feature: np.ndarray, y: np.ndarray) -> float:
    """t statistic of the slope of an ordinary regression y ~ a + b feature."""
    A = np.column_stack([np.ones_like(feature), feature])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    cov = resid @ resid / (len(y) - 2) * np.linalg.inv(A.T @ A)
    return float(coef[1] / np.sqrt(cov[1, 1]))


def _radial_component(residuals_px, observed_px, center_px):
    x = observed_px - center_px
    radius = np.linalg.norm(x, axis=1)
    return np.sum(residuals_px * x, axis=1) / radius, radius


def test_two_kappa_rms(refined):
    print(f"\nrefine q=2 on Oulu: RMS {refined.estimate.rms_px:.6f} px, kappa "
          f"{refined.estimate.camera.kappa}, iterations "
          f"{len(refined.value('cost_per_iteration')) - 1}")
    assert refined.estimate.rms_px <= RMS_TWO_KAPPA_MAX_PX
    assert not refined.warnings


def test_no_radial_trend(refined, data):
    """The radial component of the residual (about the refined principal point) has no trend with
    the radius.

    Measured two ways: the slope of a regression on r and on r^3 (the shapes
    of a focal-length error and of an unmodelled kappa1) is insignificant,
    |t| < 3; and the mean radial residual in each of 5 radius bins (equal
    counts) is below 0.03 px. The linear start's residuals fail both by far,
    so the measure can fail.
    """
    X, uv = data
    cam = refined.estimate.camera
    center = np.array([cam.u0, cam.v0])
    linear = solve("homogeneous", X, uv)
    figures = {}
    for name, der in (("refine", refined), ("homogeneous", linear)):
        e, radius = _radial_component(der.estimate.residuals_px, uv, center)
        t_r, t_r3 = _slope_t(radius, e), _slope_t(radius**3, e)
        edges = np.quantile(radius, np.linspace(0, 1, RADIAL_BINS + 1))
        which = np.clip(np.digitize(radius, edges[1:-1]), 0, RADIAL_BINS - 1)
        means = np.array([e[which == k].mean() for k in range(RADIAL_BINS)])
        figures[name] = (t_r, t_r3, means)
        print(f"\n{name}: slope t on r {t_r:+.2f}, on r^3 {t_r3:+.2f}, radial bin means (px) "
              f"{np.round(means, 4)}")
    t_r, t_r3, means = figures["refine"]
    assert abs(t_r) < MAX_SLOPE_T and abs(t_r3) < MAX_SLOPE_T
    assert np.all(np.abs(means) < MAX_BIN_MEAN_PX)
    t_r, t_r3, means = figures["homogeneous"]
    assert abs(t_r) > LINEAR_SLOPE_T and abs(t_r3) > LINEAR_SLOPE_T
    assert np.max(np.abs(means)) > 10 * MAX_BIN_MEAN_PX


def test_linear_focal_length_is_short(refined, data):
    X, uv = data
    lin = solve("homogeneous", X, uv).estimate.camera
    ref = refined.estimate.camera
    short_alpha, short_beta = 1 - lin.alpha / ref.alpha, 1 - lin.beta / ref.beta
    print(f"\nalpha: linear {lin.alpha:.3f} px, refine {ref.alpha:.3f} ± "
          f"{refined.estimate.sigma['alpha']:.3f} px ({100 * short_alpha:.2f}% short); beta: "
          f"linear {lin.beta:.3f}, refine {ref.beta:.3f} ({100 * short_beta:.2f}% short)")
    assert short_alpha > 0.03 and short_beta > 0.03  # several percent
    # far beyond refine's uncertainty
    assert short_alpha > 50 * refined.estimate.sigma["alpha"] / ref.alpha


def test_opencv_k1_k2_comparison(refined, data):
    """OpenCV's forward model (k1, k2 on the ideal radius) on the same data: about 0.073 px."""
    X, uv = data
    rms_cv, K, dist, residuals = _opencv(X, uv, solve("homogeneous", X, uv).estimate.camera.K,
                                         distortion=True)
    ours = refined.estimate.rms_px
    print(f"\nOpenCV k1 k2: RMS {rms_cv:.6f} px (returned), {_rms_per_point(residuals):.6f} px per "
          f"point, {_rms_per_coordinate(residuals):.6f} px per coordinate; k = {dist[:2]}, fx "
          f"{K[0, 0]:.3f} fy {K[1, 1]:.3f}; refine {ours:.6f} px per point, "
          f"{_rms_per_coordinate(refined.estimate.residuals_px):.6f} per coordinate")
    # OpenCV returns the per-point RMS
    assert _rms_per_point(residuals) == pytest.approx(rms_cv, rel=1e-5)
    assert _rms_per_point(residuals) == pytest.approx(OPENCV_K1K2_RMS_PX, abs=0.001)
    assert ours < _rms_per_point(residuals)  # the lecture's model fits this lens a little better
    assert K[0, 0] == pytest.approx(refined.estimate.camera.alpha, rel=2e-3)


def test_equal_models_match_opencv(data):
    """No distortion, no skew in both: the same cost, so the same minimum to 1e-6 px."""
    X, uv = data
    ours = solve("refine", X, uv, distortion_terms=0, fix=("theta",))
    rms_cv, K, _, residuals = _opencv(X, uv, solve("homogeneous", X, uv).estimate.camera.K,
                                      distortion=False)
    cam = ours.estimate.camera
    print(f"\npinhole, zero skew: refine {ours.estimate.rms_px:.12f} px, OpenCV "
          f"{_rms_per_point(residuals):.12f} px (returned {rms_cv:.12f})")
    assert cam.theta == np.pi / 2 and cam.kappa == ()
    assert ours.estimate.rms_px == pytest.approx(_rms_per_point(residuals), abs=1e-6)
    assert _rms_per_coordinate(ours.estimate.residuals_px) == pytest.approx(
        _rms_per_coordinate(residuals), abs=1e-6)
    np.testing.assert_allclose([cam.alpha, cam.beta, cam.u0, cam.v0],
                               [K[0, 0], K[1, 1], K[0, 2], K[1, 2]], rtol=1e-6)


@pytest.mark.skipif("radial" not in METHODS, reason="the radial method is not registered")
def test_radial_about_image_center_and_refined_principal_point(refined, data):
    """The radial method's RMS with its center at the image center and at refine's (u0, v0): print
    both."""
    X, uv = data
    cam = refined.estimate.camera
    about_image = solve("radial", X, uv).estimate.rms_px
    about_refined = solve("radial", X, uv, center=(cam.u0, cam.v0)).estimate.rms_px
    print(f"\nradial (q=2) RMS about the image center (384, 288): {about_image:.4f} px; about "
          f"refine's principal point ({cam.u0:.2f}, {cam.v0:.2f}): {about_refined:.4f} px; refine "
          f"{refined.estimate.rms_px:.4f} px")
    # The lecture's model puts the distortion center at the principal point; the image center is 25
    # px off here.
    assert about_refined < 0.2 * about_image
    assert refined.estimate.rms_px <= about_refined


# the target with the circle-center correction (plain refine: 0.0714)
CIRCLE_RMS_MAX_PX = 0.060


@pytest.fixture(scope="module")
def normals(oulu_path, oulu):
    from calib.pointsfile import read_normals

    return read_normals(oulu_path.parent / "normals.csv", len(oulu.points_world_mm))


def test_circle_center_correction_reaches_its_rms(data, normals, refined):
    """Oulu's dots are 5 mm circles: modelling their centroids (q = 2) takes the RMS below 0.060
    px."""
    X, uv = data
    d = solve("refine", X, uv, distortion_terms=2, circle_radius_mm=5.0, normals_world=normals)
    print(f"\nrefine q=2 with the circle correction, r = 5 mm: RMS {d.estimate.rms_px:.5f} px "
          f"(plain {refined.estimate.rms_px:.5f} px), {d.value('iterations')} iterations")
    assert d.estimate.rms_px < CIRCLE_RMS_MAX_PX < refined.estimate.rms_px
    assert d.options["circle_radius_mm"] == 5.0 and d.value("circle_radius_mm") == 5.0


def test_circle_center_correction_on_the_command_line(oulu_path, capsys):
    import json

    from app.cli.main import main

    normals_file = oulu_path.parent / "normals.csv"
    argv = ["solve", str(oulu_path), "--method", "refine", "--circle-radius", "5", "--normals",
            str(normals_file)]
    assert main(argv + ["--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rms_px"] < CIRCLE_RMS_MAX_PX
    assert main(argv[:-2]) == 2  # a radius without normals
    assert capsys.readouterr().err.startswith("error: --normals: ")
