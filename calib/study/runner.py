"""The Monte Carlo experiment: bias and spread of every method versus the pixel noise.

For a camera and a rig, at each noise level sigma (pixels, per coordinate),
draw ``trials`` noisy images (Gaussian noise added to the noise-free
projections of the visible points, as :func:`calib.observations.observe`),
solve each with every method, and report per parameter the bias (mean -
truth), the spread (standard deviation) and the root-mean-square error,
beside the standard deviation predicted by the refine method's covariance at
the true camera, sigma^2 (J^T J)^-1 (:mod:`calib.uncertainty`): for Gaussian
noise that is the Cramer-Rao bound, the smallest covariance an unbiased
estimator can have.

The trials are solved in batches (:mod:`calib.study.batched`): homogeneous,
m34 and refine for all trials of a level at once, radial by
:func:`calib.study.batched_radial.radial_batch` (tested equal to
:func:`calib.methods.radial.solve` trial by trial).

Parameters compared (:func:`calib.parameters.parameter_names`): alpha, beta,
theta, u0, v0, rx, ry, rz (the rotation vector of R_cam_world; each
estimate's on the branch nearest the truth's, so that nothing wraps by
2 pi), tx, ty, tz and, for the methods that estimate them, kappa1..kappaq.
Inside everything is in radians; the report and the plot show angles in
degrees (:data:`calib.parameters.PARAMETERS`).

Examples
--------
>>> from calib.study import run_experiment
>>> from scenes import load_scene
>>> rig = load_scene("corner")
>>> res = run_experiment(rig.default_camera(), rig.points_world_mm, noise_px=(0.5,), trials=20,
...                      methods=("homogeneous", "refine"), seed=1)
>>> res.spread.shape == (2, 1, len(res.parameters))
True
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ..camera import Camera
from ..errors import CalibError
from ..methods import radial, refine
from ..observations import observe
from ..parameters import check_distortion_terms, parameter_names
from ..rotation import nearest_rotation
from ..uncertainty import inverse_normal_matrix
from ..validate import check_correspondences, homogeneous
from .batched import homogeneous_batch, m34_batch, refine_batch

from .batched_radial import radial_batch

__all__ = [
    "ExperimentResult",
    "run_experiment",
    "default_methods",
    "DEFAULT_NOISE_PX",
    "DEFAULT_TRIALS",
    "METHODS",
    "RADIAL_CENTERS",
]

DEFAULT_NOISE_PX = (0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)
DEFAULT_TRIALS = 100
METHODS = ("homogeneous", "m34", "radial", "refine")
# Where the radial method puts the distortion center: the image center (W/2, H/2), the true
# principal point (u0, v0), or a given (u, v) in pixels.
RADIAL_CENTERS = ("image", "principal-point")
MAX_TRIALS = 100_000  # beyond this the arrays (trials x points x 2 x params) stop fitting in memory
# What one noise level's batched solves hold per trial and rig point (Jacobians, their products):
# measured as peak RSS, 2000 against 200 trials of one level, 660 bytes (two-faces, 512 points) and
# 650 (corner, 300); the levels run one after another, so their number does not add.
BYTES_PER_TRIAL_POINT = 700
MAX_EXPERIMENT_BYTES = 2 * 2**30
# Beyond 100 px a pixel's noise is larger than what a calibration is for (the image is ~800 px);
# near 1e308 the solves overflowed (LinAlgError).
MAX_NOISE_PX = 100.0
_ROTATION = slice(5, 8)  # rx, ry, rz in parameter_names(q)


def default_methods() -> tuple[str, ...]:
    """homogeneous, m34, radial, refine."""
    return METHODS


@dataclass(frozen=True, eq=False)
class ExperimentResult:
    """The Monte Carlo table.

    Attributes
    ----------
    camera : Camera
        The true camera.
    scene : str
        The rig's name (or ``""``).
    n_points : int
        Visible points used per trial.
    noise_px : (L,) ndarray
        Noise levels, standard deviation per pixel coordinate.
    trials : int
    seed : int
    methods : tuple of str
        (M,) in the order of the arrays.
    parameters : tuple of str
        (P,) :func:`calib.parameters.parameter_names` (library units: radians).
    truth : (P,) ndarray
    estimates : (M, L, T, P) ndarray
        Every trial's estimate; NaN where a method does not estimate a
        parameter (kappa for the linear methods) or failed.
    bound : (L, P) ndarray
        Standard deviation predicted by refine's covariance at the truth
        (Cramer-Rao for Gaussian noise); NaN for a parameter refine holds fixed.
    failures : (M, L) int ndarray
        Trials a method could not solve.
    refine_options : dict
        ``distortion_terms`` and ``fix`` of the refine method.
    radial_options : dict
        ``distortion_terms``, ``center`` (how the center was chosen:
        ``"image"``, ``"principal-point"`` or ``"given"``) and ``center_px``
        (u, v) of the radial method; empty without radial.
    elapsed_s : dict
        Wall time per method, seconds (for the benchmark and the caption).
    """

    camera: Camera
    scene: str
    n_points: int
    noise_px: np.ndarray
    trials: int
    seed: int
    methods: tuple[str, ...]
    parameters: tuple[str, ...]
    truth: np.ndarray
    estimates: np.ndarray
    bound: np.ndarray
    failures: np.ndarray
    refine_options: dict = field(default_factory=dict)
    radial_options: dict = field(default_factory=dict)
    elapsed_s: dict = field(default_factory=dict)

    def _stat(self, fn) -> np.ndarray:
        with (
            warnings.catch_warnings()
        ):  # a parameter a method does not estimate is all NaN: NaN it stays
            warnings.simplefilter("ignore", RuntimeWarning)
            return fn(self.estimates)

    @property
    def mean(self) -> np.ndarray:
        """(M, L, P) mean estimate."""
        return self._stat(lambda e: np.nanmean(e, axis=2))

    @property
    def bias(self) -> np.ndarray:
        """(M, L, P) mean estimate minus the truth."""
        return self.mean - self.truth

    @property
    def spread(self) -> np.ndarray:
        """(M, L, P) standard deviation over the trials (ddof = 1)."""
        return self._stat(lambda e: np.nanstd(e, axis=2, ddof=1))

    @property
    def rmse(self) -> np.ndarray:
        """(M, L, P) root-mean-square error about the truth, sqrt(bias^2 + spread^2) up to ddof."""
        return self._stat(lambda e: np.sqrt(np.nanmean((e - self.truth) ** 2, axis=2)))

    @property
    def std_error(self) -> float:
        """Relative standard error of a standard deviation estimated from the trials,
        ~1 / sqrt(2 (T - 1))."""
        return float(1.0 / np.sqrt(2.0 * max(self.trials - 1, 1)))

    def caption(self) -> str:
        """One line: the run's size, the rig, the seed, the time, and radial's distortion center."""
        total = sum(self.elapsed_s.values())
        text = (
            f"{self.trials} trials x {len(self.noise_px)} noise levels x "
            f"{len(self.methods)} methods ({', '.join(self.methods)}) on {self.scene or 'the rig'} "
            f"({self.n_points} points), seed {self.seed}: {total:.2f} s"
        )
        if self.radial_options:
            u, v = self.radial_options["center_px"]
            where = {
                "image": "the image center",
                "principal-point": "the true principal point",
            }.get(self.radial_options["center"], "a given point")
            text += f"; radial's distortion center: {where} ({u:.1f}, {v:.1f}) px"
        return text


def _rotvec_near(R: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Rotation vectors of a stack of rotations (T, 3, 3), each on the branch nearest ``reference``.

    w and (|w| + 2 pi k) w / |w| are the same rotation; of k = -1, 0, 1 (the
    branches within reach of an angle in [0, pi]) the one nearest the
    reference is kept, so an estimate near the truth never jumps by 2 pi.
    """
    w = Rotation.from_matrix(R).as_rotvec()
    angle = np.linalg.norm(w, axis=1, keepdims=True)
    axis = np.divide(w, angle, out=np.zeros_like(w), where=angle > 0)
    branches = np.stack([w + 2.0 * np.pi * k * axis for k in (-1, 0, 1)])  # (3, T, 3)
    best = np.argmin(np.linalg.norm(branches - reference, axis=2), axis=0)
    return branches[best, np.arange(len(w))]


def _rows(names, p: dict, w_true: np.ndarray, kappa=None) -> np.ndarray:
    """(T, P) estimates in the order of ``names`` from stacked parameters (``R`` rotations
    or NaN)."""
    T = len(p["alpha"])
    out = np.full((T, len(names)), np.nan)
    out[:, 0:5] = np.column_stack([p[k] for k in ("alpha", "beta", "theta", "u0", "v0")])
    out[:, 8:11] = p["t"]
    finite = np.all(np.isfinite(p["R"].reshape(T, -1)), axis=1)
    if finite.any():
        out[finite, _ROTATION] = _rotvec_near(nearest_rotation(p["R"][finite]), w_true)
    q = len(names) - 11
    if kappa is not None and q:
        out[:, 11:] = kappa[:, :q] if kappa.shape[1] >= q else np.nan
    return out


def _bound(
    camera: Camera, X: np.ndarray, q: int, free: np.ndarray, noise_px: np.ndarray
) -> np.ndarray:
    """(L, P) predicted standard deviations at the truth: sigma sqrt(diag((J^T J)^-1)),
    NaN where fixed.

    The parameters are refine's own (rx, ry, rz its rotation vector), so its
    covariance bounds them directly.
    """
    x_true = refine.params_from_camera(camera, q)
    _, J = refine.model_and_jacobian(x_true, X, q)
    inv, _ = inverse_normal_matrix(J.reshape(2 * len(X), -1)[:, free])
    sigma = np.full(len(free), np.nan)
    sigma[free] = np.sqrt(np.diag(inv))
    return noise_px[:, None] * sigma[None, :]


def _radial_center(radial_center, camera: Camera) -> tuple[str, tuple[float, float]]:
    """(how, (u, v)) of the radial method's distortion center."""
    if isinstance(radial_center, str):
        if radial_center == "image":
            return "image", (camera.width_px / 2.0, camera.height_px / 2.0)
        if radial_center == "principal-point":
            return "principal-point", (float(camera.u0), float(camera.v0))
        raise CalibError(
            f"radial_center must be one of {', '.join(RADIAL_CENTERS)} "
            f"or a point (u, v) in pixels, got {radial_center!r}",
            parameter="radial_center",
        )
    uv = np.asarray(radial_center, dtype=float).ravel()
    if uv.shape != (2,) or not np.all(np.isfinite(uv)):
        raise CalibError(
            f"radial_center must be one of {', '.join(RADIAL_CENTERS)} "
            f"or a point (u, v) in pixels, got {radial_center!r}",
            parameter="radial_center",
        )
    try:
        radial.check_center(uv)  # as radial.solve will, but naming this argument
    except CalibError as exc:
        raise CalibError(str(exc), parameter="radial_center") from None
    return "given", (float(uv[0]), float(uv[1]))


def _check_arguments(noise_px, trials, methods) -> tuple[np.ndarray, int, tuple[str, ...]]:
    noise = np.atleast_1d(np.asarray(noise_px, dtype=float))
    if (
        noise.ndim != 1
        or noise.size == 0
        or not np.all(np.isfinite(noise))
        or np.any(noise <= 0)
        or np.any(noise > MAX_NOISE_PX)
    ):
        raise CalibError(
            f"noise levels must be positive numbers of pixels up to {MAX_NOISE_PX:g}, "
            f"got {np.asarray(noise_px).tolist()}",
            parameter="noise_px",
        )
    trials = int(trials)
    if not 2 <= trials <= MAX_TRIALS:
        raise CalibError(
            f"trials must be between 2 and {MAX_TRIALS} (a spread needs two), got {trials}",
            parameter="trials",
        )
    methods = tuple(default_methods() if methods is None else methods)
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise CalibError(
            f"unknown method {', '.join(unknown) or '(none)'}; choose from {', '.join(METHODS)}",
            parameter="methods",
        )
    return noise, trials, methods


def _check_memory(trials: int, n_points: int) -> None:
    """Refuse a run whose batched solves would not fit in :data:`MAX_EXPERIMENT_BYTES`."""
    need = BYTES_PER_TRIAL_POINT * trials * n_points
    if need > MAX_EXPERIMENT_BYTES:
        most = MAX_EXPERIMENT_BYTES // (BYTES_PER_TRIAL_POINT * n_points)
        raise CalibError(
            f"{trials} trials of {n_points} points need about {need / 2**30:.1f} GB "
            f"of memory ({BYTES_PER_TRIAL_POINT} bytes a point and trial); at most "
            f"{most} trials fit in {MAX_EXPERIMENT_BYTES / 2**30:g} GB",
            parameter="trials",
        )


def run_experiment(
    camera: Camera,
    points_world_mm,
    *,
    noise_px=DEFAULT_NOISE_PX,
    trials: int = DEFAULT_TRIALS,
    methods=None,
    seed: int = 0,
    distortion_terms: int | None = None,
    fix: tuple[str, ...] = (),
    radial_center="image",
    scene: str = "",
) -> ExperimentResult:
    """Run the Monte Carlo experiment.

    Parameters
    ----------
    camera : Camera
        The true camera (its kappa distorts the images).
    points_world_mm : (N, 3) array_like
        The rig; the points the camera sees (in front, inside the image) are used.
    noise_px : sequence of float
        Noise levels, standard deviation per pixel coordinate (> 0).
    trials : int
        Noise draws per level (>= 2).
    methods : sequence of str, optional
        Some of :data:`METHODS`; default :func:`default_methods`.
    seed : int
        Seeds the noise (numpy ``default_rng``).
    distortion_terms : int, optional
        q, the kappa terms of refine and radial (radial takes at least one);
        by default the camera's number of kappa terms.
    fix : tuple of str
        Parameters refine holds fixed (as its ``fix`` option).
    radial_center : {"image", "principal-point"} or (float, float)
        The radial method's distortion center: the image center (W/2, H/2),
        the true principal point (u0, v0), or a given (u, v) in pixels.
    scene : str
        The rig's name, for captions.

    Raises
    ------
    CalibError
        Bad noise levels, trials, q or center, an unknown method, a rig the
        camera sees too little of (or a planar one), an unknown name in
        ``fix``; ``parameter`` names the argument at fault.
    """
    noise, trials, methods = _check_arguments(noise_px, trials, methods)
    q = check_distortion_terms(len(camera.kappa) if distortion_terms is None else distortion_terms)
    try:
        free = refine.free_mask(fix, q)
    except CalibError as exc:
        raise CalibError(str(exc), parameter=exc.parameter or "fix") from None
    center = _radial_center(radial_center, camera) if "radial" in methods else None

    obs = observe(camera, points_world_mm, sigma_px=0.0)
    X = obs.points_world_mm[obs.visible]
    ideal = obs.ideal_px[obs.visible]
    check_correspondences(
        X,
        ideal,
        min_points=max(refine.MIN_POINTS, radial.MIN_POINTS),
        method="experiment",
        why="every method must be able to solve",
        labels=None,
    )
    _check_memory(trials, len(X))
    names = parameter_names(q)
    truth = refine.params_from_camera(camera, q)
    rng = np.random.default_rng(seed)
    estimates = np.full((len(methods), len(noise), trials, len(names)), np.nan)
    elapsed = dict.fromkeys(methods, 0.0)
    radial_options = (
        {}
        if center is None
        else {"distortion_terms": max(q, 1), "center": center[0], "center_px": center[1]}
    )
    study = _Study(camera, X, homogeneous(X), names, truth, q, free, radial_options)
    for level, sigma in enumerate(noise):
        uv = ideal + sigma * rng.standard_normal((trials, len(X), 2))
        study.solve_level(methods, uv, estimates[:, level], elapsed)
    failures = np.sum(~np.isfinite(estimates[..., 0]), axis=2)
    return ExperimentResult(
        camera=camera,
        scene=scene,
        n_points=len(X),
        noise_px=noise,
        trials=trials,
        seed=int(seed),
        methods=methods,
        parameters=names,
        truth=truth,
        estimates=estimates,
        bound=_bound(camera, X, q, free, noise),
        failures=failures,
        refine_options={"distortion_terms": q, "fix": list(fix)},
        radial_options=radial_options,
        elapsed_s=elapsed,
    )


@dataclass(frozen=True)
class _Study:
    """What every level shares: the rig, the truth and the methods' options."""

    camera: Camera
    X: np.ndarray
    Xh: np.ndarray
    names: tuple[str, ...]
    truth: np.ndarray
    q: int
    free: np.ndarray
    radial_options: dict

    def solve_level(self, methods, uv: np.ndarray, out: np.ndarray, elapsed: dict) -> None:
        """Fill ``out`` (M, T, P) for one level's images ``uv`` (T, n, 2); add each method's
        time."""
        homog = None
        for mi, method in enumerate(methods):
            t0 = time.perf_counter()
            if method in ("homogeneous", "refine") and homog is None:
                homog = homogeneous_batch(self.Xh, uv)  # refine starts from it
            if method == "homogeneous":
                out[mi] = _rows(self.names, homog, self.truth[_ROTATION])
            elif method == "m34":
                p = m34_batch(self.Xh, uv)
                out[mi] = _rows(
                    self.names, dict(p, theta=np.full(len(uv), np.pi / 2)), self.truth[_ROTATION]
                )
            elif method == "refine":
                out[mi] = self._refine(homog, uv)
            else:
                out[mi] = self._radial(uv)
            elapsed[method] += time.perf_counter() - t0

    def _refine(self, start: dict, uv: np.ndarray) -> np.ndarray:
        """refine_batch from the homogeneous estimates; rotation vectors re-branched as the
        linear ones."""
        T, q = len(uv), self.q
        R0 = nearest_rotation(np.nan_to_num(start["R"]))
        x0 = np.column_stack(
            [
                start["alpha"],
                start["beta"],
                start["theta"],
                start["u0"],
                start["v0"],
                _rotvec_near(R0, self.truth[_ROTATION]),
                start["t"],
                np.zeros((T, q)),
            ]
        )
        if not self.free[self.names.index("theta")]:
            x0[:, self.names.index("theta")] = np.pi / 2
        x, ok = refine_batch(x0, self.X, uv, q, self.free)
        R = Rotation.from_rotvec(np.nan_to_num(x[:, _ROTATION])).as_matrix()
        R[~ok] = np.nan
        p = dict(zip(("alpha", "beta", "theta", "u0", "v0"), x[:, :5].T), R=R, t=x[:, 8:11])
        return _rows(self.names, p, self.truth[_ROTATION], kappa=x[:, 11:])

    def _radial(self, uv: np.ndarray) -> np.ndarray:
        """The radial method for every trial at once
        (:func:`calib.study.batched_radial.radial_batch`)."""
        size = (self.camera.width_px, self.camera.height_px)
        qr, center = self.radial_options["distortion_terms"], self.radial_options["center_px"]
        p = radial_batch(self.X, uv, image_size_px=size, distortion_terms=qr, center_px=center)
        return _rows(self.names, p, self.truth[_ROTATION], kappa=p["kappa"])
