"""The refine method: every parameter by nonlinear least squares on the pixel error.

After eq. (18) the lecture notes that lambda makes the projection "highly
nonlinear constraints on the q + 11 camera parameters" and that "one is using
nonlinear least-square to solve parameters". This module does exactly that:
starting from a linear estimate it minimises the reprojection error in pixels

    min  sum_i |p_i - p_hat_i(alpha, beta, theta, u0, v0, R, t, kappa)|^2

of the lecture's model (eqs. 17-18, :mod:`calib.distortion`) by
Levenberg-Marquardt (:func:`refine_batch`, one model evaluation with its
analytic Jacobian per iteration, the same code the Monte Carlo study runs for
many trials at once), and reports the covariance of the result
(:mod:`calib.uncertainty`). With a robust ``loss`` (huber, soft_l1, cauchy)
scipy's ``least_squares`` minimises sum rho((r / s)^2) instead and the
derivation lists the points it down-weighted. With ``circle_radius_mm`` and
``normals_world`` the model is the centroid of each round dot's image
(:mod:`calib.methods.rim`), not the projection of its center.

A mirrored pairing of rig and image (det R = -1: the image's v axis up, or
the rig's axes left-handed) has no camera with alpha, beta > 0 and a
rotation; refine never returns alpha or beta <= 0, it stops and says which
option undoes each cause (:data:`calib.decompose.MIRRORED_PAIRING`).

The model, in normalized coordinates
------------------------------------
With X_c = R X + t = (x, y, z), the ideal normalized point is n = (x/z, y/z).
The distortion center is the principal point c = (u0, v0), so for an observed
pixel p, d^2 of eq. (18) is |m|^2 with m = N (p - c) = K2^-1 (p - c) (K2 the
upper-left 2 x 2 block of K): d^2 does not depend on the intrinsics once
written in m. Eq. (17), (p - c) = (p_ideal - c) / lambda, becomes

    m lambda(|m|^2) = n,    p = c + K2 m,

so m is n pulled towards the center, found per point by
:func:`calib.distortion.distort` (solving f(r) = r lambda(r^2) = |n|).

The Jacobian by implicit differentiation
----------------------------------------
Differentiating m lambda(|m|^2) = n gives A dm = dn - m d^(2p) dkappa_p with
A = lambda I + 2 lambda' m m^T (lambda' = d lambda / d(d^2)), inverted in
closed form: A^-1 = (I - 2 lambda' m m^T / (lambda + 2 lambda' |m|^2)) / lambda.
dn / dX_c is the pinhole's, dX_c / dw = -[R X]_x J_l(w) for the rotation
vector w (J_l the left Jacobian of SO(3)), dX_c / dt = I, and the intrinsics
enter only p = c + K2 m. A test checks it against central differences.

Parameters (names used by ``fix`` and by ``Estimate.sigma``)
------------------------------------------------------------
The names of :mod:`calib.parameters` (:func:`calib.parameters.parameter_names`):
alpha, beta (px), theta (rad), u0, v0 (px), rx, ry, rz (the rotation vector
of R_cam_world, radians, as OpenCV's rvec), tx, ty, tz (mm), kappa1..kappaq.
Groups (:data:`calib.parameters.GROUPS`): ``rotation`` (rx, ry, rz), ``t``
(tx, ty, tz), ``principal_point`` (u0, v0), ``kappa`` (all kappa of the model).
A fixed parameter keeps its start value, except theta: fixing it means no
skew, theta = pi/2 (the value anyone fixes it at).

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

import math

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from ..camera import Camera
from ..conventions import DEFAULT_HEIGHT_PX, DEFAULT_WIDTH_PX
from ..decompose import MIRRORED_PAIRING, mirrored_pairing
from ..derivation import Derivation, Estimate, reprojection, residual_summary
from ..distortion import _newton as _radius_newton  # distort's own Newton step on the radius
from ..distortion import distort, max_invertible_radius
from ..errors import CalibError
from ..parameters import CAMERA_PARAMETERS, GROUPS, MAX_KAPPA_TERMS, check_distortion_terms, parameter_names
from ..rotation import nearest_rotation, rotvec_from_matrix
from ..sheets.refine import KAPPA_START, KAPPA_START_DEFAULT, SHEET
from ..uncertainty import covariance_from_jacobian, standard_deviations
from ..validate import check_correspondences, check_in_front

__all__ = [
    "solve", "parameter_names", "free_mask", "params_from_camera", "camera_from_params",
    "model_and_jacobian", "jacobian_at", "refine_batch", "mirrored_pairing", "loss_weights", "LOSSES",
    "DEFAULT_DISTORTION_TERMS", "START_METHODS", "MIN_POINTS",
]

# The parameters module's names, under the names calib.experiment still reads them by.
BASE_NAMES = CAMERA_PARAMETERS
MAX_DISTORTION_TERMS = MAX_KAPPA_TERMS
DEFAULT_DISTORTION_TERMS = 2
START_METHODS = ("homogeneous", "m34", "radial")
MIN_POINTS = 6  # the linear start needs them

# Stopping tolerances of least_squares (relative change of cost, of x, and
# the scaled gradient): tight, so that a noise-free solve recovers the camera
# to ~1e-9 and two optimizers of the same cost agree to ~1e-9 px.
_TOL = 1e-12
_MAX_NFEV = 200
# Below this rotation angle (rad) the left Jacobian uses its Taylor series
# (a - sin a loses digits to cancellation; the series' next term is a^6 / 362880).
_SMALL_ANGLE = 1e-3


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
                extra = (f" (the model has {distortion_terms} kappa terms: distortion_terms = {distortion_terms})"
                         if name.startswith("kappa") else "")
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
    return np.concatenate([[camera.alpha, camera.beta, camera.theta, camera.u0, camera.v0], w,
                           camera.t_cam_world_mm, kappa]).astype(float)


def jacobian_at(camera: Camera, points_world_mm: np.ndarray, distortion_terms: int) -> np.ndarray:
    """d pixels / d parameters at ``camera`` (R made a rotation first), (2n, 11 + q), kept with the camera.

    The lab asks it twice of one estimate (the principal point's conditioning,
    :mod:`calib.conditioning`, and the points' influence, :mod:`calib.influence`);
    it is computed once and kept in the camera's own cache for as long as the
    same points array is asked about.
    """
    key = ("jacobian", distortion_terms)
    cached = camera._cache.get(key)
    if cached is not None and cached[0] is points_world_mm:
        return cached[1]
    X = np.asarray(points_world_mm, dtype=float)
    _, J = model_and_jacobian(params_from_camera(camera, distortion_terms)[None], X, distortion_terms)
    J = J[0].reshape(2 * len(X), -1)
    J.setflags(write=False)
    camera._cache[key] = (points_world_mm, J)
    return J


def camera_from_params(params: np.ndarray, distortion_terms: int, *, width_px: int = DEFAULT_WIDTH_PX,
                       height_px: int = DEFAULT_HEIGHT_PX) -> Camera:
    """The camera of a parameter vector; the distortion center is the principal point."""
    x = np.asarray(params, dtype=float)
    return Camera(alpha=float(x[0]), beta=float(x[1]), theta=float(x[2]), u0=float(x[3]), v0=float(x[4]),
                  R_cam_world=Rotation.from_rotvec(x[5:8]).as_matrix(), t_cam_world_mm=x[8:11],
                  kappa=tuple(x[11:11 + distortion_terms]), width_px=int(width_px), height_px=int(height_px))


# The generators of rotations, [v]_x = v_0 G_0 + v_1 G_1 + v_2 G_2, as one (3, 9) matrix: one matrix
# product builds [v]_x, each entry exactly +-v_k or 0.
_GENERATORS = np.array([[[0, 0, 0], [0, 0, -1], [0, 1, 0]],
                        [[0, 0, 1], [0, 0, 0], [-1, 0, 0]],
                        [[0, -1, 0], [1, 0, 0], [0, 0, 0]]], dtype=float).reshape(3, 9)
_GENERATORS.setflags(write=False)


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]_x for (..., 3) vectors: [v]_x a = v x a."""
    return (v @ _GENERATORS).reshape(v.shape + (3,))


_I3 = np.eye(3)
_I3.setflags(write=False)
_P_FROM_2 = np.arange(2, MAX_KAPPA_TERMS + 1)  # the p of p kappa_p d^(2(p-1)) in d lambda / d(d^2), p >= 2


def _rotation_and_left_jacobian(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R = exp([w]_x) and its left Jacobian J_l(w), from the same [w]_x and [w]_x^2 (a = |w|).

    R = I + (sin a)/a [w]_x + (1 - cos a)/a^2 [w]_x^2 (Rodrigues), and
    J_l = I + (1 - cos a)/a^2 [w]_x + (a - sin a)/a^3 [w]_x^2, with
    exp([w + dw]_x) = exp([J_l(w) dw]_x) exp([w]_x) to first order.
    """
    a = np.linalg.norm(w, axis=-1)
    small = a < _SMALL_ANGLE
    any_small = small.any()
    a_safe = np.where(small, 1.0, a) if any_small else a
    sin_a = np.sin(a_safe)
    # 1 - cos a = 2 sin^2(a/2) has no cancellation; a - sin a has, so small angles take its series.
    c0 = sin_a / a_safe
    c1 = 2.0 * np.sin(a_safe / 2) ** 2 / a_safe**2
    c2 = (a_safe - sin_a) / a_safe**3
    if any_small:  # rare: the series only where they are needed
        c0 = np.where(small, 1.0 - a**2 / 6.0 + a**4 / 120.0, c0)
        c1 = np.where(small, 0.5 - a**2 / 24.0 + a**4 / 720.0, c1)
        c2 = np.where(small, 1.0 / 6.0 - a**2 / 120.0 + a**4 / 5040.0, c2)
    W = _skew(w)
    W2 = W @ W
    c0, c1, c2 = c0[..., None, None], c1[..., None, None], c2[..., None, None]
    return _I3 + c0 * W + c1 * W2, _I3 + c1 * W + c2 * W2


def _left_jacobian(w: np.ndarray) -> np.ndarray:
    """J_l(w) (see :func:`_rotation_and_left_jacobian`)."""
    return _rotation_and_left_jacobian(w)[1]


def _distort_normalized(n_ideal: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """m with m lambda(|m|^2) = n, per trial (eq. 17 in normalized coordinates).

    In normalized coordinates (alpha = beta = 1, theta = pi/2) d^2 = |m|^2, so m
    is n scaled by r / |n| with r lambda(r^2) = |n|: Newton's method of
    :mod:`calib.distortion` on the radius, over the range [0, r_ok] up to
    1.5 times the largest |n| where f(r) = r lambda(r^2) increases (a cheap
    test there, where :func:`calib.distortion.distort` first looks for f's
    turning point far beyond). Where Newton leaves that range,
    :func:`calib.distortion.distort` decides; a trial whose kappa cannot
    produce its points becomes NaN, so an optimizer step into that region is
    rejected rather than fatal. Both give the same root: the one on f's
    increasing branch from 0.
    """
    out = np.empty_like(n_ideal)
    radii = np.sqrt(np.einsum("tij,tij->ti", n_ideal, n_ideal))
    for k, kappa_k in enumerate(kappa.tolist()):
        if not any(kappa_k):
            out[k] = n_ideal[k]
            continue
        r_ideal = radii[k]
        r = None
        r_max = float(r_ideal.max())
        if math.isfinite(r_max):  # not NaN: no point behind the camera
            r_ok = max_invertible_radius(kappa_k, 1.5 * r_max + 1e-9)
            if r_max < r_ok:  # Newton then starts inside [0, r_ok), where f' > 0
                r = _radius_newton(r_ideal, kappa_k, r_ok)
        if r is not None:
            # m = n r / |n|; a point at the center (|n| = 0) stays there.
            if r_ideal.min() > 0:
                scale = r / r_ideal
            else:
                scale = np.divide(r, r_ideal, out=np.ones_like(r), where=r_ideal > 0)
            np.multiply(n_ideal[k], scale[:, None], out=out[k])
            continue
        try:
            out[k] = distort(n_ideal[k], (0.0, 0.0), kappa_k, 1.0, 1.0, np.pi / 2)
        except CalibError:
            out[k] = np.nan
    return out


def model_and_jacobian(params: np.ndarray, points_world_mm: np.ndarray, distortion_terms: int, *,
                       jacobian: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Projected pixels of the lecture's model and their derivatives, for stacked parameters.

    Parameters
    ----------
    params : (T, p) ndarray
        T parameter vectors (order :func:`parameter_names`).
    points_world_mm : (n, 3) ndarray
    distortion_terms : int
        q, the number of kappa terms (p = 11 + q).
    jacobian : bool
        Also return d pixels / d params.

    Returns
    -------
    pixels_px : (T, n, 2) ndarray
        NaN for points at or behind the camera (z <= 0).
    J : (T, n, 2, p) ndarray or None
    """
    x = np.asarray(params, dtype=float)
    X = np.asarray(points_world_mm, dtype=float)
    q = distortion_terms
    alpha, beta, theta, u0, v0 = (x[:, i, None] for i in range(5))
    w, t, kappa = x[:, 5:8], x[:, 8:11], x[:, 11:11 + q]
    R, J_left = _rotation_and_left_jacobian(w)
    RX = X @ R.transpose(0, 2, 1)
    Xc = RX + t[:, None, :]
    # A point at or behind the camera gets z = NaN: NaN propagates without a division warning.
    z = np.where(Xc[..., 2] > 0, Xc[..., 2], np.nan)
    n_ideal = np.empty(Xc.shape[:2] + (2,))  # x / z, y / z: one division over the points each, not over pairs
    np.divide(Xc[..., 0], z, out=n_ideal[..., 0])
    np.divide(Xc[..., 1], z, out=n_ideal[..., 1])
    m = _distort_normalized(n_ideal, kappa) if q else n_ideal
    sin_t, cos_t = np.sin(theta), np.cos(theta)
    cot_t = cos_t / sin_t
    mx, my = m[..., 0], m[..., 1]
    du_dalpha = mx - cot_t * my
    pixels = np.empty(m.shape)
    pixels[..., 0] = u0 + alpha * du_dalpha
    pixels[..., 1] = v0 + beta / sin_t * my
    if not jacobian:
        return pixels, None

    T, n = m.shape[:2]
    J = np.zeros((T, n, 2, 11 + q))
    J[..., 0, 0] = du_dalpha  # d u / d alpha
    J[..., 1, 1] = my / sin_t  # d v / d beta
    sin2_t = sin_t**2
    J[..., 0, 2] = alpha * my / sin2_t  # d(-cot)/d theta = 1 / sin^2
    J[..., 1, 2] = -beta * cos_t / sin2_t * my
    J[..., 0, 3] = 1.0
    J[..., 1, 4] = 1.0

    # dn / dX_c has rows a_u = (1, 0, -nx) / z, a_v = (0, 1, -ny) / z; a^T [v]_x = (a x v)^T,
    # so dn / dw = -(a x R X)^T J_l(w) row by row (written out), and dn / dt = a^T.
    # Each entry is a (T, n) array, and dn is laid out (T, 2, 6 + q, n): numpy's loops then run over the
    # points, not over 2 or 3 components.
    inv_z = 1.0 / z
    minus_inv_z = -inv_z  # saves negations: (-a) (1 / z) and a (-1 / z) are the same number
    nx, ny = n_ideal[..., 0], n_ideal[..., 1]
    X1, X2, X3 = RX[..., 0], RX[..., 1], RX[..., 2]
    cross = np.empty((T, n, 2, 3))  # -(a x R X) for a_u, a_v
    cross[..., 0, 0] = nx * X2 * minus_inv_z
    cross[..., 0, 1] = (nx * X1 + X3) * inv_z
    cross[..., 0, 2] = X2 * minus_inv_z
    cross[..., 1, 0] = (X3 + ny * X2) * minus_inv_z
    cross[..., 1, 1] = ny * X1 * inv_z
    cross[..., 1, 2] = X1 * inv_z
    dn = np.empty((T, 2, 6 + q, n))  # dn[:, i, j] = d n_i / d (w, t, kappa)_j; dm for kappa, added below
    dn[:, :, :3] = (cross.reshape(T, 2 * n, 3) @ J_left).reshape(T, n, 2, 3).transpose(0, 2, 3, 1)
    dn[:, 0, 3] = dn[:, 1, 4] = inv_z
    dn[:, 0, 4] = dn[:, 1, 3] = 0.0
    np.multiply(n_ideal.transpose(0, 2, 1), minus_inv_z[:, None], out=dn[:, :, 5])
    if q:
        # Implicit differentiation of m lambda(|m|^2) = n: A dm = dn - m d^(2p) dkappa_p.
        d2 = mx * mx + my * my
        # d^(2p), p = 1..q, laid out (T, n, q): einsum's order of additions over p depends on the layout.
        powers = np.empty((T, n, q))
        powers[..., 0] = d2
        for p in range(1, q):
            powers[..., p] = powers[..., p - 1] * d2
        lam = 1.0 + np.einsum("tnp,tp->tn", powers, kappa)
        # d lambda / d(d^2) = sum_p p kappa_p d^(2(p-1))
        dlam = kappa[:, 0, None] + (
            np.einsum("tnp,tp->tn", powers[..., :-1], kappa[:, 1:] * _P_FROM_2[:q - 1]) if q > 1 else 0.0)
        mx_, my_ = mx[:, None], my[:, None]  # (T, 1, n), against the (T, 6 + q, n) rows of dn
        powers_by_p = powers.transpose(0, 2, 1)
        np.multiply(-mx_, powers_by_p, out=dn[:, 0, 6:])
        np.multiply(-my_, powers_by_p, out=dn[:, 1, 6:])
        # A^-1 = (I - g m m^T) / lambda, g = 2 lambda' / (lambda + 2 lambda' |m|^2) (a rank-one update)
        g = 2.0 * dlam / (lam + 2.0 * dlam * d2)
        g_mv = mx_ * dn[:, 0]
        g_mv += my_ * dn[:, 1]
        g_mv *= g[:, None]
        dn[:, 0] -= g_mv * mx_
        dn[:, 1] -= g_mv * my_
        dn /= lam[:, None, None]
    # p = c + K2 m: d p = K2 d m, written into J's (T, n, 6 + q) rows of u and v.
    dn[:, 0] -= cot_t[..., None] * dn[:, 1]
    np.multiply(alpha[..., None], dn[:, 0].transpose(0, 2, 1), out=J[..., 0, 5:])
    np.multiply((beta / sin_t)[..., None], dn[:, 1].transpose(0, 2, 1), out=J[..., 1, 5:])
    return pixels, J


# The Levenberg-Marquardt of :func:`refine_batch`: damping mu (times the unit diagonal of the
# column-scaled J^T J) starts small and follows Nielsen's rule (see refine_batch's Notes); a trial
# stops when the next step would lower the cost by less than _COST_RTOL (relative: the parameters
# have then converged to far below their spread) or _COST_ATOL_PX2, when mu passes _MU_MAX, or after
# max_iterations.
_MU_START, _MU_MAX = 1e-8, 1e8
_COST_RTOL = 1e-10
# ... or below this many px^2 per pixel coordinate (residuals of 1e-12 px, a few roundings of a pixel
# coordinate): noise-free data, whose cost only rounding moves.
_COST_ATOL_PX2 = 1e-24
_MAX_ITERATIONS = 50
LOSSES = ("linear", "huber", "soft_l1", "cauchy")


def refine_batch(x0: np.ndarray, points_world_mm: np.ndarray, pixels_px: np.ndarray, distortion_terms: int,
                 free: np.ndarray, *, model=None, max_iterations: int = _MAX_ITERATIONS,
                 info: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Levenberg-Marquardt for many images at once (the refine method's cost, model and Jacobian).

    The one optimizer of the refine method: :func:`solve` runs it with T = 1,
    the Monte Carlo study (:mod:`calib.study.batched`) with T trials.

    Parameters
    ----------
    x0 : (T, p) ndarray
        Start per trial (order :func:`calib.parameters.parameter_names`).
    points_world_mm : (n, 3) ndarray
    pixels_px : (T, n, 2) ndarray
    distortion_terms : int
    free : (p,) bool ndarray
        The parameters adjusted; the others keep their start.
    model : callable, optional
        ``model(x (T', p)) -> (pixels (T', n, 2), J (T', n, 2, p))``; by default
        :func:`model_and_jacobian` of the points (the circle-center correction
        adds its offsets here).
    max_iterations : int
    info : dict, optional
        Filled with ``costs`` (list: |r|^2 / 2 of trial 0 at the start and
        after each iteration), ``evaluations`` (model evaluations, each with
        its Jacobian), ``converged`` ((T,) bool: stopped by the cost test
        or the damping, not by the iteration count), and ``pixels``, ``J``:
        the model and its Jacobian at trial 0's result (so that the caller
        need not evaluate it once more).

    Returns
    -------
    x : (T, p) ndarray
        The refined parameters; NaN rows for trials that failed.
    ok : (T,) bool ndarray

    Notes
    -----
    Per trial: with J_s the Jacobian of the free parameters scaled to unit
    columns, solve (J_s^T J_s + mu I) delta_s = -J_s^T r and accept the step if
    the cost drops. The damping follows Nielsen (Madsen, Nielsen and
    Tingleff, *Methods for non-linear least squares problems*, 2nd ed.,
    2004, the Levenberg-Marquardt method): with rho the actual decrease over
    the one the undamped linear model predicts,
    an accepted step sets mu *= max(1/3, 1 - (2 rho - 1)^3) and nu = 2, a
    rejected one mu *= nu, nu *= 2. Dividing mu by 10 on every accepted step
    and multiplying it by 10 on every rejected one (the textbook's first
    version) alternated accept and reject in flat valleys (a far camera, high
    noise, kappa2 barely determined) and crept: up to the 200-evaluation cap;
    over 81 such lab settings 29 evaluations on average, 17 with Nielsen's, at
    the same minima (within 0.02 sigma; lower costs where the old one stopped
    at the cap). One model evaluation (pixels and Jacobian together) per
    iteration, and only for trials not yet converged. From a linear start,
    4-8 evaluations suffice on a well-posed problem.
    """
    q = distortion_terms
    X = np.asarray(points_world_mm, dtype=float)
    uv = np.asarray(pixels_px, dtype=float)
    T, n = uv.shape[:2]
    free = np.asarray(free, dtype=bool)
    all_free = bool(free.all())
    if model is None:
        def model(x_try):
            return model_and_jacobian(x_try, X, q)
    evaluations = 0

    last = {}  # the model at trial 0's latest trial point, for info

    def evaluate(x_try: np.ndarray, pixels_try: np.ndarray):
        """cost |r|^2, J^T J and J^T r of the free parameters (J itself is not kept)."""
        nonlocal evaluations
        evaluations += 1
        pixels, J = model(x_try)
        last.update(pixels=pixels[:1], J=J[:1])
        r = (pixels - pixels_try).reshape(len(x_try), 2 * n)
        Jf = J.reshape(len(x_try), 2 * n, -1)
        if not all_free:
            Jf = Jf[:, :, free]
        JtJ = Jf.transpose(0, 2, 1) @ Jf
        Jtr = (Jf.transpose(0, 2, 1) @ r[..., None])[..., 0]
        return np.einsum("tm,tm->t", r, r), JtJ, Jtr

    def diagonal(A: np.ndarray) -> np.ndarray:
        """The diagonals of stacked square matrices (C-contiguous, as all here), as a writable view."""
        return A.reshape(len(A), -1)[:, ::A.shape[-1] + 1]

    x = np.array(x0, dtype=float)
    cost, JtJ, Jtr = evaluate(x, uv)
    costs = [0.5 * float(cost[0])]
    at_result = dict(last)
    ok = np.isfinite(cost)
    active = ok.copy()
    converged = np.zeros(T, dtype=bool)
    mu = np.full(T, _MU_START)
    nu = np.full(T, 2.0)  # the growth of mu over consecutive rejections (Nielsen)
    for _ in range(max_iterations):
        idx = active.nonzero()[0]
        if idx.size == 0:
            break
        # Column scaling D = sqrt(diag(J^T J)): A = D^-1 J^T J D^-1 has a unit diagonal.
        A = JtJ[idx]  # a copy (idx is an index array), scaled in place
        scale = np.sqrt(np.maximum(diagonal(A), 1e-300))
        A /= scale[:, :, None]
        A /= scale[:, None, :]
        diag = diagonal(A)
        diag += mu[idx, None]
        g = Jtr[idx] / scale
        step_s = -np.linalg.solve(A, g[..., None])[..., 0]
        # The decrease of |r|^2 the linear model predicts for the step: when that is below
        # _COST_RTOL of the cost, the trial has converged (no evaluation needed).
        predicted = -np.einsum("ti,ti->t", step_s, 2.0 * g + (A @ step_s[..., None])[..., 0])
        cost_idx = cost[idx]
        done = predicted <= _COST_RTOL * cost_idx + _COST_ATOL_PX2 * 2 * n
        if done.any():
            active[idx[done]] = False
            converged[idx[done]] = True
            keep = ~done
            idx, step_s, scale = idx[keep], step_s[keep], scale[keep]
            predicted, cost_idx = predicted[keep], cost_idx[keep]
            if idx.size == 0:
                break
        mu_idx = mu[idx]
        # The undamped model's decrease (the damped one's plus mu |step|^2), for the gain ratio below.
        model_drop = predicted + mu_idx * np.einsum("ti,ti->t", step_s, step_s)
        x_new = x[idx]  # a copy
        if all_free:
            x_new += step_s / scale
        else:
            x_new[:, free] += step_s / scale
        cost_new, JtJ_new, Jtr_new = evaluate(x_new, uv[idx])
        better = np.isfinite(cost_new) & (cost_new <= cost_idx)
        drop = cost_idx - np.where(better, cost_new, 0.0)
        gain = np.where(better, drop / np.maximum(model_drop, 1e-300), 0.0)
        if idx.size == T and better.all():  # every trial moved (a single trial's usual step): no copies
            x, cost, JtJ, Jtr = x_new, cost_new, JtJ_new, Jtr_new
        else:
            acc = idx[better]
            x[acc], cost[acc] = x_new[better], cost_new[better]
            JtJ[acc], Jtr[acc] = JtJ_new[better], Jtr_new[better]
        if idx[0] == 0 and better[0]:
            at_result = dict(last)
        # Nielsen's damping: an accepted step lowers mu by how well the model predicted it (by 3 at most,
        # raising it when the prediction was poor); rejections raise it by 2, 4, 8, ...
        nu_idx = nu[idx]
        mu_idx = np.where(better, mu_idx * np.maximum(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3),
                          mu_idx * nu_idx)
        mu[idx] = mu_idx
        nu[idx] = np.where(better, 2.0, nu_idx * 2.0)
        stalled = idx[mu_idx >= _MU_MAX]  # the damping has shrunk every step to nothing
        active[stalled] = False
        converged[stalled] = True
        costs.append(0.5 * float(cost[0]))
    x[~ok] = np.nan
    if info is not None:
        info.update(costs=costs, evaluations=evaluations, converged=converged, **at_result)
    return x, ok


def _start(start: str, X, uv, labels, image_size_px) -> Derivation:
    from . import METHODS  # the registry imports this module

    if start not in START_METHODS or start not in METHODS:
        raise CalibError(f"unknown start {start!r} for refine; choose one of "
                         f"{', '.join(s for s in START_METHODS if s in METHODS)}", parameter="start")
    return METHODS[start].solve(X, uv, labels=labels, image_size_px=image_size_px)


def _check_loss(loss: str, loss_scale_px: float) -> tuple[str, float]:
    if loss not in LOSSES:
        raise CalibError(f"unknown loss {loss!r}; choose one of {', '.join(LOSSES)}", parameter="loss")
    scale = float(loss_scale_px)
    if not (np.isfinite(scale) and scale > 0):
        raise CalibError(f"the loss scale must be a positive number of pixels, got {loss_scale_px}",
                         parameter="loss_scale_px")
    return loss, scale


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


def _circle_model(X: np.ndarray, q: int, radius_mm: float | None, normals_world):
    """The model's pixels and Jacobian: the projected points, or the centroids of round dots."""
    if radius_mm is None:
        if normals_world is not None:
            raise CalibError("the dots' normals are given without their radius (circle_radius_mm)",
                             parameter="circle_radius_mm")
        return lambda x: model_and_jacobian(x, X, q)
    from .rim import centroid_offsets  # rim imports this module

    if not (np.isfinite(radius_mm) and radius_mm > 0):
        raise CalibError(f"the dots' radius must be a positive number of mm, got {radius_mm}",
                         parameter="circle_radius_mm")
    if normals_world is None:
        raise CalibError("the circle-center correction needs each dot's plate normal (normals_world)",
                         parameter="normals_world")
    normals = np.asarray(normals_world, dtype=float)
    if normals.shape != (len(X), 3):
        raise CalibError(f"normals_world must be one normal (nx, ny, nz) per point: {len(X)} x 3, got "
                         f"{' x '.join(map(str, normals.shape))}", parameter="normals_world")

    def model(x):
        pixels, J = model_and_jacobian(x, X, q)
        offsets, J_off = centroid_offsets(x, X, normals, radius_mm, q)
        return pixels + offsets, J + J_off

    return model


def _robust(model, x0, free, uv, loss, loss_scale_px):
    """scipy's least_squares with a robust loss (trust region reflective); (x, costs, evaluations, converged).

    ``costs``: the plain |r|^2 / 2 at each iterate (the robust cost is what decreases).
    """
    n = len(uv)
    cache: dict = {}

    def evaluate(xf):  # fun and jac share one model evaluation per x
        if cache.get("x") is None or not np.array_equal(cache["x"], xf):
            x = x0.copy()
            x[free] = xf
            pixels, J = model(x[None])
            cache.update(x=xf.copy(), r=(pixels[0] - uv).ravel(), J=J[0].reshape(2 * n, -1)[:, free])
        return cache

    costs = []
    result = least_squares(lambda xf: evaluate(xf)["r"], x0[free], jac=lambda xf: evaluate(xf)["J"],
                           method="trf", x_scale="jac", loss=loss, f_scale=loss_scale_px, ftol=_TOL, xtol=_TOL,
                           gtol=_TOL, max_nfev=_MAX_NFEV,
                           callback=lambda xf: costs.append(0.5 * float(evaluate(xf)["r"] @ evaluate(xf)["r"])))
    x = x0.copy()
    x[free] = result.x
    return x, costs, int(result.nfev), result.status > 0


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
) -> Derivation:
    """Refine every parameter of the lecture's model by Levenberg-Marquardt.

    Parameters
    ----------
    points_world_mm : (N, 3) array_like
        Rig points, not coplanar (the linear start needs N >= 6).
    pixels_px : (N, 2) array_like
        Observed pixels (frame: :mod:`calib.conventions`).
    labels : sequence of str, optional
        Names of the points for messages.
    image_size_px : (int, int)
        Width and height, carried into the camera.
    distortion_terms : int
        q = 0..3, the number of kappa terms of lambda (eq. 17).
    fix : tuple of str
        Parameters (or groups ``rotation``, ``t``, ``kappa``,
        ``principal_point``) held fixed; see the module docstring.
    start : {"homogeneous", "m34", "radial"}
        The linear method giving the start. The radial method also seeds
        kappa; the others start from kappa = 0.
    loss : {"linear", "huber", "soft_l1", "cauchy"}
        rho of ``min sum rho((r_i / s)^2)`` over the pixel coordinates'
        residuals r_i (scipy.optimize.least_squares' losses): linear is
        least squares (by :func:`refine_batch`); the others grow slower for
        |r| > s, so that a swapped or mistyped point pulls less.
    loss_scale_px : float
        s, the residual (px) beyond which a robust loss down-weights.
    circle_radius_mm : float, optional
        The points are the centers of round dots of this radius whose image
        centroids were measured: the model becomes the centroid of each
        projected dot (:func:`calib.methods.rim.centroid_offsets`), not the
        projection of its center (Heikkila 2000).
    normals_world : (N, 3) array_like, optional
        Each dot's plate normal, with ``circle_radius_mm``.

    Returns
    -------
    Derivation
        Steps: the start, the model (17-18), the iterations (cost and RMS
        of each), the down-weighted points (robust loss), the uncertainty
        table, the RMS. ``Estimate.sigma`` holds one standard deviation per
        free parameter (``theta_deg`` too), ``Estimate.covariance`` the
        covariance in the order ``sigma_names``.

    Raises
    ------
    CalibError
        What the start method raises, q outside 0..3, an unknown name in
        ``fix``, fewer equations (2N) than free parameters, an unknown loss;
        a mirrored pairing of rig and image (det R = -1, see
        :func:`mirrored_pairing`), which no camera with alpha, beta > 0
        fits (the fit ends at alpha or beta <= 0): the message says which
        option undoes each of its two causes.
    """
    q = check_distortion_terms(distortion_terms)
    fix = tuple(fix) if not isinstance(fix, str) else tuple(fix.split(","))
    free = free_mask(fix, q)
    names = parameter_names(q)
    loss, loss_scale_px = _check_loss(loss, loss_scale_px)
    X, uv = check_correspondences(points_world_mm, pixels_px, min_points=MIN_POINTS, method="refine",
                                  why="the linear start needs them", labels=labels)
    n = len(X)
    if 2 * n <= free.sum():
        raise CalibError(f"the refine method needs more than {free.sum()} equations for {free.sum()} free "
                         f"parameters; {n} points give {2 * n}")
    model = _circle_model(X, q, circle_radius_mm, normals_world)
    start_derivation = _start(start, X, uv, labels, image_size_px)
    # A mirrored start is the symptom of a mirrored pairing, or of a start bent by outliers (a swapped pair
    # far apart can do it): the fit decides; a camera with alpha or beta <= 0 is never a result.
    start_mirrored = mirrored_pairing(start_derivation.estimate.M, X)
    x0 = params_from_camera(start_derivation.estimate.camera, q)
    if not free[names.index("theta")]:
        x0[names.index("theta")] = np.pi / 2
    kappa_start = KAPPA_START.get(start, KAPPA_START_DEFAULT)
    steps = [SHEET.step("start", {"start": start, "start_rms_px": float(start_derivation.estimate.rms_px),
                                  **{f"start_{k}": float(v) for k, v in zip(names, x0)}},
                        note=SHEET["start"].note.format(kappa_start=kappa_start), start=start),
             SHEET.step("17", {"distortion_terms": q, "free": [k for k, f in zip(names, free) if f],
                               "fixed": [k for k, f in zip(names, free) if not f], "n_points": n})]
    if circle_radius_mm is not None:
        steps.append(SHEET.step("circles", {"circle_radius_mm": float(circle_radius_mm)}))

    beyond_reach = CalibError(f"the {start} start puts points behind the camera or outside the distortion "
                              "model's reach; start from m34 or homogeneous instead", parameter="start")
    if loss == "linear":
        info: dict = {}
        xs, ok = refine_batch(x0[None], X, uv[None], q, free, model=model, max_iterations=_MAX_NFEV, info=info)
        if not ok[0]:
            raise beyond_reach
        x, costs, evaluations, converged = xs[0], info["costs"], info["evaluations"], bool(info["converged"][0])
        pixels, J = info["pixels"], info["J"]
    else:
        r0 = model(x0[None])[0][0] - uv
        if not np.all(np.isfinite(r0)):
            raise beyond_reach
        x, costs, evaluations, converged = _robust(model, x0, free, uv, loss, loss_scale_px)
        costs = [0.5 * float(np.sum(r0 ** 2))] + costs
        pixels, J = model(x[None])
    camera = camera_from_params(x, q, width_px=image_size_px[0], height_px=image_size_px[1])
    if not (camera.alpha > 0 and camera.beta > 0):
        bent = (f" - or outliers bent the {start} start (its RMS is {start_derivation.estimate.rms_px:.3g} px: "
                "check the points the linear method reprojects worst)" if start_mirrored else "")
        raise CalibError(f"refine: {MIRRORED_PAIRING}{bent}; the fit ends at alpha = {camera.alpha:.6g}, beta = "
                         f"{camera.beta:.6g} px (a right-handed camera fits a mirrored pairing only with a focal "
                         "length negated), so refine stops here")
    reprojected = pixels[0]
    check_in_front(camera.to_camera(X)[:, 2], labels)
    residuals, rms = reprojection(uv, reprojected)
    costs = np.array(costs)
    steps.append(SHEET.step("lm", {
        "iterations": int(len(costs) - 1), "cost_per_iteration": costs,
        "rms_px_per_iteration": np.sqrt(2.0 * costs / n), "function_evaluations": int(evaluations),
        "converged": converged}, note=None if loss == "linear" else SHEET["robust"].note.format(
            loss=loss, loss_scale_px=loss_scale_px)))
    weights = np.ones(2 * n)
    if loss != "linear":
        weights = loss_weights(residuals.ravel(), loss, loss_scale_px)
        per_point = weights.reshape(n, 2).min(axis=1)
        # Down-weighted: a coordinate beyond s, where the loss leaves the parabola.
        edge = float(loss_weights(np.array([loss_scale_px]), loss, loss_scale_px)[0])
        down = np.flatnonzero(per_point < edge)
        down = down[np.argsort(per_point[down], kind="stable")]
        point_names = list(labels) if labels is not None else [f"point {i + 1}" for i in range(n)]
        steps.append(SHEET.step("down_weighted", {
            "loss": loss, "loss_scale_px": loss_scale_px, "n_down_weighted": int(len(down)),
            "down_weighted_indices": [int(i) for i in down],
            "down_weighted_labels": [str(point_names[i]) for i in down],
            "down_weighted_weights": [float(per_point[i]) for i in down]}))
    sw = np.sqrt(weights)
    Jf = J[0].reshape(2 * n, -1)[:, free]
    cov = covariance_from_jacobian(sw[:, None] * Jf, sw * (reprojected - uv).ravel())
    free_names = tuple(k for k, f in zip(names, free) if f)
    sigma = standard_deviations(cov.covariance, free_names)
    steps.append(SHEET.step("uncertainty", {
        "sigma_px": cov.sigma_px, "dof": cov.dof, "rank": cov.rank, "n_free": len(free_names),
        "estimate": {k: float(x[names.index(k)]) for k in free_names}, "sigma": sigma}))
    steps.append(SHEET.step("rms", {**residual_summary(residuals),
                                    "start_rms_px": float(start_derivation.estimate.rms_px)}))
    warnings = []
    if start_mirrored:
        warnings.append(f"the {start} start was mirrored (det R = -1), yet refine found a right-handed camera "
                        "(alpha, beta > 0) fitting to RMS {rms:.3g} px: outliers bent the start; see the points with "
                        "the largest residuals".replace("{rms:.3g}", f"{rms:.3g}"))
    if not converged:
        warnings.append(f"Levenberg-Marquardt stopped before converging ({evaluations} evaluations)")
    if cov.rank < len(free_names):
        warnings.append(f"the Jacobian has rank {cov.rank} < {len(free_names)} free parameters: some combination "
                        "is not determined by the data (fix some parameters)")
    if q and any(camera.kappa):
        r_ok = max_invertible_radius(camera.kappa, camera.corner_radius() * 2.0)
        if r_ok < camera.corner_radius():
            warnings.append(f"the refined kappa makes the distortion non-invertible beyond normalized radius "
                            f"{r_ok:.3f}, inside the image (corner at {camera.corner_radius():.3f})")
    estimate = Estimate(camera=camera, M=camera.M, reprojected_px=reprojected, residuals_px=residuals, rms_px=rms,
                        sigma=sigma, covariance=cov.covariance, sigma_names=free_names)
    options = {"n_points": n, "distortion_terms": q, "fix": list(fix), "start": start, "loss": loss,
               "loss_scale_px": loss_scale_px, "circle_radius_mm": circle_radius_mm}
    return Derivation("refine", tuple(steps), estimate, tuple(warnings), options)
