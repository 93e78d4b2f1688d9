"""Issue 24's numbered cases 1-3, each with the words it now gives (truth: the camera made).

1. A 100 mm plane of 120 points plus one point raised 100 um, 0.5 px noise: the DLT gave
   alpha = 8e-15 with no warning; now refused in one line that names the lone point.
2. m34 --normalize on it crashed (LinAlgError) and leaked a divide-by-zero warning.
3. Wrong advice: mirror advice on right-handed thin rigs, the principal point blamed for
   radial (which fixes it) and for noise-free rigs, rho = nan called a mirror, and a
   sigma far below the error.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from app.cli.main import main
from calib.camera import Camera
from calib.conditioning import judgement
from calib.errors import CalibError
from calib.methods import solve
from calib.pointsfile import format_points
from calib.rotation import pose_from_orbit

W, H = 768, 576


def _camera(distance_mm=400.0):
    R, t = pose_from_orbit(np.zeros(3), azimuth_deg=20, elevation_deg=30,
                           distance_mm=distance_mm)
    return Camera(alpha=1000, beta=1000, u0=384, v0=288, R_cam_world=R, t_cam_world_mm=t)


def plane_plus_one(raise_mm=0.1, noise_px=0.5, seed=1):
    """The lead's /tmp/plane1.py: 120 grid points of a 100 mm plane, one point raised."""
    rng = np.random.default_rng(seed)
    g = np.linspace(-50, 50, 11)
    X = np.array([(x, y, 0.0) for x in g for y in g])[:120]
    X = np.vstack([X, [0, 0, raise_mm]])
    uv = _camera().project(X)[0] + rng.normal(0, noise_px, (len(X), 2))
    return X, uv


def thin_rig(thick_mm, noise_px, seed=0, distance_mm=400.0):
    rng = np.random.default_rng(seed)
    g = np.linspace(-50, 50, 7)
    X = np.array([(x, y, 0.0) for x in g for y in g])
    X[:, 2] = rng.uniform(-thick_mm / 2, thick_mm / 2, len(X))
    cam = _camera(distance_mm)
    return X, cam.project(X)[0] + noise_px * rng.standard_normal((len(X), 2)), cam


@pytest.fixture
def plane_file(tmp_path):
    path = tmp_path / "plane1.txt"
    path.write_text(format_points(*plane_plus_one()))
    return str(path)


@pytest.mark.parametrize("method", ["homogeneous", "m34"])
def test_case_1_and_2_a_plane_plus_one_point_is_refused_in_one_line(plane_file, method, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy warning reaches the user
        for extra in ([], ["--normalize"]):
            assert main(["solve", plane_file, "--method", method, *extra]) == 2
            err = capsys.readouterr().err.strip()
            assert err.count("\n") == 0 and err.startswith("error: ")
            assert "every point but one (plane1.txt line 122) lies on a plane" in err
            assert "m is not unique" in err and "raise a second point off the plane" in err


@pytest.mark.parametrize("method", ["radial", "refine"])
def test_case_1_the_other_methods_refuse_it_too_without_a_traceback(plane_file, method, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["solve", plane_file, "--method", method]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("error: ")
    assert "mirror" not in err  # rho = nan is not a mirror


def test_case_1_a_second_raised_point_is_answered_or_warned_with_its_cause():
    X, uv = plane_plus_one()
    X = np.vstack([X, [30, -20, 0.1]])
    uv = np.vstack([uv, _camera().project(X[-1:])[0]])
    for method in ("homogeneous", "m34"):
        for normalize in (False, True):
            try:
                d = solve(method, X, uv, normalize=normalize, image_size_px=(W, H))
            except CalibError:
                continue
            said = judgement(d, X)
            c = d.estimate.camera
            assert max(abs(c.alpha / 1000 - 1), abs(c.v0 / 288 - 1)) > 0.1  # wrong: say so
            assert any("the points do not fix" in w and "off the plane of the others" in w
                       for w in said), said


def test_case_3_thin_rigs_get_no_mirror_advice_but_their_cause():
    """11-15 um thick rigs, 0.5 px: the only warning was the mirror message, false (a
    right-handed rig); following it gave alpha 10.9 px. Now: the cause, and no mirror."""
    seen = 0
    for seed in range(6):
        X, uv, cam = thin_rig(0.013, 0.5, seed)
        try:
            d = solve("homogeneous", X, uv, image_size_px=(W, H))
        except CalibError as exc:
            assert "pair through a mirror" not in str(exc)
            continue
        seen += 1
        said = judgement(d, X)
        assert not any("pair through a mirror" in w for w in said), said
        if abs(d.estimate.camera.alpha / cam.alpha - 1) > 0.1:
            assert any("nearly planar" in w and "thick against" in w for w in said), said
    assert seen


def test_case_3_radial_is_not_told_of_a_principal_point_it_fixes():
    X, uv, cam = thin_rig(1.0, 0.5, seed=2)
    d = solve("radial", X, uv, image_size_px=(W, H))
    said = judgement(d, X)
    assert not any("principal point is not resolved" in w for w in said), said
    error = abs(d.estimate.camera.alpha / cam.alpha - 1)
    assert error < 0.1 or any("the points do not fix radial's camera" in w for w in said)


@pytest.mark.parametrize("thick_mm", [1.0, 10.0])
@pytest.mark.parametrize("method", ["homogeneous", "m34", "refine"])
def test_case_3_noise_free_rigs_resolve_their_principal_point(thick_mm, method):
    X, uv, cam = thin_rig(thick_mm, 0.0)
    d = solve(method, X, uv, image_size_px=(W, H))
    assert abs(d.estimate.camera.u0 - cam.u0) < 1e-3  # the truth: resolved
    assert not any("principal point is not resolved" in w for w in judgement(d, X))


def test_case_3_an_undetermined_parameter_has_no_small_sigma(tmp_path, capsys):
    """A far camera, noise-free: refine's Jacobian rank-deficient. The pseudo-inverse's sigma
    covered only what is determined; now an undetermined parameter's sigma is inf (JSON null)."""
    rng = np.random.default_rng(4)
    X = rng.uniform(-0.5, 0.5, (10, 3))
    R, t = pose_from_orbit(np.zeros(3), azimuth_deg=0, elevation_deg=11, distance_mm=6600)
    cam = Camera(alpha=1e6, beta=1e6, u0=384, v0=288, R_cam_world=R, t_cam_world_mm=t)
    uv = cam.project(X)[0]
    d = solve("refine", X, uv, image_size_px=(W, H), distortion_terms=0)
    if int(d.value("rank")) < int(d.value("n_free")):
        assert any(np.isinf(v) for v in d.estimate.sigma.values())
        assert None in json.loads(json.dumps(d.summary()))["sigma"].values()
    error = abs(d.estimate.camera.alpha / cam.alpha - 1)
    assert error < 0.1 or any("the points do not fix" in w for w in d.warnings), d.warnings


def _mirrored_file(tmp_path):
    """The two-faces rig measured with Z into it (a mirrored pairing), 0.3 px noise."""
    from strategies import scene_camera

    from scenes import load_scene

    X = np.array(load_scene("two-faces").points_world_mm)
    cam = scene_camera("two-faces")
    uv = cam.project(X)[0] + 0.3 * np.random.default_rng(0).standard_normal((len(X), 2))
    path = tmp_path / "mirrored.txt"
    path.write_text(format_points(X * [1, 1, -1], uv, (cam.width_px, cam.height_px)))
    return path, X * [1, 1, -1], uv


def test_case_5_an_export_records_its_mirrored_frame(tmp_path, capsys):
    """The export of a --mirror-world Z solve is in the mirrored frame: the file says so, and
    what it says is what makes cv2.projectPoints reproduce the pixels (623.8 px without it)."""
    import cv2

    from calib.opencv import read_opencv

    path, X, uv = _mirrored_file(tmp_path)
    out = tmp_path / "cal.yml"
    assert main(["solve", str(path), "--method", "refine", "--distortion-terms", "0",
                 "--mirror-world", "Z", "--export", str(out)]) == 0
    report = capsys.readouterr().out
    assert "note: rvec and tvec map the rig with its Z axis negated" in report
    text = out.read_text()
    assert "world_axis_negated: Z" in text and "negate Z of your points" in text
    cal = read_opencv(out)

    def rms(points):
        p = cv2.projectPoints(points.reshape(-1, 1, 3), cal["rvec"], cal["tvec"],
                              cal["camera_matrix"], cal["distortion_coefficients"])[0][:, 0]
        return float(np.sqrt(np.mean(np.sum((p - uv) ** 2, axis=1))))

    assert rms(X * [1, 1, -1]) < 1.0 < 100 < rms(X)  # the note is the frame the numbers are in


def test_case_5_compare_opencv_notes_a_solution_behind_the_camera(tmp_path, capsys):
    path, X, _ = _mirrored_file(tmp_path)
    assert main(["solve", str(path), "--compare", "opencv", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    import cv2

    R = cv2.Rodrigues(np.asarray(out["opencv"]["rvec"]))[0]
    behind = int(np.sum(X @ R[2] + out["opencv"]["tvec"][2] <= 0))  # checked here, by hand
    assert behind == out["opencv"]["points_behind"] > 0
    assert any(f"OpenCV's solution puts {behind} of {len(X)} points behind its camera" in w
               for w in out["warnings"])


def test_case_6_outliers_suggest_the_robust_loss_by_name():
    """5 % gross outliers: plain refine said nothing beyond its list of worst points. Now the
    residuals name them and the loss that helps; with it, the truth is met (and nothing said)."""
    from strategies import scene_camera

    from calib.observations import observe
    from scenes import load_scene

    cam = scene_camera("two-faces")
    obs = observe(cam, np.array(load_scene("two-faces").points_world_mm), sigma_px=0.5, seed=0,
                  outlier_fraction=0.05)
    plain = solve("refine", obs.points_world_mm, obs.pixels_px)
    (said,) = [w for w in plain.warnings if "outliers" in w]
    assert "refine with a robust loss (loss huber" in said and "--loss huber" in said
    robust = solve("refine", obs.points_world_mm, obs.pixels_px, loss="huber")
    assert abs(robust.estimate.camera.alpha / cam.alpha - 1) < abs(
        plain.estimate.camera.alpha / cam.alpha - 1)
    assert not any("outliers" in w for w in robust.warnings)
    clean = observe(cam, np.array(load_scene("two-faces").points_world_mm), sigma_px=0.5, seed=0)
    for method in ("homogeneous", "m34", "radial", "refine"):
        assert not any("outliers" in w for w in solve(method, clean.points_world_mm,
                                                      clean.pixels_px).warnings)


@pytest.mark.oulu
def test_case_5_a_circle_corrected_export_says_it_reprojects_centres(oulu_path, tmp_path, capsys):
    """The export reprojected centres, not centroids (0.0934 against 0.0590), and said nothing.
    Its note now gives both figures; the centres' one is checked here with cv2.projectPoints."""
    import cv2

    from calib.opencv import read_opencv
    from calib.pointsfile import read_points

    out = tmp_path / "circles.yml"
    assert main(["solve", str(oulu_path), "--method", "refine", "--circle-radius", "5",
                 "--normals", str(oulu_path.parent / "normals.csv"), "--export", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    (note,) = [n for n in summary["export"]["notes"] if "centroid" in n]
    assert note in out.read_text().replace("\\'", "'")
    pf, cal = read_points(oulu_path), read_opencv(out)
    p = cv2.projectPoints(pf.points_world_mm.reshape(-1, 1, 3), cal["rvec"], cal["tvec"],
                          cal["camera_matrix"], cal["distortion_coefficients"])[0][:, 0]
    centres = float(np.sqrt(np.mean(np.sum((p - pf.pixels_px) ** 2, axis=1))))
    said = float(note.split("by RMS ")[1].split(" px")[0])  # the lecture's model, not OpenCV's
    assert said == pytest.approx(centres, abs=0.01)
    assert centres > summary["rms_px"] * 1.2  # the centres miss by more than the fit's centroids
