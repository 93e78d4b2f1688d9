"""``calib-lab solve`` on files as people have them, and a calibration out to OpenCV and beside it.

Truths: a synthetic camera (every file form must give its exact pixels' camera),
OpenCV itself (``cv2.FileStorage`` reads the export, ``cv2.projectPoints``
reprojects with it, ``cv2.calibrateCamera`` run here directly gives the RMS
``--compare opencv`` prints).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.cli.main import main
from calib.pointsfile import format_points
from scenes import load_scene
from strategies import scene_camera


@pytest.fixture(scope="module")
def truth():
    X = np.array(load_scene("two-faces").points_world_mm)
    cam = scene_camera("two-faces")
    return X, cam, cam.project(X)[0]


def _json(capsys, *argv) -> dict:
    assert main(["solve", *argv, "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return json.loads(out)


def _rows(X, uv, sep: str) -> list[str]:
    return [sep.join(f"{v:.10f}" for v in (*p, *q)) for p, q in zip(X, uv)]


@pytest.mark.parametrize("form", ["semicolon", "tab", "header", "bom-crlf", "european"])
def test_file_forms_load(truth, tmp_path, capsys, form):
    X, cam, uv = truth
    if form == "semicolon":
        text = "\n".join(_rows(X, uv, ";"))
    elif form == "tab":
        text = "\n".join(_rows(X, uv, "\t"))
    elif form == "header":  # columns in another order, named
        text = "v,u,Z,Y,X\n" + "\n".join(",".join(f"{v:.10f}"
                                                  for v in (q[1], q[0], p[2], p[1], p[0]))
                                        for p, q in zip(X, uv))
    elif form == "bom-crlf":
        text = "\ufeff# X Y Z u v\r\n" + "\r\n".join(_rows(X, uv, " ")) + "\r\n"
    else:  # a spreadsheet's export: semicolons and a header
        text = "X;Y;Z;u;v\n" + "\n".join(_rows(X, uv, ";"))
    path = tmp_path / f"{form}.csv"
    path.write_bytes(text.encode("utf-8"))
    out = _json(capsys, str(path))
    assert out["n_points"] == len(X)
    np.testing.assert_allclose(out["K"], cam.K, rtol=1e-7, atol=1e-7 * cam.alpha)


def test_delimiter_given(truth, tmp_path, capsys):
    X, cam, uv = truth
    path = tmp_path / "p.txt"
    path.write_text("\n".join(_rows(X, uv, ";")))
    out = _json(capsys, str(path), "--delimiter", "semicolon")
    np.testing.assert_allclose(out["K"], cam.K, rtol=1e-7, atol=1e-7 * cam.alpha)
    assert main(["solve", str(path), "--delimiter", "comma"]) == 2
    assert "line 1" in capsys.readouterr().err


@pytest.mark.parametrize("columns", ["1,2,3,6,7", "X,Y,Z,u2,v2"])
def test_columns_pick_the_second_camera_of_a_stereo_file(truth, tmp_path, capsys, columns):
    X, cam, uv = truth
    other = scene_camera("two-faces", alpha=700.0, beta=690.0)
    uv1 = other.project(X)[0]
    path = tmp_path / "stereo.txt"
    path.write_text("X Y Z u1 v1 u2 v2\n" + "\n".join(" ".join(f"{v:.10f}" for v in (*p, *a, *b))
                                                      for p, a, b in zip(X, uv1, uv)))
    out = _json(capsys, str(path), "--columns", columns)
    np.testing.assert_allclose(out["K"], cam.K, rtol=1e-7, atol=1e-7 * cam.alpha)


def test_a_bad_column_names_its_flag(truth, tmp_path, capsys):
    X, _, uv = truth
    path = tmp_path / "p.txt"
    path.write_text("X Y Z u v\n" + "\n".join(_rows(X, uv, " ")))
    assert main(["solve", str(path), "--columns", "X,Y,Z,u,w"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --columns: ") and err.count("\n") == 1


@pytest.mark.oulu
@pytest.mark.parametrize("suffix", [".yml", ".json"])
def test_export_reads_back_in_opencv_and_reprojects_as_the_lab(oulu, oulu_path, tmp_path, capsys,
                                                               suffix):
    import cv2

    path = tmp_path / f"oulu{suffix}"
    # No skew: OpenCV's projection reads fx, fy, cx, cy only (with skew the mismatch
    # says what that costs).
    assert main(["solve", str(oulu_path), "--method", "refine", "--fix", "theta", "--export",
                 str(path)]) == 0
    text = capsys.readouterr().out
    assert f"Exported for OpenCV: {path}" in text and "largest mismatch" in text and "k1 = " in text
    out = _json(capsys, str(oulu_path), "--method", "refine", "--fix", "theta", "--export",
                str(path), "--force")  # the same file again: overwritten only when asked
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    K, dist = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat().ravel()
    rvec, tvec = fs.getNode("rvec").mat().ravel(), fs.getNode("tvec").mat().ravel()
    assert fs.getNode("rms").real() == pytest.approx(out["rms_px"], rel=1e-12)
    assert int(fs.getNode("image_width").real()) == 768
    fs.release()
    np.testing.assert_allclose(dist, out["export"]["distortion_coefficients"], rtol=1e-12)
    projected = cv2.projectPoints(oulu.points_world_mm.reshape(-1, 1, 3), rvec, tvec, K,
                                  dist)[0][:, 0]
    from calib.methods import solve

    lab = solve("refine", oulu.points_world_mm, oulu.pixels_px,
                fix=("theta",)).estimate.reprojected_px
    gap = np.max(np.linalg.norm(projected - lab, axis=1))
    assert gap < 0.01
    assert gap <= out["export"]["mismatch_px"] + 1e-9 and out["export"]["mismatch_px"] < 0.01


@pytest.mark.oulu
def test_compare_opencv_prints_both_and_opencvs_rms_is_opencvs(oulu, oulu_path, capsys):
    import cv2

    from calib.methods import solve

    assert main(["solve", str(oulu_path), "--method", "refine", "--compare", "opencv"]) == 0
    text = capsys.readouterr().out
    assert "Beside OpenCV calibrateCamera" in text and "RMS px" in text and "alpha (fx) px" in text
    out = _json(capsys, str(oulu_path), "--method", "refine", "--compare", "opencv")
    K0 = solve("homogeneous", oulu.points_world_mm, oulu.pixels_px).estimate.camera.K.copy()
    K0[0, 1] = 0.0
    flags = cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3
    rms = cv2.calibrateCamera([oulu.points_world_mm.reshape(-1, 1, 3).astype(np.float64)],
                              [oulu.pixels_px.reshape(-1, 1, 2).astype(np.float64)], (768, 576), K0,
                              np.zeros(5), flags=flags,
                              criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 500,
                                        1e-15))[0]
    assert out["opencv"]["rms_px"] == pytest.approx(rms, rel=1e-9)
    assert f"{out['opencv']['rms_px']:.6f}" in text and f"{out['rms_px']:.6f}" in text


@pytest.mark.oulu
def test_conditioning_warning_reaches_the_json(tmp_path, capsys):
    """A far camera: the principal point unresolved, said in the warnings (calib.conditioning's own
    test has the truth)."""
    from calib.camera import Camera

    X = np.array(load_scene("two-faces").points_world_mm)
    cam = scene_camera("two-faces")
    far = Camera(alpha=cam.alpha * 2000, beta=cam.beta * 2000, u0=cam.u0, v0=cam.v0,
                 R_cam_world=cam.R_cam_world, t_cam_world_mm=cam.t_cam_world_mm * 2000)
    uv = far.project(X)[0] + 0.3 * np.random.default_rng(0).standard_normal((len(X), 2))
    path = tmp_path / "far.txt"
    path.write_text(format_points(X, uv))
    out = _json(capsys, str(path))
    assert any("principal point is not resolved" in w for w in out["warnings"])
