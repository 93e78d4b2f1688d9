"""``calib-lab solve --method radial`` and the options of the radial method and of Hartley
normalization."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.cli.main import main
from calib.camera import Camera
from calib.observations import observe
from calib.rotation import pose_from_orbit
from scenes import load_scene

KAPPA = (-0.2, 0.05)
CENTRE_PX = (372.0, 277.0)


@pytest.fixture(scope="module")
def truth() -> Camera:
    v = load_scene("two-faces").view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], v["distance_mm"],
                           v["roll_deg"], v["up"], v["forward"])
    return Camera(alpha=970.0, beta=963.0, u0=CENTRE_PX[0], v0=CENTRE_PX[1], R_cam_world=R,
                  t_cam_world_mm=t, kappa=KAPPA, center_px=CENTRE_PX)


@pytest.fixture(scope="module")
def points_file(tmp_path_factory, truth):
    """Noise-free distorted observations of the two-faces rig, written as 'X Y Z u v' lines (17
    digits)."""
    X, uv = observe(truth, load_scene("two-faces").points_world_mm).used()
    path = tmp_path_factory.mktemp("radial") / "points.txt"
    lines = ["# X Y Z u v: two-faces rig, kappa = (-0.2, 0.05) about (372, 277)"]
    lines += [" ".join(f"{x:.17g}" for x in row) for row in np.column_stack([X, uv])]
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(capsys, *argv) -> tuple[int, str, str]:
    try:
        rc = main(["solve", *map(str, argv)])
    except SystemExit as exc:  # argparse's own errors exit from inside parse_args
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def _assert_one_error_line(rc, out, err, *words):
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_json_keeps_kappa_and_the_center(capsys, points_file, truth):
    rc, out, _ = _run(capsys, points_file, "--method", "radial", "--center", *CENTRE_PX,
                      "--distortion-terms", 2, "--json")
    assert rc == 0
    d = json.loads(out)
    assert d["method"] == "radial"
    np.testing.assert_allclose(d["kappa"], KAPPA, rtol=1e-6)
    assert d["center_px"] == list(CENTRE_PX) and (d["u0"], d["v0"]) == CENTRE_PX
    assert d["alpha"] == pytest.approx(truth.alpha, rel=1e-6)
    assert d["rms_px"] < 1e-6
    assert d["options"]["distortion_terms"] == 2 and d["options"]["center_from"] == "given"


def test_distortion_terms_and_center_from_linear(capsys, points_file):
    rc, out, _ = _run(capsys, points_file, "--method", "radial", "--distortion-terms", 3,
                      "--center-from", "linear", "--json")
    assert rc == 0
    d = json.loads(out)
    assert len(d["kappa"]) == 3 and d["options"]["center_from"] == "linear"


def test_report_shows_kappa_and_the_normalization(capsys, points_file):
    rc, out, _ = _run(capsys, points_file, "--method", "radial", "--normalize")
    assert rc == 0
    assert "kappa = " in out and "Hartley normalization" in out and "condition_before" in out
    assert "eq. (28)" in out and "epsilon" in out


@pytest.mark.parametrize("q", [0, 4])
def test_distortion_terms_out_of_range(capsys, points_file, q):
    _assert_one_error_line(*_run(capsys, points_file, "--method", "radial",
                                 "--distortion-terms", q),
                           "distortion terms q must be one of 1, 2, 3")


def test_options_a_method_does_not_take(capsys, points_file):
    _assert_one_error_line(*_run(capsys, points_file, "--method", "homogeneous",
                                 "--distortion-terms", 2),
                           "homogeneous", "--distortion-terms")
    _assert_one_error_line(*_run(capsys, points_file, "--method", "m34", "--center", 1, 2),
                           "m34", "--center")
    _assert_one_error_line(*_run(capsys, points_file, "--method", "m34", "--center-from", "linear"),
                           "--center-from")


def test_bad_center_arguments(capsys, points_file):
    _assert_one_error_line(*_run(capsys, points_file, "--method", "radial", "--center", 1, 2,
                                 "--center-from", "linear"), "not both")
    _assert_one_error_line(*_run(capsys, points_file, "--method", "radial", "--center-from",
                                 "middle"),
                           "--center-from")
    _assert_one_error_line(*_run(capsys, points_file, "--method", "radial", "--center", 1),
                           "--center")
    _assert_one_error_line(*_run(capsys, points_file, "--method", "radial", "--distortion-terms",
                                 "two"),
                           "--distortion-terms")


@pytest.mark.parametrize("method", ["homogeneous", "m34"])
def test_normalize_for_the_linear_methods(capsys, tmp_path, method):
    """Noise-free pinhole data: --normalize gives the same camera, and says so in the options."""
    rig = load_scene("corner")
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], v["distance_mm"])
    cam = Camera(alpha=900.0, beta=880.0, u0=380.0, v0=290.0, R_cam_world=R, t_cam_world_mm=t)
    X, uv = observe(cam, rig.points_world_mm).used()
    path = tmp_path / "pinhole.txt"
    path.write_text("\n".join(" ".join(f"{x:.17g}" for x in row)
                              for row in np.column_stack([X, uv])) + "\n")
    results = []
    for extra in ((), ("--normalize",)):
        rc, out, _ = _run(capsys, path, "--method", method, "--json", *extra)
        assert rc == 0
        results.append(json.loads(out))
    plain, normalized = results
    assert normalized["options"]["normalize"] is True and "normalize" not in plain["options"]
    for name in ("alpha", "beta", "u0", "v0"):
        assert (normalized[name] == pytest.approx(plain[name], rel=1e-8)
                == pytest.approx(getattr(cam, name), rel=1e-8))
    np.testing.assert_allclose(normalized["M"], plain["M"], rtol=0,
                               atol=1e-8 * np.abs(plain["M"]).max())


def test_oulu_radial(capsys, oulu_path):
    rc, out, _ = _run(capsys, oulu_path, "--method", "radial", "--json")
    assert rc == 0
    d = json.loads(out)
    assert d["center_px"] == [384.0, 288.0] and len(d["kappa"]) == 2
    assert d["rms_px"] < 0.96  # the lecture's figure for the linear fit
