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
- :func:`refine_batch` (:mod:`calib.study.batched_refine`): Levenberg-Marquardt
  on refine's model and Jacobian for all trials at once; stands in for
  :func:`calib.methods.refine.solve` (``calib-lab bench --only experiment``
  measures the gain).
"""

from __future__ import annotations

import numpy as np

from ..decompose import depth_signs, homogeneous_parameters, m34_parameters
from .batched_refine import refine_batch  # noqa: F401 (re-exported beside the linear ones)
from .fast_null_vector import gram_matrices, gram_times, null_vectors

__all__ = ["homogeneous_batch", "m34_batch", "m34_least_squares", "refine_batch"]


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
