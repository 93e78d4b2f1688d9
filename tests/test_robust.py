"""Robust refinement and the culprit named: a swapped pair in Oulu's 491 points.

Truths: the pair we plant (its indices, hence its file lines), and the
untouched data's own refine (which a robust fit of the planted data must
approach far better than least squares does).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from app.cli.main import main
from calib.errors import CalibError
from calib.methods import solve
from calib.methods.refine import LOSSES, loss_weights
from calib.pointsfile import format_points, read_points

PAIR = (100, 300)


@pytest.fixture(scope="module")
def swapped(oulu, tmp_path_factory):
    """Oulu with the pixels of two points swapped, written as a points file (lines = index + 1)."""
    uv = oulu.pixels_px.copy()
    uv[list(PAIR)] = uv[list(PAIR[::-1])]
    path = tmp_path_factory.mktemp("robust") / "swapped.txt"
    path.write_text(format_points(oulu.points_world_mm, uv))
    return path, uv


def _lines(path) -> set[str]:
    pf = read_points(path)
    return {pf.labels[i] for i in PAIR}


@pytest.mark.oulu
@pytest.mark.parametrize("method", ["homogeneous", "m34", "refine"])
def test_the_swapped_pair_is_named_first_in_the_report(swapped, capsys, method):
    path, _ = swapped
    assert main(["solve", str(path), "--method", method]) == 0
    out = capsys.readouterr().out
    report = out.split("Points to check", 1)[1]
    residual_block = report.split("largest residuals:", 1)[1].split("largest influence", 1)[0]
    named = re.findall(r"^    (.+ line \d+):", residual_block, flags=re.M)
    assert named[0] in _lines(path) and set(named[:2]) == _lines(path)
    influence_block = report.split("largest influence", 1)[1]
    first_by_influence = re.findall(r"^    (.+ line \d+):", influence_block, flags=re.M)[0]
    assert first_by_influence in _lines(path)


@pytest.mark.oulu
def test_the_json_names_them_too(swapped, capsys):
    path, _ = swapped
    assert main(["solve", str(path), "--method", "refine", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {p["index"] for p in out["largest_residuals"][:2]} == set(PAIR)
    assert {p["label"] for p in out["largest_residuals"][:2]} == _lines(path)
    assert out["largest_influence"][0]["index"] in PAIR


@pytest.mark.oulu
@pytest.mark.parametrize("loss", ["huber", "soft_l1", "cauchy"])
def test_a_robust_loss_lists_the_pair_and_resists_it(oulu, swapped, loss):
    """The pair comes first among the down-weighted; the fit stays near the clean data's, least
    squares does not."""
    _, uv = swapped
    X = oulu.points_world_mm
    clean = solve("refine", X, oulu.pixels_px).estimate
    plain = solve("refine", X, uv).estimate
    d = solve("refine", X, uv, loss=loss, loss_scale_px=0.2)
    indices = d.value("down_weighted_indices")
    assert set(indices[:2]) == set(PAIR)
    weights = d.value("down_weighted_weights")
    # lowest weight first; the pair's near zero
    assert np.all(np.diff(weights) >= 0) and weights[0] < 0.1
    assert d.value("down_weighted_labels")[0] == f"point {indices[0] + 1}"

    def moved(est) -> float:  # how far the rig's reprojection is from the clean fit's (px, RMS)
        keep = np.setdiff1d(np.arange(len(X)), PAIR)
        return float(np.sqrt(np.mean(np.sum(
            (est.reprojected_px[keep] - clean.reprojected_px[keep]) ** 2, axis=1))))

    assert moved(d.estimate) < 0.2 * moved(plain)
    assert d.estimate.camera.alpha == pytest.approx(clean.camera.alpha, rel=1e-3)


def test_loss_weights_are_scipys():
    """rho'(z) of each loss, against scipy's own (its loss functions return rho, rho', rho'')."""
    from scipy.optimize._lsq.least_squares import IMPLEMENTED_LOSSES

    r = np.linspace(-5, 5, 41)
    for loss in LOSSES:
        z = (r / 0.7) ** 2
        if loss == "linear":
            expected = np.ones_like(z)
        else:
            rho = np.empty((3, len(z)))
            IMPLEMENTED_LOSSES[loss](z, rho, cost_only=False)
            expected = rho[1]
        np.testing.assert_allclose(loss_weights(r, loss, 0.7), expected, rtol=1e-12)


def test_least_squares_lists_no_down_weighted_step():
    from scenes import load_scene
    from strategies import scene_camera

    X = np.array(load_scene("two-faces").points_world_mm)
    d = solve("refine", X, scene_camera("two-faces").project(X)[0])
    with pytest.raises(KeyError):
        d.value("down_weighted_indices")
    assert d.options["loss"] == "linear"


@pytest.mark.parametrize("options, flag", [({"loss": "l1"}, "loss"),
                                           ({"loss": "huber", "loss_scale_px": 0.0},
                                            "loss_scale_px")])
def test_bad_loss_options(options, flag):
    from scenes import load_scene
    from strategies import scene_camera

    X = np.array(load_scene("two-faces").points_world_mm)
    with pytest.raises(CalibError) as exc:
        solve("refine", X, scene_camera("two-faces").project(X)[0], **options)
    assert exc.value.parameter == flag


def test_cli_loss_scale_names_its_flag(tmp_path, capsys):
    from scenes import load_scene
    from strategies import scene_camera

    X = np.array(load_scene("two-faces").points_world_mm)
    path = tmp_path / "p.txt"
    path.write_text(format_points(X, scene_camera("two-faces").project(X)[0]))
    assert main(["solve", str(path), "--method", "refine", "--loss", "huber", "--loss-scale",
                 "-1"]) == 2
    # argparse bounds it, naming the flag
    assert capsys.readouterr().err.startswith("error: argument --loss-scale: ")
