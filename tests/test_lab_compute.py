"""compute(state, data): against synthetic truth, the noise model, the lecture's Oulu figures,
and theory."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.lab import compute as compute_module
from app.lab.compute import METHODS, compute, random_camera, true_camera
from app.lab.state import RANGES, LabState
from calib.errors import CalibError, DegenerateRigError, TooFewPointsError
from calib.pointsfile import parse_points, format_points
from scenes import list_scenes, load_scene

EXACT = dict(sigma_px=0.0)


def _row(result, name):
    return next(r for r in result.rows if r.name == name)


@pytest.mark.parametrize("method", ["homogeneous", "m34"])
@pytest.mark.parametrize("scene", ["two-faces", "cloud", "corner"])
def test_noise_free_recovers_the_true_camera(scene, method):
    r = compute(LabState.from_scene(scene, method=method, **EXACT))
    assert r.error is None and r.has_truth
    truth = r.true_camera
    est = r.derivation.estimate.camera
    np.testing.assert_allclose([est.alpha, est.beta, est.u0, est.v0],
                               [truth.alpha, truth.beta, truth.u0, truth.v0], rtol=1e-7)
    np.testing.assert_allclose(est.R_cam_world, truth.R_cam_world, atol=1e-8)
    np.testing.assert_allclose(est.t_cam_world_mm, truth.t_cam_world_mm, atol=1e-5)
    assert r.rms_px < 1e-6
    for row in r.rows:  # the table's truth is the camera's, its errors vanish
        assert row.true is not None and abs(row.abs_error) < 1e-4, row


@settings(max_examples=40, deadline=None)
@given(alpha=st.floats(600, 2000), aspect=st.floats(0.9, 1.1), u0=st.floats(300, 460),
       v0=st.floats(220, 350), az=st.floats(20, 70), el=st.floats(0, 35), roll=st.floats(-30, 30),
       theta=st.floats(80, 100))
def test_homogeneous_recovers_any_camera_without_noise(alpha, aspect, u0, v0, az, el, roll, theta):
    s = LabState.from_scene("two-faces", alpha=alpha, beta=alpha * aspect, u0=u0, v0=v0,
                            theta_deg=theta, azimuth_deg=az, elevation_deg=el, roll_deg=roll,
                            distance_mm=520 * alpha / 970, **EXACT)
    r = compute(s)
    assert r.error is None, r.error
    est = r.derivation.estimate.camera
    assert est.alpha == pytest.approx(alpha, rel=1e-6)
    assert est.beta == pytest.approx(alpha * aspect, rel=1e-6)
    assert est.theta_deg == pytest.approx(theta, abs=1e-6)
    assert est.u0 == pytest.approx(u0, abs=1e-4) and est.v0 == pytest.approx(v0, abs=1e-4)


def test_rms_matches_the_noise_model():
    # Least squares with p = 11 parameters leaves E|r|^2 = 2 sigma^2 (1 - p / 2n) per point.
    sigma = 1.0
    rms = [compute(LabState.from_scene(sigma_px=sigma, seed=seed)).rms_px for seed in range(8)]
    n = len(load_scene("two-faces").points_world_mm)
    expected = sigma * np.sqrt(2.0 * (1 - 11 / (2 * n)))
    assert np.mean(rms) == pytest.approx(expected, rel=0.03)


def test_more_noise_means_larger_errors():
    errs = []
    for sigma in (0.1, 1.0, 4.0):
        e = [abs(_row(compute(LabState.from_scene(sigma_px=sigma, seed=s)), "alpha").abs_error)
             for s in range(6)]
        errs.append(np.mean(e))
    assert errs[0] < errs[1] < errs[2]


def test_planar_rig_is_an_error():
    r = compute(LabState.from_scene("plane"))
    assert r.derivation is None and "planar" in r.error


def test_planar_rig_says_which_singular_values_collapse_and_keeps_the_steps_to_eq_2():
    r = compute(LabState.from_scene("plane"))
    # Theory: a plane n.X = d gives (n, -d) in each of the m1, m2, m3 blocks, exact null vectors
    # whatever the noise; with exact data the camera's own m is a fourth, with noise it
    # stays at the noise level.
    assert any("3 of them collapse" in m for m in r.moments), r.moments
    assert "2" in [s.eq for s in r.failed_steps]
    exact = compute(LabState.from_scene("plane", sigma_px=0.0))
    assert any("4 of them collapse" in m for m in exact.moments), exact.moments


def test_too_few_points_is_an_error():
    r = compute(LabState.from_scene(max_points=5))
    assert r.derivation is None and "at least 6" in r.error
    assert len(r.points_world_mm) == 5


def test_too_few_points_says_how_many_are_needed():
    r = compute(LabState.from_scene(max_points=5))
    assert any("at least 6 points; only 5" in m for m in r.moments), r.moments


def test_a_linear_method_absorbing_distortion_is_said_and_radial():
    r = compute(LabState.from_scene(kappa1=0.3, sigma_px=0.1))
    (moment,) = [m for m in r.moments if m.startswith("Radial distortion")]
    frac = float(moment.split("(")[2].split("%")[0]) / 100  # "...rays from the
                                                            # image center (75% of ..."
    assert frac > 0.5
    assert r.rms_px > 3 * np.sqrt(2) * 0.1
    assert not any(m.startswith("Radial distortion")
                   for m in compute(LabState.from_scene(sigma_px=0.1)).moments)


def test_kappa_past_invertibility_is_an_error_with_the_reason():
    r = compute(LabState.from_scene(kappa1=-2.5))
    assert r.derivation is None and "non-invertible" in r.error
    assert any("invertible" in m for m in r.moments)


def test_points_behind_the_camera_are_counted_in_words():
    r = compute(LabState.from_scene("two-faces", distance_mm=60.0))
    assert r.observations.behind.any()
    n = int(r.observations.behind.sum())
    assert any(m.startswith(f"{n} point(s) are behind the camera") for m in r.moments)


def test_v_up_compares_in_the_flipped_frame():
    s = LabState.from_scene(theta_deg=85.0, image_axes="v-up", **EXACT)
    r = compute(s)
    # v' = H - v flips the skew: theta' = 180 - theta, v0' = H - v0.
    assert _row(r, "theta").true == pytest.approx(95.0)
    assert _row(r, "v0").true == pytest.approx(s.height_px - s.v0)
    assert abs(_row(r, "theta").abs_error) < 1e-6 and abs(_row(r, "v0").abs_error) < 1e-4
    assert all(_row(r, n).true is None for n in ("rx", "ry", "rz", "tx", "ty", "tz"))
    # The drawing frame stays v-down: the reprojections land on the observed pixels.
    np.testing.assert_allclose(r.reprojected_px, r.observed_px, atol=1e-6)


@pytest.mark.parametrize("method", list(METHODS))
def test_only_the_options_a_method_takes_are_passed(method):
    r = compute(LabState.from_scene(method=method, normalize=True, distortion_terms=1))
    assert set(r.options) <= set(METHODS[method].options)
    assert set(r.method_options) == set(r.options)
    assert r.error is None, r.error


def test_a_points_file_has_no_truth_but_the_same_derivation():
    # A file made by a known camera: the lab recovers that camera without knowing it.
    s = LabState.from_scene(**EXACT)
    rig = load_scene(s.scene)
    cam = true_camera(s, rig)
    uv, _ = cam.project(rig.points_world_mm)
    data = parse_points(format_points(rig.points_world_mm, uv), source="made.txt")
    r = compute(s.replace(use_file=True, alpha=2000.0), data)
    assert not r.has_truth and r.rig is None and r.source == "points file made.txt"
    assert all(row.true is None and row.estimate is not None for row in r.rows)
    assert r.derivation.estimate.camera.alpha == pytest.approx(cam.alpha, rel=1e-7)
    assert compute(s.replace(use_file=False), data).has_truth  # the switch decides,
                                                               # not the data's presence


@pytest.mark.oulu
def test_oulu_file_gives_the_lectures_K_and_rms(oulu):
    # The lecture: K = [[970.2841, 0.0986, 372.0050], [0, 963.3466, 299.2921]],
    # RMS 0.96 px (v-up frame).
    r = compute(LabState.from_scene(use_file=True, image_axes="v-up"), oulu)
    K = r.derivation.estimate.camera.K
    np.testing.assert_allclose(K[:2], [[970.2841, 0.0986, 372.0050], [0, 963.3466, 299.2921]],
                               atol=6e-5)
    assert round(r.rms_px, 2) == 0.96
    assert len(r.points_world_mm) == 491


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), scene=st.sampled_from(["two-faces", "cloud", "corner"]))
def test_random_camera_sees_the_whole_rig_within_the_sliders(seed, scene):
    s = random_camera(LabState.from_scene(scene, sigma_px=1.25, method="m34"),
                      np.random.default_rng(seed))
    assert (s.sigma_px, s.method, s.scene) == (1.25, "m34", scene)
    for field, r in RANGES.items():
        assert r.min <= getattr(s, field) <= r.max, field
    r = compute(s)
    assert r.observations.visible.all() and r.error is None


@pytest.mark.parametrize("scene", list_scenes())
def test_every_scene_computes_or_says_why(scene):
    r = compute(LabState.from_scene(scene))
    assert (r.derivation is None) == (r.error is not None)
    assert r.compute_ms > 0


# -- the method registry ------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["homogeneous", "m34", "radial", "refine"])
def test_the_registry_says_what_each_method_takes_and_needs(method):
    import inspect

    # The truth is the method itself: its keyword options, and the fewest points it solves with.
    solve_fn = METHODS[method].solve
    params = inspect.signature(solve_fn).parameters
    takes = {n for n, p in params.items() if p.kind is p.KEYWORD_ONLY} - {"labels", "image_size_px"}
    assert set(METHODS[method].options) == takes
    s = LabState.from_scene("cloud", **EXACT)
    rig = load_scene(s.scene)
    X = rig.points_world_mm
    uv, _ = true_camera(s, rig).project(X)
    k = METHODS[method].min_points
    # refine's 2k equations must also exceed its 11 + q unknowns: at the minimum, without kappa.
    options = {"distortion_terms": 0} if method == "refine" else {}
    assert (solve_fn(X[:k], uv[:k], **options).estimate.camera.alpha
            == pytest.approx(s.alpha, rel=1e-6))
    with pytest.raises(CalibError, match=f"at least {k}"):
        solve_fn(X[: k - 1], uv[: k - 1])


# -- a failure carries its evidence; compute keeps it ----------------------------------------------

def test_a_failure_keeps_the_errors_steps_and_reads_its_evidence(monkeypatch):
    from app.views import derivation_panel
    from calib.derivation import Step

    steps = (Step("1", "Projection", "u = 1", {"n_points": 9}),
             Step("2", "Stack them", "P m = 0", {"rank": 8}))
    rel = np.array([1.0, 0.3, 0.1, 2e-3, 4e-9, 3e-10, 1e-12])

    def degenerate(method, *args, **kwargs):
        raise DegenerateRigError("the rig is planar", steps=steps,
                                 evidence={"kind": "planar", "singular_values_relative": rel})

    monkeypatch.setattr(compute_module, "solve", degenerate)
    r = compute(LabState.from_scene())
    assert r.derivation is None and r.error == "the rig is planar"
    assert r.failed_steps == steps
    assert any("3 of them collapse" in m and "1.0e-12" in m for m in r.moments), r.moments
    html = derivation_panel.render_html(r)
    assert 'data-steps="2"' in html and 'data-failed="true"' in html and 'data-eq="2"' in html
    assert all(row.estimate is None for row in r.rows)


# -- the teaching moments, from errors made here -----------------------------------------------

def test_too_few_points_moment_reads_needed_and_got():
    from app.lab.moments import failure_moments

    (m,) = failure_moments("homogeneous", TooFewPointsError("x", evidence={"needed": 6, "got": 4}))
    assert "at least 6 points; only 4 are used" in m and "eq. 2" in m
    (m,) = failure_moments("radial", TooFewPointsError("x", evidence={"needed": 8, "got": 7}))
    assert "at least 8 points; only 7" in m and "eq. 20" in m


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(1e-16, 1.0), min_size=3, max_size=12))
def test_planar_moment_counts_the_collapsed_singular_values(values):
    from app.lab.moments import failure_moments

    rel = np.sort(np.asarray(values))[::-1] / max(values)
    plain, m = failure_moments("m34", DegenerateRigError(
        "planar", evidence={"kind": "planar", "singular_values_relative": rel}))
    assert "one plane" in plain and "equally well" in plain  # the plain sentence first
    assert f"{int(np.sum(rel < 1e-6))} of them collapse" in m
    assert m.count("e-") + m.count("e+") >= min(5, len(rel))  # the five smallest are quoted
    assert "P (eq. 2)" in m and "m3" in m


def test_degenerate_moments_by_kind_and_method():
    from app.lab.moments import failure_moments

    def moments(method, **evidence):
        return failure_moments(method, DegenerateRigError("bad rig", evidence=evidence))

    (_, radial) = moments("radial", kind="planar", singular_values_relative=[1.0, 0.5, 1e-9, 1e-10])
    assert "Q (eq. 20)" in radial and "2 of them collapse" in radial and "m3" not in radial
    (_, bare) = moments("homogeneous", kind="planar")
    assert bare.startswith("A planar rig") and "collapse" not in bare
    assert moments("homogeneous", kind="collinear")[0].startswith("A collinear rig")
    (unique,) = moments("homogeneous", kind="not-unique",
                        singular_values_relative=[1.0, 0.1, 1e-9, 1e-11])
    assert "2 collapse" in unique and "not unique" in unique
    assert moments("homogeneous", kind="something else") == []
    assert failure_moments("homogeneous", CalibError("a bad file")) == []


# -- the results table: calib.parameters' names, shown units ------------------------------------

def test_table_rows_are_the_parameters_in_their_shown_units():
    from calib.parameters import CAMERA_PARAMETERS, label
    from calib.rotation import matrix_from_rotvec

    from app.views import results_table

    s = LabState.from_scene(theta_deg=87.5, kappa1=0.05, method="radial", distortion_terms=2,
                            **EXACT)
    r = compute(s)
    assert [row.name for row in r.rows] == list(CAMERA_PARAMETERS) + ["kappa1", "kappa2"]
    assert _row(r, "theta").true == pytest.approx(87.5) and _row(r, "theta").unit == "deg"
    # rx, ry, rz: the rotation vector of the true R, in degrees (Rodrigues' formula gives R back).
    w_deg = [_row(r, n).true for n in ("rx", "ry", "rz")]
    np.testing.assert_allclose(matrix_from_rotvec(np.radians(w_deg)), r.true_camera.R_cam_world,
                               atol=1e-12)
    np.testing.assert_allclose([_row(r, n).true for n in ("tx", "ty", "tz")],
                               r.true_camera.t_cam_world_mm)
    assert (_row(r, "kappa1").true, _row(r, "kappa2").true) == (0.05, 0.0)
    html = results_table.render_html(r)
    for row in r.rows:
        assert row.label == label(row.name) and f"<td>{row.label}</td>" in html
        assert f'data-param="{row.name}" data-kind="true"' in html


def test_refine_sigma_is_shown_in_each_parameters_unit():
    r = compute(LabState.from_scene(method="refine", sigma_px=0.5, kappa1=-0.1, distortion_terms=1))
    assert r.error is None, r.error
    sigma = r.derivation.estimate.sigma
    for name in ("alpha", "u0", "tx", "kappa1"):
        assert _row(r, name).sigma == pytest.approx(sigma[name], rel=1e-12)
    for name in ("theta", "rx", "ry", "rz"):  # radians inside, degrees shown
        assert _row(r, name).sigma == pytest.approx(np.degrees(sigma[name]), rel=1e-12)
    # The table's rotation is refine's: the rotation vector of the same R.
    from scipy.spatial.transform import Rotation

    w = Rotation.from_matrix(r.derivation.estimate.camera.R_cam_world).as_rotvec()
    np.testing.assert_allclose([_row(r, n).estimate for n in ("rx", "ry", "rz")], np.degrees(w),
                               atol=1e-9)
