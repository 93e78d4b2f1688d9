"""The lab's photograph: the rig rendered as the true camera sees it, its dots found and matched.

With ``LabState.points_source = "photo"`` the method no longer sees exact
projections: it sees what a real calibration sees, the centroids of the dots
found in pixels (:mod:`calib.photo`). The centroid of a round dot's image is
not the image of its center (perspective and distortion displace it), and
that bias is what this mode shows: ``Photo.bias_px`` per dot, detected minus
projected center.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib.camera import Camera
from calib.photo import detect_dots, match_dots, render_photo
from scenes import Rig

from .state import LabState

__all__ = ["Photo", "photograph", "DOT_RADIUS_MM"]

# The Oulu rig's dots (its README); the shipped rigs use the same.
DOT_RADIUS_MM = 5.0
# A photograph as a classroom camera takes it: a little defocus, sensor noise, uneven light.
_BLUR_PX, _NOISE_GREY, _GRADIENT = 0.7, 2.0, 0.3


@dataclass(frozen=True, eq=False)
class Photo:
    """The photograph and what was found in it.

    Attributes
    ----------
    image : (H, W) uint8 ndarray
    pixels_px : (n, 2) ndarray
        Detected centroids of the matched dots (v down).
    used : (n,) int ndarray
        Their rig points' indices.
    bias_px : (n, 2) ndarray
        Detected centroid minus the projection of the dot's center (the true camera's).
    n_detected, n_rejected : int
    missed : tuple of (int, str)
        Rig points expected in view but not matched, with the reason.
    moments : tuple of str
        What the photo teaches, in words.
    """

    image: np.ndarray
    pixels_px: np.ndarray
    used: np.ndarray
    bias_px: np.ndarray
    n_detected: int
    n_rejected: int
    missed: tuple
    moments: tuple[str, ...]


def photograph(camera: Camera, rig: Rig, state: LabState, visible: np.ndarray) -> Photo:
    """Render, detect and match; the true camera is the matching's guess (the lab knows it)."""
    rng = np.random.default_rng(int(state.seed))
    image = render_photo(camera, rig, dot_radius_mm=DOT_RADIUS_MM, blur_px=_BLUR_PX, noise=_NOISE_GREY,
                         gradient=_GRADIENT, rng=rng)
    centroids, info = detect_dots(image)
    matching = match_dots(centroids, rig.points_world_mm, camera, normals_world=rig.normals_world, refit_rounds=0)
    order = np.argsort(matching.point_index, kind="stable")
    used = np.asarray(matching.point_index, int)[order]
    pixels = np.asarray(centroids, float)[np.asarray(matching.detection_index, int)[order]]
    projected = camera.project(rig.points_world_mm[used])[0]
    bias = pixels - projected
    n_bias = np.linalg.norm(bias, axis=1)
    said = [f"From the photograph: {len(used)} dots found and matched ({len(info.rejected)} blobs rejected, "
            f"{len(matching.missed)} expected dots missed). The centroid of a dot's image is not the image of its "
            f"center: here they differ by {np.median(n_bias):.3f} px typically and {n_bias.max():.3f} px at most, "
            "a bias no amount of averaging removes."]
    return Photo(image, pixels, used, bias, len(centroids), len(info.rejected), tuple(matching.missed), tuple(said))
