"""The teaching moments: what a lab's result means, said in the lecture's terms.

Pure functions of what was computed: the observations, the derivation, or the
:class:`calib.errors.CalibError` a method raised. A failure carries its own
evidence (``TooFewPointsError.evidence`` holds ``needed`` and ``got``;
``DegenerateRigError.evidence`` the ``kind`` and the relative singular values
of the method's system), so nothing here recomputes a failed step.

>>> from calib.errors import TooFewPointsError
>>> failure_moments("m34", TooFewPointsError("too few", evidence={"needed": 6, "got": 5}),
...                 5)[0][-62:]
"needs at least 6 points; only 5 are used. Raise 'points used'."
"""

from __future__ import annotations

import numpy as np

from calib.camera import Camera
from calib.conditioning import judgement
from calib.conventions import ImageAxes
from calib.decompose import MIRRORED_PAIRING
from calib.derivation import Derivation
from calib.errors import CalibError, DegenerateRigError, TooFewPointsError
from calib.observations import Observations, facing_away

from .state import LabState

__all__ = ["NOT_INVERTIBLE", "observation_moments", "failure_moments", "success_moments",
           "file_moments", "radial_fraction", "PLANAR_PLAIN", "PLANAR_AT_FULL_DEPTH",
           "CENTER_FAR_PX", "ROUNDING_RMS_PX"]

# A radial residual pattern is reported when the RMS exceeds what the noise alone explains by
# this factor (the noise alone gives about sqrt(2) sigma per point) plus a floor for sigma = 0.
_DISTORTION_RMS_FACTOR = 1.5
_DISTORTION_RMS_FLOOR_PX = 0.1
# Residuals below this RMS are rounding: their direction says nothing.
ROUNDING_RMS_PX = 1e-6
# Fewer points than this leave few equations beyond the 11 unknowns: say so when noisy.
_FEW_POINTS = 12
# Singular values below this fraction of the largest count as "collapsed". In Hartley's frame the
# units of X and u, v drop out: a real rig's smallest ones stay near 1e-2.
_COLLAPSED_REL = 1e-6
# The standard deviation of one point's radial share of noise (cos^2 of a uniform angle): over n
# points the share is 50 % within 3 of these / sqrt(n), beyond which distortion shows.
_SHARE_SD_PER_POINT = float(np.sqrt(1.0 / 8.0))
# How many of the smallest singular values a moment quotes.
_QUOTED = 5
# radial's assumed distortion center this far (px) from the principal point biases kappa and alpha
# visibly: the default camera's 16 px (image center against (372, 277)) costs alpha 2.3 %.
CENTER_FAR_PX = 5.0

# The planar rig's lesson in one plain sentence, before the singular values that prove it.
PLANAR_PLAIN = ("All the dots lie on one plane, and then many different cameras explain this image "
                "equally well: the method cannot choose one. Use a rig with two faces (or raise "
                "'rig depth').")
# The same where 'rig depth' is already at its maximum (a planar scene): raising it cannot help.
PLANAR_AT_FULL_DEPTH = PLANAR_PLAIN.replace(" (or raise 'rig depth')", "")

NOT_INVERTIBLE = ("Eq. (17) must be invertible across the image: each observed point needs exactly "
                  "one ideal point, so lambda(d) d must keep increasing out to the image corners. "
                  "Make kappa smaller (or of the other sign).")


def observation_moments(obs: Observations, camera: Camera | None = None, rig=None) -> list[str]:
    """The points left out (behind the camera, outside the image), a camera looking away, dots seen
    through a plate.

    A dot on a plate that faces away from the camera is still given to the
    method (the lessons use such views), but the status says that a real
    camera would not see it: the plate is opaque.
    """
    out = list(obs.messages())
    normals = getattr(rig, "normals_world", None)
    if camera is not None and normals is not None:
        through = int(np.sum(obs.visible & facing_away(camera, obs.points_world_mm, normals)))
        if through:
            out.append(f"{through} of the dots used are on the back of a plate that faces away "
                       "from the camera: a real camera would not see them through the opaque plate "
                       "(the synthetic one does). Turn the camera toward the printed side.")
    if obs.behind.all():
        out.append("The camera looks away from the rig: every point is behind it (z <= 0). "
                   "Turn the camera back with azimuth and elevation.")
    return out


def _system(method: str) -> tuple[str, tuple[str, ...]]:
    """The homogeneous system a method solves, and its blocks: P of eq. (2), or radial's Q of eq.
    (20)."""
    if method == "radial":
        return "Q (eq. 20)", ("m1", "m2")
    return "P (eq. 2)", ("m1", "m2", "m3")


def _singular_values(method: str, rel) -> tuple[str, int]:
    """'the smallest singular values of P ... are ...' and how many collapsed."""
    rel = np.asarray(rel, dtype=float)
    tail = ", ".join(f"{x:.1e}" for x in rel[-_QUOTED:])
    system = _system(method)[0]
    return (f"the smallest singular values of {system} (normalized, relative to the largest) are "
            f"{tail}",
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


def failure_moments(method: str, error: CalibError, max_points: int = 0,
                    rig_depth: float = 0.0) -> list[str]:
    """Why ``method`` could not run, in the lecture's terms, from the evidence ``error`` carries.

    ``max_points`` is the 'points used' control (0: all), so that the advice for
    too few points says where more can come from.
    """
    evidence = error.evidence
    if isinstance(error, TooFewPointsError) and {"needed", "got"} <= evidence.keys():
        why = _WHY_POINTS.get(method, _WHY_POINTS_LINEAR)
        return [f"Too few points: {why}, so {method} needs at least {evidence['needed']} points; "
                f"only {evidence['got']} are used. "
                f"{_more_points(max_points, int(evidence['got']))}"]
    if isinstance(error, DegenerateRigError) and evidence.get("kind") in _DEGENERATE:
        said = _DEGENERATE[evidence["kind"]](method, evidence)
        plain = PLANAR_AT_FULL_DEPTH if rig_depth >= 1.0 else PLANAR_PLAIN
        return [plain, said] if evidence["kind"] == "planar" else [said]
    return []


def all_points_used(max_points: int, n_used: int) -> bool:
    """Whether 'points used' is at its maximum (0: all; fewer used than allowed: all there are)."""
    return max_points == 0 or n_used < max_points


def _more_points(max_points: int, n_used: int) -> str:
    """Where more points come from: the 'points used' slider, or (at its maximum) the camera."""
    if not all_points_used(max_points, n_used):
        return "Raise 'points used'."
    return ("Every point in view is already used: bring more of the rig into the image "
            "(move the camera back, or lower alpha), or choose a rig with more dots.")


def success_moments(state: LabState, camera: Camera, obs: Observations, derivation: Derivation,
                    observed_px: np.ndarray, reprojected_px: np.ndarray,
                    points_world_mm: np.ndarray | None = None) -> list[str]:
    """What a synthetic lab's estimate shows: distortion absorbed or hidden, outliers, few points,
    skew, exact data."""
    out = _distortion_moments(state, camera, derivation, observed_px, reprojected_px)
    if state.outlier_fraction > 0 and obs.outlier.any():
        out.append(f"{int(obs.outlier.sum())} outlier(s) with errors of 5-50 px pull the "
                   "least-squares solution: every point counts with the square of its residual.")
    n = len(observed_px)
    if n < _FEW_POINTS and state.sigma_px > 0:
        compare = ("Compare the errors with 'points used' at its maximum."
                   if not all_points_used(state.max_points, n)
                   else "Every point in view is used: bring more of the rig into the image to "
                        "average more.")
        out.append(f"Only {n} points: {2 * n} equations for 11 unknowns, so the noise is barely "
                   "averaged out. "
                   + compare)
    if state.method == "m34" and abs(state.theta_deg - 90.0) > 0.05:
        out.append("The m34 decomposition (eqs. 13-16) assumes no skew (theta = 90 deg); the true "
                   f"theta is {state.theta_deg:g} deg, so its alpha, u0 and R absorb the skew.")
    if state.sigma_px == 0 and not camera.kappa and state.outlier_fraction == 0:
        out.append("No noise: the data fit M exactly, so the smallest singular value and the RMS "
                   "are at rounding level and every parameter is recovered to many digits.")
    truth_pp = _principal_point_in_axes(state, camera)
    out += _center_moments(derivation, truth_pp, "the true principal point")
    out += _conditioning_moments(derivation, points_world_mm, state.sigma_px)
    out += list(derivation.warnings)
    return out


def file_moments(state: LabState, derivation: Derivation, points_world_mm: np.ndarray,
                 observed_px: np.ndarray, reprojected_px: np.ndarray) -> list[str]:
    """What an estimate from a points file shows: the residuals' radial share, radial's center,
    conditioning.

    There is no truth: the rays start at the image center, radial's center is
    compared with the estimate's own principal point, and the noise is taken
    as the RMS shared between the two coordinates (RMS / sqrt 2).
    """
    out = []
    if not any(derivation.estimate.camera.kappa) and derivation.estimate.rms_px > ROUNDING_RMS_PX:
        center = np.array([state.width_px / 2, state.height_px / 2])
        out.append(_radial_share_line(radial_fraction(observed_px - reprojected_px, observed_px,
                                                      center),
                                      "the image center"))
    est = derivation.estimate.camera
    out += _center_moments(derivation, np.array([est.u0, est.v0]), "the estimated principal point")
    out += _conditioning_moments(derivation, points_world_mm,
                                 float(derivation.estimate.rms_px) / np.sqrt(2.0))
    return out + _lecture_axes(state, derivation)


def _lecture_axes(state: LabState, derivation: Derivation) -> list[str]:
    """The derivation's warnings, the mirror's said as the success it is in the lecture's v-up
    frame.

    In Figure 1.17's frame (v up) the Oulu rig pairs with the image through a mirror: the lecture
    works so, eq. (9) forces det R = +1 and K comes out as the lecture's. The command line's
    mirror advice (its flags) read there as "I did it wrong"; the lab says what happened.
    """
    warnings = list(derivation.warnings)
    mirror = [w for w in warnings if MIRRORED_PAIRING in w]
    if ImageAxes(state.image_axes) is not ImageAxes.V_UP or not mirror:
        return warnings
    cam = derivation.estimate.camera
    said = (f"As in the lecture: in Figure 1.17's v-up frame the rig and the image pair through a "
            f"mirror (det R = -1), and eq. (9), which forces det R = +1, negates r1 and leaves K "
            f"as the lecture's (alpha {cam.alpha:.2f}, beta {cam.beta:.2f}, u0 {cam.u0:.2f}, "
            f"v0 {cam.v0:.2f} px). For a camera with a rotation (refine, an OpenCV export) use "
            "v-down.")
    return [w for w in warnings if w not in mirror] + [said]


def _radial_share_line(frac: float, center: str) -> str:
    return (f"The residuals are {frac:.0%} radial (their energy along rays from {center}): noise "
            "alone gives about 50 %, distortion a linear method cannot model gives nearly 100 %.")


def _distortion_moments(state: LabState, camera: Camera, derivation: Derivation,
                        observed_px: np.ndarray, reprojected_px: np.ndarray) -> list[str]:
    """A linear method's residuals: their radial share always; distortion absorbed, or hidden by
    the noise.

    With noise sigma per coordinate the RMS of a correct model is about
    sqrt(2) sigma; distortion the model lacks adds in quadrature, so
    sqrt(RMS^2 - 2 sigma^2) estimates its share of the residuals.
    """
    if any(derivation.estimate.camera.kappa):
        return []
    frac = radial_fraction(observed_px - reprojected_px, observed_px, camera.distortion_center_px)
    rms = float(derivation.estimate.rms_px)
    noise_rms = np.sqrt(2.0) * state.sigma_px
    unexplained = rms > _DISTORTION_RMS_FACTOR * noise_rms + _DISTORTION_RMS_FLOOR_PX
    if not camera.kappa:
        return [_radial_share_line(frac, "the distortion center")] if rms > ROUNDING_RMS_PX else []
    kappa = ", ".join(f"{k:g}" for k in camera.kappa)
    if unexplained:
        return [f"Radial distortion (kappa = {kappa}) is absorbed by a linear method: its model "
                f"has no kappa. The residuals point along rays from the image center ({frac:.0%} "
                f"of their energy is radial) and the RMS, {rms:.2f} px, is far above the noise "
                f"({noise_rms:.2f} px). Try a method that estimates kappa (eqs. 17-28)."]
    extra = np.sqrt(max(rms**2 - noise_rms**2, 0.0))
    if frac > 0.5 + 3 * _SHARE_SD_PER_POINT / np.sqrt(max(len(observed_px), 1)):
        alpha_off = derivation.estimate.camera.alpha / camera.alpha - 1
        return [f"Radial distortion (kappa = {kappa}) barely raises the RMS ({rms:.2f} px against "
                f"the noise's own {noise_rms:.2f} px), but the residuals show it: {frac:.0%} of "
                f"their energy is radial (noise alone: about 50 %), and alpha is {alpha_off:+.1%} "
                "off the truth. A linear method has no kappa: choose radial or refine."]
    return [f"The true camera has radial distortion (kappa = {kappa}), but the noise hides it: the "
            f"RMS, {rms:.2f} px, is close to the noise's own {noise_rms:.2f} px (sqrt 2 sigma), "
            f"the distortion adds only about {extra:.2f} px, and the residuals are {frac:.0%} "
            "radial (noise alone: about 50 %). Lower the noise to see the radial pattern, or "
            "choose radial or refine and compare their RMS with the noise level."]


def _principal_point_in_axes(state: LabState, camera: Camera) -> np.ndarray:
    """The true (u0, v0) in the frame the method works in (v0' = H - v0 for v-up)."""
    v0 = state.height_px - camera.v0 if ImageAxes(state.image_axes) is ImageAxes.V_UP else camera.v0
    return np.array([camera.u0, v0], dtype=float)


def _center_moments(derivation: Derivation, principal_px: np.ndarray, whose: str) -> list[str]:
    """radial's assumed distortion center against a principal point: far means biased kappa and
    alpha."""
    est = derivation.estimate.camera
    if derivation.method != "radial" or est.center_px is None:
        return []
    c = np.asarray(est.center_px, dtype=float)
    far = float(np.linalg.norm(c - principal_px))
    if far <= CENTER_FAR_PX:
        return []
    if derivation.options.get("center_from") == "linear":
        why = ("The homogeneous estimate's (u0, v0) is itself pulled by the distortion it cannot "
               "model: give the center (refine's u0, v0, or the true one) instead.")
    else:
        why = ("Choose the distortion center 'linear' (the homogeneous estimate's u0, v0) or give "
               "it.")
    return [f"radial assumes the distortion center at ({c[0]:.1f}, {c[1]:.1f}) px, {far:.1f} px "
            f"from {whose} ({principal_px[0]:.1f}, {principal_px[1]:.1f}): eq. (17) then measures "
            f"d from the wrong point, so kappa and alpha come out biased. {why}"]


def _conditioning_moments(derivation: Derivation, points_world_mm: np.ndarray | None,
                          sigma_px: float) -> list[str]:
    """The principal point not resolved by these points at this noise
    (:mod:`calib.conditioning`)."""
    if points_world_mm is None or len(points_world_mm) == 0:
        return []
    # The derivation's own warnings are shown apart: only what the judgement adds.
    lines = judgement(derivation, points_world_mm, sigma_px)[len(derivation.warnings):]
    return [line[0].upper() + line[1:] + "." for line in lines]


def radial_fraction(residuals_px: np.ndarray, observed_px: np.ndarray,
                    center_px: np.ndarray) -> float:
    """Share of the residuals' squared length along the rays from ``center_px`` (1: purely
    radial)."""
    d = observed_px - center_px
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    unit = np.divide(d, norm, out=np.zeros_like(d), where=norm > 0)
    radial = np.sum(residuals_px * unit, axis=1)
    total = float(np.sum(residuals_px**2))
    return float(np.sum(radial**2) / total) if total > 0 else 0.0
