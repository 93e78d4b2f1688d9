"""From a synthetic photograph to the camera: render, detect, match, and refine with
the circle correction.

One 768 x 576 photo of the two-faces rig, noise-free and sharp, seen through a distorted camera.
Truths: the exact centroid of each projected disk (calib.photo.circles.exact_centroid_px, an
integral over the disk), the camera that took the photo.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.optimize import least_squares

from calib.distortion import lambda_from_d2
from calib.methods import refine
from calib.photo import (centroid_offsets, detect_dots, dot_visibility, exact_centroid_px,
                         match_dots, render_photo)
from calib.rotation import pose_from_orbit
from scenes import load_scene

RADIUS_MM = 5.0
KAPPA = (-0.25, 0.08)
CENTROID_TOL_PX = 0.02  # the tolerance; ~0.005 px is measured (pixel-area sampling)
RECOVER_REL = 1e-4  # the issue's: the camera from a noise-free photo, with the correction


@pytest.fixture(scope="module")
def rig():
    return load_scene("two-faces")


@pytest.fixture(scope="module")
def truth(rig):
    return rig.default_camera(kappa=KAPPA)


@pytest.fixture(scope="module")
def photo(rig, truth):
    return render_photo(truth, rig, dot_radius_mm=RADIUS_MM)


@pytest.fixture(scope="module")
def found(rig, truth, photo):
    """Detections, matched with a guess 2 % off in focal length, 3 px in u0, and
    without distortion."""
    centroids, info = detect_dots(photo)
    guess = truth.replace(alpha=truth.alpha * 1.02, beta=truth.beta * 1.02, u0=truth.u0 + 3.0,
                          kappa=())
    matching = match_dots(centroids, rig.points_world_mm, guess, normals_world=rig.normals_world)
    return centroids, info, matching


def test_every_drawn_dot_is_found_at_the_exact_centroid_of_its_disk(rig, truth, found):
    centroids, info, matching = found
    drawn = np.flatnonzero(dot_visibility(truth, rig, dot_radius_mm=RADIUS_MM).drawn)
    assert len(drawn) == len(rig.points_world_mm)  # the default view sees every dot
    assert sorted(matching.point_index.tolist()) == drawn.tolist()
    assert matching.unmatched == () and matching.missed == ()
    X, N = rig.points_world_mm[matching.point_index], rig.normals_world[matching.point_index]
    exact = exact_centroid_px(truth, X, N, RADIUS_MM)
    detected = centroids[matching.detection_index]
    assert np.abs(detected - exact).max() < CENTROID_TOL_PX
    # The bias field: detected minus projected center, against exact minus projected center.
    center = truth.project(X)[0]
    bias_true = exact - center
    assert np.linalg.norm(bias_true, axis=1).max() > 3 * CENTROID_TOL_PX  # a field the test can see
    assert np.abs((detected - center) - bias_true).max() < CENTROID_TOL_PX


def test_planted_blobs_are_refused_with_their_reason():
    """On a bright plate filling the view: a square, a speck, a faint disk, and a true
    disk beside them."""
    image = np.full((576, 768), 220, np.uint8)
    cv2.rectangle(image, (15, 485), (30, 500), 20, thickness=-1)  # square 16 x 16
    image[540:542, 20:22] = 20  # speck
    cv2.circle(image, (300, 300), 8, 200, thickness=-1, lineType=cv2.LINE_AA)  # contrast 20,
                                                                               # far from the rest
    cv2.circle(image, (110, 520), 8, 20, thickness=-1, lineType=cv2.LINE_AA)  # a dot
    centroids, info = detect_dots(image)
    reasons = {(round(r.centroid_px[0]), round(r.centroid_px[1])): r.reason for r in info.rejected}

    def reason_near(u, v):
        return next(text for (x, y), text in reasons.items() if abs(x - u) <= 2 and abs(y - v) <= 2)

    assert reason_near(22.5, 492.5).startswith("not an ellipse")
    assert reason_near(20.5, 540.5).startswith("too small")
    assert reason_near(300, 300).startswith("too faint")
    assert np.min(np.hypot(*(centroids - [110, 520]).T)) < 0.05


def test_matching_reports_a_missing_dot_and_a_stray_detection(rig, truth, found):
    centroids, _, matching = found
    gone = int(matching.point_index[100])
    kept = np.delete(centroids, matching.detection_index[100], axis=0)
    stray = np.vstack([kept, [[5.0, 5.0]]])
    again = match_dots(stray, rig.points_world_mm, truth, normals_world=rig.normals_world,
                       refit_rounds=0)
    assert [i for i, _ in again.missed] == [gone]
    assert again.missed[0][1].startswith("no detection within")
    assert [k for k, _ in again.unmatched] == [len(stray) - 1]
    assert again.unmatched[0][1].startswith("no rig point predicted within")


def test_dots_on_a_plate_facing_away_are_not_drawn(rig, truth):
    v = rig.view
    R, t = pose_from_orbit(v["target_mm"], -30.0, v["elevation_deg"], v["distance_mm"],
                           up_world=v["up"], forward_world=v["forward"])
    behind_z_face = truth.replace(R_cam_world=R, t_cam_world_mm=t)
    vis = dot_visibility(behind_z_face, rig)
    away = rig.normals_world[:, 2] < 0  # the Z = 0 face's dots
    assert not vis.drawn[away].any()
    assert ({vis.reasons[i] for i in np.flatnonzero(away)}
            == {"its plate faces away from the camera"})
    assert vis.drawn[~away].any()


def _fit(X, N, uv, x0, q, corrected: bool) -> np.ndarray:
    """Least squares on refine's model, plus the circle offsets when corrected
    (analytic Jacobian)."""
    def fun(x):
        pixels, _ = refine.model_and_jacobian(x, X, q, jacobian=False)
        offsets = centroid_offsets(x, X, N, RADIUS_MM, q, jacobian=False)[0] if corrected else 0.0
        return (pixels + offsets - uv).ravel()

    def jac(x):
        _, J = refine.model_and_jacobian(x, X, q)
        J_off = centroid_offsets(x, X, N, RADIUS_MM, q)[1] if corrected else 0.0
        return (J + J_off).reshape(2 * len(X), -1)

    return least_squares(fun, x0, jac=jac, method="trf", x_scale="jac", ftol=1e-12, xtol=1e-12,
                         gtol=1e-12).x


def test_refine_with_the_circle_correction_recovers_the_camera(rig, truth, found):
    centroids, _, matching = found
    X, N = rig.points_world_mm[matching.point_index], rig.normals_world[matching.point_index]
    uv = centroids[matching.detection_index]
    q = len(KAPPA)
    start = refine.params_from_camera(refine.solve(X, uv, distortion_terms=q).estimate.camera, q)
    x_true = refine.params_from_camera(truth, q)
    names = refine.parameter_names(q)
    # Relative error: focal lengths and principal point by alpha, t by |t|, angles
    # and kappa as they are.
    scale = np.array([truth.alpha] * 2 + [1.0] + [truth.alpha] * 2 + [1.0] * 3
                     + [np.linalg.norm(truth.t_cam_world_mm)] * 3 + [1.0] * q)
    x_plain = _fit(X, N, uv, start, q, corrected=False)
    x_corrected = _fit(X, N, uv, start, q, corrected=True)
    geometry = [i for i, n in enumerate(names) if not n.startswith("kappa")]
    plain = np.abs(x_plain - x_true)[geometry] / scale[geometry]
    corrected = np.abs(x_corrected - x_true)[geometry] / scale[geometry]
    # kappa1 and kappa2 trade off; what is measured is lambda (relative to its 1) over the image.
    d2 = np.linspace(0.0, truth.corner_radius(), 50) ** 2

    def lambda_error(x):
        return np.abs(lambda_from_d2(d2, x[-q:]) - lambda_from_d2(d2, KAPPA)).max()

    shown = [names[i] for i in geometry]
    print(f"\nrelative error, plain refine: {dict(zip(shown, plain.round(7).tolist()))}, lambda "
          f"{lambda_error(x_plain):.2e}\nrelative error, circle-corrected: "
          f"{dict(zip(shown, corrected.round(7).tolist()))}, lambda "
          f"{lambda_error(x_corrected):.2e}")
    assert corrected.max() < RECOVER_REL
    assert lambda_error(x_corrected) < RECOVER_REL
    assert plain.max() > 2 * RECOVER_REL  # the bias shows without the correction
