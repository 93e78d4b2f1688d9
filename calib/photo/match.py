"""Which detected dot is which rig point: the nearest predicted position from a guessed camera.

Said plainly, because the matching is not the lesson: project every rig point
through a starting camera (a guess: the lab's own camera, or one a user
typed), and pair each point with the nearest detection, and that detection
with its nearest point (mutual nearest neighbours), if they are closer than a
gate. The gate defaults to 0.4 times the median distance between neighbouring
predicted points, so that a pair is never halfway to the next dot. A guess
off by more than that pairs some dots wrongly; so, by default, the camera is
then refitted to the pairs found (:func:`calib.methods.refine.solve`) and the
dots matched again with its predictions, until the pairs stop changing (at
most ``refit_rounds`` times): a guess 2 % off in focal length and without
distortion still matches all 512 dots of the two-faces rig.

Examples
--------
>>> import numpy as np
>>> from calib.camera import Camera
>>> from calib.photo.match import match_dots
>>> cam = Camera(alpha=900., beta=900., u0=50., v0=50., R_cam_world=np.eye(3),
...              t_cam_world_mm=np.array([0., 0., 100.]), width_px=100, height_px=100)
>>> X = np.array([[0., 0., 0.], [5., 0., 0.], [0., 5., 0.]])
>>> m = match_dots(np.array([[95.2, 50.1], [50.3, 49.9]]), X, cam)
>>> m.point_index.tolist(), m.detection_index.tolist(), m.missed
([0, 1], [1, 0], ((2, 'no detection within 18.0 px of its predicted position'),))
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..camera import Camera
from ..errors import CalibError

__all__ = ["match_dots", "Matching", "GATE_FRACTION"]

GATE_FRACTION = 0.4  # of the median distance between neighbouring predicted points


@dataclass(frozen=True)
class Matching:
    """Pairs of detections and rig points, and what stayed unpaired.

    Attributes
    ----------
    detection_index, point_index : (m,) int ndarray
        Detection ``detection_index[i]`` is rig point ``point_index[i]``.
    distance_px : (m,) ndarray
        Between the detection and the point's predicted position.
    missed : tuple of (int, str)
        Rig points without a detection, and why.
    unmatched : tuple of (int, str)
        Detections without a rig point, and why.
    gate_px : float
    predicted_px : (N, 2) ndarray
        Every rig point's position under ``camera`` (NaN behind it).
    camera : Camera
        The camera of the last predictions: the guess, or its refit.
    rounds : int
        Refits done.
    """

    detection_index: np.ndarray
    point_index: np.ndarray
    distance_px: np.ndarray
    missed: tuple
    unmatched: tuple
    gate_px: float
    predicted_px: np.ndarray
    camera: Camera
    rounds: int = 0

    def by_point(self, centroids_px) -> tuple[np.ndarray, np.ndarray]:
        """The matched pairs in the rig's order: (rig point indices ascending, their detected
        pixels)."""
        order = np.argsort(self.point_index, kind="stable")
        points = np.asarray(self.point_index, int)[order]
        return points, np.asarray(centroids_px, float)[np.asarray(self.detection_index, int)[order]]


def match_dots(
    centroids_px,
    points_world_mm,
    camera_guess: Camera,
    *,
    normals_world=None,
    gate_px: float | None = None,
    refit_rounds: int = 3,
    refit_distortion_terms: int = 2,
) -> Matching:
    """Pair detections with rig points by the nearest predicted position.

    Parameters
    ----------
    centroids_px : (k, 2) array_like
        Detected dot centroids.
    points_world_mm : (N, 3) array_like
        The rig points.
    camera_guess : Camera
        A starting camera; its distortion is used.
    normals_world : (N, 3) array_like, optional
        Plate normals: a point whose plate faces away is not expected (and
        said so), rather than matched to a dot on the face in front.
    gate_px : float, optional
        Largest accepted distance; default :data:`GATE_FRACTION` times the
        median nearest-neighbour distance of the expected predictions.
    refit_rounds : int
        How often at most the camera is refitted to the pairs and the dots
        matched again (0: the guess alone).
    refit_distortion_terms : int
        q of the refitted camera.

    Returns
    -------
    Matching
    """
    from ..methods import refine  # the refit; imported here, as the methods import the core

    D = np.asarray(centroids_px, dtype=float).reshape(-1, 2)
    X = np.asarray(points_world_mm, dtype=float).reshape(-1, 3)
    matching = _match_once(D, X, camera_guess, normals_world, gate_px)
    for rounds in range(1, refit_rounds + 1):
        if len(matching.point_index) < 2 * refine.MIN_POINTS:
            break
        try:
            fitted = refine.solve(
                X[matching.point_index],
                D[matching.detection_index],
                distortion_terms=refit_distortion_terms,
                image_size_px=(camera_guess.width_px, camera_guess.height_px),
            ).estimate.camera
        except (
            CalibError
        ):  # pairs that fix no camera (coplanar, too few): keep the guess's matching
            break
        again = _match_once(D, X, fitted, normals_world, gate_px)
        same = np.array_equal(again.point_index, matching.point_index) and np.array_equal(
            again.detection_index, matching.detection_index
        )
        matching = dataclasses.replace(again, rounds=rounds)
        if same:
            break
    return matching


def _match_once(
    D: np.ndarray, X: np.ndarray, camera_guess: Camera, normals_world, gate_px
) -> Matching:
    """One round: the mutual nearest neighbours of detections and predictions, within the gate."""
    try:
        predicted, depth = camera_guess.project(X)
    except CalibError:  # the guess's kappa cannot reach every point: predict without it
        predicted, depth = camera_guess.project_ideal(X)
    predicted = np.where((depth > 0)[:, None], predicted, np.nan)
    reason = np.full(len(X), None, dtype=object)
    reason[~(depth > 0)] = "behind the guessed camera"
    if normals_world is not None:
        n = np.asarray(normals_world, dtype=float).reshape(-1, 3)
        away = np.sum(n * (camera_guess.center_world_mm - X), axis=1) <= 0
        reason[away & (reason == None)] = "its plate faces away from the guessed camera"  # noqa: E711
    W, H = camera_guess.width_px, camera_guess.height_px
    inside = np.all(np.isfinite(predicted), axis=1)
    inside &= (predicted[:, 0] >= -0.5) & (predicted[:, 0] <= W - 0.5)
    inside &= (predicted[:, 1] >= -0.5) & (predicted[:, 1] <= H - 0.5)
    reason[~inside & (reason == None)] = "predicted outside the image"  # noqa: E711
    expected = np.flatnonzero(reason == None)  # noqa: E711
    if gate_px is None:
        if len(expected) >= 2:
            d_nn, _ = cKDTree(predicted[expected]).query(predicted[expected], k=2)
            gate_px = GATE_FRACTION * float(np.median(d_nn[:, 1]))
        else:
            gate_px = np.inf
    gate_px = float(gate_px)

    det_idx, pt_idx, dist = [], [], []
    unmatched = []
    if len(expected) and len(D):
        d_pt, near_det = cKDTree(D).query(predicted[expected])  # each point's nearest detection
        d_det, near_pt = cKDTree(predicted[expected]).query(D)  # each detection's nearest point
        for j, i in enumerate(expected):
            k = near_det[j]
            if d_pt[j] > gate_px:
                reason[i] = f"no detection within {gate_px:.1f} px of its predicted position"
            elif near_pt[k] != j:
                reason[i] = (
                    f"its nearest detection ({d_pt[j]:.1f} px) is nearer to rig point "
                    f"{expected[near_pt[k]]}"
                )
            else:
                det_idx.append(k), pt_idx.append(i), dist.append(d_pt[j])
        paired = set(det_idx)
        for k in range(len(D)):
            if k in paired:
                continue
            if d_det[k] > gate_px:
                unmatched.append(
                    (
                        k,
                        f"no rig point predicted within {gate_px:.1f} px "
                        f"(nearest {d_det[k]:.1f} px)",
                    )
                )
            else:
                unmatched.append((k, f"rig point {expected[near_pt[k]]} took a nearer detection"))
    else:
        for i in expected:
            reason[i] = f"no detection within {gate_px:.1f} px of its predicted position"
        unmatched = [(k, "no rig point is expected in the image") for k in range(len(D))]
    missed = tuple((int(i), str(reason[i])) for i in range(len(X)) if reason[i] is not None)
    order = np.argsort(pt_idx, kind="stable")
    return Matching(
        detection_index=np.asarray(det_idx, dtype=int)[order],
        point_index=np.asarray(pt_idx, dtype=int)[order],
        distance_px=np.asarray(dist, dtype=float)[order],
        missed=missed,
        unmatched=tuple(unmatched),
        gate_px=gate_px,
        predicted_px=predicted,
        camera=camera_guess,
    )
