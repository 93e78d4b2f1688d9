"""The conventions of Calib Lab, stated once. Every module links here.

Frames and units
----------------
world
    The rig's frame. Points ``points_world_mm`` are in millimetres.
camera
    OpenCV's camera frame: x to the right, y down, z forward (along the optical
    axis). A point is in front of the camera when its z is positive.
pose
    ``R_cam_world`` (3 x 3, det = +1) and ``t_cam_world_mm`` (3,) map world
    coordinates into camera coordinates, ``X_cam = R_cam_world @ X_world + t``.
    Its rows are the lecture's r1, r2, r3; t = (t_x, t_y, t_z).
image
    Pixels, origin at the top-left corner of the image, u to the right, v down
    (``ImageAxes.V_DOWN``, the default). The lecture's Figure 1.17 frame has v
    pointing up from the bottom edge (``ImageAxes.V_UP``: v' = height - v); the
    lecture's K for the Oulu data is reproduced in that frame to 4 decimals.
    Flipping v reverses the sign of r2 and makes the frame left-handed; see
    :func:`pixels_in_axes` and the README.

Intrinsics (the lecture's names, eq. 4)
---------------------------------------
    K = [[alpha, -alpha cot(theta), u0],
         [0,      beta / sin(theta), v0],
         [0,      0,                 1 ]]

alpha, beta
    Focal lengths in pixels (positive).
theta
    The angle between the image axes, in **radians** in the library (pi/2 for
    a camera without skew); the user interface and the command line show
    degrees (``theta_deg``).
u0, v0
    The principal point in pixels.
M
    The 3 x 4 projection matrix ``K [R | t]``; the homogeneous method recovers
    it up to the scale rho (eq. 3), the m34 method with m34 = 1 (eq. 10).

Radial distortion (eqs. 17-18)
------------------------------
The observed point p is the ideal one pulled towards the distortion center c by
lambda: ``(p - c) = (p_ideal - c) / lambda``, with
``lambda = 1 + sum_p kappa_p d^(2p)`` (q <= 3) and d^2 the squared radius of the
*observed* point in normalized coordinates (eq. 18). kappa is dimensionless.
"""

from __future__ import annotations

import enum

import numpy as np

__all__ = [
    "ImageAxes",
    "pixels_in_axes",
    "mirror_world",
    "WORLD_AXES",
    "DEFAULT_WIDTH_PX",
    "DEFAULT_HEIGHT_PX",
]

WORLD_AXES = ("X", "Y", "Z")

DEFAULT_WIDTH_PX = 768
DEFAULT_HEIGHT_PX = 576


class ImageAxes(str, enum.Enum):
    """Which way the image v axis points."""

    V_DOWN = "v-down"
    V_UP = "v-up"


def pixels_in_axes(pixels_px: np.ndarray, height_px: float, axes: ImageAxes | str) -> np.ndarray:
    """Convert pixels between the v-down frame and ``axes``.

    The map is its own inverse: v' = height - v for ``V_UP`` (the frame in which
    the lecture's K for the Oulu data comes out, to its 4 printed decimals).

    Parameters
    ----------
    pixels_px : (N, 2) array_like
        (u, v) in one frame.
    height_px : float
        Image height in pixels.
    axes : ImageAxes or str

    Returns
    -------
    (N, 2) ndarray
        (u, v) in the other frame (a copy).
    """
    out = np.array(pixels_px, dtype=float, copy=True)
    if ImageAxes(axes) is ImageAxes.V_UP:
        out[:, 1] = height_px - out[:, 1]
    return out


def mirror_world(points_world_mm: np.ndarray, axis: str | None) -> np.ndarray:
    """The rig's points with one world axis negated (``axis`` ``"X"``, ``"Y"`` or ``"Z"``; None: as
    given).

    A rig measured with left-handed axes (e.g. Z measured into the rig) pairs
    with a right-handed image only through a mirror: no rotation maps it, and
    the methods find det R = -1. Negating one axis makes the world frame
    right-handed again; the map is its own inverse.
    """
    out = np.array(points_world_mm, dtype=float, copy=True)
    if axis in (None, "", "none"):
        return out
    if axis not in WORLD_AXES:
        from .errors import CalibError

        raise CalibError(
            f"the world axis to mirror must be one of {', '.join(WORLD_AXES)}, got {axis!r}",
            parameter="mirror_world",
        )
    out[:, WORLD_AXES.index(axis)] *= -1.0
    return out
