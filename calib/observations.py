"""Synthetic observations: what a camera sees of a rig, with noise and outliers.

Examples
--------
>>> import numpy as np
>>> from calib.camera import Camera
>>> from calib.observations import observe
>>> cam = Camera(alpha=900., beta=900., u0=384., v0=288., R_cam_world=np.eye(3),
...              t_cam_world_mm=np.array([0., 0., 500.]))
>>> obs = observe(cam, np.array([[0., 0., 0.], [0., 0., -600.]]), sigma_px=0.5, seed=1)
>>> obs.visible.tolist(), obs.behind.tolist()
([True, False], [False, True])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import Camera

__all__ = ["Observations", "observe", "facing_away"]


def facing_away(
    camera: Camera, points_world_mm: np.ndarray, normals_world: np.ndarray
) -> np.ndarray:
    """Points printed on a plate that faces away from the camera's center O: n . (O - X) <= 0.

    A zero normal is a point without a plate (in the air): never hidden.
    """
    X = np.asarray(points_world_mm, dtype=float)
    n = np.asarray(normals_world, dtype=float)
    on_plate = np.any(n != 0, axis=1)
    return on_plate & (np.sum(n * (camera.center_world_mm - X), axis=1) <= 0)


@dataclass(frozen=True, eq=False)
class Observations:
    """Every rig point's fate in one camera.

    Attributes
    ----------
    points_world_mm : (N, 3) ndarray
        All rig points.
    ideal_px : (N, 2) ndarray
        Noise-free projections (with distortion); NaN behind the camera.
    pixels_px : (N, 2) ndarray
        ``ideal_px`` plus Gaussian noise and, for outliers, a gross error.
    depth_mm : (N,) ndarray
        z in the camera frame.
    behind, outside, outlier : (N,) bool ndarray
        Behind the camera (z <= 0); in front but outside the image; given a
        gross error.
    sigma_px : float
        The noise's standard deviation per coordinate.
    away : (N,) bool ndarray
        In front, but printed on a plate that faces away from the camera
        (n . (O - X) <= 0): the opaque plate hides it. All False when the
        rig's normals were not given.
    """

    points_world_mm: np.ndarray
    ideal_px: np.ndarray
    pixels_px: np.ndarray
    depth_mm: np.ndarray
    behind: np.ndarray
    outside: np.ndarray
    outlier: np.ndarray
    sigma_px: float
    away: np.ndarray | None = None

    @property
    def visible(self) -> np.ndarray:
        """In front of the camera, on a plate facing it, inside the image: the points a method
        gets."""
        hidden = self.behind | self.outside
        return ~(hidden | self.away) if self.away is not None else ~hidden

    def used(self, max_points: int | None = None,
             order: str = "first") -> tuple[np.ndarray, np.ndarray]:
        """(points_world_mm, pixels_px) of ``max_points`` visible points (:meth:`used_indices`)."""
        idx = self.used_indices(max_points, order)
        return self.points_world_mm[idx], self.pixels_px[idx]

    def used_indices(self, max_points: int | None = None, order: str = "first") -> np.ndarray:
        """The indices of ``max_points`` of the visible points, in the rig's order.

        ``order="first"``: the first ones (a rig stores its faces one after another, so few
        points lie on one face); ``"spread"``: a fixed draw (seed 0) over all of them, so that
        every face is used and six points are in general position, as the lecture's n >= 6
        assumes (an even stride over a grid would put them on its diagonal, a line).
        """
        idx = np.flatnonzero(self.visible)
        if max_points is None or max_points >= len(idx) or order == "first":
            return idx[:max_points]
        return np.sort(idx[np.random.default_rng(0).permutation(len(idx))[:max_points]])

    def messages(self) -> list[str]:
        """What a student should be told about the points left out."""
        out = []
        if self.behind.any():
            out.append(
                f"{int(self.behind.sum())} point(s) are behind the camera (z <= 0) "
                "and cannot be seen"
            )
        if self.away is not None and self.away.any():
            out.append(
                f"{int(self.away.sum())} point(s) are on the back of a plate (it faces away from "
                "the camera) and are hidden by it"
            )
        if self.outside.any():
            out.append(
                f"{int(self.outside.sum())} point(s) project outside the image and are left out"
            )
        return out


def observe(
    camera: Camera,
    points_world_mm: np.ndarray,
    *,
    sigma_px: float = 0.0,
    seed: int | None = 0,
    outlier_fraction: float = 0.0,
    outlier_px: tuple[float, float] = (5.0, 50.0),
    rng: np.random.Generator | None = None,
    normals_world: np.ndarray | None = None,
) -> Observations:
    """Project a rig with ``camera`` and add noise.

    Parameters
    ----------
    camera : Camera
    points_world_mm : (N, 3) array_like
    sigma_px : float
        Standard deviation of the Gaussian noise per pixel coordinate.
    seed : int, optional
        Seeds ``numpy.random.default_rng`` when ``rng`` is not given.
    outlier_fraction : float
        Fraction of the visible points given a gross error: a displacement in
        a uniformly random direction with a length uniform in ``outlier_px``.
    rng : numpy.random.Generator, optional
    normals_world : (N, 3) array_like, optional
        The normals of the plates the points are printed on (facing the side
        the dots are on): a point whose plate faces away from the camera's
        center O, n . (O - X) <= 0, is hidden (``Observations.away``). The
        rig's own occlusion of one plate by another is left to
        :func:`calib.photo.dot_visibility`.

    Raises
    ------
    CalibError
        When the camera's kappa makes its distortion non-invertible inside
        the image (from :meth:`Camera.project`).
    """
    if not np.isfinite(sigma_px) or sigma_px < 0:
        raise ValueError(f"sigma_px must be a non-negative number, got {sigma_px}")
    if not 0.0 <= outlier_fraction <= 1.0:
        raise ValueError(f"outlier_fraction must lie in [0, 1], got {outlier_fraction}")
    rng = np.random.default_rng(seed) if rng is None else rng
    X = np.asarray(points_world_mm, dtype=float)
    ideal, depth = camera.project(X)
    behind = depth <= 0
    ideal[behind] = np.nan
    noisy = ideal + sigma_px * rng.standard_normal(ideal.shape)
    with np.errstate(invalid="ignore"):
        outside = ~behind & ~(
            (ideal[:, 0] >= 0)
            & (ideal[:, 0] <= camera.width_px)
            & (ideal[:, 1] >= 0)
            & (ideal[:, 1] <= camera.height_px)
        )
    away = None
    if normals_world is not None:
        away = ~behind & facing_away(camera, X, normals_world)
        outside &= ~away  # one reason per point: hidden by its plate first
    outlier = np.zeros(len(X), dtype=bool)
    hidden = behind | outside | (away if away is not None else False)
    candidates = np.flatnonzero(~hidden)
    k = int(round(outlier_fraction * len(candidates)))
    if k:
        chosen = rng.choice(candidates, size=k, replace=False)
        angle = rng.uniform(0.0, 2.0 * np.pi, k)
        length = rng.uniform(*outlier_px, k)
        noisy[chosen] += length[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
        outlier[chosen] = True
    return Observations(X, ideal, noisy, depth, behind, outside, outlier, float(sigma_px), away)
