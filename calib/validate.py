"""Checks of user input, each failing with a one-line :class:`CalibError`."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .errors import CalibError

__all__ = ["check_correspondences", "check_rig_geometry", "check_in_front", "homogeneous"]

# Relative size of a singular value of the centred, scaled rig below which the
# rig counts as flat in that direction. A points file holds ~9 significant
# digits, so a plane or a line read from one is flat only to ~1e-9 of its size;
# a tape-measure rig is never 1e-6 thin (0.25 um across a 250 mm rig).
_FLAT_TOL = 1e-6
# No rig (1e15 mm is 6,700 au) or image is this large; far below it, squares and products of the
# coordinates (P, Q, their SVDs) stay finite, where values near 1e300 made numpy's SVD fail.
MAX_ABS_COORD = 1e15


def homogeneous(points_world_mm: np.ndarray) -> np.ndarray:
    """(N, 3) -> (N, 4): append the homogeneous 1 (the lecture's P_i)."""
    X = np.asarray(points_world_mm, dtype=float)
    out = np.empty((len(X), 4), order="F")  # column-major: products over the n points run on long rows
    out[:, :3] = X
    out[:, 3] = 1.0
    return out


def _name(i: int, labels: Sequence[str] | None) -> str:
    return labels[i] if labels is not None else f"point {i + 1}"


def check_correspondences(
    points_world_mm,
    pixels_px,
    *,
    min_points: int,
    method: str,
    why: str,
    labels: Sequence[str] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Validate 3D-2D correspondences and return them as float arrays.

    Parameters
    ----------
    points_world_mm : (N, 3) array_like
    pixels_px : (N, 2) array_like
    min_points : int
        The fewest points the method can use.
    method, why : str
        For the message: the method's name and why it needs ``min_points``.
    labels : sequence of str, optional
        How to name point i in a message (e.g. ``"line 7"``).

    Raises
    ------
    CalibError
        Wrong shapes, too few points, non-finite or absurdly large values, a repeated 3D point,
        or a rig without depth (see :func:`check_rig_geometry`).
    """
    X = np.asarray(points_world_mm, dtype=float)
    uv = np.asarray(pixels_px, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3:
        raise CalibError(f"3D points must be an (N, 3) array, got shape {X.shape}")
    if uv.ndim != 2 or uv.shape[1] != 2 or len(uv) != len(X):
        raise CalibError(f"pixels must be an (N, 2) array matching the {len(X)} 3D points, got shape {uv.shape}")
    if len(X) < min_points:
        raise CalibError(f"the {method} method needs at least {min_points} points ({why}); got {len(X)}")
    # A sum is finite unless some value is not (or it overflows): the row-by-row search runs only then.
    if not np.isfinite(X.sum() + uv.sum()):
        bad = ~(np.isfinite(X).all(axis=1) & np.isfinite(uv).all(axis=1))
        if bad.any():
            raise CalibError(f"{_name(int(np.argmax(bad)), labels)} has a non-finite value (NaN or infinity)")
    if max(np.abs(X).max(initial=0.0), np.abs(uv).max(initial=0.0)) > MAX_ABS_COORD:
        huge = (np.abs(X) > MAX_ABS_COORD).any(axis=1) | (np.abs(uv) > MAX_ABS_COORD).any(axis=1)
        raise CalibError(f"{_name(int(np.argmax(huge)), labels)} has a coordinate beyond {MAX_ABS_COORD:g} "
                         "(mm or px): no rig or image is that large")
    repeated = _first_repeated_pair(X)
    if repeated is not None:
        i, j = repeated
        raise CalibError(
            f"{_name(i, labels)} and {_name(j, labels)} are the same 3D point {X[i].tolist()}: "
            "each fiducial must appear once"
        )
    check_rig_geometry(X)
    return X, uv


# Weights of a one-number key per point: equal points get equal keys (same arithmetic).
_KEY_WEIGHTS = np.array([1.0, np.pi, np.e])


def _first_repeated_pair(X: np.ndarray) -> tuple[int, int] | None:
    """Indices (i < j) of two identical rows of X, or None.

    Sorting one key per point (X @ w) is several times faster than a
    lexicographic sort of the three columns; only the rows whose keys tie
    (the repeats, and the rare distinct points sharing a key) are then
    compared exactly, lexicographically.
    """
    key = X @ _KEY_WEIGHTS
    # Equal points have equal keys in any precision; a float32 sort is ~3x cheaper than argsort, and
    # only a tie there (a repeat, or points within ~1e-7 relative) needs the exact search below.
    coarse = np.sort(key.astype(np.float32))
    if not np.any(coarse[1:] == coarse[:-1]):
        return None
    order = np.argsort(key)
    ties = np.flatnonzero(key[order[1:]] == key[order[:-1]])
    candidates = np.unique(np.concatenate([order[ties], order[ties + 1]]))
    sub = X[candidates]
    sub_order = np.lexsort(sub.T[::-1])
    same = np.all(sub[sub_order[1:]] == sub[sub_order[:-1]], axis=1)
    if not same.any():
        return None
    k = int(np.argmax(same))
    i, j = sorted((int(candidates[sub_order[k]]), int(candidates[sub_order[k + 1]])))
    return i, j


def check_rig_geometry(points_world_mm: np.ndarray) -> np.ndarray:
    """Fail for a collinear or planar rig; return the rig's 3 relative singular values.

    For a planar rig every point satisfies one plane equation n . X = d, so
    (n, -d) placed in the block of m1, of m2 or of m3 solves P m = 0 exactly:
    the 2n x 12 system of eq. (2) gains three exact null vectors beside the
    camera's, and no unique m exists. The rig's own singular values (of the
    centred points) show it: the smallest is zero.
    """
    Xt = np.ascontiguousarray(np.asarray(points_world_mm, dtype=float).T)  # (3, n): long rows, fast products
    centred_t = Xt - Xt.mean(axis=1, keepdims=True)
    # Singular values from the 3 x 3 scatter matrix (one pass over the points, not an n x 3 SVD):
    # relative error ~1e-8 at worst, far below the tolerance.
    s = np.sqrt(np.maximum(np.linalg.eigvalsh(centred_t @ centred_t.T)[::-1], 0.0))
    rel = s / s[0] if s[0] > 0 else np.zeros(3)
    if rel[1] < _FLAT_TOL:
        raise CalibError(
            f"the rig is collinear (its singular values {np.array2string(rel, precision=2)} have two zeros): "
            "a line of points cannot fix a camera; use points spread in 3D"
        )
    if rel[2] < _FLAT_TOL:
        raise CalibError(
            f"the rig is planar (relative singular values {np.array2string(rel, precision=2)}): "
            "every plane equation n.X = d gives P m = 0 for m in the m1, m2 or m3 block, so eq. (2) has a "
            "4-dimensional null space and m is not unique; use a rig with two or more faces"
        )
    return rel


def check_in_front(depth: np.ndarray, labels: Sequence[str] | None = None) -> None:
    """Fail if the points do not all lie on one side of the recovered camera.

    ``depth`` is z in the recovered camera frame with its sign already chosen
    so that most points are in front (the lecture's epsilon).
    """
    behind = np.flatnonzero(np.asarray(depth) <= 0)
    if behind.size:
        names = ", ".join(_name(int(i), labels) for i in behind[:5]) + (" ..." if behind.size > 5 else "")
        raise CalibError(
            f"{behind.size} point(s) lie behind the recovered camera ({names}) while the others are in front: "
            "a camera sees only what is in front of it; check those correspondences"
        )
