"""Is a nonlinear method's camera plausible? Checked against the linear start, and by the mirror.

Radial (eqs. 17-28) and refine return a camera whatever the data: on a rig
whose world frame is left-handed relative to the image (a mirrored pairing,
:data:`calib.decompose.MIRRORED_PAIRING`) radial's stage 2 runs off to an
almost affine camera (alpha 1e17 px, kappa 1e29, RMS 0.3 px on noise-free
pixels), and refine can stop in a wrong minimum (alpha 2414 px against 2107 at
RMS 0.07 px, a held-out point 34 px off). Nothing of that raised or warned.
:func:`review` looks at the result and says so in a warning that names what
it found:

- **refine**: fewer than :data:`MIN_REDUNDANCY` equations beyond its free
  parameters; its own uncertainty (one standard deviation of alpha or beta,
  from sigma^2 (J^T J)^-1 with sigma the residuals' RMS) above
  :data:`MAX_RELATIVE_SIGMA`, or an RMS above that of its linear start (from
  which Levenberg-Marquardt only ever descends on the same model). Either
  says the points do not fix the camera: many cameras fit them about as well,
  and points left out can be far off.
- **radial**: alpha or beta more than :data:`MAX_LINEAR_RATIO` times from the
  homogeneous (DLT) estimate of the same points, with a larger RMS than the
  DLT's. Distortion moves the linear alpha by some percent; a far camera
  (focal 8e5 px) with kappa near its limit put it 1000 times off while radial
  was exact (RMS 1e-12 px), hence the second condition; the mirrored runs were
  1e11 to 1e13 times off and fitted 3 to 5 times worse than the DLT.

An implausible result is then solved again with one world axis negated (the
flip undoes a mirror whichever axis it was on). Only where that fits clearly
better (:data:`MIRROR_GAIN`) is the warning about a mirror; else it is about
the points. The DLT's det R alone cannot say it: with a far camera (nearly
affine) its sign is the noise's, and it called right-handed rigs mirrored.

The check costs nothing more for refine (the numbers are in its derivation)
and one homogeneous solve for radial; the second solve only for an
implausible result.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..decompose import MIRRORED_PAIRING
from ..derivation import Derivation, reprojection
from ..errors import CalibError, DegenerateRigError
from ..parameters import parameter_names
from ..uncertainty import covariance_from_jacobian

__all__ = ["review", "MAX_RELATIVE_SIGMA", "MIN_REDUNDANCY", "MAX_LINEAR_RATIO", "MIRROR_GAIN"]

# One standard deviation of alpha or beta above 4 % of it, or of u0 or v0 above 4 % of the image's
# half-size: the points do not fix the camera. 10 % off (issue 24's test against the truth) is then
# 2.5 standard deviations, so a silent answer is that far off in about 1 % of the borderline cases
# (on Oulu the spread is 0.02 %, on the lab's default view with 0.5 px of noise 0.2 %; noise-free
# fuzzed cases that recover the camera, below 1e-11).
MAX_RELATIVE_SIGMA = 0.04
# Fewer equations than this beyond the free parameters (2n - p): the residuals check nothing
# (7 points for refine's 13: one; the fuzz's wrong cameras there had sigma_alpha 7-9 % from it).
MIN_REDUNDANCY = 2
# Radial's focal length this many times from the DLT's: not a camera the data describe.
MAX_LINEAR_RATIO = 1000.0
# The mirrored rig fits this much better (RMS ratio) before a warning says the cause is a mirror.
MIRROR_GAIN = 0.5
# Every warning that a camera is not fixed by its points begins so (front ends add no second one).
UNFIXED_WORDS = "the points do not fix"
# The rig thinner than this fraction of its extent is "nearly planar" (a warning's cause).
THIN_RATIO = 0.02
# A point whose residual is beyond this many robust standard deviations of the rest (a model that
# misses something reached 7 on clean data in tests/test_plausibility.py), and beyond
# OUTLIER_FLOOR_PX, is an outlier; outliers are named where they are at most OUTLIER_SHARE of the
# points (more is not a few bad points but a bad model or bad data).
OUTLIER_SIGMAS = 10.0
OUTLIER_FLOOR_PX = 2.0
OUTLIER_SHARE = 0.3
# At most this many points off the plane of the others is "few" (a warning's cause).
MAX_FEW_OFF_PLANE = 3
# The points' depths in the camera spread over less than this fraction of their distance: the
# camera sees them almost affinely (a warning's cause).
AFFINE_DEPTH_RATIO = 0.05
# The points' bounding box covers less than this fraction of the image (a warning's cause).
MIN_COVERAGE = 0.05
# Radial's cross-check of refine solves at most this many points (an even subset of more).
CROSS_CHECK_POINTS = 48
# A refine RMS above its start's by more than rounding.
_RMS_SLACK = 1e-6
# Below this RMS a fit is exact (noise-free points): no other minimum fits better.
_EXACT_RMS_PX = 1e-9


@dataclasses.dataclass(frozen=True)
class RigGeometry:
    """What of a rig's shape and view bears on whether its points fix a camera.

    Attributes
    ----------
    thickness_mm, extent_mm : float
        The rig's range along its thinnest and its widest principal axis.
    n_points, n_off_plane : int
        The points, and those more than a quarter of the thickness from the median plane.
    depth_ratio : float
        The range of the points' depths in the camera over their mean depth (NaN: no camera).
    coverage : float
        The area of the pixels' bounding box over the image's (NaN: no image size).
    """

    thickness_mm: float
    extent_mm: float
    n_points: int
    n_off_plane: int
    depth_ratio: float = float("nan")
    coverage: float = float("nan")

    @property
    def thin(self) -> bool:
        return self.thickness_mm < THIN_RATIO * self.extent_mm

    @property
    def affine(self) -> bool:
        return bool(self.depth_ratio < AFFINE_DEPTH_RATIO)

    @property
    def small(self) -> bool:
        return bool(self.coverage < MIN_COVERAGE)

    def causes(self) -> list[str]:
        """Each cause that holds, in words with its number."""
        said = []
        verb = "lies" if self.n_off_plane == 1 else "lie"
        few = 0 < self.n_off_plane <= MAX_FEW_OFF_PLANE
        off = (f"only {self.n_off_plane} of its {self.n_points} points {verb} "
               "off the plane of the others")
        if self.thin:
            said.append(f"the rig is nearly planar: {self.thickness_mm:.3g} mm thick against "
                        f"{self.extent_mm:.3g} mm across ({self.thickness_mm / self.extent_mm:.2g})"
                        + (f", and {off}" if few else ""))
        elif few:
            said.append(f"{off} ({self.thickness_mm:.3g} mm from it): "
                        "they alone fix the perspective")
        if self.affine:
            said.append(f"the camera sees the rig almost affinely: its depth varies by "
                        f"{100 * self.depth_ratio:.2g} % of its distance")
        if self.small:
            said.append(f"the points cover {100 * self.coverage:.2g} % of the image")
        return said

    def leading(self) -> str:
        """:meth:`causes`, or else the one of them nearest its threshold, said with its number.

        Where the covariance says the camera is not fixed and no threshold is crossed, the
        weakest part of the geometry is still what to change.
        """
        causes = self.causes()
        if causes:
            return "; ".join(causes)
        nearness = {"thin": self.thickness_mm / self.extent_mm / THIN_RATIO,
                    "affine": self.depth_ratio / AFFINE_DEPTH_RATIO,
                    "small": self.coverage / MIN_COVERAGE}
        nearest = min((v, k) for k, v in nearness.items() if np.isfinite(v))[1]
        return {
            "thin": f"the rig is thin for this view: {self.thickness_mm:.3g} mm thick against "
                    f"{self.extent_mm:.3g} mm across ({self.thickness_mm / self.extent_mm:.2g})",
            "affine": "the rig's depth varies by only "
                      f"{100 * self.depth_ratio:.2g} % of its distance",
            "small": f"the points cover only {100 * self.coverage:.2g} % of the image",
        }[nearest]


def rig_geometry(points_world_mm, camera=None, pixels_px=None) -> RigGeometry:
    """The :class:`RigGeometry` of these points, seen by ``camera`` in its image if given."""
    X = np.asarray(points_world_mm, dtype=float)
    centered = X - X.mean(axis=0)
    _, _, Vt = np.linalg.svd(centered, full_matrices=False)
    along = centered @ Vt.T
    thickness = float(np.ptp(along[:, 2])) if along.shape[1] > 2 else 0.0
    off = int(np.sum(np.abs(along[:, 2] - np.median(along[:, 2])) > thickness / 4)) if thickness \
        else 0
    depth_ratio = coverage = float("nan")
    if camera is not None:
        z = camera.to_camera(X)[:, 2]
        if np.all(np.isfinite(z)) and np.mean(z) > 0:
            depth_ratio = float(np.ptp(z) / np.mean(z))
        if pixels_px is not None:
            uv = np.asarray(pixels_px, dtype=float)
            coverage = float(np.prod(np.ptp(uv, axis=0)) / (camera.width_px * camera.height_px))
    return RigGeometry(thickness, float(np.ptp(along[:, 0])), len(X), off, depth_ratio, coverage)


def with_cause(exc: CalibError, points_world_mm) -> CalibError:
    """``exc`` with the rig's nearly planar shape added where it holds and is not yet said.

    A linear method on such a rig can put half the points behind its camera; "check those
    correspondences" alone would send a student after a typo that is not there.
    """
    try:
        X = np.asarray(points_world_mm, dtype=float)
        thin = X.ndim == 2 and X.shape[1] == 3 and len(X) >= 4 and np.all(np.isfinite(X)) and (
            rig_geometry(X).thin)
    except (ValueError, TypeError, np.linalg.LinAlgError):
        thin = False
    if not thin or isinstance(exc, DegenerateRigError) or "planar" in str(exc):
        return exc
    return type(exc)(f"{exc}; {geometry_words(X)}, which alone can do this",
                     parameter=exc.parameter, evidence=exc.evidence, steps=exc.steps)


def geometry_words(points_world_mm, camera=None, pixels_px=None) -> str:
    """The causes :func:`rig_geometry` finds, joined, or a sentence saying none of them holds."""
    causes = rig_geometry(points_world_mm, camera, pixels_px).causes()
    return "; ".join(causes) if causes else (
        "the rig is not thin, and nothing of the view explains it: check the correspondences")


Spread = tuple  # (the worst ratio, the parameter's name, its standard deviation)


def _worst(sd: dict, camera) -> Spread:
    """The parameter whose standard deviation is the largest share of its scale (:data:`Spread`).

    alpha and beta against themselves, u0 and v0 against the image's half-width and
    half-height (where the principal point is): the 10 % of issue 24's truth test.
    """
    scales = {"alpha": abs(camera.alpha), "beta": abs(camera.beta),
              "u0": camera.width_px / 2, "v0": camera.height_px / 2}
    worst = (0.0, "alpha", 0.0)
    for name, scale in scales.items():
        if name in sd:
            ratio = sd[name] / scale if scale else float("inf")
            ratio = ratio if np.isfinite(ratio) else float("inf")
            if ratio > worst[0] or not np.isfinite(ratio):
                worst = (ratio, name, float(sd[name]))
    return worst


def _relative_sigma(derivation: Derivation) -> Spread:
    """:func:`_worst` of refine's own sigma ((0, ...) where none of them is free).

    Unbounded where its Jacobian is rank-deficient: the pseudo-inverse's sigma is then only that
    of the determined combinations (5e-10 on a plane plus one point, alpha 376 px off).
    """
    est = derivation.estimate
    try:
        deficient = int(derivation.value("rank")) < int(derivation.value("n_free"))
    except KeyError:
        deficient = False
    if deficient:
        return (float("inf"), "alpha", float("inf"))
    return _worst(dict(est.sigma or {}), est.camera)


def focal_spread(camera, points_world_mm, pixels_px, distortion_terms: int,
                 fixed: tuple[str, ...] = (), residuals_px=None) -> Spread:
    """The intrinsic parameter least fixed by the points at ``camera`` (:data:`Spread`).

    refine's first-order covariance sigma^2 (J^T J)^-1 (:mod:`calib.uncertainty`) with J
    refine's Jacobian at this camera (its q kappa terms, the parameters ``fixed`` left out) and
    sigma^2 the camera's own residuals' sum of squares over 2n - p: what the data support of
    alpha, beta, u0 and v0 wherever the camera came from (``residuals_px``: a linear method's
    own, of its M). inf where nothing is determined (no redundancy, a camera that cannot
    project the points, a rank-deficient J).
    """
    from .refine import jacobian_at

    X = np.asarray(points_world_mm, dtype=float)
    names = parameter_names(distortion_terms)
    keep = [i for i, name in enumerate(names) if name not in fixed]
    unbounded = (float("inf"), "alpha", float("inf"))
    with np.errstate(all="ignore"):
        try:
            residuals = (camera.project(X)[0] - np.asarray(pixels_px, dtype=float)
                         if residuals_px is None else np.asarray(residuals_px, dtype=float))
            J = jacobian_at(camera, X, distortion_terms)[:, keep]
        except (CalibError, ValueError):
            return unbounded
        if not (np.all(np.isfinite(J)) and np.all(np.isfinite(residuals))):
            return unbounded
        cov = covariance_from_jacobian(J, residuals)
        if cov.dof <= 0 or cov.rank < len(keep):
            return unbounded
        sd = np.sqrt(np.abs(np.diag(cov.covariance)))
        return _worst({names[k]: float(v) for k, v in zip(keep, sd)}, camera)


def _percent(spread: Spread) -> str:
    ratio, name, sd = spread
    if not np.isfinite(ratio):
        return f"of {name} is unbounded"
    if name in ("alpha", "beta"):
        return f"of {name} is {100 * ratio:.3g} % of it"
    side = "half-width" if name == "u0" else "half-height"
    return f"of {name} is {sd:.3g} px, {100 * ratio:.3g} % of the image's {side}"


def _spread_words(spread: Spread, n: int, rms_px: float, who: str, cause: str = "") -> str:
    """The words of a camera the points do not fix, with the cause where one is found."""
    return (
        f"{UNFIXED_WORDS} {who} camera: one standard deviation "
        f"{_percent(spread)} ({n} points, RMS {rms_px:.3g} px), so other cameras fit about as "
        "well and points left out can be far off" + (f" ({cause})" if cause else "")
    )


def _cause(derivation: Derivation, X, uv) -> str:
    """The geometric causes that hold for this derivation's camera and points, joined."""
    return rig_geometry(X, derivation.estimate.camera, uv).leading()


def _refine_doubt(derivation: Derivation, X, uv) -> str | None:
    """What is implausible about a refine result, in words, or None."""
    est = derivation.estimate
    start_rms = float(derivation.value("start_rms_px"))
    spread = _relative_sigma(derivation)
    dof, n_free = int(derivation.value("dof")), int(derivation.value("n_free"))
    if dof < MIN_REDUNDANCY:
        return (
            f"{len(est.residuals_px)} points give only {dof} equation(s) more than the {n_free} "
            "free parameters: nothing in the data checks the fit, and a wrong camera fits as well "
            "(add points or fix parameters)"
        )
    if est.rms_px > start_rms * (1 + _RMS_SLACK) + 1e-12:
        return (
            f"refine ended at an RMS of {est.rms_px:.3g} px, above its linear start's "
            f"{start_rms:.3g} px: a wrong minimum"
        )
    if spread[0] > MAX_RELATIVE_SIGMA:
        return _spread_words(spread, len(est.residuals_px), est.rms_px, "the",
                             _cause(derivation, X, uv))
    return None


def _radial_cross_check(
    derivation: Derivation, X, uv, options: dict, solve
) -> tuple[Derivation, bool]:
    """(refine restarted or warned of a mirror where radial fits better, a mirror named?).

    Radial's camera (principal point at the distortion center, the same q) is
    a point of refine's parameter space, so refine's optimum fits at least as
    well: where it does not, Levenberg-Marquardt stopped in a wrong minimum,
    and refine is restarted from radial's camera. Where radial refuses the
    points (its first stage puts the rig behind the camera, the symptom of a
    mirror) and fits them with one world axis negated clearly better than
    refine did, the cause is a mirror. Only for refine's plain problem
    (nothing fixed, least squares, points); ``derivation`` as it is where
    nothing is found.
    """
    from . import radial

    plain = not (
        options.get("fix")
        or options.get("loss", "linear") != "linear"
        or options.get("circle_radius_mm") is not None
        or options.get("start") == "radial"
    )
    q = int(derivation.options.get("distortion_terms", 0))
    rms = derivation.estimate.rms_px
    if not plain or q < 1 or len(X) < radial.MIN_POINTS or rms < _EXACT_RMS_PX:
        return derivation, False
    radial_options = {
        **{k: options[k] for k in ("labels", "image_size_px") if k in options},
        "distortion_terms": q,
    }
    # On many points radial is solved on an even subset (its camera is still a point of refine's
    # space) and judged by its RMS over all of them: the same verdict for a fraction of the cost.
    every = np.unique(np.linspace(0, len(X) - 1, min(len(X), CROSS_CHECK_POINTS)).astype(int))
    labels = options.get("labels")
    subset = radial_options | ({} if labels is None else {"labels": [labels[i] for i in every]})
    rival = _solved(radial.solve, X[every], np.asarray(uv)[every], subset)
    rival_rms = np.inf if rival is None else _rms_over(rival, X, uv)
    if rival is None:
        X_mirror = reflected(X)
        mirrored = _solved(radial.solve, X_mirror[every], np.asarray(uv)[every], subset)
        mirrored_rms = np.inf if mirrored is None else _rms_over(mirrored, X_mirror, uv)
        if not (
            mirrored_rms < MIRROR_GAIN * rms
            and _radial_spread(mirrored, X_mirror[every], np.asarray(uv)[every])
            [0] <= MAX_RELATIVE_SIGMA
        ):  # a nearly affine camera fits the mirrored rig too, at any focal length
            return derivation, False
        said = (
            f"refine's camera (alpha = {derivation.estimate.camera.alpha:.4g} px, RMS {rms:.3g} "
            f"px) is not these points' camera: {_mirror_words(mirrored_rms, mirrored)}"
        )
        return dataclasses.replace(derivation, warnings=derivation.warnings + (said,)), True
    if not rival_rms < rms * (1 - _RMS_SLACK):
        return derivation, False
    again = _solved(solve, X, uv, {**options, "start": "radial"})
    if again is None or not again.estimate.rms_px < rms * (1 - _RMS_SLACK):
        return derivation, False
    said = (
        f"refine from the {derivation.options.get('start', 'homogeneous')} start stopped in a "
        f"wrong minimum (RMS {rms:.3g} px, alpha = {derivation.estimate.camera.alpha:.4g} px): "
        f"the radial method fits better ({rival_rms:.3g} px), so refine was restarted "
        f"from it and reaches {again.estimate.rms_px:.3g} px (alpha = "
        f"{again.estimate.camera.alpha:.4g} px), the camera returned"
    )
    return dataclasses.replace(again, warnings=again.warnings + (said,)), False


def reflected(X: np.ndarray) -> np.ndarray:
    """The rig mirrored across the plane through its centroid normal to its widest axis.

    Any mirror undoes a mirror (up to a rigid motion, which no camera fit sees), so this is one
    world axis negated; but negating Z of a rig nearly in the plane Z = 0 gives nearly the same
    rig, and its fit says nothing. Across the widest axis the mirror image is always distinct.
    """
    X = np.asarray(X, dtype=float)
    c = X.mean(axis=0)
    axis = np.linalg.eigh((X - c).T @ (X - c))[1][:, -1]
    return X - 2.0 * np.outer((X - c) @ axis, axis)


def _mirror_words(rms_px: float, flipped: Derivation) -> str:
    """The warning's end where the rig with one world axis negated fits clearly better."""
    return (
        f"with one world axis negated the same points fit to {rms_px:.3g} px "
        f"(alpha = {flipped.estimate.camera.alpha:.4g} px): {MIRRORED_PAIRING}"
    )


def _rms_over(derivation: Derivation, X, uv) -> float:
    """The RMS of the camera of ``derivation`` over all the points (inf: kappa cannot map them)."""
    try:
        return reprojection(uv, derivation.estimate.camera.project(X)[0])[1]
    except CalibError:
        return float("inf")


def _radial_spread(derivation: Derivation, X, uv) -> Spread:
    """:func:`focal_spread` of radial's camera, its principal point (the center) and skew fixed."""
    q = int(derivation.options.get("distortion_terms", 0))
    return focal_spread(derivation.estimate.camera, X, uv, q, fixed=("theta", "u0", "v0"))


def _radial_doubt(derivation: Derivation, linear: Derivation | None, X, uv) -> str | None:
    """What is implausible about a radial result, in words, or None.

    First the focal length's spread at radial's camera (:func:`focal_spread`): a nearly affine
    camera fits a rig mirrored or not, at any focal length. Then against the DLT's; both must
    hold: alpha or beta far from the DLT's, and a worse fit than the
    DLT's (a far camera with kappa near its limit can put the DLT 1000 times
    off while radial is exact).
    """
    est = derivation.estimate
    spread = _radial_spread(derivation, X, uv)
    if spread[0] > MAX_RELATIVE_SIGMA:
        return _spread_words(spread, len(est.residuals_px), est.rms_px, "radial's",
                             _cause(derivation, X, uv))
    if linear is None:
        return None
    lin = linear.estimate
    cam, lin_cam = est.camera, lin.camera
    ratio = max(
        cam.alpha / lin_cam.alpha,
        lin_cam.alpha / cam.alpha,
        cam.beta / lin_cam.beta,
        lin_cam.beta / cam.beta,
    )
    if np.isfinite(ratio) and ratio <= MAX_LINEAR_RATIO or not est.rms_px > lin.rms_px:
        return None
    return (
        f"radial's focal length (alpha = {cam.alpha:.4g} px) is {ratio:.3g} times from the "
        f"homogeneous estimate's ({lin_cam.alpha:.4g} px) and fits worse (RMS {est.rms_px:.3g} px "
        f"against {lin.rms_px:.3g}): not a camera these points describe"
    )


def _linear_mirror(derivation: Derivation, X, uv) -> Derivation:
    """A linear method's mirror advice kept only where mirroring a world axis would fix the fit.

    eq. (9)'s det R = -1 is the DLT's sign, and a rig and its mirror image fit the DLT equally
    well, so on a thin rig or a far camera the sign is the noise's (issue 24: following the advice
    gave alpha 10.9 px). refine (no distortion), whose camera is a rotation, judges: the rig as
    given and with one axis negated; only where the negated one fits clearly better
    (:data:`MIRROR_GAIN`) is the advice true. Otherwise it is replaced by what was found.
    """
    said = [w for w in derivation.warnings if MIRRORED_PAIRING in w]
    if not said:
        return derivation
    from . import refine

    cam = derivation.estimate.camera
    options = {"image_size_px": (cam.width_px, cam.height_px), "distortion_terms": 0}

    def best(points):
        fits = [_solved(refine.solve, points, uv, {**options, "start": start})
                for start in ("homogeneous", "m34")]
        fits = [f for f in fits if f is not None]
        return min(fits, key=lambda f: f.estimate.rms_px, default=None)

    X_mirror = reflected(X)
    right_fit, flipped_fit = best(X), best(X_mirror)
    right, flipped = (float("inf") if f is None else f.estimate.rms_px
                      for f in (right_fit, flipped_fit))
    if flipped < MIRROR_GAIN * right and _refine_doubt(flipped_fit, X_mirror, uv) is None:
        return derivation  # the mirrored rig fits clearly better, with a camera it fixes
    fits = (f"a right-handed camera fits these points to RMS {right:.3g} px (refine), the rig "
            f"with one axis negated to {flipped:.3g} px" if np.isfinite(flipped) else
            "refine finds no camera for the rig with one axis negated either")
    instead = (
        f"eq. (9) gives det R = -1 here, yet no mirror is shown to be the cause: {fits}, so "
        "negating an axis would not help; the sign is the noise's where the points fix the camera "
        "this poorly"
    )
    kept = tuple(w for w in derivation.warnings if w not in said) + (instead,)
    return dataclasses.replace(derivation, warnings=kept)


def _linear_doubt(derivation: Derivation, X, uv) -> str | None:
    """A linear method's camera whose focal length the points do not fix, in words, or None.

    The DLT's 11 degrees of freedom are the pinhole camera's (m34's without skew), so the
    first-order spread of that camera's alpha and beta (:func:`focal_spread`, the method's own
    residuals) is what its points support.
    """
    est = derivation.estimate
    fixed = ("theta",) if derivation.method == "m34" else ()
    spread = focal_spread(est.camera, X, uv, 0, fixed, residuals_px=est.residuals_px)
    if spread[0] <= MAX_RELATIVE_SIGMA:
        return None
    return _spread_words(spread, len(est.residuals_px), est.rms_px,
                         f"the {derivation.method} method's", _cause(derivation, X, uv))


def _solved(solve, X, uv, options) -> Derivation | None:
    try:
        return solve(X, uv, **options)
    except CalibError:
        return None


def outlier_words(derivation: Derivation, X=None, uv=None) -> str | None:
    """Where the residuals say outliers, the robust loss suggested by name; else None.

    The noise is estimated robustly from the median residual (a point's residual length
    is Rayleigh-distributed for Gaussian noise, median sigma sqrt(2 ln 2)), so the outliers
    themselves do not inflate it. A refine already under a robust loss is not told. With the
    points (``X``, ``uv``) the verdict is checked: refine under the huber loss must leave the
    suspects as far off; a model that only missed something (a wrong distortion center, a
    linear method on a distorted image) fits them there, and nothing is said.
    """
    if derivation.options.get("loss", "linear") != "linear":
        return None
    r = np.linalg.norm(np.asarray(derivation.estimate.residuals_px, dtype=float), axis=1)
    if not (len(r) and np.all(np.isfinite(r))):
        return None
    sigma = float(np.median(r)) / np.sqrt(2.0 * np.log(2.0))
    limit = max(OUTLIER_SIGMAS * sigma, OUTLIER_FLOOR_PX)
    suspects = r > limit
    far = int(np.sum(suspects))
    if not 0 < far <= OUTLIER_SHARE * len(r):
        return None
    if X is not None and not _still_far(derivation, X, uv, suspects, limit):
        return None
    return (
        f"{far} of {len(r)} points reproject more than {limit:.3g} px off ({OUTLIER_SIGMAS:g} "
        f"times the rest's noise of {sigma:.3g} px; the worst {r.max():.3g} px): outliers, if "
        "the model is right, and they pull least squares toward them; refine with a robust loss "
        "(loss huber, soft_l1 or cauchy; on the command line --method refine --loss huber) "
        "down-weights them"
    )


def _still_far(derivation: Derivation, X, uv, suspects: np.ndarray, limit: float) -> bool:
    """Whether refine under the huber loss (its scale a third of ``limit``) leaves the suspects
    beyond ``limit`` while the rest fit: outliers, not a model's miss."""
    from . import refine

    cam = derivation.estimate.camera
    q = max(int(derivation.options.get("distortion_terms", 0) or 0), 2)
    robust = _solved(refine.solve, np.asarray(X, dtype=float), uv, {
        "image_size_px": (cam.width_px, cam.height_px), "distortion_terms": q,
        "loss": "huber", "loss_scale_px": limit / 3})
    if robust is None:
        return True  # nothing better found: the residuals' word stands
    r = np.linalg.norm(np.asarray(robust.estimate.residuals_px, dtype=float), axis=1)
    return bool(np.any(r[suspects] > limit))


def review(derivation: Derivation, solve, points_world_mm, pixels_px, options: dict) -> Derivation:
    """``derivation`` with a warning where its camera is implausible, and where outliers pull it.

    :func:`_review` (module docstring), then :func:`outlier_words`.
    """
    reviewed = _review(derivation, solve, points_world_mm, pixels_px, options)
    said = outlier_words(reviewed, points_world_mm, pixels_px)
    if said is None:
        return reviewed
    return dataclasses.replace(reviewed, warnings=reviewed.warnings + (said,))


def _review(derivation: Derivation, solve, points_world_mm, pixels_px, options: dict) -> Derivation:
    """``derivation`` with a warning if its camera is implausible (module docstring).

    Parameters
    ----------
    derivation : Derivation
        A radial or refine result (others are returned as they are).
    solve : callable
        The method's ``solve``, for the second solve with the rig mirrored.
    points_world_mm, pixels_px, options
        What ``derivation`` was solved from.
    """
    from . import homogeneous  # the linear estimate radial is compared with

    X = np.asarray(points_world_mm, dtype=float)
    if derivation.method == "refine":
        derivation, mirror_named = _radial_cross_check(derivation, X, pixels_px, options, solve)
        if mirror_named:
            return derivation
        derivation, mirror_named = _mirrored_start(derivation, X, pixels_px, options, solve)
        if mirror_named:
            return derivation

        def doubt_of(d, X):
            return _refine_doubt(d, X, pixels_px)
    elif derivation.method == "radial":
        linear_options = {k: options[k] for k in ("labels", "image_size_px") if k in options}
        # The DLT's alpha and beta are the same for the rig mirrored (a column of M negated).
        linear = _solved(homogeneous.solve, X, pixels_px, linear_options)

        def doubt_of(d, X):
            return _radial_doubt(d, linear, X, pixels_px)
    else:
        derivation = _linear_mirror(derivation, X, pixels_px)
        doubt = _linear_doubt(derivation, X, pixels_px)
        if doubt is None:
            return derivation
        return dataclasses.replace(derivation, warnings=derivation.warnings + (doubt,))
    doubt = doubt_of(derivation, X)
    if doubt is None:
        return derivation
    flipped_X = reflected(X)
    flipped = _solved(solve, flipped_X, pixels_px, options)
    if (
        flipped is not None
        and flipped.estimate.rms_px < MIRROR_GAIN * derivation.estimate.rms_px
        and doubt_of(flipped, flipped_X) is None
    ):
        doubt = f"{doubt}; {_mirror_words(flipped.estimate.rms_px, flipped)}"
    return dataclasses.replace(derivation, warnings=derivation.warnings + (doubt,))


def _mirrored_start(
    derivation: Derivation, X, uv, options: dict, solve
) -> tuple[Derivation, bool]:
    """(refine with a true warning where its linear start was mirrored, a mirror named?).

    The DLT fits a rig and its mirror image equally well (a column of M negated), so its
    det R = -1 says little where the camera is nearly affine: its sign is then the noise's.
    refine, whose camera has a rotation, is solved again with one world axis negated: where that
    fits clearly better (and fixes its focal length), the rig is mirrored; where about as well,
    the points cannot tell the handedness (nor, mostly, the focal length); where clearly worse,
    refine's right-handed camera stands and the start's sign was wrong: nothing is said.
    """
    try:
        mirrored = bool(derivation.value("start_mirrored"))
    except KeyError:
        mirrored = False
    rms = derivation.estimate.rms_px
    if not mirrored or rms < _EXACT_RMS_PX:
        return derivation, False
    flipped_X = reflected(X)
    flipped = _solved(solve, flipped_X, uv, options)
    flipped_rms = np.inf if flipped is None else flipped.estimate.rms_px
    start = derivation.options.get("start", "homogeneous")
    if flipped_rms < MIRROR_GAIN * rms and _refine_doubt(flipped, flipped_X, uv) is None:
        said = (
            f"refine's camera (alpha = {derivation.estimate.camera.alpha:.4g} px, RMS {rms:.3g} "
            f"px) is not these points' camera: {_mirror_words(flipped_rms, flipped)}"
        )
        return dataclasses.replace(derivation, warnings=derivation.warnings + (said,)), True
    if flipped_rms * MIRROR_GAIN > rms:
        return derivation, False
    said = (
        f"the {start} start was mirrored (det R = -1) and refine's right-handed camera fits to "
        f"RMS {rms:.3g} px, but the rig mirrored (one world axis negated) fits about as well "
        f"({flipped_rms:.3g} px, alpha = {flipped.estimate.camera.alpha:.4g} px): the camera sees "
        "the rig almost affinely, so these points cannot tell whether it is mirrored "
        f"(one standard deviation {_percent(_relative_sigma(derivation))}); "
        "a deeper rig or a closer camera can"
    )
    return dataclasses.replace(derivation, warnings=derivation.warnings + (said,)), False
