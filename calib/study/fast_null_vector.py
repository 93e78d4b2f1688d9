"""A fast path for the null vector of eq. (2): the Gram matrix P^T P with two refinement steps.

The homogeneous method a student reads (:mod:`calib.methods.homogeneous`)
takes ``np.linalg.svd(P)`` and keeps the last right singular vector. That is
the definition; this module computes the same vector faster for the Monte
Carlo study and ``calib-lab bench``, and says when it cannot.

How
---
P^T P is assembled from four 4 x 4 blocks (one (4 x n) (n x 16) product, P
itself never formed) and diagonalised (12 x 12, ``eigh``). Forming P^T P
squares P's condition number, so the eigenvector of the smallest eigenvalue
is then corrected twice: with r = P^T (P m) - lambda m, evaluated through
P m (as accurate as P itself),

    m <- m - sum_{k >= 2} v_k (v_k . r) / (w_k - lambda),

over the other eigenpairs (v_k, w_k) of P^T P, then normalised.

When it cannot
--------------
Each correction shrinks the error by about eps w_max / (w_2 - w_1), the
rounding of P^T P over the gap between its two smallest eigenvalues. On a
nearly planar rig (1 um thick over 200 mm) that gap is below rounding, the
eigenvectors are noise and no number of steps recovers m: there
:func:`null_vectors` falls back to the SVD. The test is the relative gap
(w_2 - w_1) / w_max against :data:`MIN_RELATIVE_GAP`, and, as a second
guard, the size of the last correction against :data:`MAX_LAST_STEP`
(a converged refinement moves m by rounding only).

>>> import numpy as np
>>> from calib.study.fast_null_vector import null_vector
>>> rng = np.random.default_rng(0)
>>> Xh = np.column_stack([rng.uniform(0, 200, (50, 3)), np.ones(50)])
>>> M = np.array([[900., 0, 380, 1e5], [0, 880, 290, 2e5], [0, 0, 1, 800]])
>>> h = Xh @ M.T
>>> m, _, path = null_vector(Xh, h[:, :2] / h[:, 2:])
>>> path, bool(np.allclose(m, M.ravel() / np.linalg.norm(M)))
('gram', True)
"""

from __future__ import annotations

import numpy as np

from ..methods.homogeneous import design_matrix

__all__ = [
    "null_vector",
    "null_vectors",
    "svd_null_vector",
    "gram_matrices",
    "gram_times",
    "MIN_RELATIVE_GAP",
    "MAX_LAST_STEP",
]

# Below this relative gap (w_2 - w_1) / w_max of P^T P, two corrections no longer bring m to the
# SVD's: each shrinks the error by ~eps / gap. Realistic rigs measure 1e-12 .. 1e-9 (the unscaled
# columns span 1 .. u X ~ 1e5); over 200 mm, a rig 100 um thick ~5e-15, 10 um thick or less 1e-16.
MIN_RELATIVE_GAP = 1e-14
# A converged second correction moves m by rounding only; more means the Gram path is not converged.
MAX_LAST_STEP = 1e-10


def gram_matrices(points_t: np.ndarray, pixels_px: np.ndarray) -> np.ndarray:
    """P^T P of eq. (2) for a stack of images, from the 4 x 4 blocks X^T W X.

    Parameters
    ----------
    points_t : (4, n) ndarray
        The homogeneous points as rows (contiguous: BLAS runs several times
        faster on long rows than on n rows of 4).
    pixels_px : (T, n, 2) ndarray
        One image per trial.

    Returns
    -------
    (T, 12, 12) ndarray
        With W = 1, u, v and u^2 + v^2 (diagonal weights) the blocks are

            ( X^T X      0         -X^T U X        )
            ( 0          X^T X     -X^T V X        )
            ( -X^T U X   -X^T V X   X^T (U^2+V^2) X ),

        all from one (16 T x n) (n x 4) product; P itself is never formed.
    """
    u, v = pixels_px[..., 0], pixels_px[..., 1]
    T, n = u.shape
    weights = np.stack([np.ones_like(u), u, v, u * u + v * v], axis=1)  # (T, 4, n)
    S = ((weights[:, :, None, :] * points_t).reshape(T * 16, n) @ points_t.T).reshape(T, 4, 4, 4)
    XX, XUX, XVX, XWX = S[:, 0], S[:, 1], S[:, 2], S[:, 3]
    G = np.zeros((T, 12, 12))
    G[:, 0:4, 0:4] = G[:, 4:8, 4:8] = XX
    G[:, 0:4, 8:12] = -XUX
    G[:, 8:12, 0:4] = -XUX.transpose(0, 2, 1)
    G[:, 4:8, 8:12] = -XVX
    G[:, 8:12, 4:8] = -XVX.transpose(0, 2, 1)
    G[:, 8:12, 8:12] = XWX
    return G


def gram_times(
    points_t: np.ndarray, pixels_px: np.ndarray, m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(P^T P m, |P m|^2) per trial, evaluated through P m, which keeps P's own accuracy.

    Shapes: points (4, n) rows, pixels (T, n, 2), m (T, 12); returns (T, 12), (T,).
    """
    u, v = pixels_px[..., 0], pixels_px[..., 1]
    x = m.reshape(-1, 3, 4) @ points_t  # (T, 3, n): m1 . P_i, m2 . P_i, m3 . P_i
    E = np.empty_like(x)
    E[:, 0] = x[:, 0] - u * x[:, 2]  # the u-rows of P m
    E[:, 1] = x[:, 1] - v * x[:, 2]  # the v-rows
    E[:, 2] = -(u * E[:, 0] + v * E[:, 1])
    g = (E @ points_t.T).reshape(len(m), 12)
    return g, np.einsum("tn,tn->t", E[:, 0], E[:, 0]) + np.einsum("tn,tn->t", E[:, 1], E[:, 1])


def _fixed_sign(m: np.ndarray) -> np.ndarray:
    """Each m (..., 12) with its largest entry positive: a fixed sign makes m reproducible."""
    big = np.take_along_axis(m, np.argmax(np.abs(m), axis=-1)[..., None], axis=-1)
    return np.where(big < 0, -m, m)


def svd_null_vector(points_h: np.ndarray, pixels_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The readable path: ``np.linalg.svd(P)`` of eq. (2), its last right singular vector.

    Returns
    -------
    m : (12,) ndarray
        Unit, largest entry positive.
    singular : (12,) ndarray
        P's singular values, descending.
    """
    _, singular, Vt = np.linalg.svd(design_matrix(points_h, pixels_px), full_matrices=False)
    return _fixed_sign(Vt[-1]), singular


def null_vectors(
    points_h: np.ndarray, pixels_px: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unit m minimising |P m| (eq. 2) for each of a stack of images, and P's singular values.

    Parameters
    ----------
    points_h : (n, 4) ndarray
        Homogeneous rig points.
    pixels_px : (T, n, 2) ndarray
        One image per trial.

    Returns
    -------
    m : (T, 12) ndarray
        Unit, largest entry positive (as :func:`svd_null_vector`).
    singular : (T, 12) ndarray
        Descending; the smallest is |P m|, the others from the eigenvalues.
    by_svd : (T,) bool ndarray
        The trials where the Gram path could not match the SVD (see the module
        docstring) and the SVD was taken instead.
    """
    X = np.ascontiguousarray(np.asarray(points_h, dtype=float).T)  # (4, n)
    uv = np.asarray(pixels_px, dtype=float)
    w, V = np.linalg.eigh(gram_matrices(X, uv))
    m = V[..., 0]
    step = np.full(len(m), np.inf)
    for _ in range(2):
        g, lam = gram_times(X, uv, m)
        r = g - lam[:, None] * m
        coeffs = np.einsum("tki,tk->ti", V[..., 1:], r) / (w[:, 1:] - lam[:, None])
        m_new = m - np.einsum("tki,ti->tk", V[..., 1:], coeffs)
        m_new /= np.linalg.norm(m_new, axis=1, keepdims=True)
        step, m = np.linalg.norm(m_new - m, axis=1), m_new
    _, lam = gram_times(X, uv, m)
    singular = np.sqrt(np.maximum(w[:, ::-1], 0.0))
    singular[:, -1] = np.sqrt(np.maximum(lam, 0.0))
    m = _fixed_sign(m)
    with np.errstate(invalid="ignore"):
        gap_ok = (w[:, 1] - w[:, 0]) >= MIN_RELATIVE_GAP * w[:, -1]
    by_svd = ~(gap_ok & (step <= MAX_LAST_STEP))
    for k in np.flatnonzero(by_svd):
        m[k], singular[k] = svd_null_vector(points_h, uv[k])
    return m, singular, by_svd


def null_vector(points_h: np.ndarray, pixels_px: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """:func:`null_vectors` for one image (n, 2): m (12,), singular values (12,), and ``"gram"`` or
    ``"svd"``."""
    m, singular, by_svd = null_vectors(points_h, np.asarray(pixels_px, dtype=float)[None])
    return m[0], singular[0], "svd" if by_svd[0] else "gram"
