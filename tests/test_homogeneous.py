"""The homogeneous method (eqs. 1-9) against synthetic ground truth and a full SVD."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from calib import normalization as hartley
from calib.camera import Camera
from calib.errors import DegenerateRigError, TooFewPointsError
from calib.methods import homogeneous, solve
from calib.methods.homogeneous import design_matrix, null_vector
from calib.rotation import pose_from_orbit
from calib.validate import homogeneous as to_h
from scenes import load_scene
from strategies import scenarios, scene_camera

# Noise-free recovery, relative (issue 2): every parameter, every realistic camera.
EXACT_REL = 1e-8
# The same for the plain SVD of P on raw coordinates (the slide's eq. 2, normalize=False): P's
# columns range from 1 to u P, and the SVD's rounding (eps sigma_1) reaches m through the gap
# sigma_11 ~ 1e-6 sigma_1. Measured over 1500 scenarios: median 2.5e-10, worst 1.3e-8; in
# Hartley's frame (normalize=True) worst 4e-13, within EXACT_REL.
RAW_SVD_REL = 1e-7
PROPERTY = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def rel_err(estimate: float, truth: float) -> float:
    return abs(estimate - truth) / abs(truth)


def unit_up_to_sign(m: np.ndarray) -> np.ndarray:
    m = np.asarray(m, float).ravel() / np.linalg.norm(m)
    return m if m[np.argmax(np.abs(m))] > 0 else -m


def assert_recovers(estimate: Camera, truth: Camera, M: np.ndarray, *,
                    tol: float = EXACT_REL) -> None:
    """alpha, beta, theta, u0, v0 relative; R absolute (unit rows); t relative to |t|;
    M up to scale."""
    for name in ("alpha", "beta", "theta", "u0", "v0"):
        assert rel_err(getattr(estimate, name), getattr(truth, name)) < tol, name
    assert np.max(np.abs(estimate.R_cam_world - truth.R_cam_world)) < tol
    t_true = truth.t_cam_world_mm
    assert np.linalg.norm(estimate.t_cam_world_mm - t_true) / np.linalg.norm(t_true) < tol
    assert np.max(np.abs(unit_up_to_sign(M) - unit_up_to_sign(truth.M))) < tol


@PROPERTY
@given(scenarios(skew=True))
def test_noise_free_recovery_with_skew(s):
    d = solve("homogeneous", s.points_world_mm, s.pixels_px)
    assert_recovers(d.estimate.camera, s.camera, d.estimate.M, tol=RAW_SVD_REL)
    assert d.estimate.rms_px < 1e-6
    assert d.warnings == ()
    normalized = solve("homogeneous", s.points_world_mm, s.pixels_px, normalize=True)
    assert_recovers(normalized.estimate.camera, s.camera, normalized.estimate.M)


@PROPERTY
@given(scenarios(skew=True))
def test_M_is_unit_and_rho_scales_it_to_K_R_t(s):
    d = solve("homogeneous", s.points_world_mm, s.pixels_px)
    M = d.estimate.M
    assert np.linalg.norm(M) == pytest.approx(1.0, abs=1e-12)
    rho = d.value("rho")
    cam = d.estimate.camera
    # eq. (3): rho (A b) = K (R t), with the rig in front (epsilon chosen by the points).
    KRt = cam.K @ np.column_stack([cam.R_cam_world, cam.t_cam_world_mm])
    assert np.max(np.abs(rho * M - KRt)) / np.max(np.abs(KRt)) < 1e-12
    assert np.linalg.det(cam.R_cam_world) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("seed", range(8))
def test_minimal_six_points(seed):
    """n = 6 is the fewest the method takes (2n >= 11 + 1); a random cloud of 6 still fixes M.

    Six points are much worse conditioned than a rig (sigma_11 / sigma_1 ~
    1e-7 here, against ~1e-6 for a rig), so the bound is looser than for rigs.
    """
    rng = np.random.default_rng(seed)
    X = rng.uniform(-150.0, 150.0, (6, 3))
    R, t = pose_from_orbit(np.zeros(3), rng.uniform(0, 360), rng.uniform(-60, 60), 900.0,
                           rng.uniform(-180, 180))
    cam = Camera(alpha=950.0, beta=930.0, theta=np.radians(87.0), u0=390.0, v0=280.0, R_cam_world=R,
                 t_cam_world_mm=t)
    d = solve("homogeneous", X, cam.project(X)[0])
    assert_recovers(d.estimate.camera, cam, d.estimate.M, tol=1e-6)


@PROPERTY
@given(scenarios(skew=True), st.floats(0.0, 2.0), st.integers(0, 2**32 - 1))
def test_null_vector_equals_full_svd(s, sigma_px, seed):
    """null_vector is the SVD's last right singular vector (sign fixed), on raw coordinates."""
    noisy = s.pixels_px + sigma_px * np.random.default_rng(seed).standard_normal(s.pixels_px.shape)
    Xh = to_h(s.points_world_mm)
    m, singular = null_vector(Xh, noisy)
    P = design_matrix(Xh, noisy)
    _, svd_singular, Vt = np.linalg.svd(P)
    assert np.max(np.abs(m - unit_up_to_sign(Vt[-1]))) < 1e-8
    assert np.linalg.norm(m) == pytest.approx(1.0, abs=1e-14)
    assert np.allclose(singular, svd_singular, rtol=0, atol=1e-12 * svd_singular[0])
    assert singular[-1] == pytest.approx(np.linalg.norm(P @ m), rel=1e-9,
                                         abs=1e-14 * svd_singular[0])


def test_null_vector_sign_is_fixed():
    rng = np.random.default_rng(0)
    X = to_h(rng.uniform(-100, 100, (30, 3)))
    uv = rng.uniform(0, 700, (30, 2))
    m, _ = null_vector(X, uv)
    assert m[np.argmax(np.abs(m))] > 0


def test_design_matrix_is_eq_2_element_by_element():
    """Each point's u-row is (P^T, 0^T, -u P^T) and its v-row (0^T, P^T, -v P^T)
    (the full listing)."""
    P_i = np.array([10.0, -20.0, 30.0, 1.0])
    u, v = 400.0, 250.0
    P = design_matrix(P_i[None], np.array([[u, v]]))
    Px, Py, Pz, _ = P_i
    assert P[0].tolist() == [Px, Py, Pz, 1, 0, 0, 0, 0, -u * Px, -u * Py, -u * Pz, -u]
    assert P[1].tolist() == [0, 0, 0, 0, Px, Py, Pz, 1, -v * Px, -v * Py, -v * Pz, -v]


@PROPERTY
@given(scenarios(skew=True))
def test_true_m_is_in_the_null_space(s):
    """P m = 0 for the true camera's m (eq. 2): the equations are the projection (eq. 1)."""
    P = design_matrix(to_h(s.points_world_mm), s.pixels_px)
    m = unit_up_to_sign(s.camera.M)
    assert np.linalg.norm(P @ m) < 1e-9 * np.linalg.norm(P)


@settings(max_examples=30, deadline=None)
@given(scenarios(skew=True), st.integers(0, 2**32 - 1))
def test_order_of_points_does_not_matter(s, seed):
    rng = np.random.default_rng(seed)
    noisy = s.pixels_px + 0.5 * rng.standard_normal(s.pixels_px.shape)
    order = rng.permutation(len(noisy))
    a = solve("homogeneous", s.points_world_mm, noisy).estimate
    b = solve("homogeneous", s.points_world_mm[order], noisy[order]).estimate
    assert np.max(np.abs(a.M - b.M)) < 1e-9
    assert np.allclose(a.residuals_px[order], b.residuals_px, atol=1e-6)


def test_derivation_steps_follow_the_lecture():
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 200, (40, 3))
    R, t = pose_from_orbit(np.full(3, 100.0), 30, 20, 800, 0)
    cam = Camera(alpha=900.0, beta=880.0, u0=380.0, v0=290.0, R_cam_world=R, t_cam_world_mm=t)
    d = homogeneous.solve(X, cam.project(X)[0], image_size_px=(640, 480))
    assert [s.eq for s in d.steps] == ["1", "2", "2", "3", "5", "6", "7", "8", "9", "", "", "1"]
    assert d.method == "homogeneous"
    assert "typo" in d.steps[1].note  # the slide's last row of eq. (2)
    assert d.value("epsilon") in (1, -1)
    assert d.estimate.camera.width_px == 640 and d.estimate.camera.height_px == 480
    assert d.step("8").values["theta_deg"] == pytest.approx(90.0, abs=1e-8)
    # The reported residual is |P m| (the smallest singular value) and tiny for exact data.
    assert d.value("residual_norm_Pm") < 1e-9


def test_bench_methods_section_and_cli(capsys):
    """``calib-lab bench --quick --json --only methods``: the rows' shape and the accuracy figure
    (no timing asserted)."""
    import json

    from app.bench import SECTIONS
    from app.cli.main import main

    assert "methods" in SECTIONS
    assert main(["bench", "--quick", "--json", "--only", "methods"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["results"]
    assert {(r["case"], r["n"]) for r in rows} == {(c, n) for c in ("homogeneous", "m34")
                                                   for n in (491, 10_000)}
    for r in rows:
        assert r["section"] == "methods"
        assert r["ratio"] == pytest.approx(r["textbook_s"] / r["ours_s"])
        assert r["solve_s"] > 0 and r["path"] == "gram"  # a rig with depth: the fast path holds
        # The study's fast m is the textbook's (full SVD, or lstsq on the raw columns
        # for m34) to rounding.
        assert r["max_abs_diff_m"] < 1e-8
    assert main(["bench", "--only", "methods,nope"]) == 2
    assert capsys.readouterr().err.startswith("error: unknown bench section 'nope'; "
                                              "choose from methods")


@pytest.mark.parametrize("method", ["homogeneous", "m34"])
@pytest.mark.parametrize("sigma_px, collapsed", [(0.5, 3), (0.0, 4)])
def test_planar_rig_carries_the_singular_values_of_P(method, sigma_px, collapsed):
    """Theory: a plane n.X = d gives (n, -d) in each of the m1, m2, m3 blocks, exact null vectors of
    P whatever the noise; with exact data the camera's own m is a fourth. The error
    says so by itself."""
    X = np.array(load_scene("plane").points_world_mm)
    uv = (scene_camera("plane").project(X)[0]
          + sigma_px * np.random.default_rng(0).standard_normal((len(X), 2)))
    with pytest.raises(DegenerateRigError, match="the rig is planar") as info:
        solve(method, X, uv)
    evidence = info.value.evidence
    assert evidence["kind"] == "planar"
    assert evidence["rig_singular_values_relative"][2] < 1e-12
    relative = evidence["singular_values_relative"]
    assert relative[0] == 1.0
    assert np.sum(relative < 1e-8) == collapsed and relative[-collapsed - 1] > 1e-4
    # The derivation up to eq. (2): the build step, and the solve step showing
    # those singular values.
    steps = info.value.steps
    assert [s.eq for s in steps] == ["1", "2", "2"]
    assert steps[1].values["shape"] == [2 * len(X), 12]
    np.testing.assert_array_equal(steps[2].values["singular_values_relative"], relative)
    norm = hartley.normalize(X, uv)
    singular = np.linalg.svd(design_matrix(norm.points_h, norm.pixels), compute_uv=False)
    np.testing.assert_allclose(steps[2].values["singular_values"], singular, rtol=1e-12)
    assert "\n" not in str(info.value)


def test_second_null_vector_carries_its_evidence():
    """All points but one on a face: one exact null vector beside the camera's (exact data)."""
    rig = load_scene("two-faces")
    on_face = rig.points_world_mm[:, 2] == 0
    X = rig.points_world_mm[np.r_[np.flatnonzero(on_face), np.flatnonzero(~on_face)[:1]]]
    with pytest.raises(DegenerateRigError, match="m is not unique") as info:
        solve("homogeneous", X, scene_camera("two-faces").project(X)[0])
    assert info.value.evidence["kind"] == "not-unique"
    assert np.sum(info.value.evidence["singular_values_relative"] < 1e-8) == 2
    assert [s.eq for s in info.value.steps] == ["1", "2", "2"]


@pytest.mark.parametrize("method, needed",
                         [("homogeneous", 6), ("m34", 6), ("radial", 8), ("refine", 6)])
def test_too_few_points_says_how_many(method, needed):
    X = np.random.default_rng(0).uniform(0, 100, (needed - 1, 3))
    with pytest.raises(TooFewPointsError) as info:
        solve(method, X, X[:, :2])
    assert info.value.evidence == {"needed": needed, "got": needed - 1}


@pytest.mark.parametrize("normalize", [False, True])
def test_one_svd_of_the_system_solved(normalize, monkeypatch):
    """The solve takes one full SVD (of P, or of P in Hartley's frame); its check
    reads the same one."""
    rng = np.random.default_rng(5)
    X = rng.uniform(0, 200, (40, 3))
    R, t = pose_from_orbit(np.full(3, 100.0), 30, 20, 800, 0)
    cam = Camera(alpha=900.0, beta=880.0, u0=380.0, v0=290.0, R_cam_world=R, t_cam_world_mm=t)
    calls = []
    svd = np.linalg.svd

    def counting_svd(a, *args, **kwargs):
        if kwargs.get("compute_uv", True):
            calls.append(np.shape(a))
        return svd(a, *args, **kwargs)

    monkeypatch.setattr(np.linalg, "svd", counting_svd)
    homogeneous.solve(X, cam.project(X)[0], normalize=normalize)
    assert calls == [(80, 12)]
