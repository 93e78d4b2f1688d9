"""The teaching moments: what a lab's result means, said in the lecture's terms.

Pure functions of what was computed: the observations, the derivation, or the
:class:`calib.errors.CalibError` a method raised. A failure carries its own
evidence (``TooFewPointsError.evidence`` holds ``needed`` and ``got``;
``DegenerateRigError.evidence`` the ``kind`` and the relative singular values
of the method's system), so nothing here recomputes a failed step.

>>> from calib.errors import TooFewPointsError
>>> failure_moments("m34", TooFewPointsError("too few", evidence={"needed": 6, "got": 5}))[0][-62:]
"needs at least 6 points; only 5 are used. Raise 'points used'."
"""

from __future__ import annotations

import numpy as np

from calib.camera import Camera
from calib.derivation import Derivation
from calib.errors import CalibError, DegenerateRigError, TooFewPointsError
from calib.observations import Observations

from .state import LabState

__all__ = ["NOT_INVERTIBLE", "observation_moments", "failure_moments", "success_moments",
           "radial_fraction"]

# A radial residual pattern is reported when the RMS exceeds what the noise alone explains by
# this factor (the noise alone gives about sqrt(2) sigma per point) plus a floor for sigma = 0.
_DISTORTION_RMS_FACTOR = 1.5
_DISTORTION_RMS_FLOOR_PX = 0.1
# Fewer points than this leave few equations beyond the 11 unknowns: say so when noisy.
_FEW_POINTS = 12
# Singular values below this fraction of the largest count as "collapsed". In Hartley's frame the
# units of X and u, v drop out: a real rig's smallest ones stay near 1e-2.
_COLLAPSED_REL = 1e-6
# How many of the smallest singular values a moment quotes.
_QUOTED = 5

NOT_INVERTIBLE = ("Eq. (17) must be invertible across the image: each observed point needs exactly "
                  "one ideal point, so lambda(d) d must keep increasing out to the image corners. "
                  "Make kappa smaller (or of the other sign).")


def observation_moments(obs: Observations) -> list[str]:
    """The points left out (behind the camera, outside the image), and a camera looking away."""
    out = list(obs.messages())
    if obs.behind.all():
        out.append("The camera looks away from the rig: every point is behind it (z <= 0). "
                   "Turn the camera back with azimuth and elevation.")
    return out


def _system(method: str) -> tuple[str, tuple[str, ...]]:
    """The homogeneous system a method solves, and its blocks: P of eq. (2), or radial's Q of eq. (20)."""
    if method == "radial":
        return "Q (eq. 20)", ("m1", "m2")
    return "P (eq. 2)", ("m1", "m2", "m3")


def _singular_values(method: str, rel) -> tuple[str, int]:
    """'the smallest singular values of P ... are ...' and how many collapsed."""
    rel = np.asarray(rel, dtype=float)
    tail = ", ".join(f"{x:.1e}" for x in rel[-_QUOTED:])
    system = _system(method)[0]
    return (f"the smallest singular values of {system} (normalized, relative to the largest) are {tail}",
            int(np.sum(rel < _COLLAPSED_REL)))


def _planar(method: str, evidence: dict) -> str:
    system, blocks = _system(method)
    which = ", of ".join(blocks[:-1]) + f" or of {blocks[-1]}"
    why = (f"the plane's equation n.X = d placed in the block of {which} solves {system} exactly, "
           f"whatever the camera, so m is not unique")
    if "singular_values_relative" not in evidence:
        return f"A planar rig: {why}. Use a rig with two faces."
    values, k = _singular_values(method, evidence["singular_values_relative"])
    nth = {2: "third", 3: "fourth"}[len(blocks)]
    return (f"A planar rig: {values}. {k} of them collapse to zero: {why} "
            f"(with exact data the camera's own m is a {nth}). Use a rig with two faces.")


def _collinear(method: str, evidence: dict) -> str:
    return ("A collinear rig: the points lie on one line, and the camera can turn about it without "
            "moving their images, so no method can fix it. Use points spread in 3D.")


def _not_unique(method: str, evidence: dict) -> str:
    system = _system(method)[0]
    said = f"{system} has more than one null vector"
    if "singular_values_relative" in evidence:
        values, k = _singular_values(method, evidence["singular_values_relative"])
        said = f"{values}: {k} collapse to zero, so {said}"
    return (f"The rig does not fix the camera: {said}, and m is not unique. "
            "Spread the points over more of the rig (several faces and depths).")


_DEGENERATE = {"planar": _planar, "collinear": _collinear, "not-unique": _not_unique}
_WHY_POINTS = {"radial": "Each point gives one equation (eq. 20) for the 8 entries of m1 and m2"}
_WHY_POINTS_LINEAR = "Each point gives two equations (eq. 2) and M has 11 unknowns up to scale"


def failure_moments(method: str, error: CalibError) -> list[str]:
    """Why ``method`` could not run, in the lecture's terms, from the evidence ``error`` carries."""
    evidence = error.evidence
    if isinstance(error, TooFewPointsError) and {"needed", "got"} <= evidence.keys():
        why = _WHY_POINTS.get(method, _WHY_POINTS_LINEAR)
        return [f"{why}, so {method} needs at least {evidence['needed']} points; "
                f"only {evidence['got']} are used. Raise 'points used'."]
    if isinstance(error, DegenerateRigError) and evidence.get("kind") in _DEGENERATE:
        return [_DEGENERATE[evidence["kind"]](method, evidence)]
    return []


def success_moments(state: LabState, camera: Camera, obs: Observations, derivation: Derivation,
                    observed_px: np.ndarray, reprojected_px: np.ndarray) -> list[str]:
    """What a synthetic lab's estimate shows: distortion absorbed, outliers, few points, skew, exact data."""
    out = []
    rms = float(derivation.estimate.rms_px)
    noise_rms = np.sqrt(2.0) * state.sigma_px
    unexplained = rms > _DISTORTION_RMS_FACTOR * noise_rms + _DISTORTION_RMS_FLOOR_PX
    if camera.kappa and not any(derivation.estimate.camera.kappa) and unexplained:
        frac = radial_fraction(observed_px - reprojected_px, observed_px, camera.distortion_center_px)
        kappa = ", ".join(f"{k:g}" for k in camera.kappa)
        out.append(f"Radial distortion (kappa = {kappa}) is absorbed by a linear method: its model has no "
                   f"kappa. The residuals point along rays from the image center ({frac:.0%} of their "
                   f"energy is radial) and the RMS, {rms:.2f} px, is far above the noise "
                   f"({noise_rms:.2f} px). Try a method that estimates kappa (eqs. 17-28).")
    if state.outlier_fraction > 0 and obs.outlier.any():
        out.append(f"{int(obs.outlier.sum())} outlier(s) with errors of 5-50 px pull the least-squares "
                   "solution: every point counts with the square of its residual.")
    n = len(observed_px)
    if n < _FEW_POINTS and state.sigma_px > 0:
        out.append(f"Only {n} points: {2 * n} equations for 11 unknowns, so the noise is barely averaged "
                   "out. Compare the errors with 'points used' at its maximum.")
    if state.method == "m34" and abs(state.theta_deg - 90.0) > 0.05:
        out.append(f"The m34 decomposition (eqs. 13-16) assumes no skew (theta = 90 deg); the true theta "
                   f"is {state.theta_deg:g} deg, so its alpha, u0 and R absorb the skew.")
    if state.sigma_px == 0 and not camera.kappa and state.outlier_fraction == 0:
        out.append("No noise: the data fit M exactly, so the smallest singular value and the RMS are at "
                   "rounding level and every parameter is recovered to many digits.")
    out += list(derivation.warnings)
    return out


def radial_fraction(residuals_px: np.ndarray, observed_px: np.ndarray, center_px: np.ndarray) -> float:
    """Share of the residuals' squared length along the rays from ``center_px`` (1: purely radial)."""
    d = observed_px - center_px
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    unit = np.divide(d, norm, out=np.zeros_like(d), where=norm > 0)
    radial = np.sum(residuals_px * unit, axis=1)
    total = float(np.sum(residuals_px**2))
    return float(np.sum(radial**2) / total) if total > 0 else 0.0
