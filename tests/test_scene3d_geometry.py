"""The 3D view's geometry, against the camera model itself (eq. 1): its pyramid and its image plane.

The truth is projection: a pyramid's corners project back to the image's
corners, its apex is the optical center (the null vector of M), its principal
ray projects to (u0, v0); a dot on the image plane is where the observed pixel
lies, a plane ``depth`` in front of the center. Random cameras, skew included
(hypothesis); an R that is not quite a rotation (a linear estimate's may
not be) is drawn with its own inverse.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from app.lab.compute import compute
from app.lab.state import LabState
from app.views import scene3d
from strategies import scenarios

PROPERTY = settings(max_examples=60, deadline=None)


@PROPERTY
@given(scenarios(skew=True), st.floats(50.0, 800.0))
def test_the_pyramid_projects_onto_the_image_corners_and_its_apex_is_the_center(s, depth_mm):
    cam = s.camera
    segs = scene3d.pyramid_segments(cam, depth_mm)
    assert segs.shape == (9, 2, 3)
    C = cam.center_world_mm
    np.testing.assert_allclose(segs[[0, 1, 2, 3, 8], 0], np.tile(C, (5, 1)), rtol=1e-9,
                               atol=1e-9 * np.linalg.norm(C))
    corners, principal = segs[:4, 1], segs[8, 1]
    pixels, depth = cam.project_ideal(np.vstack([corners, principal]))
    W, H = cam.width_px, cam.height_px
    np.testing.assert_allclose(pixels, [[0, 0], [W, 0], [W, H], [0, H], [cam.u0, cam.v0]],
                               atol=1e-6 * W)
    np.testing.assert_allclose(depth, depth_mm, rtol=1e-9)
    # the base: each corner to the next, around
    np.testing.assert_array_equal(segs[4:8, 0], corners)
    np.testing.assert_array_equal(segs[4:8, 1], np.roll(corners, -1, axis=0))


def test_a_pyramid_with_an_R_that_is_not_a_rotation_uses_that_R_as_it_is():
    """A linear estimate's R need not be orthonormal: the pyramid's ends still project, by that
    camera, to its corners."""
    cam = compute(LabState.from_scene("two-faces")).true_camera
    R = cam.R_cam_world @ np.array([[1.01, 0.02, 0.0], [-0.01, 0.99, 0.03], [0.0, 0.01, 1.02]])
    bent = cam.replace(R_cam_world=R)
    segs = scene3d.pyramid_segments(bent, 200.0)
    pixels, depth = bent.project_ideal(segs[:4, 1])
    W, H = bent.width_px, bent.height_px
    np.testing.assert_allclose(pixels, [[0, 0], [W, 0], [W, H], [0, H]], atol=1e-6 * W)
    np.testing.assert_allclose(depth, 200.0, rtol=1e-9)
    np.testing.assert_allclose(segs[0, 0], bent.center_world_mm, rtol=1e-9)


@PROPERTY
@given(st.sampled_from(["two-faces", "corner", "cloud"]), st.floats(800.0, 1600.0),
       st.floats(80.0, 100.0), st.floats(0.0, 2.0), st.floats(450.0, 1300.0))
def test_the_image_planes_dots_lie_where_the_observed_pixels_are(scene, alpha, theta_deg, sigma_px,
                                                                 distance_mm):
    r = compute(LabState.from_scene(scene).replace(alpha=alpha, theta_deg=theta_deg,
                                                   sigma_px=sigma_px, distance_mm=distance_mm),
                draft=True)
    cam, depth_mm = r.true_camera, 200.0
    pos_m, _, width_m, height_m, dots_m = scene3d._image_plane(r, cam, depth_mm)
    W, H = r.width_px, r.height_px
    p = r.observed_px[(r.observed_px[:, 0] >= 0) & (r.observed_px[:, 0] < W)
                      & (r.observed_px[:, 1] >= 0) & (r.observed_px[:, 1] < H)]
    # every update of a rig draws as many dots: the rest repeat the last one
    assert len(dots_m) == len(r.rig.points_world_mm) and len(p) > 0
    np.testing.assert_array_equal(dots_m[len(p):],
                                  np.tile(dots_m[len(p) - 1], (len(dots_m) - len(p), 1)))
    # the dots seen from the camera: each observed pixel, a plane depth - lift
    # in front of the center
    X_cam = cam.to_camera(dots_m[: len(p)].astype(float) / scene3d.MM)
    np.testing.assert_allclose(X_cam[:, 2], depth_mm - scene3d._DOT_LIFT_M / scene3d.MM, rtol=1e-5)
    # across the quad: linearly in u and v from the image center's ray, W x H pixels spanning
    # its width and height
    np.testing.assert_allclose(X_cam[:, :2], depth_mm * _across_the_quad(cam, p), atol=1e-3)
    assert np.isclose(width_m / scene3d.MM, W * depth_mm / cam.alpha)
    center_cam = cam.to_camera(np.asarray(pos_m)[None] / scene3d.MM)[0]
    np.testing.assert_allclose(cam.project_ideal(np.asarray(pos_m)[None] / scene3d.MM)[0][0],
                               [W / 2, H / 2], atol=1e-6 * W)
    assert np.isclose(center_cam[2], depth_mm)


def _across_the_quad(cam, p_px: np.ndarray) -> np.ndarray:
    """Where the image quad puts pixel (u, v), over depth: linearly across its width and height
    (the quad has no skew)."""
    W, H = cam.width_px, cam.height_px
    c = np.linalg.solve(cam.K, [W / 2, H / 2, 1.0])
    x = c[0] + (p_px[:, 0] / W - 0.5) * W / cam.alpha
    y = c[1] + (p_px[:, 1] / H - 0.5) * H / (cam.beta / np.sin(cam.theta))
    return np.column_stack([x, y])
