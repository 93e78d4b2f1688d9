"""The lab's photograph: the rig rendered as the true camera sees it, its dots found and matched.

With ``LabState.points_source = "photo"`` the method no longer sees exact
projections: it sees what a real calibration sees, the centroids of the dots
found in pixels (:mod:`calib.photo`). The centroid of a round dot's image is
not the image of its center (perspective and distortion displace it), and
that bias is what this mode shows: ``Photo.bias_px`` per dot, detected minus
projected center, and one dot up close (``Photo.zoom``: its rim, the projection
of its center, its detected and its exact centroid), for :mod:`app.views.photo_view`.

The photograph's settings are the lab's, fixed here (a classroom camera: a
little defocus, sensor noise, uneven light); ``state.seed`` draws the noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from calib.camera import Camera
from calib.errors import CalibError
from calib.photo import detect_dots, exact_centroid_px, match_dots, render_photo
from calib.photo.render import rim_pixels
from scenes import Rig

from .state import LabState

__all__ = ["Photo", "Zoom", "photograph", "DOT_RADIUS_MM", "BLUR_PX", "NOISE_GREY", "GRADIENT"]

# The Oulu rig's dots (its README); the shipped rigs use the same.
DOT_RADIUS_MM = 5.0
# A photograph as a classroom camera takes it: a little defocus, sensor noise, uneven light.
BLUR_PX, NOISE_GREY, GRADIENT = 0.7, 2.0, 0.3
# The reasons match_dots gives for a dot in view that no detection matched.
_IN_VIEW_MISSES = ("no detection", "its nearest detection")
# Rim points of the zoomed dot's outline (a smooth ellipse at any magnification).
_ZOOM_RIM_POINTS = 96


@dataclass(frozen=True, eq=False)
class Zoom:
    """One dot up close: where its centroid is against where its center projects.

    Attributes
    ----------
    point : int
        Its rig point's index.
    rim_px : (K, 2) ndarray
        The projected rim (the true camera, distortion included): the dot's outline.
    center_px : (2,) ndarray
        The projection of the dot's center.
    detected_px, exact_px : (2,) ndarray
        Its detected centroid, and the exact centroid of its projected disk
        (:func:`calib.photo.exact_centroid_px`, an integral over the disk).
    """

    point: int
    rim_px: np.ndarray
    center_px: np.ndarray
    detected_px: np.ndarray
    exact_px: np.ndarray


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
    detected_px : (k, 2) ndarray
        Every accepted dot's centroid, matched or not.
    rejected_px : (r, 2) ndarray
        Where the refused blobs are; ``rejected_reasons`` says why, one each.
    missed_px : (m, 2) ndarray
        Where the missed dots that should be in view project (the true camera).
    zoom : Zoom or None
        The dot with the largest bias, up close.
    error : str or None
        Why there is no photograph (a rig without plates), else None.
    """

    image: np.ndarray
    pixels_px: np.ndarray
    used: np.ndarray
    bias_px: np.ndarray
    n_detected: int
    n_rejected: int
    missed: tuple
    moments: tuple[str, ...]
    detected_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    rejected_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    rejected_reasons: tuple[str, ...] = ()
    missed_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    zoom: Zoom | None = None
    error: str | None = None


def _zoom(camera: Camera, rig: Rig, used: np.ndarray, pixels: np.ndarray,
          bias: np.ndarray) -> Zoom | None:
    """The matched dot whose centroid is farthest from its center's projection."""
    if not len(used):
        return None
    j = int(np.argmax(np.linalg.norm(bias, axis=1)))
    i = int(used[j])
    X, n = rig.points_world_mm[i:i + 1], rig.normals_world[i:i + 1]
    return Zoom(point=i, rim_px=rim_pixels(camera, X, n, DOT_RADIUS_MM, _ZOOM_RIM_POINTS)[0],
                center_px=pixels[j] - bias[j], detected_px=pixels[j],
                exact_px=exact_centroid_px(camera, X, n, DOT_RADIUS_MM)[0])


def photograph(camera: Camera, rig: Rig, state: LabState, visible: np.ndarray) -> Photo:
    """Render, detect and match; the true camera is the matching's guess (the lab knows it)."""
    rng = np.random.default_rng(int(state.seed))
    try:
        image = render_photo(camera, rig, dot_radius_mm=DOT_RADIUS_MM, blur_px=BLUR_PX,
                             noise=NOISE_GREY, gradient=GRADIENT, rng=rng)
    except CalibError as exc:
        # a rig without plates (a point cloud): no photo, so no points; the lab says why
        return Photo(np.zeros((camera.height_px, camera.width_px), np.uint8), np.zeros((0, 2)),
                     np.zeros(0, int), np.zeros((0, 2)), 0, 0, (), (f"No photograph: {exc}.",),
                     error=str(exc))
    centroids, info = detect_dots(image)
    matching = match_dots(centroids, rig.points_world_mm, camera, normals_world=rig.normals_world,
                          refit_rounds=0)
    used, pixels = matching.by_point(centroids)
    projected = camera.project(rig.points_world_mm[used])[0]
    bias = pixels - projected
    n_bias = np.linalg.norm(bias, axis=1)
    said = [f"From the photograph: {len(used)} dots found and matched "
            f"({len(info.rejected)} blobs rejected, "
            f"{len(matching.missed)} expected dots missed)."]
    if len(used):
        said[0] += (" The centroid of a dot's image is not the image of its center: here they "
                    f"differ by {np.median(n_bias):.3f} px typically and {n_bias.max():.3f} px at "
                    "most, a bias no amount of averaging removes.")
    # Where the dots the camera should have shown project (not those hidden or out of the image).
    missed_at = np.array([i for i, reason in matching.missed if reason.startswith(_IN_VIEW_MISSES)],
                         dtype=int)
    rejected = info.rejected
    return Photo(image, pixels, used, bias, len(centroids), len(rejected), tuple(matching.missed),
                 tuple(said),
                 detected_px=np.asarray(centroids, float).reshape(-1, 2),
                 rejected_px=np.array([r.centroid_px for r in rejected], float).reshape(-1, 2),
                 rejected_reasons=tuple(r.reason for r in rejected),
                 missed_px=np.asarray(matching.predicted_px, float)[missed_at].reshape(-1, 2),
                 zoom=_zoom(camera, rig, used, pixels, bias))
