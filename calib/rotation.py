"""Rotations: building R_cam_world from an orbit about the rig, and angles for display.

Frames as in :mod:`calib.conventions`. ``R_cam_world`` maps world coordinates
into the camera frame (x right, y down, z forward).
"""

from __future__ import annotations

import math

import numpy as np

from .vectors import cross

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
    """The inverse of :func:`matrix_from_rotvec` (angle in [0, pi]), by way of the unit quaternion.

    The quaternion (x, y, z, w) is read from the largest of R's diagonal
    entries and its trace (Markley's choice: the one component that cannot be
    small, then the others from sums and differences of off-diagonal pairs),
    normalized, and taken with w >= 0; then angle = 2 atan2(|(x, y, z)|, w) and
    w_vec = angle (x, y, z) / sin(angle / 2), with the series of
    angle / sin(angle / 2) below 1e-3 rad. That is scipy's
    ``Rotation.from_matrix(R).as_rotvec()`` to rounding (a test compares), in
    plain floats for one matrix: 4 us instead of scipy's 45 (the lab asks a
    few times per update).

    Parameters
    ----------
    R : (3, 3) array_like
        A rotation (a matrix near one gives the rotation of its quaternion).

    Returns
    -------
    (3,) ndarray
        Axis times angle, radians.
    """
    m = np.asarray(R, dtype=float).tolist()
    trace = m[0][0] + m[1][1] + m[2][2]
    diagonal = (m[0][0], m[1][1], m[2][2])
    if trace >= max(diagonal):
        q = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1.0 + trace]
    else:
        i = diagonal.index(max(diagonal))
        j, k = (i + 1) % 3, (i + 2) % 3
        q = [0.0, 0.0, 0.0, m[k][j] - m[j][k]]
        q[i], q[j], q[k] = 1.0 - trace + 2.0 * m[i][i], m[j][i] + m[i][j], m[k][i] + m[i][k]
    norm = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[3] < 0 else 1.0  # the angle in [0, pi]
    x, y, z, w = (sign * c / norm for c in q)
    angle = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), w)
    scale = 2.0 + angle**2 / 12.0 + 7.0 * angle**4 / 2880.0 if angle <= 1e-3 else angle / math.sin(angle / 2.0)
    return np.array([scale * x, scale * y, scale * z])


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
    e2 = cross(up, e1)
    direction = np.cos(el) * (np.cos(az) * e1 + np.sin(az) * e2) + np.sin(el) * up
    center = target + distance_mm * direction
    z = -direction
    x = cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking straight along up: any x will do
        x = cross(z, e1)
    x /= np.linalg.norm(x)
    y = cross(z, x)
    c, s = np.cos(roll), np.sin(roll)
    R_roll = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    R_cam_world = R_roll @ np.stack([x, y, z])
    return R_cam_world, -R_cam_world @ center


def orthonormality_error(R: np.ndarray) -> float:
    """max |R^T R - I|: zero for a rotation, the check a teacher shows."""
    R = np.asarray(R, dtype=float)
    return float(np.max(np.abs(R.T @ R - np.eye(3))))
