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

The trials are batched, not looped, where it matters:

- homogeneous: the null vector of eq. (2) per trial
  (:func:`calib.methods.homogeneous.null_vector`, 12 x 12), then the
  decomposition of eqs. (5)-(9) for all trials at once
  (:func:`calib.decompose.homogeneous_parameters` on the stack of M);
- m34: eq. (12) by least squares for all trials at once (corrected
  semi-normal equations, as accurate as the single solve's QR/SVD), then
  eqs. (14)-(16) at once (:func:`calib.decompose.m34_parameters`);
- refine: a batched Levenberg-Marquardt (Gauss-Newton with a damping per
  trial) on the model and Jacobian of :mod:`calib.methods.refine` for all
  trials at once, from the homogeneous estimates; a test checks it against the
  single solve;
- any other registered method (radial) is solved trial by trial with
  :func:`calib.methods.solve`.

Parameters compared: alpha, beta, theta, u0, v0, the rotation error
(rot_x, rot_y, rot_z: the rotation vector of R_est R_true^T, radians, about
the camera's axes; zero for the truth), tx, ty, tz and, for the methods that
estimate them, kappa1..kappaq. Inside everything is in radians; the table,
the CSV and the plot show theta and the rotation in degrees.

Examples
--------
>>> from calib.experiment import run_experiment, scene_camera
>>> from scenes import load_scene
>>> rig = load_scene("corner")
>>> res = run_experiment(scene_camera(rig), rig.points_world_mm, noise_px=(0.5,), trials=20,
...                      methods=("homogeneous", "refine"), seed=1)
>>> res.spread.shape == (2, 1, len(res.parameters))
True
"""

from __future__ import annotations

import io
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from .camera import Camera
from .decompose import depth_signs, homogeneous_parameters, m34_parameters
from .errors import CalibError
from .methods import METHODS, homogeneous, m34
from .methods import refine as refine_method
from .methods import solve
from .observations import observe
from .uncertainty import inverse_normal_matrix
from .validate import check_correspondences
from .validate import homogeneous as homogeneous_points

__all__ = ["ExperimentResult", "run_experiment", "scene_camera", "default_methods", "refine_batch", "table_rows",
           "to_csv", "write_csv", "format_table", "DEFAULT_NOISE_PX", "DEFAULT_TRIALS", "BATCHED_METHODS", "DISPLAY"]

DEFAULT_NOISE_PX = (0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)
DEFAULT_TRIALS = 100
BATCHED_METHODS = ("homogeneous", "m34", "refine")
MAX_TRIALS = 100_000  # beyond this the arrays (trials x points x 2 x params) stop fitting in memory
# The batched Levenberg-Marquardt: damping mu (times the unit diagonal of the
# column-scaled J^T J) starts small and moves by these factors; a trial stops
# when the next step would lower the cost by less than _COST_RTOL (relative:
# the parameters have then converged to far below their spread), when mu
# passes _MU_MAX, or after _MAX_ITERATIONS.
_MU_START, _MU_DOWN, _MU_UP, _MU_MAX = 1e-8, 0.1, 10.0, 1e8
_COST_RTOL = 1e-12
_MAX_ITERATIONS = 50

# How a parameter is shown: its display name, unit and the factor from the inside unit.
DISPLAY = {
    "alpha": ("alpha", "px", 1.0), "beta": ("beta", "px", 1.0), "theta": ("theta_deg", "deg", np.degrees(1.0)),
    "u0": ("u0", "px", 1.0), "v0": ("v0", "px", 1.0),
    "rot_x": ("rot_x_deg", "deg", np.degrees(1.0)), "rot_y": ("rot_y_deg", "deg", np.degrees(1.0)),
    "rot_z": ("rot_z_deg", "deg", np.degrees(1.0)),
    "tx": ("tx", "mm", 1.0), "ty": ("ty", "mm", 1.0), "tz": ("tz", "mm", 1.0),
}
_ROTATION = ("rot_x", "rot_y", "rot_z")


def _display(name: str) -> tuple[str, str, float]:
    return DISPLAY.get(name, (name, "", 1.0))


def default_methods() -> tuple[str, ...]:
    """homogeneous, m34, refine, and radial when it is registered."""
    return BATCHED_METHODS + tuple(m for m in ("radial",) if m in METHODS)


def scene_camera(rig, *, kappa=()) -> Camera:
    """The camera of a stored scene: its default intrinsics and orbit view (and optional kappa)."""
    return rig.default_camera(kappa=tuple(kappa))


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
        (P,) inside names (theta, rot_* in radians; see :data:`DISPLAY`).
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
    elapsed_s: dict = field(default_factory=dict)

    def _stat(self, fn) -> np.ndarray:
        with warnings.catch_warnings():  # a parameter a method does not estimate is all NaN: NaN it stays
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
        """Relative standard error of a standard deviation estimated from the trials, ~1 / sqrt(2 (T - 1))."""
        return float(1.0 / np.sqrt(2.0 * max(self.trials - 1, 1)))

    def caption(self) -> str:
        total = sum(self.elapsed_s.values())
        return (f"{self.trials} trials x {len(self.noise_px)} noise levels x {len(self.methods)} methods "
                f"({', '.join(self.methods)}) on {self.scene or 'the rig'} ({self.n_points} points), "
                f"seed {self.seed}: {total:.2f} s")


def _nearest_rotations(R: np.ndarray) -> np.ndarray:
    """The nearest rotation to each of a stack of 3 x 3 matrices (a linear R may be slightly off)."""
    U, _, Vt = np.linalg.svd(R)
    d = np.sign(np.linalg.det(U @ Vt))
    U[..., :, 2] *= d[..., None]
    return U @ Vt


def _rotation_errors(R_est: np.ndarray, R_true: np.ndarray) -> np.ndarray:
    """rotvec(R_est R_true^T) for a stack (..., 3, 3): the small rotation about the camera's axes."""
    shape = R_est.shape[:-2]
    rel = _nearest_rotations(R_est.reshape(-1, 3, 3)) @ R_true.T
    return Rotation.from_matrix(rel).as_rotvec().reshape(shape + (3,))


def _pack(names, alpha, beta, theta, u0, v0, R, t, R_true, kappa=None) -> np.ndarray:
    """(T, P) estimates in the order of ``names`` from stacked parameters."""
    T = len(alpha)
    out = np.full((T, len(names)), np.nan)
    values = {"alpha": alpha, "beta": beta, "theta": theta, "u0": u0, "v0": v0,
              "tx": t[:, 0], "ty": t[:, 1], "tz": t[:, 2]}
    finite = np.all(np.isfinite(R.reshape(T, -1)), axis=1)
    rot = np.full((T, 3), np.nan)
    if finite.any():
        rot[finite] = _rotation_errors(R[finite], R_true)
    values.update(zip(_ROTATION, rot.T))
    if kappa is not None:
        values.update({f"kappa{p}": kappa[:, p - 1] for p in range(1, kappa.shape[1] + 1)})
    for j, name in enumerate(names):
        if name in values:
            out[:, j] = values[name]
    return out


def _homogeneous_batch(Xh: np.ndarray, uv: np.ndarray) -> dict[str, np.ndarray]:
    """The homogeneous method for a stack of images: null vectors per trial, eqs. (5)-(9) at once."""
    M = np.stack([homogeneous.null_vector(Xh, pixels)[0] for pixels in uv]).reshape(-1, 3, 4)
    return homogeneous_parameters(M, depth_signs(M, Xh))


def _least_squares_batch(A: np.ndarray, U: np.ndarray) -> np.ndarray:
    """argmin |A m - U| for a stack (T, rows, k), (T, rows), without a LAPACK call per trial.

    Corrected semi-normal equations: with the columns scaled to unit norm
    (A_s = A D^-1), solve A_s^T A_s y = A_s^T U, then once more for the
    residual, y += (A_s^T A_s)^-1 A_s^T (U - A_s y). The correction recovers
    what forming A_s^T A_s lost (it squares the condition number, which the
    scaling has brought to ~1e3 for eq. 12), so the result agrees with
    ``numpy.linalg.lstsq`` of the scaled system to ~1e-13 (the m34 method's
    unscaled QR/SVD itself is good to cond(A) eps ~ 1e-10 here; tested).
    """
    D = np.sqrt(np.einsum("tri,tri->ti", A, A))
    As = A / D[:, None, :]
    AsT = As.transpose(0, 2, 1)
    N = AsT @ As
    y = np.linalg.solve(N, AsT @ U[..., None])
    r = U[..., None] - As @ y
    y += np.linalg.solve(N, AsT @ r)
    return y[..., 0] / D


def _m34_batch(Xh: np.ndarray, uv: np.ndarray) -> dict[str, np.ndarray]:
    """The m34 method for a stack of images: eq. (12) for all trials, then eqs. (14)-(16) at once."""
    systems = [m34.design_matrix(Xh, pixels) for pixels in uv]
    m = _least_squares_batch(np.stack([A for A, _ in systems]), np.stack([U for _, U in systems]))
    M = np.concatenate([m, np.ones((len(m), 1))], axis=1).reshape(-1, 3, 4)
    return m34_parameters(M, depth_signs(M, Xh))


def refine_batch(x0: np.ndarray, points_world_mm: np.ndarray, pixels_px: np.ndarray, distortion_terms: int,
                 free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Levenberg-Marquardt for many images at once (the refine method's cost, model and Jacobian).

    Parameters
    ----------
    x0 : (T, p) ndarray
        Start per trial (order :func:`calib.methods.refine.parameter_names`).
    points_world_mm : (n, 3) ndarray
    pixels_px : (T, n, 2) ndarray
    distortion_terms : int
    free : (p,) bool ndarray

    Returns
    -------
    x : (T, p) ndarray
        The refined parameters; NaN rows for trials that failed.
    ok : (T,) bool ndarray

    Notes
    -----
    Per trial: with J_s the Jacobian of the free parameters scaled to unit
    columns, solve (J_s^T J_s + mu I) delta_s = -J_s^T r, accept the step if the
    cost drops (then mu /= 10) or reject it (mu *= 10). Only trials not yet
    converged are evaluated. From a linear start, 4-8 evaluations suffice.
    """
    q = distortion_terms
    X = np.asarray(points_world_mm, dtype=float)
    uv = np.asarray(pixels_px, dtype=float)
    T, n = uv.shape[:2]
    free = np.asarray(free, dtype=bool)

    def evaluate(x_try: np.ndarray, pixels_try: np.ndarray):
        """cost |r|^2, J^T J and J^T r of the free parameters (J itself is not kept)."""
        pixels, J = refine_method.model_and_jacobian(x_try, X, q)
        r = (pixels - pixels_try).reshape(len(x_try), 2 * n)
        Jf = J.reshape(len(x_try), 2 * n, -1)
        if not free.all():
            Jf = Jf[:, :, free]
        JtJ = Jf.transpose(0, 2, 1) @ Jf
        Jtr = (Jf.transpose(0, 2, 1) @ r[..., None])[..., 0]
        return np.einsum("tm,tm->t", r, r), JtJ, Jtr

    x = np.array(x0, dtype=float)
    cost, JtJ, Jtr = evaluate(x, uv)
    ok = np.isfinite(cost)
    active = ok.copy()
    mu = np.full(T, _MU_START)
    diagonal = np.arange(int(free.sum()))
    for _ in range(_MAX_ITERATIONS):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        # Column scaling D = sqrt(diag(J^T J)): A = D^-1 J^T J D^-1 has a unit diagonal.
        scale = np.sqrt(np.maximum(JtJ[idx][:, diagonal, diagonal], 1e-300))
        A = JtJ[idx] / scale[:, :, None] / scale[:, None, :]
        A[:, diagonal, diagonal] += mu[idx, None]
        g = Jtr[idx] / scale
        step_s = -np.linalg.solve(A, g[..., None])[..., 0]
        # The decrease of |r|^2 the linear model predicts for the step: when that is below
        # _COST_RTOL of the cost, the trial has converged (no evaluation needed).
        predicted = -2.0 * np.einsum("ti,ti->t", g, step_s) - np.einsum("ti,tij,tj->t", step_s, A, step_s)
        done = predicted <= _COST_RTOL * cost[idx]
        active[idx[done]] = False
        keep = ~done
        idx, step_s, scale = idx[keep], step_s[keep], scale[keep]
        if idx.size == 0:
            break
        x_new = x[idx].copy()
        x_new[:, free] += step_s / scale
        cost_new, JtJ_new, Jtr_new = evaluate(x_new, uv[idx])
        better = np.isfinite(cost_new) & (cost_new <= cost[idx])
        acc = idx[better]
        x[acc], cost[acc], JtJ[acc], Jtr[acc] = x_new[better], cost_new[better], JtJ_new[better], Jtr_new[better]
        mu[idx] = np.where(better, mu[idx] * _MU_DOWN, mu[idx] * _MU_UP)
        active[idx[mu[idx] >= _MU_MAX]] = False  # the damping has shrunk every step to nothing
    x[~ok] = np.nan
    return x, ok


def _bound(camera: Camera, X: np.ndarray, names: tuple[str, ...], q: int, free: np.ndarray,
           noise_px: np.ndarray) -> np.ndarray:
    """(L, P) predicted standard deviations at the truth: sigma sqrt(diag((J^T J)^-1)), rotation via J_l."""
    x_true = refine_method.params_from_camera(camera, q)
    _, J = refine_method.model_and_jacobian(x_true[None], X, q)
    inv, _ = inverse_normal_matrix(J[0].reshape(2 * len(X), -1)[:, free])
    refine_names = refine_method.parameter_names(q)
    full = np.zeros((len(refine_names), len(refine_names)))
    full[np.ix_(free, free)] = inv
    var = dict(zip(refine_names, np.diag(full)))
    # The rotation error delta = rotvec(R_est R_true^T) = J_l(w) (w_est - w) to first order.
    Jl = refine_method._left_jacobian(x_true[5:8])
    cov_rot = Jl @ full[5:8, 5:8] @ Jl.T
    var.update(zip(_ROTATION, np.diag(cov_rot)))
    out = np.full((len(noise_px), len(names)), np.nan)
    free_names = {k for k, f in zip(refine_names, free) if f}
    for j, name in enumerate(names):
        determined = name in free_names or (name in _ROTATION and free[5:8].any())
        if determined:
            out[:, j] = noise_px * np.sqrt(var[name])
    return out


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
        Default :func:`default_methods`.
    seed : int
        Seeds the noise (numpy ``default_rng``).
    distortion_terms : int, optional
        refine's q; by default the camera's number of kappa terms.
    fix : tuple of str
        Parameters refine holds fixed (as its ``fix`` option).
    scene : str
        The rig's name, for captions.

    Raises
    ------
    CalibError
        Bad noise levels or trials, an unknown method, a rig the camera sees
        too little of (or a planar one), an unknown name in ``fix``.
    """
    noise = np.atleast_1d(np.asarray(noise_px, dtype=float))
    if noise.ndim != 1 or noise.size == 0 or not np.all(np.isfinite(noise)) or np.any(noise <= 0):
        raise CalibError(f"noise levels must be positive numbers of pixels, got {np.asarray(noise_px).tolist()}")
    trials = int(trials)
    if not 2 <= trials <= MAX_TRIALS:
        raise CalibError(f"trials must be between 2 and {MAX_TRIALS} (a spread needs two), got {trials}")
    methods = tuple(default_methods() if methods is None else methods)
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise CalibError(f"unknown method {', '.join(unknown) or '(none)'}; choose from {', '.join(METHODS)}")
    q = len(camera.kappa) if distortion_terms is None else int(distortion_terms)
    if not 0 <= q <= refine_method.MAX_DISTORTION_TERMS:
        raise CalibError(f"distortion_terms must be 0..{refine_method.MAX_DISTORTION_TERMS}, got {q}")
    free = refine_method.free_mask(fix, q)

    obs = observe(camera, points_world_mm, sigma_px=0.0)
    X = obs.points_world_mm[obs.visible]
    ideal = obs.ideal_px[obs.visible]
    check_correspondences(X, ideal, min_points=max(refine_method.MIN_POINTS, 8), method="experiment",
                          why="every method must be able to solve", labels=None)
    Xh = homogeneous_points(X)
    n = len(X)
    names = refine_method.BASE_NAMES[:5] + _ROTATION + ("tx", "ty", "tz") + tuple(f"kappa{p}" for p in range(1, q + 1))
    kappa_true = (tuple(camera.kappa) + (0.0,) * q)[:q]
    truth = np.array([camera.alpha, camera.beta, camera.theta, camera.u0, camera.v0, 0.0, 0.0, 0.0,
                      *camera.t_cam_world_mm, *kappa_true])
    R_true = camera.R_cam_world
    rng = np.random.default_rng(seed)
    estimates = np.full((len(methods), len(noise), trials, len(names)), np.nan)
    elapsed = dict.fromkeys(methods, 0.0)
    theta_index = refine_method.parameter_names(q).index("theta")

    _run_levels(methods, noise, trials, rng, ideal, X, Xh, names, R_true, q, free, theta_index, camera,
                estimates, elapsed)
    failures = np.sum(~np.isfinite(estimates[..., 0]), axis=2)
    bound = _bound(camera, X, names, q, free, noise)
    return ExperimentResult(camera=camera, scene=scene, n_points=n, noise_px=noise, trials=trials, seed=int(seed),
                            methods=methods, parameters=names, truth=truth, estimates=estimates, bound=bound,
                            failures=failures, refine_options={"distortion_terms": q, "fix": list(fix)},
                            elapsed_s=elapsed)


def _run_levels(methods, noise, trials, rng, ideal, X, Xh, names, R_true, q, free, theta_index, camera,
                estimates, elapsed) -> None:
    """Fill ``estimates`` (M, L, T, P) level by level, and ``elapsed`` per method."""
    n = len(X)
    for level, sigma in enumerate(noise):
        uv = ideal + sigma * rng.standard_normal((trials, n, 2))
        homog = None
        for mi, method in enumerate(methods):
            t0 = time.perf_counter()
            if method in ("homogeneous", "refine"):
                if homog is None:
                    homog = _homogeneous_batch(Xh, uv)
                p = homog
            if method == "homogeneous":
                estimates[mi, level] = _pack(names, p["alpha"], p["beta"], p["theta"], p["u0"], p["v0"], p["R"],
                                             p["t"], R_true)
            elif method == "m34":
                p = _m34_batch(Xh, uv)
                estimates[mi, level] = _pack(names, p["alpha"], p["beta"], np.full(trials, np.pi / 2), p["u0"],
                                             p["v0"], p["R"], p["t"], R_true)
            elif method == "refine":
                R0 = _nearest_rotations(p["R"])
                x0 = np.column_stack([p["alpha"], p["beta"], p["theta"], p["u0"], p["v0"],
                                      Rotation.from_matrix(R0).as_rotvec(), p["t"], np.zeros((trials, q))])
                if not free[theta_index]:
                    x0[:, theta_index] = np.pi / 2
                x, _ = refine_batch(x0, X, uv, q, free)
                R = Rotation.from_rotvec(np.nan_to_num(x[:, 5:8])).as_matrix()
                R[~np.isfinite(x[:, 0])] = np.nan
                estimates[mi, level] = _pack(names, x[:, 0], x[:, 1], x[:, 2], x[:, 3], x[:, 4], R, x[:, 8:11],
                                             R_true, kappa=x[:, 11:11 + q])
            else:
                estimates[mi, level] = _loop(method, X, uv, names, R_true, q, camera)
            elapsed[method] += time.perf_counter() - t0


def _loop(method: str, X, uv, names, R_true, q, camera) -> np.ndarray:
    """A method without a batched form, trial by trial; a trial it cannot solve stays NaN."""
    T = len(uv)
    rows = np.full((T, len(names)), np.nan)
    size = (camera.width_px, camera.height_px)
    for k in range(T):
        try:
            cam = solve(method, X, uv[k], image_size_px=size).estimate.camera
        except CalibError:
            continue
        kappa = np.array([(tuple(cam.kappa) + (np.nan,) * q)[:q]]) if q else None
        rows[k] = _pack(names, [cam.alpha], [cam.beta], [cam.theta], [cam.u0], [cam.v0], cam.R_cam_world[None],
                        cam.t_cam_world_mm[None], R_true, kappa=kappa)[0]
    return rows


def table_rows(result: ExperimentResult) -> list[dict]:
    """One row per method, noise level and parameter, in display units (theta and rotation in degrees)."""
    rows = []
    mean, bias, spread, rmse = result.mean, result.bias, result.spread, result.rmse
    for mi, method in enumerate(result.methods):
        for li, sigma in enumerate(result.noise_px):
            for j, name in enumerate(result.parameters):
                shown, unit, f = _display(name)
                rows.append({"method": method, "noise_px": float(sigma), "parameter": shown, "unit": unit,
                             "truth": f * result.truth[j], "mean": f * mean[mi, li, j], "bias": f * bias[mi, li, j],
                             "std": f * spread[mi, li, j], "rmse": f * rmse[mi, li, j],
                             "bound_std": f * result.bound[li, j], "failures": int(result.failures[mi, li]),
                             "trials": result.trials})
    return rows


def to_csv(result: ExperimentResult) -> str:
    """The table as CSV text (header line, then :func:`table_rows`)."""
    rows = table_rows(result)
    columns = list(rows[0])
    out = io.StringIO()
    out.write(",".join(columns) + "\n")
    for row in rows:
        out.write(",".join(f"{row[c]:.10g}" if isinstance(row[c], float) else str(row[c]) for c in columns) + "\n")
    return out.getvalue()


def write_csv(result: ExperimentResult, path) -> None:
    """Write :func:`to_csv` to ``path``."""
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(to_csv(result))


def format_table(result: ExperimentResult) -> str:
    """A text table per parameter: noise, the bound, then each method's spread and bias."""
    spread, bias = result.spread, result.bias
    head = f"{'noise px':>9} {'bound':>10} " + " ".join(f"{m + ' std':>15} {m + ' bias':>15}" for m in result.methods)
    lines = [result.caption(), "std: spread over the trials; bias: mean - truth; bound: refine's predicted std "
             "(Cramer-Rao) at the truth", ""]
    for j, name in enumerate(result.parameters):
        shown, unit, f = _display(name)
        lines += [f"{shown} ({unit or 'dimensionless'}), truth {f * result.truth[j]:.6g}", head]
        for li, sigma in enumerate(result.noise_px):
            cells = " ".join(f"{f * spread[mi, li, j]:>15.4g} {f * bias[mi, li, j]:>+15.4g}"
                             for mi in range(len(result.methods)))
            lines.append(f"{sigma:>9.3g} {f * result.bound[li, j]:>10.4g} {cells}")
        lines.append("")
    if result.failures.any():
        for mi, method in enumerate(result.methods):
            if result.failures[mi].any():
                lines.append(f"{method}: {int(result.failures[mi].sum())} trial(s) failed and are left out")
    return "\n".join(lines)
