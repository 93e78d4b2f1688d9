"""OpenCV out and in: the export read back by cv2.FileStorage and reprojected by
cv2.projectPoints."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calib.camera import Camera
from calib.errors import CalibError
from calib.methods import solve
from calib.opencv import calibrate_opencv, read_opencv, to_opencv, write_opencv
from calib.rotation import pose_from_orbit


def _reproject(path, X):
    r = read_opencv(path)
    proj, _ = cv2.projectPoints(np.ascontiguousarray(X, dtype=np.float64), r["rvec"], r["tvec"],
                                r["camera_matrix"], r["distortion_coefficients"])
    return proj[:, 0], r


@pytest.mark.oulu
@pytest.mark.parametrize("suffix", [".yml", ".json"])
def test_oulu_export_reprojects_as_the_lab_does(oulu, tmp_path, suffix):
    """refine, q = 2, no skew (OpenCV has none): OpenCV's projection of the export is the lab's to
    0.01 px."""
    d = solve("refine", oulu.points_world_mm, oulu.pixels_px, fix=("theta",))
    calibration = to_opencv(d.estimate.camera, d.estimate.rms_px)
    path = tmp_path / f"oulu{suffix}"
    write_opencv(path, calibration)
    proj, r = _reproject(path, oulu.points_world_mm)
    gap = np.linalg.norm(proj - d.estimate.reprojected_px, axis=1).max()
    assert gap < 0.01
    assert calibration.mismatch_px < 0.01  # over the whole image, not only at the dots
    assert gap <= calibration.mismatch_px + 1e-9
    assert (r["image_width"], r["image_height"]) == (768, 576)
    assert r["rms"] == pytest.approx(d.estimate.rms_px)
    np.testing.assert_allclose(r["camera_matrix"], d.estimate.camera.K, rtol=1e-12)


@pytest.mark.oulu
def test_skew_is_part_of_the_reported_mismatch(oulu, tmp_path):
    """With theta free, OpenCV ignores the skew entry: the mismatch says how much that costs."""
    d = solve("refine", oulu.points_world_mm, oulu.pixels_px)
    calibration = to_opencv(d.estimate.camera, d.estimate.rms_px)
    write_opencv(tmp_path / "c.yml", calibration)
    proj, _ = _reproject(tmp_path / "c.yml", oulu.points_world_mm)
    gap = np.linalg.norm(proj - d.estimate.reprojected_px, axis=1).max()
    assert 0.01 < gap <= calibration.mismatch_px + 1e-9


def test_pinhole_export_is_exact(tmp_path):
    R, t = pose_from_orbit([0, 0, 0], 30, 20, 600)
    cam = Camera(alpha=900.0, beta=880.0, u0=380.0, v0=290.0, R_cam_world=R, t_cam_world_mm=t)
    X = np.random.default_rng(1).uniform(-100, 100, (40, 3))
    calibration = to_opencv(cam, 0.0)
    assert calibration.mismatch_px < 1e-9 and not calibration.distortion_coefficients.any()
    write_opencv(tmp_path / "p.json", calibration)
    proj, _ = _reproject(tmp_path / "p.json", X)
    np.testing.assert_allclose(proj, cam.project(X)[0], atol=1e-9)


@pytest.mark.parametrize("kappa", [(-0.2,), (0.1, -0.05), (0.05, 0.02, -0.01)])
def test_fitted_coefficients_invert_the_lecture_model(kappa):
    R, t = pose_from_orbit([0, 0, 0], 30, 20, 600)
    cam = Camera(alpha=900.0, beta=880.0, u0=384.0, v0=288.0, R_cam_world=R, t_cam_world_mm=t,
                 kappa=kappa)
    assert to_opencv(cam, 0.0).mismatch_px < 0.05


def test_refusals(tmp_path):
    R, t = pose_from_orbit([0, 0, 0], 30, 20, 600)
    cam = Camera(alpha=900.0, beta=880.0, u0=384.0, v0=288.0, R_cam_world=R, t_cam_world_mm=t)
    with pytest.raises(CalibError, match="mirrored"):
        to_opencv(cam.replace(R_cam_world=np.diag([1.0, -1.0, 1.0]) @ R), 0.0)
    with pytest.raises(CalibError, match="distortion center"):
        to_opencv(cam.replace(kappa=(0.1,), center_px=(300.0, 200.0)), 0.0)
    with pytest.raises(CalibError, match=r"ends in \.yml"):
        write_opencv(tmp_path / "c.txt", to_opencv(cam, 0.0))


@pytest.mark.oulu
def test_opencv_seeded_with_the_linear_k_solves_the_3d_rig(oulu):
    """calibrateCamera refuses a 3D rig without an initial K; the linear method's is that K."""
    lin = solve("homogeneous", oulu.points_world_mm, oulu.pixels_px)
    rms, K, dist, rvec, tvec = calibrate_opencv(oulu.points_world_mm, oulu.pixels_px,
                                                lin.estimate.camera.K, (768, 576), 2)
    ref = solve("refine", oulu.points_world_mm, oulu.pixels_px, fix=("theta",))
    # Both minimise the same pixel error over (nearly) the same model: their RMS agree closely.
    assert abs(rms - ref.estimate.rms_px) < 0.002
    assert K[0, 0] == pytest.approx(ref.estimate.camera.alpha, rel=1e-3)
    assert dist[4] == 0 and dist[2] == dist[3] == 0


@pytest.mark.oulu
def test_a_linear_estimate_of_a_mirrored_pairing_is_not_exported(oulu):
    """v-up pixels: eq. (9) forces det R = +1 (and warns), so the camera looks fine; M shows the
    mirror."""
    uv = oulu.pixels_px.copy()
    uv[:, 1] = 576 - uv[:, 1]
    d = solve("homogeneous", oulu.points_world_mm, uv)
    assert np.linalg.det(d.estimate.camera.R_cam_world) > 0
    with pytest.raises(CalibError, match="mirrored"):
        to_opencv(d.estimate.camera, d.estimate.rms_px, M=d.estimate.M,
                  points_world_mm=oulu.points_world_mm)
