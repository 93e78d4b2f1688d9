"""``calib-lab solve``: the report, its flags (--json, --method, --image-axes, --image-size), its
errors.

Synthetic files from a known camera, so every printed number has a truth.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from app.cli.main import main
from calib.methods import solve
from calib.pointsfile import format_points, read_points
from scenes import load_scene
from strategies import scene_camera


@pytest.fixture(scope="module")
def corner_file(tmp_path_factory):
    """The corner rig seen by its default camera, exact pixels (v down)."""
    X = np.array(load_scene("corner").points_world_mm)
    cam = scene_camera("corner")
    path = tmp_path_factory.mktemp("solve") / "corner.txt"
    path.write_text(format_points(X, cam.project(X)[0]))
    return path, cam


def cli(capsys, *argv: str) -> str:
    assert main(list(argv)) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return out


def test_report_lists_the_lectures_steps_and_the_truth(corner_file, capsys):
    path, cam = corner_file
    out = cli(capsys, "solve", str(path))
    assert out.startswith("Calib Lab: method 'homogeneous' on corner.txt (300 points, image axes "
                          "v-down)")
    eqs = re.findall(r"^\[\d+\] eq\. \((\d+)\)", out, flags=re.M)
    assert eqs == ["1", "2", "2", "3", "5", "6", "7", "8", "9", "1"]
    assert f"alpha = {cam.alpha:.4f} px" in out and f"beta = {cam.beta:.4f} px" in out
    assert f"u0 = {cam.u0:.4f} px" in out and f"v0 = {cam.v0:.4f} px" in out
    assert "theta = 90.0000 deg" in out
    assert "RMS reprojection error = 0.0000 px" in out
    assert "warning" not in out


@pytest.mark.parametrize("method", ["homogeneous", "m34"])
def test_json_is_the_derivations_summary(corner_file, capsys, method):
    path, cam = corner_file
    out = json.loads(cli(capsys, "solve", str(path), "--method", method, "--json"))
    pf = read_points(path)
    expected = solve(method, pf.points_world_mm, pf.pixels_px, labels=pf.labels).summary()
    summary = json.loads(json.dumps(expected))
    assert {k: out[k] for k in summary} == summary
    assert out["image_axes"] == "v-down" and out["mirror_world"] is None
    assert set(out) - set(summary) == {"image_axes", "mirror_world", "largest_residuals",
                                       "largest_influence", "image_size_px", "image_size_from"}
    assert out["image_size_px"] == [768, 576] and out["image_size_from"] == "default"
    assert out["alpha"] == pytest.approx(cam.alpha, rel=1e-8)
    assert np.allclose(out["R"], cam.R_cam_world, atol=1e-8)
    # The file holds 9 digits: t is right to ~1e-9 of its length (its small components are not).
    assert np.allclose(out["t"], cam.t_cam_world_mm, rtol=0,
                       atol=1e-8 * np.linalg.norm(cam.t_cam_world_mm))


@pytest.mark.parametrize("height", [576, 600])
def test_v_up_flips_v0_about_the_image_height(corner_file, capsys, height):
    """--image-axes v-up reads v' = H - v, with H from --image-size."""
    path, cam = corner_file
    out = json.loads(cli(capsys, "solve", str(path), "--image-axes", "v-up", "--image-size", "768",
                         str(height), "--json"))
    assert out["image_axes"] == "v-up"
    assert out["v0"] == pytest.approx(height - cam.v0, rel=1e-8)
    assert out["u0"] == pytest.approx(cam.u0, rel=1e-8)
    assert out["K"][0][1] == pytest.approx(0.0, abs=1e-6)
    assert any("does not reproduce the scaled M" in w for w in out["warnings"])


def test_commas_comments_and_blank_lines(corner_file, tmp_path, capsys):
    path, cam = corner_file
    rows = path.read_text().splitlines()[1:]
    text = "# my rig, measured by hand\n\n" + "\n".join(
        ", ".join(r.split()) + ("   # a dot" if i % 7 == 0 else "")
        for i, r in enumerate(rows)) + "\n"
    csv = tmp_path / "corner.csv"
    csv.write_text(text)
    out = json.loads(cli(capsys, "solve", str(csv), "--json"))
    assert out["n_points"] == 300
    assert out["alpha"] == pytest.approx(cam.alpha, rel=1e-8)


def test_help_exits_zero(capsys):
    assert main(["solve", "--help"]) == 0
    assert "--image-axes" in capsys.readouterr().out


def test_as_a_program(corner_file):
    """The module entry point prints one JSON object on stdout and nothing on stderr."""
    path, cam = corner_file
    proc = subprocess.run([sys.executable, "-m", "app.cli.main", "solve", str(path), "--json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert json.loads(proc.stdout)["beta"] == pytest.approx(cam.beta, rel=1e-8)


@pytest.mark.parametrize("size", [("0", "0"), ("-5", "10")])
def test_image_size_must_be_positive(tmp_path, capsys, size):
    X = load_scene("corner").points_world_mm
    path = tmp_path / "pts.txt"
    path.write_text(format_points(X, scene_camera("corner").project(X)[0]))
    assert main(["solve", str(path), "--image-size", *size]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("error: argument --image-size: must be a whole number in 1 ..")


@pytest.mark.parametrize("parameter, flag", [("distortion_terms", "--distortion-terms"),
                                             ("center_from", "--center-from"),
                                             ("image_size_px", "--image-size"),
                                             ("fix", "--fix")])
def test_a_library_error_names_the_flag_of_its_parameter(corner_file, capsys, monkeypatch,
                                                         parameter, flag):
    from calib.errors import CalibError

    def failing_solve(*args, **kwargs):
        raise CalibError("must be one of 1, 2, 3, got 5", parameter=parameter)

    monkeypatch.setattr("app.cli.solve.solve", failing_solve)
    assert main(["solve", str(corner_file[0])]) == 2
    assert capsys.readouterr().err == f"error: {flag}: must be one of 1, 2, 3, got 5\n"


def test_an_error_about_no_parameter_or_one_without_a_flag_is_printed_as_it_is(
        corner_file, capsys, monkeypatch):
    from calib.errors import CalibError

    for parameter in (None, "points_world_mm"):
        def failing_solve(*args, parameter=parameter, **kwargs):
            raise CalibError("the rig is planar", parameter=parameter)

        monkeypatch.setattr("app.cli.solve.solve", failing_solve)
        assert main(["solve", str(corner_file[0])]) == 2
        assert capsys.readouterr().err == "error: the rig is planar\n"


def test_every_flag_of_the_table_is_a_flag_of_the_command_line():
    import argparse

    from app.cli.main import FLAGS, build_parser

    def options(parser) -> set[str]:
        found = {s for a in parser._actions for s in a.option_strings}
        for a in parser._actions:
            if isinstance(a, argparse._SubParsersAction):
                for sub in a.choices.values():
                    found |= options(sub)
        return found

    assert set(FLAGS.values()) <= options(build_parser())


def test_a_bad_distortion_terms_names_its_flag_once(corner_file, capsys):
    assert main(["solve", str(corner_file[0]), "--method", "radial", "--distortion-terms",
                 "5"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert (len(err) == 1 and err[0].startswith("error: --distortion-terms")
            and err[0].count("--distortion-terms") == 1)


# --- the image size: stated by the file, taken from the points, or points outside it
# (issue 24.3) --

@pytest.fixture(scope="module")
def large_image_file(tmp_path_factory):
    """The corner rig seen by a 3000 x 3000 camera (principal point at its center), exact pixels."""
    X = np.array(load_scene("corner").points_world_mm)
    cam0 = scene_camera("corner")
    scale = 3000 / cam0.width_px
    cam = cam0.replace(alpha=cam0.alpha * scale, beta=cam0.beta * scale, u0=1500.0, v0=1500.0,
                       width_px=3000, height_px=3000)
    uv = cam.project(X)[0]
    assert uv.max() > 768 and uv.min() >= 0 and uv.max() < 3000
    folder = tmp_path_factory.mktemp("large")
    plain, stated = folder / "plain.txt", folder / "stated.txt"
    plain.write_text(format_points(X, uv))
    stated.write_text(format_points(X, uv, image_size_px=(3000, 3000)))
    return plain, stated, cam


def test_a_large_image_without_a_size_says_the_size_it_took(large_image_file, capsys):
    plain, _, cam = large_image_file
    out = json.loads(cli(capsys, "solve", str(plain), "--json"))
    w, h = out["image_size_px"]
    uv = read_points(plain).pixels_px
    assert out["image_size_from"] == "extent"
    assert uv[:, 0].max() < w <= uv[:, 0].max() + 9 and uv[:, 1].max() < h <= uv[:, 1].max() + 9
    assert any(f"took {w} x {h} from their extent" in x for x in out["warnings"])
    assert not any("outside" in x for x in out["warnings"])
    assert out["K"][0][0] == pytest.approx(cam.alpha, rel=1e-8)


def test_a_stated_image_size_is_read_from_the_file(large_image_file, capsys):
    _, stated, cam = large_image_file
    out = json.loads(cli(capsys, "solve", str(stated), "--json"))
    assert out["image_size_px"] == [3000, 3000] and out["image_size_from"] == "stated"
    assert not any("image" in x for x in out["warnings"])


def test_points_outside_a_given_image_are_named(large_image_file, capsys):
    plain, _, _ = large_image_file
    out = json.loads(cli(capsys, "solve", str(plain), "--json", "--image-size", "768", "576"))
    uv = read_points(plain).pixels_px
    n_out = int(np.sum((uv[:, 0] >= 768) | (uv[:, 1] >= 576)))
    assert out["image_size_from"] == "option" and n_out > 0
    (note,) = [x for x in out["warnings"] if "outside" in x]
    assert note.startswith(f"{n_out} of {len(uv)} points lie outside the 768 x 576 image "
                           "(--image-size)")
