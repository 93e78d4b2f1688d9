"""Batched solvers for the Monte Carlo study: many noisy images of one rig at once.

Fast paths, each tested equal to the readable method it stands in for
(``tests/test_study_fast.py``):

- :func:`homogeneous_batch`: the null vectors of eq. (2) for all trials by the
  Gram path of :mod:`calib.study.fast_null_vector` (the SVD where that cannot
  match it), then the decomposition of eqs. (5)-(9) for all trials at once
  (:func:`calib.decompose.homogeneous_parameters` on the stack of M); stands in
  for :func:`calib.methods.homogeneous.solve`.
- :func:`m34_batch`: eq. (12) by least squares for all trials at once, from the
  same Gram matrix (:func:`m34_least_squares`), then eqs. (14)-(16) at once
  (:func:`calib.decompose.m34_parameters`); stands in for
  :func:`calib.methods.m34.solve`.
- :func:`refine_batch`: Levenberg-Marquardt on the model and Jacobian of
  :mod:`calib.methods.refine` for all trials at once; stands in for
  :func:`calib.methods.refine.solve` (``calib-lab bench --only experiment``
  measures the gain: about 5x per trial on two-faces).
"""

from __future__ import annotations

import numpy as np

from ..decompose import depth_signs, homogeneous_parameters, m34_parameters
from ..methods.refine import model_and_jacobian
from .fast_null_vector import gram_matrices, gram_times, null_vectors

__all__ = ["homogeneous_batch", "m34_batch", "m34_least_squares", "refine_batch"]

# The batched Levenberg-Marquardt: damping mu (times the unit diagonal of the
# column-scaled J^T J) starts small and moves by these factors; a trial stops
# when the next step would lower the cost by less than _COST_RTOL (relative:
# the parameters have then converged to far below their spread), when mu
# passes _MU_MAX, or after _MAX_ITERATIONS.
_MU_START, _MU_DOWN, _MU_UP, _MU_MAX = 1e-8, 0.1, 10.0, 1e8
_COST_RTOL = 1e-12
_MAX_ITERATIONS = 50


def homogeneous_batch(points_h: np.ndarray, pixels_px: np.ndarray) -> dict[str, np.ndarray]:
    """The homogeneous method for a stack of images.

    Parameters
    ----------
    points_h : (n, 4) ndarray
        Homogeneous rig points.
    pixels_px : (T, n, 2) ndarray
        One image per trial.

    Returns
    -------
    dict
        :func:`calib.decompose.homogeneous_parameters` of the stacked M
        (``alpha``, ``beta``, ``theta``, ``u0``, ``v0`` (T,), ``R`` (T, 3, 3),
        ``t`` (T, 3), ...), and ``svd_fallbacks``: how many trials the Gram
        path handed to the SVD.
    """
    m, _, by_svd = null_vectors(points_h, pixels_px)
    M = m.reshape(-1, 3, 4)
    out = homogeneous_parameters(M, depth_signs(M, points_h))
    out["svd_fallbacks"] = int(by_svd.sum())
    return out


def m34_least_squares(points_h: np.ndarray, pixels_px: np.ndarray) -> np.ndarray:
    """m of eq. (12), argmin |K m - U| with m34 = 1, for a stack of images, from P^T P.

    K is P of eq. (2) without its last column and U = -(that column), so
    K^T K and K^T U are blocks of the Gram matrix the homogeneous fast path
    builds (:func:`calib.study.fast_null_vector.gram_matrices`): no 2n x 11
    matrix is formed. Solved by corrected semi-normal equations with the
    columns scaled to unit norm (K_s = K D^-1): y = (K_s^T K_s)^-1 K_s^T U,
    then once more for the residual, y += (K_s^T K_s)^-1 K_s^T (U - K_s y),
    with K^T (U - K m) = -(P^T P (m, 1))_{1..11} evaluated through P (m, 1)
    (:func:`calib.study.fast_null_vector.gram_times`). The correction
    recovers what forming K_s^T K_s lost (it squares the condition number,
    which the scaling has brought to ~1e3 for eq. 12), so m agrees with
    ``numpy.linalg.lstsq(K, U)`` to ~1e-12 (tested).

    Parameters
    ----------
    points_h : (n, 4) ndarray
    pixels_px : (T, n, 2) ndarray

    Returns
    -------
    (T, 11) ndarray
    """
    X = np.ascontiguousarray(np.asarray(points_h, dtype=float).T)
    uv = np.asarray(pixels_px, dtype=float)
    G = gram_matrices(X, uv)
    D = np.sqrt(np.einsum("tii->ti", G[:, :11, :11]))
    N = G[:, :11, :11] / D[:, :, None] / D[:, None, :]
    y = np.linalg.solve(N, (-G[:, :11, 11] / D)[..., None])[..., 0]
    g, _ = gram_times(X, uv, np.concatenate([y / D, np.ones((len(y), 1))], axis=1))
    y += np.linalg.solve(N, (-g[:, :11] / D)[..., None])[..., 0]
    return y / D


def m34_batch(points_h: np.ndarray, pixels_px: np.ndarray) -> dict[str, np.ndarray]:
    """The m34 method for a stack of images: eq. (12) for all trials, then eqs. (14)-(16) at once.

    Shapes as :func:`homogeneous_batch`; returns
    :func:`calib.decompose.m34_parameters` of the stacked M (theta = pi/2).
    """
    m = m34_least_squares(points_h, pixels_px)
    M = np.concatenate([m, np.ones((len(m), 1))], axis=1).reshape(-1, 3, 4)
    return m34_parameters(M, depth_signs(M, points_h))


def refine_batch(x0: np.ndarray, points_world_mm: np.ndarray, pixels_px: np.ndarray, distortion_terms: int,
                 free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Levenberg-Marquardt for many images at once (the refine method's cost, model and Jacobian).

    Parameters
    ----------
    x0 : (T, p) ndarray
        Start per trial (order :func:`calib.parameters.parameter_names`).
    points_world_mm : (n, 3) ndarray
    pixels_px : (T, n, 2) ndarray
    distortion_terms : int
    free : (p,) bool ndarray
        The parameters adjusted; the others keep their start.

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
        pixels, J = model_and_jacobian(x_try, X, q)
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
