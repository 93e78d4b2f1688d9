"""The Photo view: the photograph the true camera takes, its dots found, and the circle-center bias.

Shown when the lab calibrates from the photo's dots (``LabState.points_source
= "photo"``, :mod:`app.lab.photo`); otherwise one line says how to turn it on.
What it draws, all read from ``LabResult.photo``:

- the photograph, downscaled to the panel and sent as a JPEG (a 640 px wide
  grey JPEG encodes in ~1 ms, where a PNG of a noisy photo takes several and
  weighs more);
- the detections (light blue dots), the refused blobs (orange crosses, the reasons
  counted below) and the dots the camera shows that were not found (red);
- the bias field: per dot, detected centroid minus the projection of its center,
  drawn from the projected center and magnified (the gain is chosen so that
  the larger vectors are ~20 image pixels, and printed);
- one dot up close (the one with the largest bias), its pixels as they are:
  its outline (the projected rim, distortion included), the projection of its
  center (+), its detected centroid (×) and the exact centroid of its projected
  disk (○), the two centroids as vectors from the center magnified 20 times,
  with the figures.

The overlays are an SVG over the image, sharp at any size, as in
:mod:`app.views.image_view` (whose path helpers draw the marks here too).
"""

from __future__ import annotations

import base64
from collections import Counter
from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from app.lab.photo import Photo, Zoom
from app.lab.result import LabResult
from app.lab.state import POINT_SOURCE_LABELS

from .html_view import HtmlViewHandles, build_html, show
from .image_view import _TENTHS, _circles, _crosses, _dots, _segments
from .style import COLORS, esc

__all__ = ["build", "update", "render_html", "photo_jpeg", "bias_gain", "SOURCES"]

NAME = "photo"


def _path(d: str, color: str, width: float, extra: str = "") -> str:
    """One path of the image view's marks (coordinates in tenths), its stroke ``width`` in image
    pixels.

    Unlike the image view's marks, whose widths follow the page's CSS in screen pixels, the
    photo's marks are sized with the photo itself (they sit on its pixels).
    """
    return (f'<path transform="scale({1 / _TENTHS:g})" d="{d}" stroke="{color}" '
            f'stroke-width="{width * _TENTHS:.1f}" fill="none" {extra}/>')

SOURCES = POINT_SOURCE_LABELS  # the dropdown's words, as the controls' "points from" says them
BIAS_COLOR = "#c2185b"  # the bias vectors: apart from the image view's green residuals
MAX_WIDTH_PX = 640  # the photo is sent at most this wide (the panel is ~600 CSS px)
_JPEG_QUALITY = 85
_ZOOM_MARGIN_PX = 3  # pixels shown around the zoomed dot's rim
ZOOM_GAIN = 20.0  # the zoom's centroid vectors, magnified
# The zoom's marks: bright over the dark dot's pixels.
ZOOM_CENTER, ZOOM_DETECTED, ZOOM_EXACT = "#ff3b30", "#40c4ff", "#69f0ae"
DETECTED_COLOR = "#40c4ff"  # the detections over the photo: light over the dark dots
_BIAS_TARGET_PX = 20.0  # the 90th percentile bias vector drawn this long (image pixels at 768 px)


@dataclass
class PhotoViewHandles:
    view: HtmlViewHandles
    source: object  # the dropdown "calibrate from"
    on_source: Callable[[str], None]


def build(gui, on_source: Callable[[str], None]) -> PhotoViewHandles:
    """The Photo tab's content: the switch "calibrate from", then the view."""
    dropdown = gui.add_dropdown("calibrate from", list(SOURCES.values()),
                                initial_value=SOURCES["exact"],
                                hint="the method sees the exact projections, or the dots found in "
                                     "the photograph")
    handles = PhotoViewHandles(build_html(gui, "photo-view", ""), dropdown, on_source)

    @dropdown.on_update
    def _(event) -> None:
        # a forged value is none of them
        source = {v: k for k, v in SOURCES.items()}.get(dropdown.value)
        # a value set by update() is not a user's choice
        if event.client is not None and source is not None:
            on_source(source)

    return handles


def update(handles: PhotoViewHandles, result: LabResult) -> None:
    shown = SOURCES.get(result.state.points_source, SOURCES["exact"])
    if handles.source.value != shown:
        handles.source.value = shown
    show(handles.view, render_html(result))


def photo_jpeg(image: np.ndarray, max_width_px: int = MAX_WIDTH_PX) -> bytes:
    """The photo as JPEG bytes, downscaled by pixel area to at most ``max_width_px`` wide."""
    H, W = image.shape[:2]
    if W > max_width_px:
        image = cv2.resize(image, (max_width_px, max(1, round(H * max_width_px / W))),
                           interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, _JPEG_QUALITY])
    return data.tobytes() if ok else b""


def bias_gain(bias_px: np.ndarray, width_px: int) -> float:
    """A round magnification (1, 2 or 5 times a power of ten) drawing the larger bias vectors ~20 px
    long."""
    length = np.linalg.norm(np.asarray(bias_px, float).reshape(-1, 2), axis=1)
    typical = float(np.percentile(length, 90)) if len(length) else 0.0
    if not typical > 0:
        return 1.0
    want = _BIAS_TARGET_PX * width_px / 768.0 / typical
    decade = 10.0 ** np.floor(np.log10(want))
    return float(max(m for m in (1.0, 2.0, 5.0, 10.0) if m * decade <= want) * decade)


def _data_uri(mime: str, data: bytes) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _counted(reasons) -> str:
    """'73 too small, 1 too large': the reasons counted by their kind (the words before the
    figures)."""
    kinds = Counter(str(r).split(":")[0].split(" (")[0] for r in reasons)
    return ", ".join(f"{n} {esc(kind)}" for kind, n in kinds.most_common())


def render_html(result: LabResult) -> str:
    """The Photo view of ``result`` as one HTML string."""
    photo = result.photo
    if photo is None:
        why = ("a points file has no photograph: its pixels were measured elsewhere"
               if result.state.use_file
               else "the lab calibrates from the exact projections of the dots' centers")
        return ('<div class="cl" data-calib="photo-view" data-photo="off"><p>No photograph: '
                f'{esc(why)}. Choose <b>calibrate from: {esc(SOURCES["photo"])}</b> above to '
                'render the rig as the camera sees it, '
                'find its dots in the pixels and calibrate from their centroids.</p></div>')
    if photo.error is not None:
        return ('<div class="cl" data-calib="photo-view" data-photo="error"><p class="cl-error">'
                f'No photograph: {esc(photo.error)}.</p></div>')
    W, H = result.width_px, result.height_px
    gain = bias_gain(photo.bias_px, W)
    parts = [f'<div class="cl" data-calib="photo-view" data-photo="on" data-n="{len(photo.used)}" '
             f'data-gain="{gain:g}">', _summary(photo), _photo_svg(photo, W, H, gain),
             _legend(photo, gain)]
    if photo.zoom is not None:
        parts.append(_zoom_block(photo.image, photo.zoom))
    parts.append(_refusals(photo))
    return "".join(parts) + "</div>"


def _summary(photo: Photo) -> str:
    n = np.linalg.norm(photo.bias_px, axis=1)
    bias = f"; bias median {np.median(n):.3f} px, max {n.max():.3f} px" if len(n) else ""
    return (f'<p data-calib="photo-summary"><b>{len(photo.used)}</b> dots found and matched of '
            f'{photo.n_detected} detected; {photo.n_rejected} blobs refused, '
            f'{len(photo.missed)} dots missed{bias}.</p>')


def _photo_svg(photo: Photo, W: int, H: int, gain: float) -> str:
    s = W / 768.0
    uri = _data_uri("image/jpeg", photo_jpeg(photo.image))
    center = photo.pixels_px - photo.bias_px
    parts = [f'<svg viewBox="0 0 {W} {H}" width="100%" xmlns="http://www.w3.org/2000/svg" '
             'data-calib="photo-svg" style="display:block; max-height: calc(60vh - 120px)">',
             f'<image href="{uri}" x="0" y="0" width="{W}" height="{H}" '
             'preserveAspectRatio="none"/>']
    small = np.array(["too large" not in r for r in photo.rejected_reasons], bool)
    # the plates' own blob ("too large") would be a cross in the middle of everything
    if small.any():
        parts.append(_path(_crosses(photo.rejected_px[small], 3 * s), COLORS["outlier"], 1.2 * s))
    if len(photo.missed_px):
        parts.append(_path(_circles(photo.missed_px, 7 * s), COLORS["error"], 2.0 * s))
    parts.append(_path(_dots(photo.detected_px), DETECTED_COLOR, 3.0 * s, 'stroke-linecap="round"'))
    if len(center):
        parts.append(_path(_segments(center, center + gain * photo.bias_px), BIAS_COLOR, 2.4 * s,
                            'stroke-linecap="round"'))
    if photo.zoom is not None:
        z = photo.zoom.center_px
        parts.append(f'<rect x="{z[0] - 14 * s:.1f}" y="{z[1] - 14 * s:.1f}" width="{28 * s:.1f}" '
                     f'height="{28 * s:.1f}" fill="none" stroke="#ffd400" '
                     f'stroke-width="{2 * s:.1f}"/>')
    return "".join(parts) + "</svg>"


def _legend(photo: Photo, gain: float) -> str:
    items = [("#0288d1", f"● detected ({photo.n_detected})"),
             (BIAS_COLOR, f"— bias (centroid − projected center) × {gain:g}"),
             (COLORS["outlier"], f"× refused ({photo.n_rejected})"),
             (COLORS["error"], f"○ missed ({len(photo.missed)})"),
             ("#8a6d00", "□ the dot up close")]
    return ('<p data-calib="photo-legend" style="margin:0.2em 0">'
            + " &nbsp; ".join(f'<span style="color:{c}">{esc(t)}</span>' for c, t in items)
            + "</p>")


def _zoom_block(image: np.ndarray, zoom: Zoom) -> str:
    """The zoomed dot: its pixels (PNG, drawn pixelated), outline, projected center and
    centroids."""
    H, W = image.shape
    rim = zoom.rim_px[np.all(np.isfinite(zoom.rim_px), axis=1)]
    if not len(rim):
        return ""
    lo = np.clip(np.floor(rim.min(axis=0)).astype(int) - _ZOOM_MARGIN_PX, 0, [W - 1, H - 1])
    hi = np.clip(np.ceil(rim.max(axis=0)).astype(int) + _ZOOM_MARGIN_PX, 0, [W - 1, H - 1])
    crop = np.ascontiguousarray(image[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1])
    ok, png = cv2.imencode(".png", crop)
    # Pixel i spans [i - 1/2, i + 1/2]: the crop's corner is half a pixel before its first center.
    x0, y0 = lo[0] - 0.5, lo[1] - 0.5
    w, h = crop.shape[1], crop.shape[0]
    ring = " ".join(f"{u:.3f},{v:.3f}" for u, v in rim)
    scale = 'vector-effect="non-scaling-stroke"'
    c, d, e = zoom.center_px, zoom.detected_px, zoom.exact_px
    # The centroids are ~0.1 px from the center: drawn as vectors from it, magnified ZOOM_GAIN
    # times.
    g = ZOOM_GAIN
    d_tip, e_tip = c + g * (d - c), c + g * (e - c)
    r = 0.5  # mark size, image pixels
    svg = (f'<svg viewBox="{x0} {y0} {w} {h}" xmlns="http://www.w3.org/2000/svg" '
           'data-calib="photo-zoom" '
           'style="width: 15em; max-width: 45%; flex: none; display:block; border: 1px solid #222">'
           f'<image href="{_data_uri("image/png", png.tobytes()) if ok else ""}" x="{x0}" y="{y0}" '
           f'width="{w}" height="{h}" style="image-rendering: pixelated" '
           'preserveAspectRatio="none"/>'
           f'<polygon points="{ring}" fill="none" stroke="#ffd400" stroke-width="2" {scale}/>'
           f'<path d="M{c[0]:.3f} {c[1]:.3f}L{e_tip[0]:.3f} {e_tip[1]:.3f}" stroke="{ZOOM_EXACT}" '
           f'stroke-width="2.5" {scale}/>'
           f'<circle cx="{e_tip[0]:.3f}" cy="{e_tip[1]:.3f}" r="{r:.2f}" fill="none" '
           f'stroke="{ZOOM_EXACT}" stroke-width="2.5" {scale}/>'
           f'<path d="M{c[0]:.3f} {c[1]:.3f}L{d_tip[0]:.3f} {d_tip[1]:.3f}'
           f'M{d_tip[0] - r:.3f} {d_tip[1] - r:.3f}l{2 * r} {2 * r}m0 -{2 * r}l-{2 * r} {2 * r}" '
           f'stroke="{ZOOM_DETECTED}" stroke-width="2.5" {scale}/>'
           f'<path d="M{c[0] - r:.3f} {c[1]:.3f}h{2 * r}M{c[0]:.3f} {c[1] - r:.3f}v{2 * r}" '
           f'stroke="{ZOOM_CENTER}" stroke-width="3" {scale}/></svg>')
    b, x = d - c, e - c
    text = (f'<div><b>Dot {zoom.point} up close</b> ({w} x {h} px). Its outline is the projected '
            'rim (an ellipse in perspective, bent further by any distortion); the centroid of its '
            'image is not the image of its center.'
            f'<br><span style="color:{ZOOM_CENTER}"><b>+</b> projected center</span> '
            f'({c[0]:.2f}, {c[1]:.2f}); from it, magnified × {g:g}:'
            f'<br><span style="color:{ZOOM_DETECTED}"><b>×</b> detected centroid</span> '
            f'<span class="cl-num">{b[0]:+.3f}, {b[1]:+.3f}</span> px'
            f'<br><span style="color:{ZOOM_EXACT}"><b>○</b> exact centroid</span> '
            f'<span class="cl-num">{x[0]:+.3f}, {x[1]:+.3f}</span> px (the disk integrated)'
            f'<br>detected − exact: <span class="cl-num">{np.linalg.norm(d - e):.3f}</span> px '
            '(noise, blur)</div>')
    return '<div data-calib="photo-zoom-block" style="display:flex; gap:0.8em; ' \
           f'align-items:flex-start; margin:0.4em 0">{svg}{text}</div>'


def _refusals(photo: Photo) -> str:
    lines = []
    if photo.rejected_reasons:
        lines.append(f"<b>Refused blobs:</b> {_counted(photo.rejected_reasons)}.")
    if photo.missed:
        lines.append(f"<b>Missed dots:</b> {_counted(reason for _, reason in photo.missed)}.")
    return f'<p data-calib="photo-refusals">{" ".join(lines)}</p>' if lines else ""
