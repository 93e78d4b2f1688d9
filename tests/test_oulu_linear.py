"""The linear methods on the Oulu rig (lecture Figure 1.17) against the lecture's published figures.

The lecture prints K = [[970.2841, 0.0986, 372.0050], [0, 963.3466, 299.2921],
[0, 0, 1]] and an RMS reprojection error of 0.96 pixel for this 768 x 576
image. Its K comes out in the frame with v pointing up (v' = 576 - v); the
file's pixels are v down.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.cli.main import main
from calib.conventions import ImageAxes, pixels_in_axes
from calib.methods import solve
from calib.methods.homogeneous import design_matrix, null_vector
from calib.validate import homogeneous as to_h

pytestmark = pytest.mark.oulu

LECTURE_K = np.array([[970.2841, 0.0986, 372.0050], [0.0, 963.3466, 299.2921], [0.0, 0.0, 1.0]])
LECTURE_RMS_PX = 0.96
HEIGHT_PX = 576
JSON_KEYS = {"method", "n_points", "K", "R", "t", "M", "alpha", "beta", "theta_deg", "u0", "v0",
             "kappa", "rms_px"}


def _pixels(oulu, axes: str) -> np.ndarray:
    return pixels_in_axes(oulu.pixels_px, HEIGHT_PX, axes)


def _cli_json(capsys, *argv: str) -> dict:
    assert main(["solve", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_the_data_is_the_lectures(oulu):
    assert len(oulu.points_world_mm) == 491  # "491 3D fiducial points"


@pytest.mark.parametrize("axes, rms_px", [("v-down", 0.9572), ("v-up", 0.9574)])
def test_homogeneous_rms(oulu, axes, rms_px):
    d = solve("homogeneous", oulu.points_world_mm, _pixels(oulu, axes))
    assert round(d.estimate.rms_px, 2) == LECTURE_RMS_PX
    assert round(d.estimate.rms_px, 4) == rms_px


def test_v_up_reproduces_the_lectures_K_to_its_printed_decimals(oulu):
    K = solve("homogeneous", oulu.points_world_mm, _pixels(oulu, "v-up")).estimate.camera.K
    assert np.round(K, 4).tolist() == LECTURE_K.tolist()


def test_v_down_K_differs_as_the_flip_predicts(oulu):
    """v' = H - v maps K's v0 to H - v0 and the skew entry to minus itself (alpha, beta
    unchanged)."""
    down = solve("homogeneous", oulu.points_world_mm, _pixels(oulu, "v-down")).estimate.camera
    up = solve("homogeneous", oulu.points_world_mm, _pixels(oulu, "v-up")).estimate.camera
    assert down.v0 == pytest.approx(HEIGHT_PX - up.v0, abs=0.05)
    assert down.K[0, 1] == pytest.approx(-up.K[0, 1], abs=0.05)
    assert down.alpha == pytest.approx(up.alpha, abs=0.5)
    assert down.beta == pytest.approx(up.beta, abs=0.5)


def test_cli_json_keys_and_values(oulu_path, capsys):
    out = _cli_json(capsys, str(oulu_path), "--image-axes", "v-up")
    assert JSON_KEYS <= set(out)
    assert out["method"] == "homogeneous" and out["n_points"] == 491 and out["image_axes"] == "v-up"
    assert np.round(np.array(out["K"]), 4).tolist() == LECTURE_K.tolist()
    assert (out["alpha"], out["u0"], out["v0"]) == (out["K"][0][0], out["K"][0][2], out["K"][1][2])
    assert out["kappa"] == []
    assert round(out["rms_px"], 2) == LECTURE_RMS_PX
    assert np.array(out["M"]).shape == (3, 4) and np.linalg.norm(out["M"]) == pytest.approx(1.0)
    assert np.array(out["R"]).shape == (3, 3) and len(out["t"]) == 3


def test_cli_json_m34(oulu_path, capsys):
    out = _cli_json(capsys, str(oulu_path), "--method", "m34")
    assert JSON_KEYS <= set(out)
    assert out["method"] == "m34" and out["theta_deg"] == 90.0 and out["M"][2][3] == 1.0
    # Same data, a different linear criterion: the same camera to within a pixel or so.
    assert out["rms_px"] == pytest.approx(0.957, abs=0.01)


def test_v_up_warns_homogeneous_R_does_not_reproduce_M(oulu, oulu_path, capsys):
    """In the left-handed v-up frame eq. (9) still builds a right-handed R: K is right, r1 is
    negated."""
    d = solve("homogeneous", oulu.points_world_mm, _pixels(oulu, "v-up"))
    (warning,) = d.warnings
    assert ("does not reproduce the scaled M" in warning and "v axis points up" in warning
            and "r1 comes out negated" in warning)
    R_up = d.estimate.camera.R_cam_world
    assert np.linalg.det(R_up) == pytest.approx(1.0)
    # The camera that made the v-up M is the v-down one mirrored, diag(1, -1, 1) R (det -1); eq. (9)
    # returns that with r1 negated too, i.e. the v-down R turned half a turn about the optical axis.
    R_down = solve("homogeneous", oulu.points_world_mm,
                   _pixels(oulu, "v-down")).estimate.camera.R_cam_world
    np.testing.assert_allclose(R_up, np.diag([-1.0, -1.0, 1.0]) @ R_down, atol=2e-3)
    assert solve("homogeneous", oulu.points_world_mm, _pixels(oulu, "v-down")).warnings == ()
    # ... and the student sees it in the report.
    assert main(["solve", str(oulu_path), "--image-axes", "v-up"]) == 0
    assert "warning: K [R | t] does not reproduce the scaled M" in capsys.readouterr().out


def test_v_up_m34_has_det_R_minus_one(oulu, oulu_path, capsys):
    """Eq. (16) builds r2 from m2 directly, so the flip shows as det R = -1."""
    d = solve("m34", oulu.points_world_mm, _pixels(oulu, "v-up"))
    assert np.linalg.det(d.estimate.camera.R_cam_world) == pytest.approx(-1.0, abs=1e-3)
    assert any("det R = -1.000 < 0: the rig and the image pair through a mirror" in w
               for w in d.warnings)
    down = solve("m34", oulu.points_world_mm, _pixels(oulu, "v-down"))
    assert np.linalg.det(down.estimate.camera.R_cam_world) == pytest.approx(1.0, abs=1e-3)
    # v-up R is v-down R with r2 negated (v' = H - v flips the camera's y axis).
    assert np.allclose(d.estimate.camera.R_cam_world,
                       np.diag([1, -1, 1]) @ down.estimate.camera.R_cam_world, atol=1e-4)
    assert main(["solve", str(oulu_path), "--method", "m34", "--image-axes", "v-up"]) == 0
    assert "warning: det R = -1.000 < 0" in capsys.readouterr().out


@pytest.mark.parametrize("axes", [a.value for a in ImageAxes])
def test_null_vector_equals_full_svd_on_oulu(oulu, axes):
    Xh = to_h(oulu.points_world_mm)
    uv = _pixels(oulu, axes)
    m, singular = null_vector(Xh, uv)
    _, svd_singular, Vt = np.linalg.svd(design_matrix(Xh, uv))
    v = Vt[-1] * np.sign(Vt[-1][np.argmax(np.abs(Vt[-1]))])
    assert np.max(np.abs(m - v)) < 1e-8
    assert np.allclose(singular, svd_singular, rtol=0, atol=1e-8 * svd_singular[0])
