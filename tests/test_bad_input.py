"""Every bad input gets its own one-line message: CalibError in the library,
``error: ...`` on stderr and exit status 2 on the command line, never a traceback."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from app.cli.main import main
from calib.errors import CalibError
from calib.methods import METHODS, solve
from calib.pointsfile import format_points
from scenes import load_scene
from strategies import scene_camera

LINEAR = ("homogeneous", "m34")


@pytest.fixture(scope="module")
def good():
    """The default view of the two-faces rig: points and exact pixels."""
    X = np.array(load_scene("two-faces").points_world_mm)
    return X, scene_camera("two-faces").project(X)[0]


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    """``calib-lab ARGV`` in this process: (exit status, stdout, stderr)."""
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse exits for a bad option (one line, status 2)
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, out: str, err: str, *needles: str) -> str:
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def write(tmp_path, name: str, X, uv) -> str:
    path = tmp_path / name
    path.write_text(format_points(np.asarray(X), np.asarray(uv)))
    return str(path)


# --- too few points, non-finite values, duplicates --------------------------------------------

@pytest.mark.parametrize("method", LINEAR)
def test_too_few_points(good, method, tmp_path, capsys):
    X, uv = good
    with pytest.raises(CalibError, match=rf"the {method} method needs at least 6 points .*got 5"):
        solve(method, X[:5], uv[:5])
    code, out, err = run_cli(capsys, "solve", "--method", method,
                             write(tmp_path, "five.txt", X[:5], uv[:5]))
    assert_one_line_error(code, out, err, "at least 6 points", "got 5")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("where", [(3, 2), (7, 4)])  # a 3D coordinate, a pixel coordinate
def test_non_finite_library(good, bad, where):
    X, uv = good
    data = np.column_stack([X, uv])
    data[where] = bad
    with pytest.raises(CalibError, match=rf"point {where[0] + 1} has a non-finite value"):
        solve("homogeneous", data[:, :3], data[:, 3:])


@pytest.mark.parametrize("method", sorted(METHODS))
@pytest.mark.parametrize("where", [(3, 2), (7, 4)])  # a 3D coordinate, a pixel coordinate
def test_absurdly_large_coordinate(good, method, where):
    """Finite but near the float limit: numpy's SVD failed on it (a traceback) before the check."""
    X, uv = good
    data = np.column_stack([X, uv])
    data[where] = 1e300
    with pytest.raises(CalibError, match=rf"point {where[0] + 1} has a coordinate beyond 1e\+15"):
        solve(method, data[:, :3], data[:, 3:])


def test_radial_center_far_away(good, tmp_path, capsys):
    X, uv = good
    code, out, err = run_cli(capsys, "solve", write(tmp_path, "p.txt", X, uv), "--method", "radial",
                             "--center", "1e308", "1e308")
    assert_one_line_error(code, out, err, "center must lie within")


def test_distort_a_point_at_infinity():
    """An optimizer's trial can put a point at z = 0: a CalibError (refine rejects the step), not
    numpy's."""
    from calib.distortion import distort

    with pytest.raises(CalibError, match="non-finite ideal pixel"):
        distort(np.array([[1.0, 2.0], [np.nan, np.inf]]), (0.0, 0.0), (0.1,), 1.0, 1.0, np.pi / 2)


@pytest.mark.parametrize("text", ["nan", "inf", "-Infinity"])
def test_non_finite_in_file_names_its_line(good, text, tmp_path, capsys):
    X, uv = good
    path = tmp_path / "p.txt"
    write(tmp_path, "p.txt", X[:20], uv[:20])
    rows = path.read_text().splitlines()  # header, then point 1 on line 2
    fields = rows[5].split()
    fields[1] = text
    rows[5] = " ".join(fields)
    path.write_text("\n".join(rows) + "\n")
    code, out, err = run_cli(capsys, "solve", str(path))
    assert_one_line_error(code, out, err, "p.txt line 6", "non-finite")


def test_duplicated_points(good, tmp_path, capsys):
    X, uv = good
    X2, uv2 = X[:30].copy(), uv[:30].copy()
    X2[17] = X2[4]  # the same fiducial twice (a copy-paste slip)
    with pytest.raises(CalibError, match=r"point 5 and point 18 are the same 3D point"):
        solve("homogeneous", X2, uv2)
    code, out, err = run_cli(capsys, "solve", write(tmp_path, "dup.txt", X2, uv2))
    # The header is line 1, so point i is on line i + 1.
    assert_one_line_error(code, out, err, "dup.txt line 6 and dup.txt line 19", "same 3D point")


# --- degenerate rigs ------------------------------------------------------------------------------

@pytest.mark.parametrize("method", LINEAR)
def test_coplanar_rig(method, tmp_path, capsys):
    X = np.array(load_scene("plane").points_world_mm)
    uv = scene_camera("plane").project(X)[0]
    with pytest.raises(CalibError, match="the rig is planar"):
        solve(method, X, uv)
    code, out, err = run_cli(capsys, "solve", "--method", method,
                             write(tmp_path, "plane.txt", X, uv))
    assert_one_line_error(code, out, err, "planar", "not unique")


def test_tilted_plane_is_planar_too(good):
    """The check is about the rig's shape, not about Z = 0: a plane in any pose is caught."""
    rng = np.random.default_rng(3)
    a, b = np.linalg.qr(rng.standard_normal((3, 3)))[0][:, :2].T
    s = rng.uniform(-100, 100, (40, 2))
    X = 500.0 + s[:, :1] * a + s[:, 1:] * b
    with pytest.raises(CalibError, match="the rig is planar"):
        solve("homogeneous", X, rng.uniform(0, 500, (40, 2)))


def test_planar_rig_from_a_file_is_still_planar(tmp_path, capsys):
    """A file rounds coordinates to 9 digits: a tilted plane is then flat only to ~1e-9 of its
    size."""
    rng = np.random.default_rng(4)
    a, b = np.linalg.qr(rng.standard_normal((3, 3)))[0][:, :2].T
    s = rng.uniform(-100, 100, (40, 2))
    X = np.array([300.0, -200.0, 900.0]) + s[:, :1] * a + s[:, 1:] * b
    code, out, err = run_cli(capsys, "solve",
                             write(tmp_path, "tilted.txt", X, rng.uniform(0, 500, (40, 2))))
    assert_one_line_error(code, out, err, "the rig is planar")


@pytest.mark.parametrize("method", LINEAR)
def test_collinear_rig(method, tmp_path, capsys):
    s = np.linspace(0.0, 300.0, 12)[:, None]
    X = np.array([10.0, 20.0, 30.0]) + s * np.array([1.0, 2.0, 0.5])
    uv = scene_camera("two-faces").project(X)[0]
    with pytest.raises(CalibError, match="the rig is collinear"):
        solve(method, X, uv)
    code, out, err = run_cli(capsys, "solve", "--method", method,
                             write(tmp_path, "line.txt", X, uv))
    assert_one_line_error(code, out, err, "collinear")


# --- points behind the recovered camera ---------------------------------------------------------

def _with_points_behind(X, camera, k: int):
    """The rig plus ``k`` points behind the camera whose pixels are what M gives them.

    M projects a point behind the camera to a real pixel (m3 . P < 0 divides
    out), so these correspondences are consistent with M and the solve
    recovers M exactly, with those points at negative depth: the situation of
    a few 3D coordinates entered with a wrong sign.
    """
    center = camera.center_world_mm
    behind = center - 0.5 * (X[:k] - center)  # mirrored through the center: depth < 0
    allX = np.vstack([X, behind])
    h = np.column_stack([allX, np.ones(len(allX))]) @ camera.M.T
    assert np.all(camera.to_camera(behind)[:, 2] < 0)
    return allX, h[:, :2] / h[:, 2:3]


@pytest.mark.parametrize("method", LINEAR)
def test_points_behind_the_camera(good, method, tmp_path, capsys):
    X, _ = good
    allX, uv = _with_points_behind(X[:60], scene_camera("two-faces"), 3)
    with pytest.raises(CalibError, match=r"3 point\(s\) lie behind the recovered camera "
                                         r"\(point 61, point 62, point 63\)"):
        solve(method, allX, uv)
    code, out, err = run_cli(capsys, "solve", "--method", method,
                             write(tmp_path, "behind.txt", allX, uv))
    assert_one_line_error(code, out, err, "behind the recovered camera", "behind.txt line 62",
                          "check those")


def test_many_points_behind_are_listed_briefly(good):
    X, _ = good
    allX, uv = _with_points_behind(X[:60], scene_camera("two-faces"), 8)
    with pytest.raises(CalibError, match=r"8 point\(s\) lie behind .*point 65 \.\.\.\)") as info:
        solve("homogeneous", allX, uv)
    assert "point 66" not in str(info.value)


# --- files ----------------------------------------------------------------------------------------

def test_malformed_line_named(tmp_path, capsys):
    path = tmp_path / "bad.txt"
    path.write_text("# X Y Z u v\n1 2 3 4 5\n\n1 2 3 4\n")
    code, out, err = run_cli(capsys, "solve", str(path))
    assert_one_line_error(code, out, err, "bad.txt line 4", "expected 5 numbers", "got 4")
    path.write_text("1 2 3 4 5\n1 2 3 4 5 6\n")
    assert_one_line_error(*run_cli(capsys, "solve", str(path)), "bad.txt line 2", "got 6")
    path.write_text("1 2 3 4 5\n1 2 3 4 5\n1 2 3 u 5\n")
    assert_one_line_error(*run_cli(capsys, "solve", str(path)), "bad.txt line 3",
                          "'u' is not a number")


@pytest.mark.parametrize("text", ["", "\n\n   \n", "# only a comment\n# X Y Z u v\n"])
def test_empty_file(text, tmp_path, capsys):
    path = tmp_path / "empty.txt"
    path.write_text(text)
    assert_one_line_error(*run_cli(capsys, "solve", str(path)), "empty.txt: no points found")


def test_directory(tmp_path, capsys):
    assert_one_line_error(*run_cli(capsys, "solve", str(tmp_path)), "is a directory")


def test_missing_file(tmp_path, capsys):
    assert_one_line_error(*run_cli(capsys, "solve", str(tmp_path / "nope.txt")), "no such file")


@pytest.mark.parametrize("content", [
    b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x03\x00",  # an image, not valid UTF-8
    b"\x93NUMPY\x01\x00v\x00{'descr': '<f8'",  # a NumPy array file
    b"1 2 3 4 5\n\x00\x00\x00\x00 6 7 8 9\n",  # valid UTF-8, but NUL bytes: still binary
])
def test_binary_file(content, tmp_path, capsys):
    path = tmp_path / "data.bin"
    path.write_bytes(content)
    assert_one_line_error(*run_cli(capsys, "solve", str(path)), "not a text file")


def test_unknown_method(good, tmp_path, capsys):
    X, uv = good
    with pytest.raises(CalibError,
                       match=r"unknown method 'dlt'; choose one of " + ", ".join(METHODS)):
        solve("dlt", X, uv)
    code, out, err = run_cli(capsys, "solve", "--method", "dlt", write(tmp_path, "p.txt", X, uv))
    assert_one_line_error(code, out, err, "invalid choice: 'dlt'")


def test_option_a_method_does_not_take(good):
    X, uv = good
    with pytest.raises(CalibError,
                       match="the homogeneous method does not take the parameter fix") as info:
        solve("homogeneous", X, uv, fix=("u0",))
    assert info.value.parameter == "fix"
    # the library speaks of parameters; the command line of flags
    assert "--" not in str(info.value)


def test_shape_errors(good):
    X, uv = good
    with pytest.raises(CalibError, match=r"3D points must be an \(N, 3\) array"):
        solve("homogeneous", X[:, :2], uv)
    with pytest.raises(CalibError, match=r"pixels must be an \(N, 2\) array matching the 512"):
        solve("homogeneous", X, uv[:-1])


def test_console_command_has_no_traceback(tmp_path):
    """The installed entry point end to end (a subprocess): one line, exit 2."""
    path = tmp_path / "short.txt"
    path.write_text("1 2 3 4 5\n")
    proc = subprocess.run([sys.executable, "-m", "app.cli.main", "solve", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.strip().splitlines() == [
        "error: the homogeneous method needs at least 6 points (2n equations for the 11 degrees of "
        "freedom of M up to scale); got 1"]


def test_all_points_but_one_on_a_plane_is_not_unique():
    """A plane plus one point passes the planarity check, but P m = 0 then has two null vectors."""
    rig = load_scene("two-faces")
    on_face = rig.points_world_mm[:, 2] == 0
    idx = np.r_[np.flatnonzero(on_face), np.flatnonzero(~on_face)[:1]]
    X = rig.points_world_mm[idx]
    uv = scene_camera("two-faces").project(X)[0]
    with pytest.raises(CalibError, match="m is not unique"):
        solve("homogeneous", X, uv)
    # Two points off the plane fix it again.
    idx2 = np.r_[np.flatnonzero(on_face), np.flatnonzero(~on_face)[:2]]
    d = solve("homogeneous", rig.points_world_mm[idx2],
              scene_camera("two-faces").project(rig.points_world_mm[idx2])[0])
    assert d.estimate.rms_px < 1e-6


def test_serve_on_an_address_not_of_this_machine():
    """viser retries ports forever on such an address: serve says so at once (192.0.2.1:
    TEST-NET-1)."""
    proc = subprocess.run([sys.executable, "-m", "app.cli.main", "serve", "--host", "192.0.2.1",
                           "--port", "0"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert (len(lines) == 1
            and lines[0].startswith("error: cannot listen on 192.0.2.1:0")), proc.stderr
