"""The refine method: every parameter by nonlinear least squares on the pixel error.

After eq. (18) the lecture notes that lambda makes the projection "highly
nonlinear constraints on the q + 11 camera parameters" and that "one is using
nonlinear least-square to solve parameters". This module does exactly that:
starting from a linear estimate it minimises the reprojection error in pixels

    min  sum_i |p_i - p_hat_i(alpha, beta, theta, u0, v0, R, t, kappa)|^2

of the lecture's model (eqs. 17-18) with ``scipy.optimize.least_squares``
(Levenberg-Marquardt, MINPACK's) and the model's analytic Jacobian, and
reports the covariance of the result (:mod:`calib.uncertainty`). With a robust
``loss`` (huber, soft_l1, cauchy) least_squares minimises sum rho((r / s)^2)
instead (trust region reflective) and the derivation lists the points it
down-weighted. With ``circle_radius_mm`` and ``normals_world`` the model is
the centroid of each round dot's image (:mod:`calib.methods.rim`), not the
projection of its center.

A mirrored pairing of rig and image (det R = -1: the image's v axis up, or
the rig's axes left-handed) has no camera with alpha, beta > 0 and a
rotation; refine never returns alpha or beta <= 0, it stops and says which
option undoes each cause (:data:`calib.decompose.MIRRORED_PAIRING`).

The model: projection, then distortion
--------------------------------------
A chain of small functions, each with its own Jacobian:

1. the rigid motion X_c = R X + t, R = exp([w]_x) for the rotation vector w
   (:func:`calib.rotation.matrix_from_rotvec`);
2. :func:`pinhole`: the ideal normalized point n = (x/z, y/z);
3. :func:`distort_normalized`: eq. (17) in normalized coordinates. The
   distortion center is the principal point c = (u0, v0), so for an observed
   pixel p, d^2 of eq. (18) is |m|^2 with m = K2^-1 (p - c) (K2 the upper-left
   2 x 2 block of K): eq. (17), (p - c) = (p_ideal - c) / lambda, becomes
   m lambda(|m|^2) = n;
4. :func:`to_pixels`: p = c + K2 m.

The Jacobian (:func:`model_and_jacobian`) is the chain rule through these:
dX_c / dw = -[R X]_x J_l(w) (J_l the left Jacobian of SO(3),
:func:`calib.rotation.left_jacobian`), dX_c / dt = I; dn / dX_c the
pinhole's; dm / dn = A^-1 and dm / dkappa_p = -A^-1 m d^(2p), with
A = lambda I + 2 lambda' m m^T, by differentiating m lambda(|m|^2) = n
(lambda' = d lambda / d(d^2)); dp / dm = K2. A test checks it against
central differences.

Parameters (names used by ``fix`` and by ``Estimate.sigma``)
------------------------------------------------------------
The names of :mod:`calib.parameters` (:func:`calib.parameters.parameter_names`):
alpha, beta (px), theta (rad), u0, v0 (px), rx, ry, rz (the rotation vector
of R_cam_world, radians, as OpenCV's rvec), tx, ty, tz (mm), kappa1..kappaq.
Groups (:data:`calib.parameters.GROUPS`): ``rotation`` (rx, ry, rz), ``t``
(tx, ty, tz), ``principal_point`` (u0, v0), ``kappa`` (all kappa of the model).
A fixed parameter keeps its start value, except theta: fixing it means no
skew, theta = pi/2 (the value anyone fixes it at).

The Monte Carlo study solves many images at once by a batched
Levenberg-Marquardt (:mod:`calib.study.batched_refine`), tested equal to this one.

Examples
--------
>>> import numpy as np
>>> from calib.camera import Camera
>>> from calib.methods import refine
>>> rng = np.random.default_rng(0)
>>> X = rng.uniform(-100, 100, (40, 3))
>>> cam = Camera(alpha=900., beta=880., u0=380., v0=290., R_cam_world=np.eye(3),
...              t_cam_world_mm=np.array([0., 0., 800.]), kappa=(-0.2, 0.05))
>>> d = refine.solve(X, cam.project(X)[0])
>>> np.round(d.estimate.camera.kappa, 9).tolist(), round(d.estimate.camera.alpha, 6)
([-0.2, 0.05], 900.0)
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from ..camera import Camera
from ..conventions import DEFAULT_HEIGHT_PX, DEFAULT_WIDTH_PX
from ..decompose import MIRRORED_PAIRING, mirrored_pairing
from ..derivation import Derivation, Estimate, reprojection, residual_summary
from ..distortion import distort, lambda_from_d2, max_invertible_radius
from ..errors import CalibError
from ..parameters import GROUPS, check_distortion_terms, parameter_names
from ..rotation import cross_matrix, matrix_and_left_jacobian, matrix_from_rotvec
from ..rotation import nearest_rotation, rotvec_from_matrix
from ..sheets.refine import KAPPA_START, KAPPA_START_DEFAULT, SHEET
from ..uncertainty import covariance_from_jacobian, standard_deviations
from ..validate import check_correspondences, check_in_front
from . import homogeneous, m34, radial, rim

__all__ = [
    "solve", "parameter_names", "free_mask", "params_from_camera", "camera_from_params",
    "pinhole", "distort_normalized", "to_pixels", "model_and_jacobian",
    "circle_model_and_jacobian", "jacobian_at", "pinhole_jacobian", "intrinsics_jacobian",
    "intrinsic_block", "least_squares_fit", "mirrored_pairing", "loss_weights", "LOSSES",
    "DEFAULT_DISTORTION_TERMS", "START_METHODS", "MIN_POINTS",
]

DEFAULT_DISTORTION_TERMS = 2
START_METHODS = {"homogeneous": homogeneous, "m34": m34, "radial": radial}  # the linear starts
MIN_POINTS = 6  # the linear start needs them
LOSSES = ("linear", "huber", "soft_l1", "cauchy")

# Stopping tolerances of least_squares (relative change of cost, of x, and the scaled
# gradient): tight, so that a noise-free solve recovers the camera to ~1e-9 and two
# optimizers of the same cost agree to ~1e-9 px.
_TOL = 1e-12
_MAX_NFEV = 200


# --- Parameters -------------------------------------------------------------------------------

def free_mask(fix, distortion_terms: int) -> np.ndarray:
    """Which parameters are optimised, from the names (or groups) held fixed.

    Raises
    ------
    CalibError
        For a name that is not a parameter of the model.
    """
    names = parameter_names(distortion_terms)
    # A group holds what the model has of it: "kappa" is kappa1..kappa<q>.
    groups = {group: tuple(m for m in members if m in names) for group, members in GROUPS.items()}
    free = np.ones(len(names), dtype=bool)
    for item in fix:
        item = str(item).strip()
        if not item:
            continue
        for name in groups.get(item, (item,)):
            if name not in names:
                extra = "" if not name.startswith("kappa") else (
                    f" (the model has {distortion_terms} kappa terms: "
                    f"distortion_terms = {distortion_terms})")
                raise CalibError(f"cannot fix {item!r}: not a parameter{extra}; choose from "
                                 f"{', '.join(names + tuple(groups))}", parameter="fix")
            free[names.index(name)] = False
    return free


def params_from_camera(camera: Camera, distortion_terms: int) -> np.ndarray:
    """The parameter vector (order :func:`parameter_names`) of a camera.

    R is first made a rotation (nearest one); kappa is padded with zeros or cut to q terms.
    """
    w = rotvec_from_matrix(nearest_rotation(camera.R_cam_world))
    kappa = (tuple(camera.kappa) + (0.0,) * distortion_terms)[:distortion_terms]
    intrinsics = [camera.alpha, camera.beta, camera.theta, camera.u0, camera.v0]
    return np.concatenate([intrinsics, w, camera.t_cam_world_mm, kappa]).astype(float)


def camera_from_params(params: np.ndarray, distortion_terms: int, *,
                       width_px: int = DEFAULT_WIDTH_PX,
                       height_px: int = DEFAULT_HEIGHT_PX) -> Camera:
    """The camera of a parameter vector; the distortion center is the principal point."""
    x = np.asarray(params, dtype=float)
    alpha, beta, theta, u0, v0 = (float(v) for v in x[:5])
    return Camera(alpha=alpha, beta=beta, theta=theta, u0=u0, v0=v0,
                  R_cam_world=matrix_from_rotvec(x[5:8]), t_cam_world_mm=x[8:11],
                  kappa=tuple(x[11:11 + distortion_terms]), width_px=int(width_px),
                  height_px=int(height_px))


# --- The model, one small function per stage ----------------------------------------------------

def pinhole(points_cam_mm: np.ndarray) -> np.ndarray:
    """The ideal normalized points n = (x/z, y/z); NaN at or behind the camera (z <= 0)."""
    z = points_cam_mm[:, 2]
    z = np.where(z > 0, z, np.nan)
    return points_cam_mm[:, :2] / z[:, None]


def distort_normalized(n_ideal: np.ndarray, kappa) -> np.ndarray:
    """m with m lambda(|m|^2) = n (eq. 17 in normalized coordinates: alpha = beta = 1, no skew).

    :func:`calib.distortion.distort` about the origin. Where the model cannot
    produce the points (a kappa whose f(r) = r lambda(r^2) turns before their
    radius, a point behind the camera) the result is NaN, so that an
    optimizer's step into that region is rejected rather than fatal.
    """
    try:
        return distort(n_ideal, (0.0, 0.0), kappa, 1.0, 1.0, np.pi / 2)
    except CalibError:
        return np.full_like(n_ideal, np.nan)


def intrinsic_block(alpha: float, beta: float, theta: float) -> np.ndarray:
    """K2, the upper-left 2 x 2 block of K (eq. 4)."""
    return np.array([[alpha, -alpha / np.tan(theta)], [0.0, beta / np.sin(theta)]])


def to_pixels(m: np.ndarray, alpha: float, beta: float, theta: float, u0: float, v0: float):
    """p = c + K2 m, c = (u0, v0)."""
    return np.array([u0, v0]) + m @ intrinsic_block(alpha, beta, theta).T


def _split(x: np.ndarray, q: int):
    """(alpha, beta, theta, u0, v0), w, t, kappa of a parameter vector."""
    return x[:5], x[5:8], x[8:11], x[11:11 + q]


def model_and_jacobian(params, points_world_mm, distortion_terms: int, *,
                       jacobian: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """The lecture's model, projection then distortion, and its Jacobian (module docstring).

    Parameters
    ----------
    params : (p,) array_like
        One parameter vector (order :func:`parameter_names`, p = 11 + q).
    points_world_mm : (n, 3) array_like
    distortion_terms : int
        q, the number of kappa terms.
    jacobian : bool
        Also return d pixels / d params.

    Returns
    -------
    pixels_px : (n, 2) ndarray
        NaN for points at or behind the camera, or beyond the distortion's reach.
    J : (n, 2, p) ndarray or None
    """
    x = np.asarray(params, dtype=float)
    X = np.asarray(points_world_mm, dtype=float)
    (alpha, beta, theta, u0, v0), w, t, kappa = _split(x, distortion_terms)
    R, J_left = matrix_and_left_jacobian(w)
    RX = X @ R.T
    Xc = RX + t  # X_c = R X + t
    n = pinhole(Xc)
    m = distort_normalized(n, kappa)  # Eq. (17), with d^2 of eq. (18) = |m|^2.
    pixels = to_pixels(m, alpha, beta, theta, u0, v0)
    if not jacobian:
        return pixels, None
    K2 = intrinsic_block(alpha, beta, theta)
    dm_dn, dm_dkappa = _distortion_jacobian(m, kappa)
    dp_dXc = K2 @ dm_dn @ pinhole_jacobian(Xc)  # (n, 2, 3)
    dXc_dw = -cross_matrix(RX) @ J_left  # (n, 3, 3)
    J = np.concatenate([intrinsics_jacobian(m, alpha, beta, theta), dp_dXc @ dXc_dw, dp_dXc,
                        K2 @ dm_dkappa], axis=-1)
    return pixels, J


def pinhole_jacobian(points_cam_mm: np.ndarray) -> np.ndarray:
    """dn / dX_c, rows (1, 0, -x/z) / z and (0, 1, -y/z) / z, (n, 2, 3)."""
    x, y, z = points_cam_mm.T
    J = np.zeros((len(z), 2, 3))
    J[:, 0, 0] = J[:, 1, 1] = 1.0 / z
    J[:, 0, 2] = -x / z**2
    J[:, 1, 2] = -y / z**2
    return J


def _distortion_jacobian(m: np.ndarray, kappa) -> tuple[np.ndarray, np.ndarray]:
    """dm / dn (n, 2, 2) and dm / dkappa (n, 2, q), from m lambda(|m|^2) = n.

    Its differential is A dm = dn - m d^(2p) dkappa_p with A = lambda I + 2 lambda' m m^T,
    a rank-one update of lambda I: A^-1 = (I - g m m^T) / lambda, g = 2 lambda' / (lambda +
    2 lambda' |m|^2).
    """
    d2 = np.sum(m * m, axis=1)
    lam = lambda_from_d2(d2, kappa)
    dlam = sum(p * k * d2 ** (p - 1) for p, k in enumerate(kappa, start=1)) + np.zeros_like(d2)
    g = 2.0 * dlam / (lam + 2.0 * dlam * d2)
    mmT = m[:, :, None] * m[:, None, :]
    A_inv = (np.eye(2) - g[:, None, None] * mmT) / lam[:, None, None]
    powers = d2[:, None] ** np.arange(1, len(kappa) + 1)  # d^(2p), p = 1..q
    return A_inv, -(A_inv @ m[:, :, None]) * powers[:, None, :]


def intrinsics_jacobian(m: np.ndarray, alpha: float, beta: float, theta: float) -> np.ndarray:
    """dp / d(alpha, beta, theta, u0, v0) of p = c + K2 m, (n, 2, 5)."""
    mx, my = m[:, 0], m[:, 1]
    sin_t, cos_t = np.sin(theta), np.cos(theta)
    J = np.zeros((len(m), 2, 5))
    J[:, 0, 0] = mx - cos_t / sin_t * my  # du / dalpha
    J[:, 1, 1] = my / sin_t  # dv / dbeta
    J[:, 0, 2] = alpha * my / sin_t**2  # d(-cot theta) / dtheta = 1 / sin^2
    J[:, 1, 2] = -beta * cos_t / sin_t**2 * my
    J[:, 0, 3] = J[:, 1, 4] = 1.0
    return J


def circle_model_and_jacobian(params, points_world_mm, normals_world, radius_mm: float,
                              distortion_terms: int, *, jacobian: bool = True):
    """The model for round dots: the centroid of each projected dot, and its Jacobian.

    :func:`model_and_jacobian` at the centers plus :func:`calib.methods.rim.centroid_offsets`
    through the same model at the rims.
    """
    def project(P, with_jacobian):
        return model_and_jacobian(params, P, distortion_terms, jacobian=with_jacobian)

    pixels, J = project(points_world_mm, jacobian)
    offsets, J_offsets = rim.centroid_offsets(project, points_world_mm, normals_world, radius_mm,
                                              jacobian=jacobian)
    return pixels + offsets, (J + J_offsets if jacobian else None)


def jacobian_at(camera: Camera, points_world_mm: np.ndarray, distortion_terms: int) -> np.ndarray:
    """d pixels / d parameters at ``camera`` (R made a rotation first), (2n, 11 + q)."""
    X = np.asarray(points_world_mm, dtype=float)
    _, J = model_and_jacobian(params_from_camera(camera, distortion_terms), X, distortion_terms)
    return J.reshape(2 * len(X), -1)


def loss_weights(residuals: np.ndarray, loss: str, loss_scale_px: float) -> np.ndarray:
    """rho'(z), z = (r / s)^2, per residual: the weight scipy's robust loss gives it.

    huber: 1 for |r| <= s, s / |r| beyond; soft_l1: 1 / sqrt(1 + z);
    cauchy: 1 / (1 + z); linear: 1.
    """
    z = (np.asarray(residuals, dtype=float) / loss_scale_px) ** 2
    if loss == "huber":
        return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z)
    if loss == "cauchy":
        return 1.0 / (1.0 + z)
    return np.ones_like(z)


# --- The solve, step by step --------------------------------------------------------------------

def solve(
    points_world_mm,
    pixels_px,
    *,
    labels=None,
    image_size_px: tuple[int, int] = (DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX),
    distortion_terms: int = DEFAULT_DISTORTION_TERMS,
    fix: tuple[str, ...] = (),
    start: str = "homogeneous",
    loss: str = "linear",
    loss_scale_px: float = 1.0,
    circle_radius_mm: float | None = None,
    normals_world=None,
    fit=None,
) -> Derivation:
    """Refine every parameter of the lecture's model by nonlinear least squares.

    Parameters
    ----------
    points_world_mm, pixels_px : (N, 3) and (N, 2) array_like
        Rig points, not coplanar (N >= 6), and their observed pixels (:mod:`calib.conventions`).
    labels, image_size_px : sequence of str (optional), (int, int)
        Names of the points for messages; width and height, carried into the camera.
    distortion_terms : int
        q = 0..3, the number of kappa terms of lambda (eq. 17).
    fix : tuple of str
        Parameters (or groups ``rotation``, ``t``, ``kappa``, ``principal_point``) held
        fixed; see the module docstring.
    start : {"homogeneous", "m34", "radial"}
        The linear method giving the start; radial also seeds kappa, the others start at 0.
    loss, loss_scale_px : {"linear", "huber", "soft_l1", "cauchy"}, float
        rho and s of ``min sum rho((r_i / s)^2)`` over the pixel coordinates' residuals
        (least_squares' losses): linear is least squares; the others grow slower for
        |r| > s, so that a swapped or mistyped point pulls less.
    circle_radius_mm, normals_world : float and (N, 3) array_like, optional
        Centers of round dots of this radius on plates with these normals, whose image
        centroids were measured (:func:`circle_model_and_jacobian`).
    fit : callable, optional
        A stand-in for :func:`least_squares_fit` under the linear loss without circles,
        ``fit(X, uv, q, x0, free) -> dict`` of the same entries or None: the lab passes the
        Monte Carlo's batched Levenberg-Marquardt (:func:`calib.study.batched_refine.fit`).

    Returns
    -------
    Derivation
        Steps: the start, the model (17-18), the iterations, the down-weighted points (robust
        loss), the covariance, sigma, the RMS; ``Estimate.sigma`` in ``sigma_names`` order.

    Raises
    ------
    CalibError
        What the start raises, a bad option, 2N <= free parameters; a mirrored pairing
        (:func:`mirrored_pairing`): the message says which option undoes each cause.
    """
    q = check_distortion_terms(distortion_terms)
    fix = tuple(fix) if not isinstance(fix, str) else tuple(fix.split(","))
    free = free_mask(fix, q)
    loss, loss_scale_px = _check_loss(loss, loss_scale_px)
    X, uv = check_correspondences(points_world_mm, pixels_px, min_points=MIN_POINTS,
                                  method="refine", why="the linear start needs them", labels=labels)
    if 2 * len(X) <= free.sum():
        raise CalibError(f"the refine method needs more than {free.sum()} equations for "
                         f"{free.sum()} free parameters; {len(X)} points give {2 * len(X)}")
    model = _model(X, q, circle_radius_mm, normals_world)
    linear = _start(start, X, uv, labels, image_size_px)
    x0 = params_from_camera(linear.estimate.camera, q)
    if not free[parameter_names(q).index("theta")]:
        x0[2] = np.pi / 2  # no skew
    if loss != "linear" or circle_radius_mm is not None:
        fit = None  # the stand-in serves the plain least squares only
    result = _fit(fit, model, X, uv, q, x0, free, start, loss, loss_scale_px)
    options = {"n_points": len(X), "distortion_terms": q, "fix": list(fix), "start": start,
               "loss": loss, "loss_scale_px": loss_scale_px, "circle_radius_mm": circle_radius_mm}
    return _derivation(result, linear, X, uv, labels, image_size_px, free, x0, options)


def _derivation(fit: dict, linear: Derivation, X, uv, labels, image_size_px, free, x0,
                options: dict) -> Derivation:
    """The steps, the estimate and the warnings of a finished fit."""
    q, start, loss = options["distortion_terms"], options["start"], options["loss"]
    loss_scale_px, n = options["loss_scale_px"], len(X)
    camera = camera_from_params(fit["x"], q, width_px=image_size_px[0], height_px=image_size_px[1])
    start_mirrored = mirrored_pairing(linear.estimate.M, X)
    residuals, rms = reprojection(uv, fit["pixels"])
    _check_right_handed(camera, start, linear, start_mirrored, rms)
    check_in_front(camera.to_camera(X)[:, 2], labels)
    steps = _start_steps(start, linear, x0, free, q, n, options["circle_radius_mm"])
    costs = np.array(fit["costs"])
    steps.append(SHEET.step("lm", {
        "iterations": int(len(costs) - 1), "cost_per_iteration": costs,
        "rms_px_per_iteration": np.sqrt(2.0 * costs / n),
        "function_evaluations": fit["evaluations"], "converged": fit["converged"]},
        note=fit.get("note") if loss == "linear" else SHEET["robust"].note.format(
            loss=loss, loss_scale_px=loss_scale_px)))
    weights = np.ones(2 * n)
    if loss != "linear":
        weights = loss_weights(residuals.ravel(), loss, loss_scale_px)
        steps.append(_down_weighted_step(weights, loss, loss_scale_px, labels))
    uncertainty_steps, cov, sigma, free_names = _uncertainty(fit, weights, free, q)
    steps.extend(uncertainty_steps)
    steps.append(SHEET.step("rms", {**residual_summary(residuals),
                                    "start_rms_px": float(linear.estimate.rms_px),
                                    "start_mirrored": bool(start_mirrored)}))
    warnings = _warnings(camera, cov, free_names, fit, q)
    estimate = Estimate(camera=camera, M=camera.M, reprojected_px=fit["pixels"],
                        residuals_px=residuals, rms_px=rms, sigma=sigma,
                        covariance=cov.covariance, sigma_names=free_names)
    return Derivation("refine", tuple(steps), estimate, tuple(warnings), options)


def _check_loss(loss: str, loss_scale_px: float) -> tuple[str, float]:
    if loss not in LOSSES:
        raise CalibError(f"unknown loss {loss!r}; choose one of {', '.join(LOSSES)}",
                         parameter="loss")
    scale = float(loss_scale_px)
    if not (np.isfinite(scale) and scale > 0):
        raise CalibError(f"the loss scale must be a positive number of pixels, got {loss_scale_px}",
                         parameter="loss_scale_px")
    return loss, scale


def _model(X: np.ndarray, q: int, radius_mm: float | None, normals_world):
    """``model(x, jacobian) -> (pixels, J)``: the projected points, or the centroids of round
    dots."""
    if radius_mm is None:
        if normals_world is not None:
            raise CalibError("the dots' normals are given without their radius (circle_radius_mm)",
                             parameter="circle_radius_mm")
        return lambda x, jacobian: model_and_jacobian(x, X, q, jacobian=jacobian)
    if not (np.isfinite(radius_mm) and radius_mm > 0):
        raise CalibError(f"the dots' radius must be a positive number of mm, got {radius_mm}",
                         parameter="circle_radius_mm")
    if normals_world is None:
        raise CalibError("the circle-center correction needs each dot's plate normal "
                         "(normals_world)", parameter="normals_world")
    normals = np.asarray(normals_world, dtype=float)
    if normals.shape != (len(X), 3):
        raise CalibError(f"normals_world must be one normal (nx, ny, nz) per point: {len(X)} x 3, "
                         f"got {' x '.join(map(str, normals.shape))}", parameter="normals_world")
    return lambda x, jacobian: circle_model_and_jacobian(x, X, normals, radius_mm, q,
                                                         jacobian=jacobian)


def _start(start: str, X, uv, labels, image_size_px) -> Derivation:
    if start not in START_METHODS:
        raise CalibError(f"unknown start {start!r} for refine; choose one of "
                         f"{', '.join(START_METHODS)}", parameter="start")
    return START_METHODS[start].solve(X, uv, labels=labels, image_size_px=image_size_px)


def _start_steps(start, linear: Derivation, x0, free, q, n, circle_radius_mm) -> list:
    """The start (the linear estimate as a parameter vector) and the model (eq. 17)."""
    names = parameter_names(q)
    kappa_start = KAPPA_START.get(start, KAPPA_START_DEFAULT)
    steps = [SHEET.step("start", {"start": start, "start_rms_px": float(linear.estimate.rms_px),
                                  **{f"start_{k}": float(v) for k, v in zip(names, x0)}},
                        note=SHEET["start"].note.format(kappa_start=kappa_start), start=start),
             SHEET.step("17", {"distortion_terms": q,
                               "free": [k for k, f in zip(names, free) if f],
                               "fixed": [k for k, f in zip(names, free) if not f], "n_points": n})]
    if circle_radius_mm is not None:
        steps.append(SHEET.step("circles", {"circle_radius_mm": float(circle_radius_mm)}))
    return steps


def _fit(fit, model, X, uv, q, x0, free, start, loss, loss_scale_px) -> dict:
    """The stand-in ``fit`` where it is given and can, else least squares from x0."""
    result = None if fit is None else fit(X, uv, q, x0, free)
    if result is not None:
        return result
    if not np.all(np.isfinite(model(x0, False)[0])):
        raise CalibError(f"the {start} start puts points behind the camera or outside the "
                         "distortion model's reach; start from m34 or homogeneous instead",
                         parameter="start")
    return least_squares_fit(model, x0, free, uv, loss, loss_scale_px)


def least_squares_fit(model, x0, free, uv, loss, loss_scale_px) -> dict:
    """min over the free parameters of sum rho(|p_i - p_hat_i(x)|^2) by scipy's least_squares.

    Returns the parameters ``x``, the model's ``pixels`` and Jacobian ``J`` (2n, p) there,
    the ``residuals`` model - observed (2n,), the plain cost |r|^2 / 2 at the start and at each
    iterate (``costs``: least_squares
    evaluates the Jacobian at exactly those points), ``evaluations`` and ``converged``.
    """
    def full(xf):
        x = x0.copy()
        x[free] = xf
        return x

    def residuals(xf):
        return (model(full(xf), False)[0] - uv).ravel()

    iterates = []  # (x, cost |r|^2 / 2, J) where least_squares asks for the Jacobian

    def jacobian(xf):
        pixels, J = model(full(xf), True)
        J = J.reshape(uv.size, -1)[:, free]
        if not iterates or not np.array_equal(iterates[-1][0], xf):  # asked twice at the end
            iterates.append((xf.copy(), 0.5 * float(np.sum((pixels - uv) ** 2)), J))
        return J

    result = least_squares(residuals, x0[free], jac=jacobian,
                           method="lm" if loss == "linear" else "trf", loss=loss,
                           f_scale=loss_scale_px, x_scale="jac", ftol=_TOL, xtol=_TOL, gtol=_TOL,
                           max_nfev=_MAX_NFEV)
    if not np.array_equal(iterates[-1][0], result.x):
        jacobian(result.x)
    J = np.zeros((uv.size, len(x0)))
    J[:, free] = iterates[-1][2]
    return {"x": full(result.x), "pixels": uv + result.fun.reshape(uv.shape), "J": J,
            "residuals": result.fun, "costs": [cost for _, cost, _ in iterates],
            "evaluations": int(result.nfev), "converged": bool(result.status > 0)}


def _check_right_handed(camera: Camera, start: str, linear: Derivation, start_mirrored: bool,
                        rms: float):
    """A mirrored pairing is never a result (module docstring).

    Its fit ends at alpha or beta <= 0, or, from a mirrored start, at a right-handed camera
    that reprojects worse than that start (outliers that bent a start are the other way).
    """
    worse = start_mirrored and rms > linear.estimate.rms_px
    if camera.alpha > 0 and camera.beta > 0 and not worse:
        return
    # A mirrored start is the symptom of a mirrored pairing, or of a start bent by outliers (a
    # swapped pair far apart can do it).
    bent = (f" - or outliers bent the {start} start (its RMS is {linear.estimate.rms_px:.3g} px: "
            "check the points the linear method reprojects worst)" if start_mirrored else "")
    ends = (f"the fit ends at alpha = {camera.alpha:.6g}, beta = {camera.beta:.6g} px (a "
            "right-handed camera fits a mirrored pairing only with a focal length negated)"
            if not worse else f"the right-handed camera it finds reprojects to RMS {rms:.3g} px, "
            f"worse than the mirrored start's {linear.estimate.rms_px:.3g} px")
    raise CalibError(f"refine: {MIRRORED_PAIRING}{bent}; {ends}, so refine stops here")


def _down_weighted_step(weights, loss, loss_scale_px, labels):
    """The points a robust loss down-weighted: a coordinate beyond s, lowest weight first."""
    per_point = weights.reshape(-1, 2).min(axis=1)
    edge = float(loss_weights(np.array([loss_scale_px]), loss, loss_scale_px)[0])
    down = np.flatnonzero(per_point < edge)
    down = down[np.argsort(per_point[down], kind="stable")]
    n = len(per_point)
    point_names = list(labels) if labels is not None else [f"point {i + 1}" for i in range(n)]
    return SHEET.step("down_weighted", {
        "loss": loss, "loss_scale_px": loss_scale_px, "n_down_weighted": int(len(down)),
        "down_weighted_indices": [int(i) for i in down],
        "down_weighted_labels": [str(point_names[i]) for i in down],
        "down_weighted_weights": [float(per_point[i]) for i in down]})


def _uncertainty(fit: dict, weights, free, q):
    """The covariance Sigma = s^2 (J^T J)^-1 at the optimum, then sigma_j = sqrt(Sigma_jj)."""
    names = parameter_names(q)
    sw = np.sqrt(weights)
    J = fit["J"][:, free]
    # Covariance: Sigma = s^2 (J^T J)^-1, s^2 = sum r^2 / (2n - p), r weighted as the loss weighs
    # it.
    cov = covariance_from_jacobian(sw[:, None] * J, sw * fit["residuals"])
    free_names = tuple(k for k, f in zip(names, free) if f)
    # Standard deviations: sigma_j = sqrt(Sigma_jj).
    sigma = standard_deviations(cov.covariance, free_names)
    if cov.rank < len(free_names):
        sigma = _undetermined(sigma, sw[:, None] * J, free_names, cov.rank)
    x = fit["x"]
    steps = [SHEET.step("covariance", {"sigma_px": cov.sigma_px, "dof": cov.dof, "rank": cov.rank,
                                       "n_free": len(free_names)}),
             SHEET.step("sigma", {"estimate": {k: float(x[names.index(k)]) for k in free_names},
                                  "sigma": sigma})]
    return steps, cov, sigma, free_names


def _undetermined(sigma: dict, J: np.ndarray, free_names, rank: int) -> dict:
    """``sigma`` with inf for every parameter in the Jacobian's null space.

    The pseudo-inverse's sigma covers only the determined combinations: a plane plus one point
    gave alpha 376 px off with sigma 5e-10 (issue 24). A parameter with any share in a direction
    the data do not fix is not known at all.
    """
    scale = np.linalg.norm(J, axis=0)
    Vt = np.linalg.svd(J / np.where(scale > 0, scale, 1.0), full_matrices=True)[2]
    null = np.abs(Vt[rank:]).max(axis=0) > 1e-6
    out = dict(sigma)
    for name, undetermined in zip(free_names, null):
        if undetermined:
            out[name] = float("inf")
            if name == "theta":
                out["theta_deg"] = float("inf")
    return out


def _warnings(camera, cov, free_names, fit, q) -> list[str]:
    """What the student should know about this fit, in words."""
    # A mirrored start that ended right-handed is judged by calib.methods.plausibility (it solves
    # the rig mirrored to tell a far camera's undetermined handedness from a bent start).
    warnings = []
    if not fit["converged"]:
        warnings.append(f"Levenberg-Marquardt stopped before converging "
                        f"({fit['evaluations']} evaluations)")
    if cov.rank < len(free_names):
        warnings.append(f"the Jacobian has rank {cov.rank} < {len(free_names)} free parameters: "
                        "some combination is not determined by the data (fix some parameters)")
    if q and any(camera.kappa):
        corner = camera.corner_radius()
        r_ok = max_invertible_radius(camera.kappa, corner * 2.0)
        if r_ok < corner:
            warnings.append(f"the refined kappa makes the distortion non-invertible beyond "
                            f"normalized radius {r_ok:.3f}, inside the image "
                            f"(corner at {corner:.3f})")
    return warnings
