"""From the photograph: render the rig as the camera sees it, find the dots, model the
circle-center bias.

- :mod:`calib.photo.render`: :func:`render_photo`, an 8-bit photo of a dotted rig
  (distortion, shading, gradient, blur, noise), and :func:`dot_visibility`.
- :mod:`calib.photo.detect`: :func:`detect_dots`, threshold, blobs, intensity-weighted
  sub-pixel centroids, refusals with their reasons.
- :mod:`calib.photo.match`: :func:`match_dots`, detections to rig points by the nearest
  predicted position from a guessed camera.
- :mod:`calib.photo.imagefile`: :func:`read_photo_grey`, a photograph's size bounded from
  its PNG or JPEG header before it is decoded (:func:`check_photo_bytes` for uploaded bytes).
- :mod:`calib.photo.circles`: where a round dot's image has its centroid
  (:func:`exact_centroid_px`) and the offset refine adds to its model
  (:func:`centroid_offsets`, with its Jacobian).

The package uses :mod:`calib.methods.refine`'s model, so it sits above ``calib.methods``
(like ``calib.homework``); it never imports ``scenes``: a rig is passed in.
"""

from .circles import centroid_offsets, exact_centroid_px
from .detect import DetectionInfo, detect_dots
from .imagefile import MAX_PHOTO_PIXELS, check_photo_bytes, read_photo_grey
from .match import Matching, match_dots
from .render import Visibility, dot_visibility, render_photo

__all__ = [
    "render_photo",
    "dot_visibility",
    "Visibility",
    "detect_dots",
    "DetectionInfo",
    "match_dots",
    "Matching",
    "exact_centroid_px",
    "centroid_offsets",
    "read_photo_grey",
    "check_photo_bytes",
    "MAX_PHOTO_PIXELS",
]
