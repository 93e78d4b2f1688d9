"""The Monte Carlo experiment: its batches against the single solves, its spread against the bound,
its outputs."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from app.cli.main import main
from calib.decompose import (decompose_homogeneous, decompose_m34, depth_signs,
                             homogeneous_parameters, m34_parameters)
from calib.errors import CalibError
from calib.methods import solve
from calib.parameters import PARAMETERS
from calib.study import format_table, run_experiment, to_csv
from calib.study.batched import homogeneous_batch, m34_batch
from calib.study.plot import experiment_figure_png, experiment_image
from calib.validate import homogeneous as homogeneous_points
from scenes import load_scene

# The Monte Carlo check: N trials estimate a standard deviation to a relative
# standard error of 1 / sqrt(2 (N - 1)) = 0.032 for N = 500, so the 15% band
# is 4.7 standard errors wide on each side (fixed seed: not flaky).
MC_TRIALS = 500
MC_NOISE_PX = 0.5
MC_BAND = 0.15


def _noisy(camera, X, sigma_px, trials, seed=0):
    return camera.project(X)[0] + sigma_px * np.random.default_rng(seed).standard_normal(
        (trials, len(X), 2))


def scene_camera(rig, *, kappa=()):
    return rig.default_camera(kappa=tuple(kappa))


def test_stacked_decompositions_equal_single():
    rng = np.random.default_rng(0)
    Ms = rng.standard_normal((20, 3, 4))
    Ms[:, 2, 3] = np.abs(Ms[:, 2, 3]) + 0.5
    Xh = homogeneous_points(rng.standard_normal((15, 3)))
    eps = depth_signs(Ms, Xh)
    ph, pm = homogeneous_parameters(Ms, eps), m34_parameters(
        Ms, depth_signs(Ms / Ms[:, 2:3, 3:4], Xh))
    for k, M in enumerate(Ms):
        dh, dm = decompose_homogeneous(M, Xh), decompose_m34(M, Xh)
        assert eps[k] == dh.epsilon
        np.testing.assert_allclose([ph[n][k] for n in ("alpha", "beta", "theta", "u0", "v0")],
                                   [dh.alpha, dh.beta, dh.theta, dh.u0, dh.v0], rtol=1e-12)
        np.testing.assert_allclose(ph["R"][k], dh.R_cam_world, atol=1e-12)
        np.testing.assert_allclose(ph["t"][k], dh.t_cam_world_mm, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose([pm[n][k] for n in ("alpha", "beta", "u0", "v0")],
                                   [dm.alpha, dm.beta, dm.u0, dm.v0], rtol=1e-12)
        np.testing.assert_allclose(pm["R"][k], dm.R_cam_world, atol=1e-12)
        np.testing.assert_allclose(pm["t"][k], dm.t_cam_world_mm, rtol=1e-12, atol=1e-12)


def test_linear_batches_equal_single_solves():
    rig = load_scene("corner")
    camera = scene_camera(rig)
    X = rig.points_world_mm
    uv = _noisy(camera, X, 0.7, 6)
    Xh = homogeneous_points(X)
    ph, pm = homogeneous_batch(Xh, uv), m34_batch(Xh, uv)
    for k in range(len(uv)):
        ch, cm = (solve("homogeneous", X, uv[k]).estimate.camera,
                  solve("m34", X, uv[k]).estimate.camera)
        # The single solve is the slide's plain SVD of the raw P (good to ~1e-10 here, condition 1e5
        # times rounding); the batch's refined Gram path is tested against it in test_study_fast.py.
        np.testing.assert_allclose([ph[n][k] for n in ("alpha", "beta", "theta", "u0", "v0")],
                                   [ch.alpha, ch.beta, ch.theta, ch.u0, ch.v0], rtol=1e-9)
        # t relative to its own size: a t_x of 0.8 mm in a t of 600 mm carries that 1e-10 of |t|.
        np.testing.assert_allclose(ph["t"][k], ch.t_cam_world_mm,
                                   atol=1e-9 * np.linalg.norm(ch.t_cam_world_mm))
        # m34's single solve is good to cond eps ~ 1e-10; the batch scales the columns.
        np.testing.assert_allclose([pm[n][k] for n in ("alpha", "beta", "u0", "v0")],
                                   [cm.alpha, cm.beta, cm.u0, cm.v0], rtol=1e-8)
        np.testing.assert_allclose(pm["R"][k], cm.R_cam_world, atol=1e-8)


def test_monte_carlo_spread_matches_the_bound(capsys):
    """At 0.5 px, the refined parameters' spread over 500 trials is within 15% of the predicted
    sigma."""
    rig = load_scene("two-faces")
    camera = scene_camera(rig).replace(theta=np.radians(89.7))
    res = run_experiment(camera, rig.points_world_mm, noise_px=(MC_NOISE_PX,), trials=MC_TRIALS,
                         seed=7, methods=("homogeneous", "m34", "refine"), scene=rig.name)
    assert not res.failures.any()
    i = res.methods.index("refine")
    ratio = res.spread[i, 0] / res.bound[0]
    lines = [f"{'parameter':>10} {'bound':>10} " + " ".join(f"{m:>12}" for m in res.methods)]
    for j, name in enumerate(res.parameters):
        lines.append(f"{name:>10} {res.bound[0, j]:>10.4g} "
                     + " ".join(f"{res.spread[m, 0, j]:>12.4g}" for m in range(len(res.methods))))
    print("\nspread (std) at 0.5 px, 500 trials, beside refine's predicted std:\n"
          + "\n".join(lines))
    assert res.std_error * 4 < MC_BAND
    np.testing.assert_array_less(np.abs(ratio - 1.0), MC_BAND,
                                 err_msg=str(dict(zip(res.parameters, ratio))))
    # The bias of refine is small against its spread (the mean of 500 trials: 1/sqrt(500) = 0.045
    # sigma).
    assert np.all(np.abs(res.bias[i, 0]) < 0.25 * res.bound[0])


def test_linear_methods_are_biased_by_distortion():
    """With kappa, the linear methods' error stays put as the noise shrinks; refine's follows the
    bound."""
    rig = load_scene("corner")
    res = run_experiment(scene_camera(rig, kappa=(-0.2,)), rig.points_world_mm, noise_px=(0.1, 1.0),
                         trials=20, methods=("homogeneous", "refine"), seed=2)
    j = res.parameters.index("alpha")
    h, r = res.methods.index("homogeneous"), res.methods.index("refine")
    assert res.rmse[h, 0, j] > 10 * res.bound[0, j]
    assert res.rmse[r, 0, j] < 2 * res.bound[0, j]
    # not a parameter of the linear model
    assert np.isnan(res.spread[h, 0, res.parameters.index("kappa1")])


def test_reproducible_and_outputs(tmp_path):
    rig = load_scene("corner")
    kwargs = dict(noise_px=(0.3, 1.0), trials=8, methods=("m34", "refine"), seed=11)
    a = run_experiment(scene_camera(rig), rig.points_world_mm, **kwargs)
    b = run_experiment(scene_camera(rig), rig.points_world_mm, **kwargs)
    np.testing.assert_array_equal(a.estimates, b.estimates)
    rows = list(csv.DictReader(io.StringIO(to_csv(a))))
    assert len(rows) == 2 * 2 * len(a.parameters)
    theta = next(r for r in rows if r["parameter"] == "theta" and r["method"] == "m34")
    assert theta["unit"] == PARAMETERS["theta"].unit == "deg"
    # no skew in eq. (13)
    assert float(theta["truth"]) == pytest.approx(90.0) and float(theta["std"]) == 0.0
    png = experiment_figure_png(a)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    image = experiment_image(a)
    assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8 and image.std() > 0
    assert "alpha (px)" in format_table(a)


@pytest.mark.parametrize("kwargs, needle", [
    (dict(noise_px=(0.0,)), "positive"), (dict(trials=1), "between 2"),
    (dict(methods=("nope",)), "unknown method"),
    (dict(fix=("gamma",)), "cannot fix"), (dict(distortion_terms=5), "q <= 3"),
    (dict(radial_center="middle"), "radial_center must be one of image, principal-point"),
])
def test_bad_arguments(kwargs, needle):
    rig = load_scene("corner")
    with pytest.raises(CalibError, match=needle) as info:
        run_experiment(scene_camera(rig), rig.points_world_mm, **kwargs)
    assert info.value.parameter == {"noise_px": "noise_px", "trials": "trials",
                                    "methods": "methods",
                                    "fix": "fix", "distortion_terms": "distortion_terms",
                                    "radial_center": "radial_center"}[next(iter(kwargs))]


def test_planar_rig_is_refused():
    rig = load_scene("plane")
    with pytest.raises(CalibError, match="planar"):
        run_experiment(scene_camera(rig), rig.points_world_mm, trials=3)


def test_cli(tmp_path, capsys):
    png, table = tmp_path / "mc.png", tmp_path / "mc.csv"
    code = main(["experiment", "--trials", "6", "--noise", "0.5,1", "--scene", "corner", "--method",
                 "homogeneous,refine", "--kappa", "-0.1", "--out", str(png), "--out", str(table),
                 "--seed", "4"])
    assert code == 0
    out = capsys.readouterr().out
    assert "kappa1" in out and f"wrote {png}" in out
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert table.read_text().startswith("method,noise_px,parameter")


@pytest.mark.parametrize("argv, needle", [
    (["--noise", "-1"], "noise levels must be positive"), (["--out", "x.txt"], "must end in .png"),
    (["--scene", "plane", "--trials", "3"], "planar"), (["--method", "nope"], "unknown method"),
    (["--kappa", "0.1,0.1,0.1,0.1"], "--kappa gives 4 terms"),
    (["--distortion-terms", "4"], "--distortion-terms: "),
    (["--radial-center", "middle"], "--radial-center"),
])
def test_cli_errors_are_one_line(argv, needle, capsys):
    assert main(["experiment", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and needle in err and err.count("\n") == 1


def test_radial_is_in_the_study_with_its_center_recorded():
    """Radial is a default method; its estimates are radial.solve's on the same images, about the
    center asked."""
    from calib.methods import radial
    from calib.observations import observe
    from calib.study import default_methods

    assert default_methods() == ("homogeneous", "m34", "radial", "refine")
    rig = load_scene("corner")
    camera = scene_camera(rig, kappa=(-0.1,))
    obs = observe(camera, rig.points_world_mm, sigma_px=0.0)
    X, ideal = obs.points_world_mm[obs.visible], obs.ideal_px[obs.visible]
    # the study's draws, seed 5
    uv = ideal + 0.4 * np.random.default_rng(5).standard_normal((3, len(X), 2))
    for center, expected in [("image", (camera.width_px / 2, camera.height_px / 2)),
                             ("principal-point", (camera.u0, camera.v0)),
                             ((380.0, 290.0), (380.0, 290.0))]:
        res = run_experiment(camera, rig.points_world_mm, noise_px=(0.4,), trials=3,
                             methods=("radial",), seed=5, radial_center=center)
        assert res.radial_options["center_px"] == pytest.approx(expected)
        assert res.radial_options["center"] == (center if isinstance(center, str) else "given")
        assert f"({expected[0]:.1f}, {expected[1]:.1f}) px" in res.caption()
        for k in range(3):
            cam = radial.solve(X, uv[k], image_size_px=(camera.width_px, camera.height_px),
                               distortion_terms=1, center=expected).estimate.camera
            single = [cam.alpha, cam.beta, cam.theta, *cam.t_cam_world_mm, cam.kappa[0]]
            got = [res.estimates[0, 0, k, res.parameters.index(n)]
                   for n in ("alpha", "beta", "theta", "tx", "ty", "tz", "kappa1")]
            np.testing.assert_allclose(got, single, rtol=1e-6, atol=1e-9)
    linear = run_experiment(camera, rig.points_world_mm, noise_px=(0.4,), trials=2,
                            methods=("m34",))
    assert linear.radial_options == {} and "radial" not in linear.caption()


def test_rotation_vectors_take_the_branch_of_the_truth():
    """Near a half turn the principal rotation vector flips; the study's estimates stay beside the
    truth."""
    from scipy.spatial.transform import Rotation

    from calib.study.runner import _rotvec_near

    axis = np.array([0.6, -0.48, 0.64])
    truth = (np.pi - 1e-3) * axis
    rng = np.random.default_rng(0)
    R = (Rotation.from_rotvec(0.01 * rng.standard_normal((50, 3))).as_matrix()
         @ Rotation.from_rotvec(truth).as_matrix())
    principal = Rotation.from_matrix(R).as_rotvec()
    assert np.max(np.linalg.norm(principal - truth, axis=1)) > 6.0  # some flipped to the other side
    near = _rotvec_near(R, truth)
    assert np.max(np.linalg.norm(near - truth, axis=1)) < 0.1
    np.testing.assert_allclose(Rotation.from_rotvec(near).as_matrix(), R, atol=1e-12)


def test_the_bound_of_the_rotation_is_refines_sigma():
    """rx, ry, rz are refine's own parameters: the bound is its predicted sigma, no conversion."""
    from calib.methods import refine

    rig = load_scene("corner")
    camera = scene_camera(rig)
    res = run_experiment(camera, rig.points_world_mm, noise_px=(0.5,), trials=2,
                         methods=("refine",))
    d = refine.solve(rig.points_world_mm, camera.project(rig.points_world_mm)[0]
                     + 0.5 * np.random.default_rng(1).standard_normal(
                         (len(rig.points_world_mm), 2)),
                     distortion_terms=0)
    for name in ("rx", "ry", "rz"):
        j = res.parameters.index(name)
        assert res.bound[0, j] == pytest.approx(d.estimate.sigma[name], rel=0.2)


def test_the_panels_figure_in_presentation_mode_has_its_own_larger_ticks():
    """The lab's panel figure: its tick labels at tick_size_pt, larger in presentation mode."""
    from calib.study.plot import experiment_figure, tick_size_pt

    rig = load_scene("corner")
    result = run_experiment(scene_camera(rig), rig.points_world_mm, noise_px=(0.5, 1.0), trials=4,
                            seed=1, methods=("homogeneous",))
    sizes = {}
    for present in (False, True):
        fig = experiment_figure(result, ("alpha", "beta"), for_panel=True, present=present)
        sizes[present] = {t.get_fontsize() for ax in fig.axes if ax.get_visible()
                          for t in ax.get_xticklabels() + ax.get_yticklabels()}
        assert sizes[present] == {tick_size_pt(present=present)}
    assert min(sizes[True]) >= 1.5 * max(sizes[False])
