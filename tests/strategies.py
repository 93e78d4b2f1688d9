"""Hypothesis strategies for realistic cameras and calibration rigs (shared by the tests).

Other test modules import these; the names and the meaning of their arguments
are kept stable:

- :func:`intrinsics` -> dict of ``alpha, beta, theta, u0, v0, width_px, height_px``
  (theta in radians, :mod:`calib.conventions`).
- :func:`rigs` -> (N, 3) non-coplanar rig points in mm: a random box cloud
  (any size, rotated, world origin inside the box) or a random subset of a
  stored scene (``cloud``, ``corner``, ``two-faces``).
- :func:`scene_camera` -> the :class:`~calib.camera.Camera` of a stored
  scene's default view and intrinsics (not a strategy: a fixed camera).
- :func:`scenarios` -> :class:`Scenario`: a camera from
  :func:`calib.rotation.pose_from_orbit` looking at a rig from a distance at
  which **every point is in front and projects inside the image** (with a
  margin), plus the noise-free pixels.

A scenario is built, not filtered, so hypothesis rarely rejects a draw: the
distance d follows from a bound. A point within radius r of the orbit target
is at depth >= d - r and at lateral distance <= r, so its normalized offset
from the principal point is at most r / (d - r); the image fits it when
r / (d - r) <= q with q the smaller of the image half-sizes (times a fill
factor) over the pixel scales alpha (1 + |cot theta|) and beta / sin theta.
The world origin is kept inside that radius too, so t_z > 0 (the m34 method
divides by m34 = t_z).

Examples
--------
>>> from hypothesis import given
>>> from strategies import scenarios  # tests/ is on sys.path under pytest
>>> @given(scenarios(skew=False))
... def test_something(s):
...     assert s.camera.project(s.points_world_mm)[1].min() > 0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

from calib.camera import Camera
from calib.rotation import matrix_from_rotvec, pose_from_orbit

__all__ = ["Scenario", "intrinsics", "rigs", "scenarios", "scene_camera", "IMAGE_SIZES_PX",
           "SCENES_3D"]

# Image sizes of real cameras (the lecture's 768 x 576 first).
IMAGE_SIZES_PX = ((768, 576), (640, 480), (1280, 720), (1920, 1080))
# Stored rigs with depth (``plane`` is the planar counter-example, never a rig here).
SCENES_3D = ("cloud", "corner", "two-faces")
# A rig is "non-coplanar enough" when its smallest relative singular value
# (centered points) is at least this: a real rig with two faces is ~0.3-0.7.
MIN_RIG_THICKNESS = 0.05
# Points off each face of a scene's subset (see :func:`rigs`).
MIN_OFF_FACE = 3
# Horizontal focal length as a fraction of the image width: fields of view
# from about 80 degrees (0.6) down to about 28 degrees (2.0).
FOCAL_OVER_WIDTH = (0.6, 2.0)
# Skewed cameras: theta within this many degrees of 90 ("in the
# neighbourhood of pi/2", the lecture before eq. 6).
MAX_SKEW_DEG = 10.0


@dataclass(frozen=True, eq=False)
class Scenario:
    """A camera, a rig it sees entirely, and the noise-free pixels.

    Attributes
    ----------
    camera : Camera
        The true camera (no distortion).
    points_world_mm : (N, 3) ndarray
    pixels_px : (N, 2) ndarray
        ``camera.project(points_world_mm)``: all in front, all inside the image.
    """

    camera: Camera
    points_world_mm: np.ndarray
    pixels_px: np.ndarray


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def _up_and_forward(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random orbit frame for :func:`pose_from_orbit`: forward well away from up."""
    up = _unit(rng)
    forward = np.cross(up, _unit(rng))
    while np.linalg.norm(forward) < 0.1:  # a draw nearly along up: try another
        forward = np.cross(up, _unit(rng))
    return up, forward / np.linalg.norm(forward)


def scene_camera(name: str, **changes) -> Camera:
    """The camera of scene ``name``'s default view (its ``view`` and ``intrinsics``).

    ``changes`` replace camera attributes (e.g. ``theta``, ``kappa``).
    """
    from scenes import load_scene

    return load_scene(name).default_camera(**changes)


@st.composite
def intrinsics(draw, skew: bool = True) -> dict:
    """Intrinsics of a real camera: alpha, beta, theta (radians), u0, v0, image size.

    Parameters
    ----------
    skew : bool
        If False, theta = pi / 2 exactly (the m34 model, eq. 13).
    """
    width, height = draw(st.sampled_from(IMAGE_SIZES_PX))
    alpha = width * draw(st.floats(*FOCAL_OVER_WIDTH))
    beta = alpha * draw(st.floats(0.9, 1.1))  # pixel aspect ratio
    theta_deg = 90.0 + (draw(st.floats(-MAX_SKEW_DEG, MAX_SKEW_DEG)) if skew else 0.0)
    u0 = width * (0.5 + draw(st.floats(-0.08, 0.08)))
    v0 = height * (0.5 + draw(st.floats(-0.08, 0.08)))
    return {"alpha": alpha, "beta": beta, "theta": float(np.radians(theta_deg)), "u0": u0, "v0": v0,
            "width_px": width, "height_px": height}


def _thickness(points: np.ndarray) -> float:
    s = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return float(s[2] / s[0])


@st.composite
def rigs(draw, min_points: int = 12, max_points: int = 120) -> np.ndarray:
    """Non-coplanar rig points (mm): a random box cloud or a subset of a stored scene.

    The box cloud has a size from 50 mm to 2 m, side ratios down to 1:5, a
    random orientation, and the world origin inside the box.
    """
    n = draw(st.integers(min_points, max_points))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kind = draw(st.sampled_from(("box",) + SCENES_3D))
    if kind == "box":
        size_mm = draw(st.floats(50.0, 2000.0))
        extents = size_mm * np.array([1.0, draw(st.floats(0.2, 1.0)), draw(st.floats(0.2, 1.0))])
        local = rng.uniform(-0.5, 0.5, (n, 3)) * extents
        R = matrix_from_rotvec(_unit(rng) * rng.uniform(0, np.pi))
        center = rng.uniform(-0.4, 0.4, 3) * extents  # the origin stays inside the box
        points = local @ R.T + R @ center
    else:
        from scenes import load_scene

        rig = load_scene(kind)
        idx = rng.choice(len(rig.points_world_mm), size=min(n, len(rig.points_world_mm)),
                         replace=False)
        points = rig.points_world_mm[idx]
        # All but one or two points on one face is a critical configuration
        # (a plane and a line through the camera center hold them all): P m = 0
        # then has a second null vector. Keep MIN_OFF_FACE points off every face.
        faces = rig.normals_world[idx]
        for normal in np.unique(faces, axis=0):
            if np.any(normal) and np.sum(np.any(faces != normal, axis=1)) < MIN_OFF_FACE:
                return draw(st.nothing())
    points = np.array(points, dtype=float)
    if _thickness(points) < MIN_RIG_THICKNESS:  # a random subset fell (almost) on one face
        return draw(st.nothing())
    return points


@st.composite
def scenarios(draw, skew: bool = True, min_points: int = 12, max_points: int = 120) -> Scenario:
    """A realistic camera and a rig it sees entirely (see the module docstring).

    Parameters
    ----------
    skew : bool
        Draw theta within ``MAX_SKEW_DEG`` of 90 degrees (else exactly 90).
    min_points, max_points : int
        Size of the rig.
    """
    points = draw(rigs(min_points=min_points, max_points=max_points))
    k = draw(intrinsics(skew=skew))
    centroid = points.mean(axis=0)
    spread = float(np.max(np.linalg.norm(points - centroid, axis=1)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    target = centroid + 0.2 * spread * rng.uniform(-1, 1, 3)  # not always the centroid
    # Everything the camera must have in front: the rig and the world origin.
    radius = max(float(np.max(np.linalg.norm(points - target, axis=1))),
                 float(np.linalg.norm(target)))
    fill = draw(st.floats(0.5, 0.95))
    cot, sin = abs(np.cos(k["theta"]) / np.sin(k["theta"])), np.sin(k["theta"])
    half_u = min(k["u0"], k["width_px"] - k["u0"])
    half_v = min(k["v0"], k["height_px"] - k["v0"])
    q = fill * min(half_u / (k["alpha"] * (1.0 + cot)), half_v / (k["beta"] / sin))
    distance_mm = radius * (1.0 + 1.0 / q)
    up, forward = _up_and_forward(rng)
    R, t = pose_from_orbit(
        target,
        azimuth_deg=draw(st.floats(0.0, 360.0)),
        elevation_deg=draw(st.floats(-75.0, 75.0)),
        distance_mm=distance_mm,
        roll_deg=draw(st.floats(-180.0, 180.0)),
        up_world=up,
        forward_world=forward,
    )
    camera = Camera(R_cam_world=R, t_cam_world_mm=t, **k)
    pixels, depth = camera.project(points)
    # The bound above guarantees these; a failure here is a bug in this strategy.
    assert depth.min() > 0 and camera.to_camera(np.zeros((1, 3)))[0, 2] > 0
    assert np.all((pixels >= 0) & (pixels <= [k["width_px"], k["height_px"]]))
    return Scenario(camera, points, pixels)
