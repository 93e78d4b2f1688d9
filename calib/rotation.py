"""Rotations: building R_cam_world from an orbit about the rig, and angles for display.

Frames as in :mod:`calib.conventions`. ``R_cam_world`` maps world coordinates
into the camera frame (x right, y down, z forward).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "matrix_from_rotvec",
    "rotvec_from_matrix",
    "cross_matrix",
    "left_jacobian",
    "matrix_and_left_jacobian",
    "euler_xyz_deg_from_matrix",
    "pose_from_orbit",
    "orthonormality_error",
    "nearest_rotation",
]


# Below this angle (rad) Rodrigues' coefficients and the left Jacobian's take their Taylor
# series: a - sin a loses digits to cancellation (the series' next term is a^6 / 362880, far
# below rounding there).
_SMALL_ANGLE = 1e-3


def matrix_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: the rotation by a = |w| radians about w / |w|.

    R = I + (sin a / a) [w]_x + ((1 - cos a) / a^2) [w]_x^2, near a = 0 by the
    coefficients' series (1 - a^2/6 + a^4/120, 1/2 - a^2/24 + a^4/720). The same
    matrix as scipy's ``Rotation.from_rotvec(w).as_matrix()`` (a test compares),
    without its conversions through a quaternion: refine's model asks for it at every
    evaluation.

    Parameters
    ----------
    rotvec : (3,) or (..., 3) array_like
        Axis times angle, radians.

    Returns
    -------
    (3, 3) or (..., 3, 3) ndarray
    """
    W, (c0, c1, _) = _cross_matrix_and_coefficients(rotvec)
    return np.eye(3) + c0 * W + c1 * (W @ W)


def rotvec_from_matrix(R: np.ndarray) -> np.ndarray:
    """The inverse of :func:`matrix_from_rotvec`, angle in [0, pi] (by scipy).

    Parameters
    ----------
    R : (3, 3) array_like
        A rotation (a matrix near one gives the rotation of its quaternion).

    Returns
    -------
    (3,) ndarray
        Axis times angle, radians.
    """
    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_rotvec()


def _cross_matrix_and_coefficients(rotvec):
    """[w]_x and sin a / a, (1 - cos a) / a^2, (a - sin a) / a^3 (a = |w|), shaped (..., 1, 1).

    Near a = 0 the coefficients' series (only where needed: refine's model asks at every
    evaluation); 1 - cos a = 2 sin^2(a/2) has no cancellation.
    """
    w = np.asarray(rotvec, dtype=float)
    a = np.sqrt(np.sum(w * w, axis=-1))
    small = a < _SMALL_ANGLE
    b = np.where(small, 1.0, a) if small.any() else a  # a where the closed forms are used
    sin_b = np.sin(b)
    c0, c1, c2 = sin_b / b, 2.0 * np.sin(b / 2) ** 2 / b**2, (b - sin_b) / b**3
    if small.any():
        c0 = np.where(small, 1.0 - a**2 / 6.0 + a**4 / 120.0, c0)
        c1 = np.where(small, 0.5 - a**2 / 24.0 + a**4 / 720.0, c1)
        c2 = np.where(small, 1.0 / 6.0 - a**2 / 120.0 + a**4 / 5040.0, c2)
    return cross_matrix(w), tuple(np.asarray(c)[..., None, None] for c in (c0, c1, c2))


def cross_matrix(v: np.ndarray) -> np.ndarray:
    """[v]_x, the matrix with [v]_x a = v x a, for a (3,) vector or a stack (..., 3)."""
    v = np.asarray(v, dtype=float)
    W = np.zeros(v.shape + (3,))
    W[..., 0, 1], W[..., 0, 2], W[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    W[..., 1, 0], W[..., 2, 0], W[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return W


def left_jacobian(rotvec: np.ndarray) -> np.ndarray:
    """J_l(w), with exp([w + dw]_x) = exp([J_l(w) dw]_x) exp([w]_x) to first order.

    J_l = I + (1 - cos a) / a^2 [w]_x + (a - sin a) / a^3 [w]_x^2, a = |w|; near a = 0
    the coefficients' series (1/2 - a^2/24 + a^4/720, 1/6 - a^2/120 + a^4/5040).
    So d(R X) / dw = -[R X]_x J_l(w) for R = exp([w]_x).

    Parameters
    ----------
    rotvec : (3,) or (..., 3) array_like

    Returns
    -------
    (3, 3) or (..., 3, 3) ndarray
    """
    W, (_, c1, c2) = _cross_matrix_and_coefficients(rotvec)
    return np.eye(3) + c1 * W + c2 * (W @ W)


def matrix_and_left_jacobian(rotvec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`matrix_from_rotvec` and :func:`left_jacobian` together, from one [w]_x and [w]_x^2."""
    W, (c0, c1, c2) = _cross_matrix_and_coefficients(rotvec)
    W2 = W @ W
    return np.eye(3) + c0 * W + c1 * W2, np.eye(3) + c1 * W + c2 * W2


def euler_xyz_deg_from_matrix(R: np.ndarray) -> np.ndarray:
    """Extrinsic x-y-z Euler angles (degrees) of a rotation, for tables.

    ``R = Rz(c) @ Ry(b) @ Rx(a)``; returns (a, b, c).
    """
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
