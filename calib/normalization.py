"""Hartley normalization: similarity transforms that condition the linear systems.

The columns of the design matrices of eqs. (2), (12) and (20) mix 1, P (mm,
~10^2) and u P (~10^5): their condition number is large and the solution loses
digits to rounding and, with noise, is biased towards the large columns.
Hartley's remedy moves the data to a standard frame first,

    P' = T_world P    (centroid to the origin, mean distance sqrt(3))
    p' = T_px p       (centroid to the origin, mean distance sqrt(2))

solves there for M', and maps back: since p' ~ M' P' = T_px M T_world^-1 P,

    M = T_px^-1 M' T_world.

Both transforms are similarities (one scale and a translation), so the third
row of ``T_px^-1`` is (0, 0, 1) and the depth m3 . P is kept up to the scale.

Examples
--------
>>> import numpy as np
>>> from calib.normalization import similarity_3d, apply
>>> X = np.array([[0., 0., 0.], [100., 0., 0.], [0., 100., 0.], [0., 0., 100.]])
>>> T = similarity_3d(X)
>>> Xn = apply(T, X)
>>> np.allclose(Xn.mean(axis=0), 0), round(float(np.linalg.norm(Xn, axis=1).mean()), 12)
(True, 1.732050807569)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .derivation import Step

__all__ = [
    "similarity_3d",
    "similarity_2d",
    "scaling_2d",
    "apply",
    "denormalize",
    "condition_number",
    "Normalized",
    "normalize",
    "normalization_step",
]

MEAN_DISTANCE_3D = np.sqrt(3.0)  # Hartley: the 'average' point is (1, 1, 1)
MEAN_DISTANCE_2D = np.sqrt(2.0)  # Hartley: the 'average' pixel is (1, 1)


def _similarity(points: np.ndarray, mean_distance: float, *, translate: bool) -> np.ndarray:
    X = np.asarray(points, dtype=float)
    dim = X.shape[1]
    centroid = X.mean(axis=0) if translate else np.zeros(dim)
    spread = float(np.linalg.norm(X - centroid, axis=1).mean())
    scale = mean_distance / spread if spread > 0 else 1.0
    T = np.eye(dim + 1)
    T[:dim, :dim] *= scale
    T[:dim, dim] = -scale * centroid
    return T


def similarity_3d(points_world_mm: np.ndarray) -> np.ndarray:
    """T_world (4 x 4): the rig's centroid to the origin, mean distance sqrt(3).

    Parameters
    ----------
    points_world_mm : (N, 3) array_like

    Returns
    -------
    (4, 4) ndarray
        ``[[s I, -s c], [0, 1]]`` with c the centroid, s = sqrt(3) / mean |X - c|.
    """
    return _similarity(points_world_mm, MEAN_DISTANCE_3D, translate=True)


def similarity_2d(pixels_px: np.ndarray) -> np.ndarray:
    """T_px (3 x 3): the pixels' centroid to the origin, mean distance sqrt(2)."""
    return _similarity(pixels_px, MEAN_DISTANCE_2D, translate=True)


def scaling_2d(centered_px: np.ndarray) -> np.ndarray:
    """A pure scale (3 x 3) giving pixels already centered (e.g. on the distortion
    center) mean distance sqrt(2); the radial method must keep its center at 0."""
    return _similarity(centered_px, MEAN_DISTANCE_2D, translate=False)


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map (N, d) points by the (d+1) x (d+1) similarity T (a similarity keeps w = 1)."""
    X = np.asarray(points, dtype=float)
    return X @ T[:-1, :-1].T + T[:-1, -1]


def denormalize(M_normalized: np.ndarray, T_px: np.ndarray, T_world: np.ndarray) -> np.ndarray:
    """M = T_px^-1 M' T_world: the projection matrix in the original frames.

    ``M_normalized`` may have 2 rows (the radial method's m1, m2 of eq. 20);
    then ``T_px`` must be a pure scale and its 2 x 2 block is used.
    """
    Mn = np.asarray(M_normalized, dtype=float)
    T_px_inv = np.linalg.inv(T_px)
    return T_px_inv[: len(Mn), : len(Mn)] @ Mn @ T_world


def condition_number(A: np.ndarray, *, rank: int) -> float:
    """sigma_1 / sigma_rank of A: the condition of a system whose solution lives
    in the complement of its last ``A.shape[1] - rank`` singular directions
    (one null vector for eqs. 2 and 20, none for eq. 12)."""
    s = np.linalg.svd(np.asarray(A, dtype=float), compute_uv=False)
    # A rank-deficient system (one point off a plane leaves eq. 12 a null vector): unbounded.
    return float(s[0] / s[rank - 1]) if s[rank - 1] > 0 else float("inf")


def _ratio(before: float, after: float) -> float:
    """before / after, NaN where both are unbounded (no warning from inf / inf)."""
    return float(before / after) if np.isfinite(after) else float("nan")


@dataclass(frozen=True, eq=False)
class Normalized:
    """Correspondences in Hartley's frame and the transforms that put them there."""

    T_world: np.ndarray  # (4, 4)
    T_px: np.ndarray  # (3, 3)
    points_h: np.ndarray  # (N, 4) homogeneous, normalized rig points
    pixels: np.ndarray  # (N, 2) normalized pixels


def normalize(
    points_world_mm: np.ndarray, pixels_px: np.ndarray, *, translate_pixels: bool = True
) -> Normalized:
    """Both similarities and the normalized data.

    ``translate_pixels=False`` only scales the pixels (about 0): for pixels
    already centered on the distortion center (the radial method).
    """
    X = np.asarray(points_world_mm, dtype=float)
    T_world = similarity_3d(X)
    T_px = similarity_2d(pixels_px) if translate_pixels else scaling_2d(pixels_px)
    Xn = apply(T_world, X)
    return Normalized(
        T_world, T_px, np.column_stack([Xn, np.ones(len(Xn))]), apply(T_px, pixels_px)
    )


def normalization_step(
    norm: Normalized,
    condition_before: float,
    condition_after: float,
    *,
    system: str,
    note: str = "",
) -> Step:
    """The derivation's "Hartley normalization" step: both transforms and both condition numbers."""
    text = (
        f"The condition of {system} drops from {condition_before:.3g} to {condition_after:.3g}; "
        "the singular values shown next are the normalized system's, and M is mapped back by "
        "M = T_px^-1 M' T_world."
    )
    return Step(
        "",
        "Hartley normalization: points to centroid 0, mean distance sqrt(3); "
        "pixels to mean distance sqrt(2)",
        r"\mathbf{P}' = T_w\mathbf{P},\quad \mathbf{p}' = T_p\mathbf{p},\quad "
        r"\mathcal{M} = T_p^{-1}\mathcal{M}'T_w",
        {
            "T_world": norm.T_world,
            "T_px": norm.T_px,
            "condition_before": float(condition_before),
            "condition_after": float(condition_after),
            "condition_ratio": _ratio(condition_before, condition_after),
        },
        note=(text + " " + note).strip(),
    )
