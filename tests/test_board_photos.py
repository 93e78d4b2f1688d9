"""Zhang's method on OpenCV's 13 chessboard photographs, beside cv2.calibrateCamera.

The photographs stay out of the repository: they are found under the data setting
(``CALIB_LAB_DATA``, tests/conftest.py), folder ``opencv-chessboard/``.
"""

from __future__ import annotations

import json
import shutil
import struct
import zlib

import numpy as np
import pytest

from app.cli.main import main
from tests.conftest import DATA_DIR

PHOTOS_DIR = DATA_DIR / "opencv-chessboard"


@pytest.fixture(scope="module")
def photos():
    files = sorted(PHOTOS_DIR.glob("left*.jpg"))
    if len(files) != 13:
        pytest.skip(f"OpenCV's 13 chessboard photographs not found at {PHOTOS_DIR} (set "
                    "CALIB_LAB_DATA to the folder holding opencv-chessboard/)")
    return files


def _opencv_alone(files):
    """OpenCV's own pipeline, as its calibration sample runs it (not through calib/)."""
    import cv2

    objp = np.zeros((54, 3), np.float32)
    objp[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 25.0
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    obj, img = [], []
    for f in files:
        grey = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(grey, (9, 6))
        assert found, f
        img.append(cv2.cornerSubPix(grey, corners, (11, 11), (-1, -1), criteria))
        obj.append(objp)
    rms, K, dist, _, _ = cv2.calibrateCamera(obj, img, grey.shape[::-1], None, None)
    return rms, K, dist.ravel()


def _run(capsys, *args):
    code = main(["solve-board", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_13_photographs_against_opencv_side_by_side(photos, capsys):
    rms_cv, K_cv, dist_cv = _opencv_alone(photos)
    assert rms_cv == pytest.approx(0.4087, abs=5e-4)  # the README's figure
    code, out, _ = _run(capsys, *photos, "--board", "9x6", "--square", "25", "--json",
                        "--compare", "opencv")
    assert code == 0
    s = json.loads(out)
    assert s["n_views"] == 13 and not s["left_out"]
    assert abs(s["rms_px"] - rms_cv) < 0.001
    for key, (i, j) in {"fx": (0, 0), "fy": (1, 1), "cx": (0, 2), "cy": (1, 2)}.items():
        assert abs(s[key] - K_cv[i, j]) < 0.05, key
    assert np.allclose(list(s["distortion"].values()), dist_cv, atol=1e-3)
    # The worst view, far worse than the others, and the RMS without it.
    assert s["worst_view"] == "left02.jpg"
    rms = s["view_rms_px"]
    assert rms["left02.jpg"] == pytest.approx(1.22, abs=0.01)
    others = [v for k, v in rms.items() if k != "left02.jpg"]
    assert 0.15 < min(others) and max(others) < 0.47
    assert 0.2 < s["rms_without_worst_px"] < s["rms_px"]
    # The linear K is a camera near the refined one, before any distortion.
    assert abs(s["linear_K"][0][0] - s["fx"]) < 0.05 * s["fx"]
    assert abs(s["opencv"]["differences"]["rms_px"]) < 0.001


def test_the_report_prints_the_linear_K_before_the_refinement(photos, capsys):
    code, out, _ = _run(capsys, *photos, "--board", "9x6", "--square", "25")
    assert code == 0
    linear = out.index("Linear (closed-form) K, before refinement")
    assert linear < out.index("K in closed form") < out.index("Nonlinear least squares")
    assert "worst view left02.jpg" in out and "the RMS of the others' points" in out
    assert "singular_values" in out


def _hostile_png() -> bytes:
    """A few hundred bytes whose header declares 30000 x 30000 pixels."""
    ihdr = struct.pack(">IIBBBBB", 30000, 30000, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    return (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk
            + struct.pack(">I", zlib.crc32(chunk)) + b"\0" * 200)


def test_hostile_and_boardless_photographs_are_named_and_left_out(photos, tmp_path, capsys):
    (tmp_path / "huge.png").write_bytes(_hostile_png())
    (tmp_path / "cut.jpg").write_bytes(photos[0].read_bytes()[:1500])
    (tmp_path / "notes.jpg").write_text("not an image at all")
    blank = tmp_path / "blank.png"
    import cv2

    cv2.imwrite(str(blank), np.full((480, 640), 200, np.uint8))
    for f in photos[:4]:
        shutil.copy(f, tmp_path / f.name)
    names = ["huge.png", "cut.jpg", "notes.jpg", "blank.png"] + [f.name for f in photos[:4]]
    code, out, _ = _run(capsys, *(tmp_path / n for n in names), "--board", "9x6", "--json")
    assert code == 0
    s = json.loads(out)
    assert s["views"] == [f.name for f in photos[:4]]
    left = s["left_out"]
    assert set(left) == {"huge.png", "cut.jpg", "notes.jpg", "blank.png"}
    assert "30000 x 30000" in left["huge.png"] and "not decoded" in left["huge.png"]
    assert "not an image" in left["notes.jpg"]
    assert "no 9 x 6 chessboard found" in left["blank.png"]
    assert all("\n" not in r for r in left.values())


def test_one_photograph_is_one_line_and_exit_2(photos, capsys):
    code, out, err = _run(capsys, photos[0], "--board", "9x6")
    assert code == 2 and not out
    assert err.startswith("error: ") and err.count("\n") == 1
    assert "one view" in err and "rank 2" in err
    code, _, err = _run(capsys, photos[0], "--board", "nine")
    assert code == 2 and err.startswith("error: --board: ")


def test_export_is_read_back_by_opencv(photos, tmp_path, capsys):
    import cv2

    path = tmp_path / "camera.yml"
    code, out, _ = _run(capsys, *photos, "--board", "9x6", "--json", "--export", path)
    assert code == 0
    s = json.loads(out)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert np.allclose(fs.getNode("camera_matrix").mat(), s["K"])
    assert fs.getNode("extrinsic_parameters").mat().shape == (13, 6)
    fs.release()
    code, _, err = _run(capsys, *photos, "--board", "9x6", "--export", path)  # no --force
    assert code == 2 and "exists" in err
