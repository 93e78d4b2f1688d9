"""The refine method against synthetic truth, central differences and its own options."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from app.cli.main import main
from calib import parameters
from calib.camera import Camera
from calib.errors import CalibError
from calib.methods import METHODS, refine, solve
from calib.pointsfile import format_points
from calib.rotation import pose_from_orbit
from scenes import load_scene
from strategies import scenarios

REL = 1e-6  # the acceptance bound for noise-free data


def _camera(*, kappa=(-0.25, 0.08), theta_deg=89.5, roll_deg=20.0, scene="two-faces") -> Camera:
    v = load_scene(scene).view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], v["distance_mm"],
                           roll_deg, v["up"], v["forward"])
    return Camera(alpha=970.0, beta=963.0, u0=380.0, v0=270.0, theta=np.radians(theta_deg),
                  R_cam_world=R, t_cam_world_mm=t, kappa=kappa)


def _assert_recovers(est: Camera, truth: Camera, rel: float = REL):
    for name in ("alpha", "beta", "theta", "u0", "v0"):
        assert getattr(est, name) == pytest.approx(getattr(truth, name), rel=rel), name
    np.testing.assert_allclose(est.R_cam_world, truth.R_cam_world, atol=rel)
    np.testing.assert_allclose(est.t_cam_world_mm, truth.t_cam_world_mm,
                               atol=rel * np.linalg.norm(truth.t_cam_world_mm))
    np.testing.assert_allclose(est.kappa, truth.kappa, rtol=rel)


def test_registered():
    assert METHODS["refine"].solve is refine.solve


@pytest.mark.parametrize("kappa", [(), (-0.3,), (-0.25, 0.08), (0.2, -0.1, 0.05)])
@pytest.mark.parametrize("start", ["homogeneous", "m34"])
def test_noise_free_recovers_every_parameter(kappa, start):
    """Pixels made by Camera.project (calib.distortion.distort in pixels): everything back to
    1e-6."""
    truth = _camera(kappa=kappa)
    X = load_scene("two-faces").points_world_mm
    uv = truth.project(X)[0]
    d = solve("refine", X, uv, distortion_terms=len(kappa), start=start)
    _assert_recovers(d.estimate.camera, truth)
    assert d.estimate.rms_px < 1e-6
    assert not d.warnings


def test_start_from_radial_seeds_kappa():
    """start="radial": the radial method's kappa (about the image center) seeds kappa; same
    optimum."""
    truth = _camera(kappa=(-0.25, 0.08))
    X = load_scene("two-faces").points_world_mm
    uv = truth.project(X)[0]
    d = solve("refine", X, uv, start="radial")
    assert d.value("start_kappa1") != 0.0
    _assert_recovers(d.estimate.camera, truth)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenarios(min_points=30, max_points=120), st.floats(-0.3, 0.3, allow_subnormal=False),
       st.floats(-0.1, 0.1, allow_subnormal=False))
def test_noise_free_random_cameras(s, kappa1, kappa2):
    truth = s.camera.replace(kappa=(kappa1, kappa2))
    try:
        uv = truth.project(s.points_world_mm)[0]
    except CalibError:  # this kappa folds the image over inside it: no camera has it
        assume(False)
    d = solve("refine", s.points_world_mm, uv, image_size_px=(truth.width_px, truth.height_px))
    est = d.estimate.camera
    for name in ("alpha", "beta", "theta", "u0", "v0"):
        assert getattr(est, name) == pytest.approx(getattr(truth, name), rel=REL), name
    np.testing.assert_allclose(est.R_cam_world, truth.R_cam_world, atol=REL)
    # kappa is dimensionless, of size ~0.1: compare absolutely at the same 1e-6 relative to its
    # scale.
    np.testing.assert_allclose(est.kappa, truth.kappa, atol=REL * 0.3)
    assert d.estimate.rms_px < 1e-6


def test_jacobian_matches_central_differences():
    """The analytic Jacobian (implicit differentiation) against central differences, every
    column."""
    truth = _camera(kappa=(-0.25, 0.08, 0.03), theta_deg=87.0)
    X = load_scene("two-faces").points_world_mm[::7]
    q = 3
    x = refine.params_from_camera(truth, q)
    _, J = refine.model_and_jacobian(x, X, q)
    for j, name in enumerate(refine.parameter_names(q)):
        h = 1e-6 * max(abs(x[j]), 1.0)
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        fd = (refine.model_and_jacobian(up, X, q, jacobian=False)[0]
              - refine.model_and_jacobian(down, X, q, jacobian=False)[0]) / (2 * h)
        scale = np.abs(fd).max()
        assert scale > 0, name
        np.testing.assert_allclose(J[..., j], fd, atol=1e-6 * scale, err_msg=name)


def test_model_is_camera_project():
    """The normalized-coordinate model reproduces Camera.project (distortion solved in pixels)."""
    truth = _camera(kappa=(-0.25, 0.08), theta_deg=88.0)
    X = load_scene("corner").points_world_mm
    ours, _ = refine.model_and_jacobian(refine.params_from_camera(truth, 2), X, 2, jacobian=False)
    np.testing.assert_allclose(ours, truth.project(X)[0], atol=1e-9)


def test_optimum_is_a_minimum():
    """Nudging any free parameter away from the refined optimum raises the cost (noisy data)."""
    truth = _camera()
    X = load_scene("two-faces").points_world_mm
    rng = np.random.default_rng(3)
    uv = truth.project(X)[0] + 0.3 * rng.standard_normal((len(X), 2))
    d = solve("refine", X, uv)
    x = refine.params_from_camera(d.estimate.camera, 2)
    cost0 = np.sum((refine.model_and_jacobian(x, X, 2, jacobian=False)[0] - uv) ** 2)
    sigma = d.estimate.sigma
    for j, name in enumerate(refine.parameter_names(2)):
        for sign in (1, -1):
            y = x.copy()
            y[j] += sign * 0.5 * sigma[name]
            cost = np.sum((refine.model_and_jacobian(y, X, 2, jacobian=False)[0] - uv) ** 2)
            assert cost > cost0, name


def test_iterations_recorded_and_decreasing():
    truth = _camera()
    X = load_scene("two-faces").points_world_mm
    uv = truth.project(X)[0] + 0.2 * np.random.default_rng(0).standard_normal((len(X), 2))
    d = solve("refine", X, uv)
    costs = np.asarray(d.value("cost_per_iteration"))
    rms = np.asarray(d.value("rms_px_per_iteration"))
    assert len(costs) >= 3 and np.all(np.diff(costs) <= 1e-12 * costs[0])
    # the start's RMS, recomputed by the model
    assert rms[0] == pytest.approx(d.value("start_rms_px"), rel=1e-9)
    assert rms[-1] == pytest.approx(d.estimate.rms_px, rel=1e-9)
    # distortion the linear start cannot model
    assert d.estimate.rms_px < 0.5 * d.value("start_rms_px")


def test_fix_holds_parameters():
    truth = _camera(kappa=(-0.25, 0.08), theta_deg=90.0)
    X = load_scene("two-faces").points_world_mm
    uv = truth.project(X)[0]
    d = solve("refine", X, uv, fix=("theta", "kappa2"), start="m34")
    est = d.estimate.camera
    assert est.theta == np.pi / 2
    assert est.kappa[1] == 0.0
    assert set(d.estimate.sigma_names) == set(refine.parameter_names(2)) - {"theta", "kappa2"}
    assert "theta" not in d.estimate.sigma and "kappa2" not in d.estimate.sigma
    start = solve("homogeneous", X, uv).estimate.camera
    d = solve("refine", X, uv, fix=("rotation", "t", "principal_point"), distortion_terms=2)
    np.testing.assert_allclose(d.estimate.camera.t_cam_world_mm, start.t_cam_world_mm, rtol=0,
                               atol=0)
    assert (d.estimate.camera.u0, d.estimate.camera.v0) == (start.u0, start.v0)
    assert d.estimate.sigma_names == ("alpha", "beta", "theta", "kappa1", "kappa2")


@pytest.mark.parametrize("fix, needle", [(("gamma",), "cannot fix 'gamma'"),
                                         (("kappa3",), "2 kappa terms")])
def test_fix_unknown_name(fix, needle):
    truth = _camera()
    X = load_scene("two-faces").points_world_mm
    with pytest.raises(CalibError, match=needle) as info:
        solve("refine", X, truth.project(X)[0], fix=fix)
    assert info.value.parameter == "fix" and "--" not in str(info.value)


@pytest.mark.parametrize("q", [0, 1, 2, 3])
def test_fix_groups_are_those_of_the_parameters_module(q):
    """A group fixes what the model has of it: "kappa" is kappa1..kappa<q> (none for q = 0)."""
    names = refine.parameter_names(q)
    assert names == parameters.parameter_names(q)
    for group, members in parameters.GROUPS.items():
        fixed = {name for name, free in zip(names, refine.free_mask((group,), q)) if not free}
        assert fixed == set(members) & set(names), group


def test_bad_distortion_terms_and_start():
    truth = _camera()
    X = load_scene("two-faces").points_world_mm
    uv = truth.project(X)[0]
    with pytest.raises(CalibError, match="q <= 3") as info:
        solve("refine", X, uv, distortion_terms=4)
    assert info.value.parameter == "distortion_terms"
    with pytest.raises(CalibError, match="unknown start") as info:
        solve("refine", X, uv, start="refine")
    assert info.value.parameter == "start"
    with pytest.raises(CalibError, match="does not take the parameter fix"):
        solve("homogeneous", X, uv, fix=("theta",))


def test_cli_refine_json(tmp_path, capsys):
    truth = _camera(kappa=(-0.25,), theta_deg=90.0)
    X = load_scene("two-faces").points_world_mm
    uv = truth.project(X)[0] + 0.1 * np.random.default_rng(1).standard_normal((len(X), 2))
    path = tmp_path / "pts.txt"
    path.write_text(format_points(X, uv))
    assert main(["solve", str(path), "--method", "refine", "--fix", "theta,kappa2", "--start",
                 "m34", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "refine" and out["theta_deg"] == 90.0
    assert len(out["kappa"]) == 2 and out["kappa"][1] == 0.0
    assert out["kappa"][0] == pytest.approx(-0.25, abs=5 * out["sigma"]["kappa1"])
    assert set(out["sigma"]) >= {"alpha", "beta", "u0", "v0", "rx", "ry", "rz", "tx", "ty", "tz",
                                 "kappa1"}
    assert out["options"]["fix"] == ["theta", "kappa2"] and out["options"]["start"] == "m34"


def test_cli_bad_fix_is_one_line(tmp_path, capsys):
    truth = _camera()
    X = load_scene("two-faces").points_world_mm
    path = tmp_path / "pts.txt"
    path.write_text(format_points(X, truth.project(X)[0]))
    assert main(["solve", str(path), "--method", "refine", "--fix", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "cannot fix 'nope'" in err and err.count("\n") == 1
    # the homogeneous method takes no --fix
    assert main(["solve", str(path), "--fix", "theta"]) == 2
    assert capsys.readouterr().err.startswith("error: --fix: the homogeneous method does not take "
                                              "the parameter fix")


def _dot_rig() -> tuple[np.ndarray, np.ndarray]:
    """Two perpendicular plates of dots (Oulu's layout in small): centers and plate normals."""
    g = np.arange(15.0, 136.0, 15.0)
    a, b = np.meshgrid(g, g)
    face_z = np.column_stack([a.ravel(), b.ravel(), np.zeros(a.size)])  # plate Z = 0
    face_x = np.column_stack([np.zeros(a.size), b.ravel(), -a.ravel()])  # plate X = 0
    normals = np.vstack([np.tile([0.0, 0.0, -1.0], (a.size, 1)),
                         np.tile([-1.0, 0.0, 0.0], (a.size, 1))])
    return np.vstack([face_z, face_x]), normals


def test_circle_correction_recovers_the_camera_from_exact_centroids():
    """Observations: the exact area centroid of each 5 mm dot's image
    (calib.photo.circles.exact_centroid_px).

    Refine with the correction recovers the camera to 1e-4 relative; without it, the bias shows.
    """
    from calib.photo.circles import exact_centroid_px

    C, normals = _dot_rig()
    # Looking into the corner (x > 0, z < 0) from 400 mm, both plates at about 45 degrees.
    target = np.array([45.0, 75.0, -45.0])
    center = target + 400.0 * np.array([1.0, 0.35, -1.0]) / np.linalg.norm([1.0, 0.35, -1.0])
    forward = (target - center) / np.linalg.norm(target - center)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    R = np.array([right, np.cross(forward, right), forward])
    t = -R @ center
    truth = Camera(alpha=1000.0, beta=1000.0, u0=380.0, v0=290.0, R_cam_world=R, t_cam_world_mm=t,
                   kappa=(-0.2, 0.05))
    assert np.all(truth.to_camera(C)[:, 2] > 0)
    uv = exact_centroid_px(truth, C, normals, 5.0)
    corrected = solve("refine", C, uv, circle_radius_mm=5.0, normals_world=normals,
                      fix=("theta",)).estimate
    plain = solve("refine", C, uv, fix=("theta",)).estimate
    truth90 = truth.replace(theta=np.pi / 2)
    _assert_recovers(corrected.camera, truth90, rel=1e-4)
    assert corrected.rms_px < 1e-4
    # Without the correction: pixels off by the centroid bias, and the camera with them.
    assert plain.rms_px > 100 * corrected.rms_px
    worst = max(abs(getattr(plain.camera, k) / getattr(truth, k) - 1)
                for k in ("alpha", "beta", "u0", "v0"))
    assert worst > 1e-4


def test_circle_correction_checks_its_inputs():
    C, normals = _dot_rig()
    uv = _camera().project(C)[0]
    with pytest.raises(CalibError) as exc:
        solve("refine", C, uv, circle_radius_mm=5.0)
    assert exc.value.parameter == "normals_world"
    with pytest.raises(CalibError) as exc:
        solve("refine", C, uv, circle_radius_mm=5.0, normals_world=normals[:-1])
    assert exc.value.parameter == "normals_world"
    with pytest.raises(CalibError) as exc:
        solve("refine", C, uv, circle_radius_mm=-1.0, normals_world=normals)
    assert exc.value.parameter == "circle_radius_mm"


def test_a_far_noisy_camera_converges_to_minpacks_minimum():
    """A flat valley (cloud rig, camera 1.3 m away, 1.8 px noise, kappa2 barely determined).

    Damping that fell by 10 on every accepted step and rose by 10 on every
    rejected one alternated accept / reject here and stopped at the cap of
    200 evaluations short of the minimum; Nielsen's damping converges. The
    minimum is checked against scipy's MINPACK Levenberg-Marquardt on the same
    model, started at refine's result and run to its tightest tolerances.
    """
    from scipy.optimize import least_squares

    rig = load_scene("cloud")
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], v["azimuth_deg"], v["elevation_deg"], 1300.0, 0.0,
                           v["up"], v["forward"])
    truth = rig.default_camera().replace(R_cam_world=R, t_cam_world_mm=t, kappa=(0.1,))
    X = rig.points_world_mm
    uv, _ = truth.project(X)
    uv = uv + 1.8 * np.random.default_rng(0).standard_normal(uv.shape)
    d = solve("refine", X, uv, distortion_terms=2)
    assert d.value("converged") and d.value("function_evaluations") < refine._MAX_NFEV
    x = refine.params_from_camera(d.estimate.camera, 2)

    def residuals(p):
        return (refine.model_and_jacobian(p, X, 2, jacobian=False)[0] - uv).ravel()

    best = least_squares(residuals, x, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                         x_scale="jac")
    assert 0.5 * np.sum(residuals(x) ** 2) <= best.cost * (1 + 1e-9)
    sigma = d.estimate.sigma
    for j, name in enumerate(refine.parameter_names(2)):
        assert abs(x[j] - best.x[j]) < 1e-3 * sigma[name], name
