"""Checks of user input, each failing with a one-line :class:`CalibError`."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .errors import CalibError, DegenerateRigError, TooFewPointsError

__all__ = ["check_correspondences", "check_rig_geometry", "check_in_front", "homogeneous",
           "PLANAR_TOL"]

# Relative size of the rig's smallest singular value (centered points) below which it counts as
# planar. Exact planes read from a points file (9 significant digits) measure ~1e-9. Thin rigs
# measured (noise-free, 200 mm across, 0.3 um to 300 um thick, read back from a 9-digit file, the
# plain SVD of eq. 2): the homogeneous alpha was off by more than 1e-3 for rigs up to 2.1e-5
# thick (4.5 um), by at most 4e-4 from 3e-5 on and 1.7e-4 from 1e-4 on; with real noise a rig
# that thin fails far sooner. No rig with two faces is within 1e-4 of a plane (20 um across 200 mm).
_FLAT_TOL = 1e-4
PLANAR_TOL = _FLAT_TOL  # the same, for the linear methods' check of all points but one
# No rig (1e15 mm is 6,700 au) or image is this large; far below it, squares and products of the
# coordinates (P, Q, their SVDs) stay finite, where values near 1e300 made numpy's SVD fail.
MAX_ABS_COORD = 1e15
# The smallest rig (its largest coordinate's distance from the centroid): 300 times below the
# smallest rig fuzzed (0.3 um across), every method recovers the camera; at 2e-10 mm the radial
# method returned alpha = -1e-21 and at 1e-298 mm numpy's SVD failed (LinAlgError).
MIN_RIG_EXTENT_MM = 1e-6


def homogeneous(points_world_mm: np.ndarray) -> np.ndarray:
    """(N, 3) -> (N, 4): append the homogeneous 1 (the lecture's P_i)."""
    X = np.asarray(points_world_mm, dtype=float)
    out = np.empty(
        (len(X), 4), order="F"
    )  # column-major: products over the n points run on long rows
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
        Wrong shapes, too few points, non-finite or absurdly large values, a rig smaller than
        :data:`MIN_RIG_EXTENT_MM`, a repeated 3D point, or a rig without depth
        (see :func:`check_rig_geometry`).
    """
    X = np.asarray(points_world_mm, dtype=float)
    uv = np.asarray(pixels_px, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3:
        raise CalibError(f"3D points must be an (N, 3) array, got shape {X.shape}")
    if uv.ndim != 2 or uv.shape[1] != 2 or len(uv) != len(X):
        raise CalibError(
            f"pixels must be an (N, 2) array matching the {len(X)} 3D points, got shape {uv.shape}"
        )
    if len(X) < min_points:
        raise TooFewPointsError(
            f"the {method} method needs at least {min_points} points ({why}); got {len(X)}",
            evidence={"needed": int(min_points), "got": len(X)},
        )
    # A sum is finite unless some value is not (or it overflows): the row-by-row search runs only
    # then.
    if not np.isfinite(X.sum() + uv.sum()):
        bad = ~(np.isfinite(X).all(axis=1) & np.isfinite(uv).all(axis=1))
        if bad.any():
            raise CalibError(
                f"{_name(int(np.argmax(bad)), labels)} has a non-finite value (NaN or infinity)"
            )
    if max(np.abs(X).max(initial=0.0), np.abs(uv).max(initial=0.0)) > MAX_ABS_COORD:
        huge = (np.abs(X) > MAX_ABS_COORD).any(axis=1) | (np.abs(uv) > MAX_ABS_COORD).any(axis=1)
        raise CalibError(
            f"{_name(int(np.argmax(huge)), labels)} has a coordinate beyond {MAX_ABS_COORD:g} "
            "(mm or px): no rig or image is that large"
        )
    extent = float(np.abs(X - X.mean(axis=0)).max())
    if extent < MIN_RIG_EXTENT_MM:
        raise CalibError(
            f"the rig spans {extent:.3g} mm: below {MIN_RIG_EXTENT_MM:g} mm (a nanometre) "
            "no rig is measured, and the products of eq. (2) lose their digits "
            "(are the units right?)"
        )
    repeated = _first_repeated_pair(X)
    if repeated is not None:
        i, j = repeated
        raise CalibError(
            f"{_name(i, labels)} and {_name(j, labels)} are the same 3D point {X[i].tolist()}: "
            "each fiducial must appear once"
        )
    check_rig_geometry(X)
    return X, uv


def _first_repeated_pair(X: np.ndarray) -> tuple[int, int] | None:
    """Indices (i < j) of two identical rows of X, the first repeat in reading order; or None.

    Sorted lexicographically (x, then y, then z), identical rows are neighbours,
    in their original order (``np.lexsort`` is stable).
    """
    order = np.lexsort(X.T[::-1])
    same = np.all(X[order[1:]] == X[order[:-1]], axis=1)
    if not same.any():
        return None
    first, second = order[:-1][same], order[1:][same]
    k = int(np.argmin(second))
    return int(first[k]), int(second[k])


def check_rig_geometry(points_world_mm: np.ndarray) -> np.ndarray:
    """Fail for a collinear or (nearly) planar rig; return the rig's 3 relative singular values.

    For a planar rig every point satisfies one plane equation n . X = d, so
    (n, -d) placed in the block of m1, of m2 or of m3 solves P m = 0 exactly:
    the 2n x 12 system of eq. (2) gains three exact null vectors beside the
    camera's, and no unique m exists. The rig's own singular values (of the
    centered points) show it: the smallest is zero, or (``_FLAT_TOL``) too
    small for the data's digits to fix m.

    Raises
    ------
    DegenerateRigError
        With ``evidence`` ``{"kind": "collinear" | "planar", "rig_singular_values_relative": ...}``.
    """
    X = np.asarray(points_world_mm, dtype=float)
    s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    rel = s / s[0] if s[0] > 0 else np.zeros(3)
    shown = (
        np.array2string(rel, precision=2) if rel[2] < _FLAT_TOL else ""
    )  # formatted only for a message
    if rel[1] < _FLAT_TOL:
        raise DegenerateRigError(
            f"the rig is collinear (relative singular values {shown}, two below {_FLAT_TOL:g}): "
            "a line of points cannot fix a camera; use points spread in 3D",
            evidence={"kind": "collinear", "rig_singular_values_relative": rel},
        )
    if rel[2] < _FLAT_TOL:
        raise DegenerateRigError(
            f"the rig is planar (relative singular values {shown}, the smallest below "
            f"{_FLAT_TOL:g}): every plane equation n.X = d gives P m = 0 "
            "for m in the m1, m2 or m3 block, so eq. (2) has a 4-dimensional null space "
            "and m is not unique; use a rig with two or more faces",
            evidence={"kind": "planar", "rig_singular_values_relative": rel},
        )
    return rel


def check_in_front(depth: np.ndarray, labels: Sequence[str] | None = None) -> None:
    """Fail if the points do not all lie on one side of the recovered camera.

    ``depth`` is z in the recovered camera frame with its sign already chosen
    so that most points are in front (the lecture's epsilon).
    """
    behind = np.flatnonzero(np.asarray(depth) <= 0)
    if behind.size:
        names = ", ".join(_name(int(i), labels) for i in behind[:5]) + (
            " ..." if behind.size > 5 else ""
        )
        raise CalibError(
            f"{behind.size} point(s) lie behind the recovered camera ({names}) while the others "
            "are in front: a camera sees only what is in front of it; check those correspondences"
        )
