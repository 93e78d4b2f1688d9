"""The circle-center bias (calib.photo.circles): two independent computations of a dot's image
centroid.

Truths: the integral over the disk (exact_centroid_px), the rim integral through refine's model
(centroid_offsets), and, without distortion, the center of the conic that is the circle's image.
"""

from __future__ import annotations

import numpy as np
import pytest

from calib.camera import Camera
from calib.errors import CalibError
from calib.methods.refine import params_from_camera, parameter_names
from calib.photo.circles import boundary_centroid, centroid_offsets, exact_centroid_px, plate_basis
from calib.rotation import pose_from_orbit

RADIUS_MM = 5.0
AGREE_PX = 1e-6  # the two computations; both are spectrally accurate (~1e-10 measured)


def _camera(kappa=(), azimuth_deg=40.0) -> Camera:
    R, t = pose_from_orbit(np.array([60.0, 120.0, 60.0]), azimuth_deg, 20.0, 450.0,
                           up_world=(0, -1, 0), forward_world=(-1, 0, 0))
    return Camera(alpha=970.0, beta=963.0, u0=372.0, v0=277.0, R_cam_world=R, t_cam_world_mm=t,
                  kappa=kappa)


def _dots():
    """Dots on the two faces of a corner (normals -z and -x), as on the Oulu rig."""
    g = np.arange(15.0, 241.0, 45.0)
    a, b = np.meshgrid(g, g)
    face_z = np.column_stack([a.ravel(), b.ravel(), np.zeros(a.size)])
    face_x = np.column_stack([np.zeros(a.size), a.ravel(), b.ravel()])
    X = np.vstack([face_z, face_x])
    N = np.vstack([np.tile([0.0, 0.0, -1.0], (a.size, 1)), np.tile([-1.0, 0.0, 0.0], (a.size, 1))])
    return X, N


@pytest.mark.parametrize("kappa", [(), (-0.3,), (-0.25, 0.08), (0.2, -0.15, 0.05)])
def test_rim_integral_agrees_with_the_disk_integral(kappa):
    cam = _camera(kappa)
    X, N = _dots()
    q = len(kappa)
    exact_bias = exact_centroid_px(cam, X, N, RADIUS_MM) - cam.project(X)[0]
    offsets, _ = centroid_offsets(params_from_camera(cam, q), X, N, RADIUS_MM, q, jacobian=False)
    assert np.abs(exact_bias).max() > 0.01  # a bias worth modelling
    assert np.abs(offsets - exact_bias).max() < AGREE_PX


def test_without_distortion_the_centroid_is_the_center_of_the_image_conic():
    """The image of a circle under the plate's homography H is the conic H^-T diag(1, 1, -r^2)
    H^-1."""
    cam = _camera()
    X, N = _dots()
    a, b = plate_basis(N)
    exact = exact_centroid_px(cam, X, N, RADIUS_MM)
    for i in range(len(X)):
        H = cam.K @ np.column_stack([cam.R_cam_world @ a[i], cam.R_cam_world @ b[i],
                                     cam.to_camera(X[i:i + 1])[0]])
        Hinv = np.linalg.inv(H)
        C = Hinv.T @ np.diag([1.0, 1.0, -RADIUS_MM**2]) @ Hinv
        center = -np.linalg.solve(C[:2, :2], C[:2, 2])
        assert np.abs(exact[i] - center).max() < AGREE_PX


def test_a_disk_facing_the_camera_has_no_bias():
    """A plate parallel to the image plane maps the disk to a circle about the projected center."""
    cam = Camera(alpha=900.0, beta=900.0, u0=380.0, v0=290.0, R_cam_world=np.eye(3),
                 t_cam_world_mm=np.array([0.0, 0.0, 500.0]))
    X = np.array([[80.0, -60.0, 0.0], [0.0, 0.0, 0.0]])
    offsets, _ = centroid_offsets(params_from_camera(cam, 0), X, [[0, 0, 1.0]] * 2, RADIUS_MM, 0)
    assert np.abs(offsets).max() < 1e-10


def test_offset_jacobian_matches_central_differences():
    cam = _camera((-0.25, 0.08))
    X, N = _dots()
    x = params_from_camera(cam, 2)
    _, J = centroid_offsets(x, X, N, RADIUS_MM, 2)
    for i, name in enumerate(parameter_names(2)):
        h = 1e-6 * max(1.0, abs(x[i]))
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        numeric = (centroid_offsets(up, X, N, RADIUS_MM, 2, jacobian=False)[0]
                   - centroid_offsets(down, X, N, RADIUS_MM, 2, jacobian=False)[0]) / (2 * h)
        assert np.abs(J[..., i] - numeric).max() < 1e-6 * max(1.0, np.abs(numeric).max()), name


def test_boundary_centroid_of_an_ellipse_and_its_orientation():
    phi = 2 * np.pi * np.arange(16) / 16
    ellipse = np.column_stack([3.0 + 4.0 * np.cos(phi), -2.0 + 1.5 * np.sin(phi)])
    for rim in (ellipse, ellipse[::-1]):
        centroid, _ = boundary_centroid(rim)
        assert np.allclose(centroid, [3.0, -2.0], atol=1e-12)


@pytest.mark.parametrize("bad", [[[0.0, 0.0, 0.0]], [[np.nan, 0.0, 1.0]]])
def test_a_dot_without_a_normal_is_refused(bad):
    with pytest.raises(CalibError, match="normal"):
        exact_centroid_px(_camera(), [[0.0, 0.0, 0.0]], bad, RADIUS_MM)
