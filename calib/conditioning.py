"""Is the principal point resolved? A one-line warning when the camera is too far for it.

Far from the rig (its depth small against the distance) a camera images it
almost affinely: every ray is nearly parallel, and the perspective that fixes
u0 and v0 (eq. 2's third row m3) fades below the noise. The solve still
returns numbers: a camera at 1e6 mm with the rig filling the image gives u0
off by 40 to 100 px, with nothing said.

How far is too far follows from first-order error propagation, as for refine's
sigma (:mod:`calib.uncertainty`): with J the Jacobian of the 2n pixel
coordinates with respect to the pinhole camera's 11 parameters (alpha, beta,
theta, u0, v0, the rotation vector, t), at the estimated camera,

    Cov = sigma^2 (J^T J)^-1,

and the principal point is unresolved when sqrt(Cov[u0, u0]) or
sqrt(Cov[v0, v0]) exceeds a fraction of the image's larger side
(:data:`MAX_FRACTION`). The noise sigma is the caller's (the residuals' RMS per
coordinate), as it is: noise-free data fix the principal point of any camera
with some perspective, and a warning there would be false (issue 24).

:func:`judgement` is the one call of every front end (the command line, its
JSON, the lab): the method's own warnings and plausibility review
(:mod:`calib.methods.plausibility`: the focal length's spread, the rig's shape),
then this principal-point check where the method estimates u0, v0, its cause
named from the rig's geometry.

Only two entries of (J^T J)^-1 are needed, so it is taken from the 11 x 11
normal matrix of the column-scaled J_s = J D^-1 (D the column norms, the
scaling of :func:`calib.uncertainty.inverse_normal_matrix`): its eigenvalues
are the squared singular values of J_s, so with the smallest above
:data:`NORMAL_EQUATIONS_RTOL` times the largest (J_s's condition number below
1e4; the lab's are below 2e3) J has full rank and the inverse of the normal
matrix loses at most ~1e-8 of its digits to rounding. Otherwise the SVD of J
decides, with its pseudo-inverse where J is rank-deficient
(:func:`calib.uncertainty.inverse_normal_matrix`).

With many points the check is screened on a subset first: leaving points out
can only lose information (a subset's J^T J is below the whole's in the
Loewner order, so the diagonal of its inverse is above), so a subset that
already resolves the principal point settles it without the whole Jacobian;
only a subset that does not (or whose J is rank-deficient, where the
pseudo-inverse promises nothing) is followed by the whole. The check's cost
is mostly fixed (about 0.26 ms on the subset, 0.34 ms on all of 512 points,
0.47 ms on 1024, 1.8 ms on 5000), so below :data:`SCREEN_FROM_POINTS` the
subset would save little when it settles the check and cost a second
Jacobian when it does not (a far camera, half the time in a classroom's
benchmark): there the whole is taken at once. The lab asks at every update
of a drag.
"""

from __future__ import annotations

import numpy as np

from .camera import Camera
from .uncertainty import inverse_normal_matrix

__all__ = [
    "judgement",
    "principal_point_warning",
    "principal_point_sigma_px",
    "MAX_FRACTION",
    "SCREEN_POINTS",
    "SCREEN_FROM_POINTS",
    "NORMAL_EQUATIONS_RTOL",
]

# One standard deviation of u0 or v0 above 2 % of the image (15 px at 768) is no longer a
# measurement.
MAX_FRACTION = 0.02
# About this many points (evenly spread over the given order) screen the check (module docstring)...
SCREEN_POINTS = 64
# ... from this many points on; below, the whole Jacobian costs less than twice the subset's.
SCREEN_FROM_POINTS = 16 * SCREEN_POINTS
# The smallest eigenvalue of the column-scaled J^T J above this fraction of the largest: full rank,
# and
# its inverse accurate to ~1e-8 (module docstring); below, the SVD of J decides.
NORMAL_EQUATIONS_RTOL = 1e-8


def _jacobian(camera: Camera, points_world_mm: np.ndarray) -> np.ndarray:
    """d pixels / d (alpha, beta, theta, u0, v0, omega, t) of the pinhole camera, (2n, 11).

    refine's analytic Jacobian (:func:`calib.methods.refine.jacobian_at`, q = 0)
    at the nearest rotation (a linear R is orthonormal only up to noise). The
    marginal variance of u0, v0 does not depend on how the rotation is
    parametrized.
    """
    from .methods import refine

    if np.linalg.det(camera.R_cam_world) <= 0:  # a mirrored pairing: no rotation, no covariance
        return np.full((2 * len(points_world_mm), 11), np.nan)
    return refine.jacobian_at(camera, points_world_mm, 0)


def principal_point_sigma_px(
    camera: Camera, points_world_mm, sigma_px: float
) -> tuple[float, float]:
    """First-order standard deviations of (u0, v0) for noise ``sigma_px`` per coordinate (floored
    at quantization).

    Parameters
    ----------
    camera : Camera
        The estimated camera (its pinhole part is used).
    points_world_mm : (N, 3) array_like
        The points the estimate used.
    sigma_px : float
        Noise per pixel coordinate (e.g. the residuals' RMS / sqrt(2)).
    """
    sd_u0, sd_v0, _ = _principal_point_sd(camera, points_world_mm, sigma_px)
    return sd_u0, sd_v0


def _noise(sigma_px: float) -> float:
    return float(sigma_px) if np.isfinite(sigma_px) and sigma_px > 0 else 0.0


def _principal_point_sd(
    camera: Camera, points_world_mm, sigma_px: float
) -> tuple[float, float, int]:
    """(sd u0, sd v0, rank of J): sigma^2 (J^T J)^-1's diagonal at u0, v0 (a pseudo-inverse where J
    is deficient)."""
    X = np.asarray(points_world_mm, dtype=float)
    J = _jacobian(camera, X)
    if not np.all(
        np.isfinite(J)
    ):  # a mirrored pairing, or points at the camera: nothing to propagate
        return float("nan"), float("nan"), 0
    variances, rank = _principal_point_variances(J)
    sd = _noise(sigma_px) * np.sqrt(np.maximum(variances, 0.0))
    return float(sd[0]), float(sd[1]), int(rank)


def _principal_point_variances(J: np.ndarray) -> tuple[np.ndarray, int]:
    """(J^T J)^-1 at (u0, u0) and (v0, v0), and the rank of J (2n, 11).

    With N = J^T J, D = diag(N)^(1/2) (the column norms of J) and
    N_s = D^-1 N D^-1 (unit diagonal), (J^T J)^-1 = D^-1 N_s^-1 D^-1. The
    eigenvalues of N_s are the squared singular values of J D^-1: with the
    smallest above :data:`NORMAL_EQUATIONS_RTOL` times the largest, N_s is
    inverted directly; otherwise (nearly deficient, or a zero column) the SVD
    of :func:`calib.uncertainty.inverse_normal_matrix` decides.
    """
    N = J.T @ J
    d = np.sqrt(np.diag(N))
    if np.all(d > 0):
        Ns = N / d[:, None] / d[None, :]
        eigenvalues = np.linalg.eigvalsh(Ns)  # ascending
        if eigenvalues[0] > NORMAL_EQUATIONS_RTOL * eigenvalues[-1]:
            inv = np.linalg.inv(Ns)
            return np.array([inv[3, 3], inv[4, 4]]) / d[3:5] ** 2, J.shape[1]
    inv, rank = inverse_normal_matrix(J)
    return np.array([inv[3, 3], inv[4, 4]]), int(rank)


def judgement(derivation, points_world_mm, sigma_px: float | None = None) -> list[str]:
    """Every warning of ``derivation``, then the principal point's where it applies.

    Parameters
    ----------
    derivation : Derivation
        From :func:`calib.methods.solve` (its plausibility review done).
    points_world_mm : (N, 3) array_like
        The points it was solved from.
    sigma_px : float, optional
        Noise per pixel coordinate; default the residuals' RMS / sqrt(2).

    Returns
    -------
    list of str
        Radial fixes u0, v0 at its distortion center: they are not estimated, so not judged.
    """
    said = list(derivation.warnings)
    est = derivation.estimate
    if derivation.method == "radial":
        return said
    sigma = est.rms_px / np.sqrt(2.0) if sigma_px is None else sigma_px
    line = principal_point_warning(est.camera, points_world_mm, sigma)
    return said + ([] if line is None else [line])


def principal_point_warning(camera: Camera, points_world_mm, sigma_px: float) -> str | None:
    """A one-line warning when u0, v0 are not resolved by these points at this noise, else None.

    Parameters
    ----------
    camera : Camera
        The estimated camera, with its image size.
    points_world_mm : (N, 3) array_like
    sigma_px : float
        Noise per pixel coordinate.

    Returns
    -------
    str or None
    """
    limit = MAX_FRACTION * max(camera.width_px, camera.height_px)
    X = np.asarray(points_world_mm, dtype=float)
    if len(X) >= SCREEN_FROM_POINTS:
        sd_u0, sd_v0, rank = _principal_point_sd(camera, X[:: len(X) // SCREEN_POINTS], sigma_px)
        if (
            rank == 11 and max(sd_u0, sd_v0) <= limit
        ):  # resolved by a subset: by all the more (docstring)
            return None
    sd_u0, sd_v0 = principal_point_sigma_px(camera, X, sigma_px)
    if (
        not max(sd_u0, sd_v0) > limit
    ):  # NaN (an undetermined fit) is left to the method's own warnings
        return None
    return (
        f"the principal point is not resolved: u0 and v0 are known only to ±{sd_u0:.3g} and "
        f"±{sd_v0:.3g} px (1 sigma at {_noise(sigma_px):.2g} px noise; more than "
        f"{MAX_FRACTION:.0%} of the image): {_why_unresolved(camera, X)}"
    )


def _why_unresolved(camera: Camera, X: np.ndarray) -> str:
    """The cause of an unresolved principal point that holds for this rig and view, in words."""
    from .methods.plausibility import rig_geometry

    geometry = rig_geometry(X, camera)
    if geometry.affine:
        return (f"the rig's depth is too small against its distance for perspective to fix them "
                f"(it varies by {100 * geometry.depth_ratio:.2g} % of the distance); bring the "
                "camera closer or use a deeper rig")
    causes = geometry.causes()
    if causes:
        return "; ".join(causes)
    return "these points and this noise do not fix them; use more points spread over the image"
