"""Uncertainty of a least-squares estimate from its Jacobian.

For residuals r(x) of 2n pixel coordinates with independent Gaussian noise of
standard deviation sigma per coordinate, the covariance of the least-squares
estimate is, to first order,

    Cov(x) = sigma^2 (J^T J)^-1,

J the Jacobian of r at the optimum. With sigma unknown it is estimated from the
residuals, sigma^2 = sum r^2 / (2n - p), p the number of free parameters. With
sigma known and J taken at the true parameters, sigma^2 (J^T J)^-1 is the
Cramer-Rao bound: no unbiased estimator has a smaller covariance.

Every function accepts stacked inputs (a leading trials axis), so that the
Monte Carlo study (:mod:`calib.study`) uses the same code as a solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Covariance",
    "inverse_normal_matrix",
    "covariance_from_jacobian",
    "predicted_covariance",
    "standard_deviations",
    "RANK_RTOL",
]

# A singular value of the column-normalised Jacobian below this fraction of the
# largest one counts as zero: that combination of parameters is not determined.
RANK_RTOL = 1e-10


@dataclass(frozen=True, eq=False)
class Covariance:
    """A covariance estimated from the residuals at the optimum.

    Attributes
    ----------
    covariance : (p, p) ndarray
        sigma^2 (J^T J)^-1.
    sigma_px : float
        The estimated noise per pixel coordinate, sqrt(sum r^2 / (2n - p)).
    dof : int
        Degrees of freedom, 2n - p.
    rank : int
        Rank of J (p when every parameter is determined).
    """

    covariance: np.ndarray
    sigma_px: float
    dof: int
    rank: int


def inverse_normal_matrix(jacobian: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J^T J)^-1 and the rank of J, for J of shape (..., m, p).

    The columns are scaled to unit norm first (J = J_s D), so the rank test
    does not depend on units (pixels per mm versus pixels per radian), and the
    inverse is taken through the SVD of J_s: (J^T J)^-1 = D^-1 V S^-2 V^T D^-1.
    Singular values below ``RANK_RTOL`` times the largest are dropped (a
    pseudo-inverse): the parameters they mix are reported as undetermined by
    the rank.
    """
    J = np.asarray(jacobian, dtype=float)
    scale = np.linalg.norm(J, axis=-2)
    scale = np.where(scale > 0, scale, 1.0)
    try:
        _, s, Vt = np.linalg.svd(J / scale[..., None, :], full_matrices=False)
    except np.linalg.LinAlgError:
        # LAPACK gives up on a J with non-finite or hopelessly scaled entries (a fit run off to a
        # camera at 1e17 px): nothing is determined there, so NaN and rank 0, one matrix at a time.
        if J.ndim == 2 or J.shape[0] == 0:
            return np.full(J.shape[:-2] + (J.shape[-1],) * 2, np.nan), np.zeros(J.shape[:-2], int)
        parts = [inverse_normal_matrix(Ji) for Ji in J]
        return np.stack([inv for inv, _ in parts]), np.stack([rank for _, rank in parts])
    keep = s > RANK_RTOL * s[..., :1]
    inv_s2 = np.where(keep, 1.0 / np.where(keep, s, 1.0) ** 2, 0.0)
    inner = np.einsum("...ki,...k,...kj->...ij", Vt, inv_s2, Vt)
    return inner / scale[..., :, None] / scale[..., None, :], keep.sum(axis=-1)


def covariance_from_jacobian(jacobian: np.ndarray, residuals: np.ndarray) -> Covariance:
    """sigma^2 (J^T J)^-1 with sigma^2 = sum r^2 / (m - p), at an optimum.

    Parameters
    ----------
    jacobian : (m, p) array_like
        d residuals / d free parameters (m = 2n pixel coordinates).
    residuals : (m,) array_like
    """
    J = np.asarray(jacobian, dtype=float)
    r = np.asarray(residuals, dtype=float).ravel()
    m, p = J.shape
    dof = m - p
    sigma2 = float(r @ r) / dof if dof > 0 else float("nan")
    inv, rank = inverse_normal_matrix(J)
    return Covariance(sigma2 * inv, float(np.sqrt(sigma2)), int(dof), int(rank))


def predicted_covariance(jacobian: np.ndarray, sigma_px) -> np.ndarray:
    """sigma^2 (J^T J)^-1 for a known noise level (the Cramer-Rao bound at the truth).

    Parameters
    ----------
    jacobian : (..., m, p) array_like
    sigma_px : float or (...) array_like
        Standard deviation of the noise per pixel coordinate.
    """
    inv, _ = inverse_normal_matrix(jacobian)
    s = np.asarray(sigma_px, dtype=float)
    return (s**2)[..., None, None] * inv


def standard_deviations(covariance: np.ndarray, names) -> dict[str, float]:
    """One standard deviation per parameter by name; theta also in degrees (``theta_deg``)."""
    sd = np.sqrt(np.maximum(np.diag(np.asarray(covariance, dtype=float)), 0.0))
    out = {str(n): float(s) for n, s in zip(names, sd)}
    if "theta" in out:
        out["theta_deg"] = float(np.degrees(out["theta"]))
    return out
