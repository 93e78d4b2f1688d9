"""``calib-lab render`` -> ``calib-lab detect`` -> ``calib-lab solve``: the photograph's round trip.

Truth: the camera the photo was rendered with (the scene's own, with distortion),
and OpenCV reading the PNG back. Refine without the circle correction is off by
the circle-center bias only (~0.05 px at most on this rig), so the camera is
recovered to ~1e-3 relative; the bias is what the correction removes.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from app.cli.main import main
from calib.photo import render_photo
from calib.pointsfile import read_points
from scenes import load_scene

KAPPA = "-0.2,0.05"
REL_TOL = 2e-3  # the bias moves alpha by ~1e-4 relative here; noise of 1 grey level adds less


@pytest.fixture(scope="module")
def photo_and_points(tmp_path_factory):
    folder = tmp_path_factory.mktemp("photo")
    photo, points = folder / "photo.png", folder / "points.csv"
    assert main(["render", "--scene", "two-faces", f"--kappa={KAPPA}", "--noise", "1", "--blur",
                 "0.5", "--out", str(photo)]) == 0
    # A guess 1 % off in focal length and without distortion: the refits find the rest.
    assert main(["detect", str(photo), "--scene", "two-faces", "--alpha", "980",
                 "--out", str(points)]) == 0
    return photo, points


def test_the_photo_is_the_scene_cameras_8_bit_image(photo_and_points):
    image = cv2.imread(str(photo_and_points[0]), cv2.IMREAD_UNCHANGED)
    rig = load_scene("two-faces")
    assert image.dtype == np.uint8 and image.shape == (rig.intrinsics["height_px"],
                                                       rig.intrinsics["width_px"])
    # The PNG holds exactly the library's photo of that camera (the command line only parses and
    # writes).
    camera = rig.default_camera(kappa=tuple(float(k) for k in KAPPA.split(",")))
    expected = render_photo(camera, rig, noise=1.0, blur_px=0.5, rng=np.random.default_rng(0))
    assert np.array_equal(image, expected)


def test_detect_writes_every_dot_as_a_rig_point(photo_and_points, capsys):
    pf = read_points(photo_and_points[1])
    rig = load_scene("two-faces")
    assert len(pf.points_world_mm) == len(rig.points_world_mm)
    # Each line's X Y Z is a rig point, each once.
    keys = {tuple(np.round(p, 6)) for p in rig.points_world_mm}
    assert {tuple(np.round(p, 6)) for p in pf.points_world_mm} == keys


def test_solve_recovers_the_camera_from_the_detected_dots(photo_and_points, capsys):
    capsys.readouterr()
    assert main(["solve", str(photo_and_points[1]), "--method", "refine", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    truth = load_scene("two-faces").intrinsics
    for name in ("alpha", "beta", "u0", "v0"):
        assert out[name] == pytest.approx(truth[name], rel=REL_TOL), name
    kappa = [float(k) for k in KAPPA.split(",")]
    assert np.allclose(out["kappa"], kappa, atol=0.02)
    assert out["rms_px"] < 0.1


def test_detect_says_what_it_found_and_rejected(tmp_path, capsys):
    photo = tmp_path / "p.png"
    image = np.full((200, 300), 220, np.uint8)
    cv2.circle(image, (100, 100), 12, 20, -1)
    cv2.rectangle(image, (200, 80), (230, 110), 20, -1)  # a square: not an ellipse
    cv2.imwrite(str(photo), image)
    code = main(["detect", str(photo), "--scene", "two-faces", "--out", str(tmp_path / "x.csv")])
    text = capsys.readouterr()
    assert "not an ellipse" in text.out
    # The rig's dots are not where this camera expects them: nothing matches, one line and exit 2.
    assert code == 2 and text.err.startswith("error: ") and len(text.err.strip().splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("argv, words", [
    (["render", "--out", "{d}/a.jpg"], "PNG"),
    (["render", "--scene", "cloud", "--out", "{d}/a.png"], "--scene"),
    (["render", "--scene", "nope", "--out", "{d}/a.png"], "unknown scene"),
    (["render", "--alpha", "-5", "--out", "{d}/a.png"], "--alpha"),
    (["render", "--kappa=1,2,3,4", "--out", "{d}/a.png"], "--kappa"),
    (["render", "--blur", "-1", "--out", "{d}/a.png"], "--blur"),
    (["render", "--radius", "0", "--out", "{d}/a.png"], "--radius"),
    (["render", "--out", "{d}/missing/a.png"], "cannot write"),
    (["detect", "{d}/none.png", "--out", "{d}/p.csv"], "no such file"),
    (["detect", "{d}/junk.png", "--out", "{d}/p.csv"], "not an image"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, words):
    (tmp_path / "junk.png").write_bytes(b"not a png at all")
    code = main([a.format(d=tmp_path) for a in argv])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1 and words in err
