"""A mirrored pairing of rig and image (det R = -1): explained, never a camera with alpha or
beta <= 0.

Two causes, one symptom: the image's v axis points up (``--image-axes v-up``
on v-down pixels, or the reverse), or the rig's axes are left-handed (one
world axis measured the other way: ``--mirror-world``). Truths: synthetic
cameras (their alpha, beta > 0 and R), and the mirror itself (mirroring a
mirrored rig back gives the rig's own camera).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.cli.main import main
from calib.conventions import WORLD_AXES, mirror_world, pixels_in_axes
from calib.errors import CalibError
from calib.methods import METHODS, solve
from calib.pointsfile import format_points
from strategies import scenarios


def _both_options_named(message: str) -> None:
    assert "--image-axes" in message and "--mirror-world" in message and "det R = -1" in message


@pytest.mark.oulu
def test_oulu_v_up_refine_stops_with_both_causes(oulu_path, capsys):
    """Today's bug: refine returned alpha = -1037.5 silently; now exit 2 naming both fixes."""
    assert main(["solve", str(oulu_path), "--method", "refine", "--image-axes", "v-up"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("error: refine: the rig and the image pair through a "
                                        "mirror")
    assert err.count("\n") == 1
    _both_options_named(err)


@pytest.mark.oulu
def test_oulu_v_up_linear_methods_warn_with_both_causes(oulu, capsys):
    uv = pixels_in_axes(oulu.pixels_px, 576, "v-up")
    for method in ("homogeneous", "m34"):
        d = solve(method, oulu.points_world_mm, uv)
        assert d.estimate.camera.alpha > 0 and d.estimate.camera.beta > 0
        assert d.warnings, method
        _both_options_named(d.warnings[0])


def _outcome(method: str, X: np.ndarray, uv: np.ndarray) -> tuple[float, float] | None:
    """(alpha, beta) of a method's result, or None where it refused (a CalibError)."""
    try:
        cam = solve(method, X, uv).estimate.camera
    except CalibError:
        return None
    return cam.alpha, cam.beta


@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenario=scenarios(min_points=20, max_points=60),
       axis=st.sampled_from(WORLD_AXES + ("v-up",)))
def test_no_method_returns_a_negative_focal_length_for_a_mirrored_pairing(scenario, axis):
    """Each world axis mirrored, or v flipped: every method refuses or returns alpha, beta > 0."""
    X, uv = scenario.points_world_mm, scenario.pixels_px
    if axis == "v-up":
        uv = pixels_in_axes(uv, scenario.camera.height_px, "v-up")
    else:
        X = mirror_world(X, axis)
    for method in METHODS:
        result = _outcome(method, X, uv)
        assert result is None or (result[0] > 0 and result[1] > 0), (method, axis, result)
    with pytest.raises(CalibError, match="--mirror-world"):
        solve("refine", X, uv)


@pytest.mark.parametrize("axis", WORLD_AXES)
def test_mirror_world_gives_the_unmirrored_camera(axis, tmp_path, capsys):
    """A rig written with one axis negated, solved with --mirror-world of that axis: the rig's own
    camera to 1e-8.

    The rig's own camera: the same pixels (as written, to the file's digits) with the rig as
    measured.
    """
    from scenes import load_scene
    from strategies import scene_camera

    X = np.array(load_scene("two-faces").points_world_mm)
    truth = scene_camera("two-faces", kappa=(-0.2, 0.05))
    path = tmp_path / "mirrored.txt"
    path.write_text(format_points(mirror_world(X, axis), truth.project(X)[0]))
    plain = tmp_path / "plain.txt"
    plain.write_text(format_points(X, truth.project(X)[0]))
    assert main(["solve", str(plain), "--method", "refine", "--json"]) == 0
    own = json.loads(capsys.readouterr().out)
    # the mirrored rig as it is: refused
    assert main(["solve", str(path), "--method", "refine"]) == 2
    _both_options_named(capsys.readouterr().err)
    assert main(["solve", str(path), "--method", "refine", "--mirror-world", axis, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mirror_world"] == axis
    np.testing.assert_allclose(out["K"], own["K"], rtol=1e-8, atol=1e-8 * truth.alpha)
    np.testing.assert_allclose(out["R"], own["R"], atol=1e-8)
    np.testing.assert_allclose(out["t"], own["t"], rtol=1e-8,
                               atol=1e-8 * np.linalg.norm(truth.t_cam_world_mm))
    np.testing.assert_allclose(out["kappa"], own["kappa"], atol=1e-8)
    # and near the truth
    np.testing.assert_allclose(out["K"], truth.K, rtol=1e-5, atol=1e-5 * truth.alpha)


def test_mirror_world_refuses_an_unknown_axis(tmp_path, capsys):
    path = tmp_path / "p.txt"
    path.write_text("0 0 0 1 1\n")
    assert main(["solve", str(path), "--mirror-world", "W"]) == 2
    assert "--mirror-world" in capsys.readouterr().err
