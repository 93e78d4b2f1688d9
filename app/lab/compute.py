"""compute(state, data) -> LabResult: one lab's whole computation, pure and browser-free.

The chain is the lecture's, in terms of :mod:`calib` and :mod:`scenes` only:
scene -> true camera (:func:`calib.rotation.pose_from_orbit`,
:class:`calib.camera.Camera`) -> observations (:func:`calib.observations.observe`)
-> method (:func:`calib.methods.solve`) -> :class:`calib.derivation.Derivation`.
With a points file there is no truth: the file's correspondences go straight to
the method.

What the views need beyond the derivation is computed here, once: the pixels to
draw in the v-down frame of the screen, the true-versus-recovered rows of the
results table, and the teaching moments said in words. A
:class:`calib.errors.CalibError` (what a user can fix) becomes ``LabResult.error``;
anything else is a bug and propagates.

>>> from app.lab.state import LabState
>>> r = compute(LabState.from_scene("two-faces", sigma_px=0.0))
>>> r.error is None, abs(r.derivation.estimate.camera.alpha - 970.0) < 1e-6
(True, True)
"""

from __future__ import annotations

import dataclasses
import functools
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from calib.camera import Camera
from calib.conventions import ImageAxes, pixels_in_axes
from calib.derivation import Derivation
from calib import normalization as hartley
from calib.errors import CalibError
from calib.methods import METHODS, method_options, solve
from calib.methods.homogeneous import null_vector
from calib.observations import Observations, observe
from calib.pointsfile import PointsFile
from calib.rotation import euler_xyz_deg_from_matrix, pose_from_orbit
from calib.validate import check_rig_geometry
from scenes import Rig, load_scene

from .state import RANGES, LabState

__all__ = ["LabResult", "ParamRow", "compute", "true_camera", "random_camera", "comparison_rows"]

# Options the lab knows how to set, by the name the methods' signatures use.
LAB_OPTIONS = ("normalize", "distortion_terms")

# A radial residual pattern is reported when the RMS exceeds what the noise alone explains by
# this factor (the noise alone gives about sqrt(2) sigma per point) plus a floor for sigma = 0.
_DISTORTION_RMS_FACTOR = 1.5
_DISTORTION_RMS_FLOOR_PX = 0.1
# Fewer points than this leave few equations beyond the 11 unknowns: say so when noisy.
_FEW_POINTS = 12
# Singular values below this fraction of the largest count as "collapsed" (planar rig).
_COLLAPSED_REL = 1e-6
# How many random cameras to draw before giving up on one that sees the whole rig.
_RANDOM_TRIES = 60


@dataclass(frozen=True)
class ParamRow:
    """One row of the results table: a parameter, its truth (if known) and its estimate."""

    name: str
    unit: str
    true: float | None
    estimate: float | None
    sigma: float | None = None

    @property
    def abs_error(self) -> float | None:
        if self.true is None or self.estimate is None:
            return None
        return float(self.estimate - self.true)

    @property
    def rel_error(self) -> float | None:
        err = self.abs_error
        if err is None or self.true == 0:
            return None
        return float(abs(err) / abs(self.true))


@dataclass(frozen=True, eq=False)
class LabResult:
    """Everything the views of one lab show, computed once from one state.

    Attributes
    ----------
    state : LabState
    source : str
        What was calibrated, in words ("scene two-faces", "points file foo.txt").
    rig : Rig or None
        The synthetic rig (None for a points file).
    true_camera : Camera or None
        The camera that took the synthetic image (None for a points file).
    observations : Observations or None
        Every rig point's fate (None for a points file).
    used_index : (n,) int ndarray or None
        Indices into the rig's points of the points given to the method.
    points_world_mm : (n, 3) ndarray
        The points given to the method.
    observed_px : (n, 2) ndarray
        Their observed pixels in the v-down frame of the screen.
    derivation : Derivation or None
        None when the method failed (see ``error``).
    reprojected_px : (n, 2) ndarray or None
        The estimate's reprojections, v-down frame.
    rows : tuple of ParamRow
        True versus recovered, for the results table.
    error : str or None
        A one-line message when something a user can fix went wrong.
    moments : tuple of str
        Teaching moments, in words (the derivation's warnings among them).
    options : dict
        The options passed to the method.
    method_options : tuple of str
        The lab options the current method takes.
    compute_ms : float
    prerendered : dict
        View name -> its content, rendered from this result where it was computed
        (a worker process: :class:`app.lab.pool.ComputePool`), so that the server
        only sends it; empty when computed in the server (the views render then).
    """

    state: LabState
    source: str
    rig: Rig | None
    true_camera: Camera | None
    observations: Observations | None
    used_index: np.ndarray | None
    points_world_mm: np.ndarray
    observed_px: np.ndarray
    derivation: Derivation | None
    reprojected_px: np.ndarray | None
    rows: tuple[ParamRow, ...] = ()
    error: str | None = None
    moments: tuple[str, ...] = ()
    options: dict = field(default_factory=dict)
    method_options: tuple[str, ...] = ()
    compute_ms: float = 0.0
    prerendered: dict = field(default_factory=dict)

    @property
    def has_truth(self) -> bool:
        return self.true_camera is not None

    @property
    def rms_px(self) -> float | None:
        return None if self.derivation is None else float(self.derivation.estimate.rms_px)

    @property
    def width_px(self) -> int:
        return int(self.state.width_px)

    @property
    def height_px(self) -> int:
        return int(self.state.height_px)


def true_camera(state: LabState, rig: Rig) -> Camera:
    """The camera of ``state``: intrinsics (eq. 4), an orbit pose about the rig, kappa (eq. 17)."""
    view = rig.view
    R, t = pose_from_orbit(view["target_mm"], state.azimuth_deg, state.elevation_deg, state.distance_mm,
                           state.roll_deg, up_world=view["up"], forward_world=view["forward"])
    return Camera(alpha=state.alpha, beta=state.beta, u0=state.u0, v0=state.v0, R_cam_world=R, t_cam_world_mm=t,
                  theta=float(np.radians(state.theta_deg)), kappa=state.kappa,
                  width_px=int(state.width_px), height_px=int(state.height_px))


def compute(state: LabState, data: PointsFile | None = None, *, rig: Rig | None = None) -> LabResult:
    """Run one lab: build the camera and its image (or take the file), solve, compare.

    Parameters
    ----------
    state : LabState
    data : PointsFile, optional
        Real correspondences; used when ``state.use_file`` is set.
    rig : Rig, optional
        A rig that is not among the stored scenes (the benchmark's 10,000
        points); by default ``load_scene(state.scene)``.

    Returns
    -------
    LabResult
        ``error`` holds the message of a :class:`CalibError`; the rest is
        filled as far as the computation got.
    """
    t0 = time.perf_counter()
    if state.use_file and data is not None:
        result = _compute_file(state, data)
    else:
        result = _compute_scene(state, rig if rig is not None else load_scene(state.scene))
    return dataclasses.replace(result, compute_ms=(time.perf_counter() - t0) * 1e3)


def _options_for(state: LabState) -> tuple[dict, tuple[str, ...]]:
    """The options the method takes, from the lab's controls (never one it does not take)."""
    if state.method not in METHODS:
        raise CalibError(f"unknown method {state.method!r}; choose one of {', '.join(METHODS)}")
    takes = _takes(state.method)
    values = {"normalize": bool(state.normalize), "distortion_terms": int(state.distortion_terms)}
    names = tuple(n for n in LAB_OPTIONS if n in takes)
    return {n: values[n] for n in names}, names


def _min_points(method: str) -> int | None:
    module = sys.modules.get(getattr(METHODS.get(method), "__module__", ""), None)
    return getattr(module, "MIN_POINTS", None)


def _solve(state: LabState, X: np.ndarray, uv_vdown: np.ndarray, labels=None):
    """Solve in the chosen image axes; return (derivation, reprojections v-down, options, error, moments)."""
    options, names = {}, ()
    try:
        options, names = _options_for(state)
        uv = pixels_in_axes(uv_vdown, state.height_px, state.image_axes)
        derivation = solve(state.method, X, uv, labels=labels, image_size_px=(state.width_px, state.height_px),
                           **options)
    except CalibError as exc:
        return None, None, options, names, str(exc), _failure_moments(state, X, uv_vdown)
    reprojected = pixels_in_axes(derivation.estimate.reprojected_px, state.height_px, state.image_axes)
    return derivation, reprojected, options, names, None, []


def _compute_scene(state: LabState, rig: Rig) -> LabResult:
    source = f"scene {rig.name}"
    empty = np.zeros((0, 3)), np.zeros((0, 2))
    camera = true_camera(state, rig)
    try:
        obs = observe(camera, rig.points_world_mm, sigma_px=state.sigma_px, seed=int(state.seed),
                      outlier_fraction=state.outlier_fraction)
    except CalibError as exc:
        moment = ("Eq. (17) must be invertible across the image: each observed point needs exactly one ideal "
                  "point, so lambda(d) d must keep increasing out to the image corners. Make kappa smaller "
                  "(or of the other sign).")
        return LabResult(state, source, rig, camera, None, None, *empty, None, None,
                         rows=comparison_rows(state, camera, None), error=str(exc), moments=(moment,))
    X, uv = obs.used(state.max_points or None)
    used = np.flatnonzero(obs.visible)[: len(X)]  # the same selection as Observations.used
    moments = list(obs.messages())
    if obs.behind.all():
        moments.append("The camera looks away from the rig: every point is behind it (z <= 0). "
                       "Turn the camera back with azimuth and elevation.")
    derivation, reprojected, options, names, error, failure = _solve(state, X, uv)
    moments += failure
    if derivation is not None:
        moments += _success_moments(state, camera, obs, derivation, uv, reprojected)
    return LabResult(state, source, rig, camera, obs, used, X, uv, derivation, reprojected,
                     rows=comparison_rows(state, camera, derivation), error=error, moments=tuple(moments),
                     options=options, method_options=names)


def _compute_file(state: LabState, data: PointsFile) -> LabResult:
    n = state.max_points or None
    X, uv = data.points_world_mm[:n], data.pixels_px[:n]
    labels = data.labels[: len(X)]
    derivation, reprojected, options, names, error, moments = _solve(state, X, uv, labels)
    if derivation is not None:
        moments = list(moments) + list(derivation.warnings)
    return LabResult(state, f"points file {data.source}", None, None, None, None, X, uv, derivation, reprojected,
                     rows=comparison_rows(state, None, derivation), error=error, moments=tuple(moments),
                     options=options, method_options=names)


def _failure_moments(state: LabState, X: np.ndarray, uv: np.ndarray) -> list[str]:
    """Why a method could not run, in the lecture's terms."""
    out = []
    need = _min_points(state.method)
    if need is not None and len(X) < need:
        out.append(f"Each point gives two equations (eq. 2) and M has 11 unknowns up to scale, so {state.method} "
                   f"needs at least {need} points; only {len(X)} are used. Raise 'points used'.")
        return out
    if len(X) >= 4:
        try:
            check_rig_geometry(X)
        except CalibError:
            # In Hartley's frame the units of X and u, v drop out: a real rig's smallest ones stay near 1e-2.
            norm = hartley.normalize(X, pixels_in_axes(uv, state.height_px, state.image_axes))
            _, s = null_vector(norm.points_h, norm.pixels, require_unique=False)
            rel = s / s[0]
            k = int(np.sum(rel < _COLLAPSED_REL))
            tail = ", ".join(f"{x:.1e}" for x in rel[-5:])
            out.append(f"A planar rig: the smallest singular values of P (normalized, relative to the largest) "
                       f"are {tail}. "
                       f"{k} of them collapse to zero: the plane's equation n.X = d placed in the block of m1, "
                       "of m2 or of m3 solves P m = 0 exactly, whatever the camera, so m is not unique "
                       "(with exact data the camera's own m is a fourth). Use a rig with two faces.")
    return out


def _success_moments(state, camera, obs, derivation, uv, reprojected) -> list[str]:
    out = []
    rms = float(derivation.estimate.rms_px)
    noise_rms = np.sqrt(2.0) * state.sigma_px
    estimates_kappa = any(derivation.estimate.camera.kappa)
    if camera.kappa and not estimates_kappa and rms > _DISTORTION_RMS_FACTOR * noise_rms + _DISTORTION_RMS_FLOOR_PX:
        frac = _radial_fraction(uv - reprojected, uv, camera.distortion_center_px)
        out.append(f"Radial distortion (kappa = {', '.join(f'{k:g}' for k in camera.kappa)}) is absorbed by a "
                   f"linear method: its model has no kappa. The residuals point along rays from the image centre "
                   f"({frac:.0%} of their energy is radial) and the RMS, {rms:.2f} px, is far above the noise "
                   f"({noise_rms:.2f} px). Try a method that estimates kappa (eqs. 17-28).")
    if state.outlier_fraction > 0 and obs.outlier.any():
        out.append(f"{int(obs.outlier.sum())} outlier(s) with errors of 5-50 px pull the least-squares solution: "
                   f"every point counts with the square of its residual.")
    n = len(uv)
    if n < _FEW_POINTS and state.sigma_px > 0:
        out.append(f"Only {n} points: {2 * n} equations for 11 unknowns, so the noise is barely averaged out. "
                   "Compare the errors with 'points used' at its maximum.")
    if state.method == "m34" and abs(state.theta_deg - 90.0) > 0.05:
        out.append(f"The m34 decomposition (eqs. 13-16) assumes no skew (theta = 90 deg); the true theta is "
                   f"{state.theta_deg:g} deg, so its alpha, u0 and R absorb the skew.")
    if state.sigma_px == 0 and not camera.kappa and state.outlier_fraction == 0:
        out.append("No noise: the data fit M exactly, so the smallest singular value and the RMS are at rounding "
                   "level and every parameter is recovered to many digits.")
    out += list(derivation.warnings)
    return out


def _radial_fraction(residuals_px: np.ndarray, observed_px: np.ndarray, centre_px: np.ndarray) -> float:
    """Share of the residuals' squared length along the rays from ``centre_px`` (1: purely radial)."""
    d = observed_px - centre_px
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    unit = np.divide(d, norm, out=np.zeros_like(d), where=norm > 0)
    radial = np.sum(residuals_px * unit, axis=1)
    total = float(np.sum(residuals_px**2))
    return float(np.sum(radial**2) / total) if total > 0 else 0.0


@functools.lru_cache(maxsize=256)
def _euler_deg(R_bytes: bytes) -> tuple[float, float, float]:
    """Euler angles of a rotation given as its float64 bytes (the true pose repeats while intrinsics move)."""
    return tuple(float(a) for a in euler_xyz_deg_from_matrix(np.frombuffer(R_bytes).reshape(3, 3)))


@functools.lru_cache(maxsize=None)
def _takes(method: str) -> frozenset[str]:
    """method_options(method), once per method (it reads the signature)."""
    return frozenset(method_options(method))


def _table_params(camera: Camera, euler_deg) -> dict[str, float]:
    """A camera's parameters by the results table's names (the rotation as Euler angles ``euler_deg``)."""
    t = camera.t_cam_world_mm
    return {"alpha": camera.alpha, "beta": camera.beta, "theta_deg": camera.theta_deg, "u0": camera.u0,
            "v0": camera.v0, "R_x_deg": euler_deg[0], "R_y_deg": euler_deg[1], "R_z_deg": euler_deg[2],
            "tx_mm": t[0], "ty_mm": t[1], "tz_mm": t[2]}


def _truth_in_axes(state: LabState, camera: Camera) -> dict[str, float | None]:
    """The true parameters as a method recovers them in the chosen image axes.

    In the v-up frame v' = H - v: K' = F K with F = diag(1, -1, 1) + H e2 e3^T,
    which a right-handed decomposition reads as v0' = H - v0 and
    theta' = 180 - theta; R and t are then not comparable (the frame is
    left-handed; the derivation's checks say so).
    """
    truth = _table_params(camera, _euler_deg(np.ascontiguousarray(camera.R_cam_world, dtype=float).tobytes()))
    if ImageAxes(state.image_axes) is ImageAxes.V_UP:
        truth.update(v0=state.height_px - camera.v0, theta_deg=180.0 - camera.theta_deg)
        truth.update({k: None for k in ("R_x_deg", "R_y_deg", "R_z_deg", "tx_mm", "ty_mm", "tz_mm")})
    return {k: (None if v is None else float(v)) for k, v in truth.items()}


_UNITS = {"alpha": "px", "beta": "px", "theta_deg": "deg", "u0": "px", "v0": "px", "R_x_deg": "deg",
          "R_y_deg": "deg", "R_z_deg": "deg", "tx_mm": "mm", "ty_mm": "mm", "tz_mm": "mm"}
# Estimate.sigma names (theta in radians, t without unit) by the table's names.
_SIGMA_NAMES = {"alpha": "alpha", "beta": "beta", "theta_deg": "theta", "u0": "u0", "v0": "v0",
                "tx_mm": "tx", "ty_mm": "ty", "tz_mm": "tz"}


def comparison_rows(state: LabState, camera: Camera | None, derivation: Derivation | None) -> tuple[ParamRow, ...]:
    """True versus recovered for every parameter (truth None for a points file)."""
    truth = _truth_in_axes(state, camera) if camera is not None else {k: None for k in _UNITS}
    est: dict[str, float | None] = {k: None for k in _UNITS}
    sigma: dict[str, float] = {}
    if derivation is not None:
        cam = derivation.estimate.camera
        est = _table_params(cam, euler_xyz_deg_from_matrix(cam.R_cam_world))
        sigma = dict(derivation.estimate.sigma or {})
    rows = []
    for name, unit in _UNITS.items():
        s = sigma.get(name)  # a method may give theta's sigma in degrees already
        if s is None:
            s = sigma.get(_SIGMA_NAMES.get(name, ""))
            if s is not None and name == "theta_deg":
                s = float(np.degrees(s))
        rows.append(ParamRow(name, unit, truth[name], None if est[name] is None else float(est[name]),
                             None if s is None else float(s)))
    true_kappa = camera.kappa if camera is not None else ()
    est_kappa = derivation.estimate.camera.kappa if derivation is not None else ()
    for p in range(1, max(len(true_kappa), len(est_kappa)) + 1):
        t = true_kappa[p - 1] if p <= len(true_kappa) else (0.0 if camera is not None else None)
        e = est_kappa[p - 1] if p <= len(est_kappa) else (0.0 if derivation is not None else None)
        rows.append(ParamRow(f"kappa{p}", "", t, e, sigma.get(f"kappa{p}")))
    return tuple(rows)


def random_camera(state: LabState, rng: np.random.Generator, *, rig: Rig | None = None) -> LabState:
    """A random plausible camera that sees the whole rig; noise, method and display stay.

    Intrinsics near the scene's, a pose within a cone about the scene's view;
    up to ``_RANDOM_TRIES`` draws, else the scene's own camera.
    """
    rig = rig if rig is not None else load_scene(state.scene)
    base = LabState.from_scene(state.scene) if rig.name == state.scene else state
    for _ in range(_RANDOM_TRIES):
        alpha = float(np.round(rng.uniform(0.7, 1.5) * base.alpha))
        trial = state.replace(
            alpha=RANGES["alpha"].clip(alpha),
            beta=RANGES["beta"].clip(float(np.round(alpha * rng.uniform(0.95, 1.05)))),
            theta_deg=float(np.round(rng.choice([90.0, rng.uniform(86.0, 94.0)]), 1)),
            u0=float(np.round(state.width_px / 2 + rng.uniform(-0.08, 0.08) * state.width_px, 1)),
            v0=float(np.round(state.height_px / 2 + rng.uniform(-0.08, 0.08) * state.height_px, 1)),
            azimuth_deg=float(np.round(base.azimuth_deg + rng.uniform(-30.0, 30.0), 1)),
            elevation_deg=RANGES["elevation_deg"].clip(float(np.round(base.elevation_deg + rng.uniform(-15, 20), 1))),
            distance_mm=RANGES["distance_mm"].clip(float(np.round(base.distance_mm * alpha / base.alpha
                                                                  * rng.uniform(1.0, 1.3), 0))),
            roll_deg=float(np.round(rng.uniform(-15.0, 15.0), 1)),
        )
        try:
            obs = observe(true_camera(trial, rig), rig.points_world_mm, sigma_px=0.0)
        except CalibError:
            continue
        if obs.visible.all():
            return trial
    return state.with_scene(state.scene)
