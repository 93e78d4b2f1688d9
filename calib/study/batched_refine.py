"""refine for many images of one rig at once: the Monte Carlo's fast path.

:func:`calib.methods.refine.solve` is the method a student reads: its model
(:func:`calib.methods.refine.model_and_jacobian`) for one parameter vector,
fitted by ``scipy.optimize.least_squares``. Here the same model for a stack
of T parameter vectors at once (:func:`model_and_jacobian`, numpy's loops run
over trials and points together) and a Levenberg-Marquardt that moves every
trial at once (:func:`refine_batch`), so that the Monte Carlo study solves
its hundreds of noisy images in a few model evaluations instead of hundreds
of least_squares calls. Tested equal to refine.solve over random cameras
and on the Oulu data (``tests/test_study_fast.py``).
"""

from __future__ import annotations

import numpy as np

from ..derivation import Derivation
from ..distortion import observed_radius
from ..errors import CalibError
from ..methods import solve as solve_by_name
from ..parameters import MAX_KAPPA_TERMS
from ..rotation import matrix_and_left_jacobian

__all__ = ["model_and_jacobian", "refine_batch", "fit", "solve", "NOTE"]

_P_FROM_2 = np.arange(2, MAX_KAPPA_TERMS + 1)  # the p of p kappa_p d^(2(p-1)) in d lambda / d(d^2)


def _distort_normalized(n_ideal: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """m with m lambda(|m|^2) = n per trial (eq. 17 in normalized coordinates).

    Each point's ray n scaled by r / |n|, r the observed radius of |n|
    (:func:`calib.distortion.observed_radius`), trial by trial (kappa differs); NaN for a
    trial whose kappa cannot produce its points, as in
    :func:`calib.methods.refine.distort_normalized`.
    """
    out = np.array(n_ideal, dtype=float)
    radii = np.sqrt(np.einsum("tij,tij->ti", n_ideal, n_ideal))
    for k, kappa_k in enumerate(kappa.tolist()):
        if not any(kappa_k):
            continue
        try:
            r = observed_radius(radii[k], kappa_k)
        except CalibError:
            out[k] = np.nan
            continue
        # A point at the center (|n| = 0) stays there.
        scale = np.divide(r, radii[k], out=np.ones_like(r), where=radii[k] > 0)
        out[k] *= scale[:, None]
    return out


def model_and_jacobian(
    params: np.ndarray, points_world_mm: np.ndarray, distortion_terms: int, *, jacobian: bool = True
) -> tuple[np.ndarray, np.ndarray | None]:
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
    w, t, kappa = x[:, 5:8], x[:, 8:11], x[:, 11 : 11 + q]
    R, J_left = matrix_and_left_jacobian(w)
    RX = X @ R.transpose(0, 2, 1)
    Xc = RX + t[:, None, :]
    # A point at or behind the camera gets z = NaN: NaN propagates without a division warning.
    z = np.where(Xc[..., 2] > 0, Xc[..., 2], np.nan)
    # x / z, y / z: one division over the points each, not over pairs
    n_ideal = np.empty(Xc.shape[:2] + (2,))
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
    # Each entry is a (T, n) array, and dn is laid out (T, 2, 6 + q, n): numpy's loops then run over
    # the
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
    # dn[:, i, j] = d n_i / d (w, t, kappa)_j; dm for kappa, added below
    dn = np.empty((T, 2, 6 + q, n))
    dn[:, :, :3] = (cross.reshape(T, 2 * n, 3) @ J_left).reshape(T, n, 2, 3).transpose(0, 2, 3, 1)
    dn[:, 0, 3] = dn[:, 1, 4] = inv_z
    dn[:, 0, 4] = dn[:, 1, 3] = 0.0
    np.multiply(n_ideal.transpose(0, 2, 1), minus_inv_z[:, None], out=dn[:, :, 5])
    if q:
        # Implicit differentiation of m lambda(|m|^2) = n: A dm = dn - m d^(2p) dkappa_p.
        d2 = mx * mx + my * my
        # d^(2p), p = 1..q, laid out (T, n, q): einsum's order of additions over p depends on the
        # layout.
        powers = np.empty((T, n, q))
        powers[..., 0] = d2
        for p in range(1, q):
            powers[..., p] = powers[..., p - 1] * d2
        lam = 1.0 + np.einsum("tnp,tp->tn", powers, kappa)
        # d lambda / d(d^2) = sum_p p kappa_p d^(2(p-1))
        dlam = kappa[:, 0, None] + (
            np.einsum("tnp,tp->tn", powers[..., :-1], kappa[:, 1:] * _P_FROM_2[: q - 1])
            if q > 1
            else 0.0
        )
        mx_, my_ = mx[:, None], my[:, None]  # (T, 1, n), against the (T, 6 + q, n) rows of dn
        powers_by_p = powers.transpose(0, 2, 1)
        np.multiply(-mx_, powers_by_p, out=dn[:, 0, 6:])
        np.multiply(-my_, powers_by_p, out=dn[:, 1, 6:])
        # A^-1 = (I - g m m^T) / lambda, g = 2 lambda' / (lambda + 2 lambda' |m|^2) (a rank-one
        # update)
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
_COST_RTOL = 1e-14
# ... or below this many px^2 per pixel coordinate (residuals of 1e-12 px, a few roundings of a
# pixel
# coordinate): noise-free data, whose cost only rounding moves.
_COST_ATOL_PX2 = 1e-24
_MAX_ITERATIONS = 50


def refine_batch(
    x0: np.ndarray,
    points_world_mm: np.ndarray,
    pixels_px: np.ndarray,
    distortion_terms: int,
    free: np.ndarray,
    *,
    max_iterations: int = _MAX_ITERATIONS,
    info: dict | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Levenberg-Marquardt for many images at once (the refine method's cost, model and Jacobian).

    The Monte Carlo study's stand-in for T calls of :func:`calib.methods.refine.solve`
    (linear loss, no circle correction), tested equal to it.

    Parameters
    ----------
    x0 : (T, p) ndarray
        Start per trial (order :func:`calib.parameters.parameter_names`).
    points_world_mm : (n, 3) ndarray
    pixels_px : (T, n, 2) ndarray
    distortion_terms : int
    free : (p,) bool ndarray
        The parameters adjusted; the others keep their start.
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
        """The diagonals of stacked square matrices (C-contiguous, as all here), as a writable
        view."""
        return A.reshape(len(A), -1)[:, :: A.shape[-1] + 1]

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
        # The undamped model's decrease (the damped one's plus mu |step|^2), for the gain ratio
        # below.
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
        if (
            idx.size == T and better.all()
        ):  # every trial moved (a single trial's usual step): no copies
            x, cost, JtJ, Jtr = x_new, cost_new, JtJ_new, Jtr_new
        else:
            acc = idx[better]
            x[acc], cost[acc] = x_new[better], cost_new[better]
            JtJ[acc], Jtr[acc] = JtJ_new[better], Jtr_new[better]
        if idx[0] == 0 and better[0]:
            at_result = dict(last)
        # Nielsen's damping: an accepted step lowers mu by how well the model predicted it (by 3 at
        # most,
        # raising it when the prediction was poor); rejections raise it by 2, 4, 8, ...
        nu_idx = nu[idx]
        mu_idx = np.where(
            better, mu_idx * np.maximum(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3), mu_idx * nu_idx
        )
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


# As many as refine's least squares may evaluate the model (its max_nfev).
_ONE_IMAGE_MAX_ITERATIONS = 200
# The "lm" step's note when the lab's refine runs :func:`fit`.
NOTE = (
    "Levenberg-Marquardt with the columns of J scaled to unit length and Nielsen's damping (an "
    "accepted step lowers mu by up to 3 as the actual decrease matches the predicted one, a "
    "rejected step raises it by 2, 4, 8, ...; stop when the predicted decrease is below 1e-14 of "
    "the cost): the Monte Carlo study's batched solver on this one image, tested equal to "
    "scipy.optimize.least_squares (calib.study.batched_refine). Analytic Jacobian by the chain "
    "rule through projection and distortion. cost = sum |r|^2 / 2, RMS = sqrt(2 cost / n)."
)


def fit(points_world_mm, pixels_px, distortion_terms: int, x0, free) -> dict | None:
    """refine's least squares for one image by :func:`refine_batch` (T = 1).

    The stand-in :func:`calib.methods.refine.solve` takes as ``fit``; None where it
    cannot (a singular step, a start beyond the model's reach), else its entries: ``x``,
    ``pixels`` (n, 2), ``J`` (2n, p), ``residuals`` (2n,), ``costs``, ``evaluations``,
    ``converged``, the step's ``note``.
    """
    uv = np.asarray(pixels_px, dtype=float)
    info: dict = {}
    try:
        x, ok = refine_batch(
            np.asarray(x0, dtype=float)[None],
            points_world_mm,
            uv[None],
            distortion_terms,
            free,
            max_iterations=_ONE_IMAGE_MAX_ITERATIONS,
            info=info,
        )
    except np.linalg.LinAlgError:  # a singular step (J^T J + mu I, mu tiny): least squares decides
        return None
    if not ok[0]:  # the start is beyond the model's reach: refine.solve says so
        return None
    pixels = info["pixels"][0]
    return {
        "x": x[0],
        "pixels": pixels,
        "J": info["J"][0].reshape(uv.size, -1),
        "residuals": (pixels - uv).ravel(),
        "costs": info["costs"],
        "evaluations": int(info["evaluations"]),
        "converged": bool(info["converged"][0]),
        "note": NOTE,
    }


def solve(method: str, points_world_mm, pixels_px, **options) -> Derivation:
    """:func:`calib.methods.solve` by name, refine with ``fit=`` :func:`fit`: the lab's path.

    The same checks and the same derivation as the methods' (refine's words, its
    covariance, its warnings); only refine's least squares under the linear loss runs
    by the batched Levenberg-Marquardt.
    """
    if method == "refine":
        options = {"fit": fit, **options}
    return solve_by_name(method, points_world_mm, pixels_px, **options)
