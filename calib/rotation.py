"""Rotations: building R_cam_world from an orbit about the rig, and angles for display.

Frames as in :mod:`calib.conventions`. ``R_cam_world`` maps world coordinates
into the camera frame (x right, y down, z forward).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "matrix_from_rotvec",
    "rotvec_from_matrix",
    "euler_xyz_deg_from_matrix",
    "pose_from_orbit",
    "orthonormality_error",
    "nearest_rotation",
]


def matrix_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: the rotation by |w| radians about w / |w|.

    Parameters
    ----------
    rotvec : (3,) array_like
        Axis times angle, radians.

    Returns
    -------
    (3, 3) ndarray
    """
    w = np.asarray(rotvec, dtype=float)
    angle = float(np.linalg.norm(w))
    W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if angle < 1e-12:
        return np.eye(3) + W
    return np.eye(3) + np.sin(angle) / angle * W + (1.0 - np.cos(angle)) / angle**2 * (W @ W)


def rotvec_from_matrix(R: np.ndarray) -> np.ndarray:
    """The inverse of :func:`matrix_from_rotvec` (angle in [0, pi])."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_rotvec()


def euler_xyz_deg_from_matrix(R: np.ndarray) -> np.ndarray:
    """Extrinsic x-y-z Euler angles (degrees) of a rotation, for tables.

    ``R = Rz(c) @ Ry(b) @ Rx(a)``; returns (a, b, c).
    """
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(nearest_rotation(R)).as_euler("xyz", degrees=True)


def nearest_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation nearest (Frobenius) to R, or to each of a stack (..., 3, 3).

    A linear estimate's R is orthonormal only up to noise (m34's eq. 16 builds
    r1 and r2 separately). With R = U S V^T, the nearest rotation is
    U diag(1, 1, det(U V^T)) V^T (the last factor keeps det = +1).
    """
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=float))
    d = np.sign(np.linalg.det(U @ Vt))
    U = U.copy()
    U[..., :, 2] *= d[..., None]
    return U @ Vt


def pose_from_orbit(
    target_world_mm: np.ndarray,
    azimuth_deg: float,
    elevation_deg: float,
    distance_mm: float,
    roll_deg: float = 0.0,
    up_world: np.ndarray = (0.0, 0.0, 1.0),
    forward_world: np.ndarray = (1.0, 0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """A camera on a sphere about ``target_world_mm``, looking at it.

    With e1 = ``forward_world``, up = ``up_world`` and e2 = up x e1 (an
    orthonormal right-handed basis), the camera center is at
    ``target + distance (cos(el) (cos(az) e1 + sin(az) e2) + sin(el) up)``.
    The camera's z axis points at the target, its y axis (image down) points
    as far from ``up_world`` as it can, then it turns by ``roll_deg`` about its
    own z axis.

    Returns
    -------
    R_cam_world : (3, 3) ndarray
    t_cam_world_mm : (3,) ndarray
    """
    az, el, roll = np.radians([azimuth_deg, elevation_deg, roll_deg])
    target = np.asarray(target_world_mm, dtype=float)
    up = np.asarray(up_world, dtype=float)
    up = up / np.linalg.norm(up)
    e1 = np.asarray(forward_world, dtype=float)
    e1 = e1 - (e1 @ up) * up
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    direction = np.cos(el) * (np.cos(az) * e1 + np.sin(az) * e2) + np.sin(el) * up
    center = target + distance_mm * direction
    z = -direction
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking straight along up: any x will do
        x = np.cross(z, e1)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll), np.sin(roll)
    R_roll = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    R_cam_world = R_roll @ np.stack([x, y, z])
    return R_cam_world, -R_cam_world @ center


def orthonormality_error(R: np.ndarray) -> float:
    """max |R^T R - I|: zero for a rotation, the check a teacher shows."""
    R = np.asarray(R, dtype=float)
    return float(np.max(np.abs(R.T @ R - np.eye(3))))
