"""The points that pull the fit: a planted swap is named first; first-order influence
against exact re-solves."""

from __future__ import annotations

import numpy as np
import pytest

from calib.errors import CalibError
from calib.influence import diagnose, influence
from calib.methods import solve
from calib.observations import observe
from scenes import load_scene

METHODS = ("homogeneous", "m34", "radial", "refine")


@pytest.mark.oulu
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("seed", range(4))
def test_a_swapped_pair_is_named_first(oulu, method, seed):
    """Two points' pixels swapped in 491 (a hand-clicking slip): they lead the residuals,
    for every method."""
    pair = tuple(int(i) for i in np.random.default_rng(seed).choice(491, 2, replace=False))
    uv = oulu.pixels_px.copy()
    uv[list(pair)] = uv[list(pair[::-1])]
    try:
        d = solve(method, oulu.points_world_mm, uv)
    except CalibError:  # the two-stage radial method may refuse such data (its lambda > 0 test):
                        # said, not wrong
        assert method == "radial"
        return
    by_residual, by_influence = diagnose(d, oulu.points_world_mm, k=3)
    assert {p.index for p in by_residual[:2]} == set(pair)
    assert set(pair) & {p.index for p in by_influence[:2]}


@pytest.mark.oulu
@pytest.mark.parametrize("method", ["homogeneous", "refine"])
@pytest.mark.parametrize("pair", [(100, 300), (245, 246), (12, 480)])
def test_a_swapped_pair_moves_the_fit_most(oulu, method, pair):
    uv = oulu.pixels_px.copy()
    uv[list(pair)] = uv[list(pair[::-1])]
    try:
        d = solve(method, oulu.points_world_mm, uv)
    except CalibError as exc:  # (12, 480) bends the linear start into a mirror:
                               # refine refuses, says so
        assert (method == "refine" and pair == (12, 480)
                and "outliers bent the homogeneous start" in str(exc))
        return
    _, by_influence = diagnose(d, oulu.points_world_mm, k=2)
    assert {p.index for p in by_influence} == set(pair)


def test_first_order_influence_matches_leaving_each_point_out():
    """Small noise, no outlier: the first-order shift is the exact leave-one-out
    shift to within 10 %."""
    rig = load_scene("corner")
    camera = rig.default_camera()
    obs = observe(camera, rig.points_world_mm, sigma_px=0.5, seed=3)
    X, uv = obs.used()
    d = solve("refine", X, uv, distortion_terms=0)
    shift = influence(d, X)
    rng = np.random.default_rng(0)
    for i in rng.choice(len(X), 8, replace=False):
        keep = np.arange(len(X)) != i
        cam = solve("refine", X[keep], uv[keep], distortion_terms=0).estimate.camera
        exact = np.sqrt(np.mean(np.sum((cam.project(X)[0] - d.estimate.reprojected_px) ** 2,
                                       axis=1)))
        assert shift[i] == pytest.approx(exact, rel=0.1)


def test_a_mirrored_camera_has_no_influence_figures():
    rig = load_scene("two-faces")
    obs = observe(rig.default_camera(), rig.points_world_mm, sigma_px=0.2, seed=1)
    X, uv = obs.used()
    uv[:, 1] = 576 - uv[:, 1]  # v up: no rotation explains it
    d = solve("m34", X, uv)
    assert np.isnan(influence(d, X)).all()
    by_residual, by_influence = diagnose(d, X)
    assert len(by_residual) == 5 and by_influence == ()
