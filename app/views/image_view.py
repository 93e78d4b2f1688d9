"""The image view: what the true camera sees, and how well the estimate reprojects it.

The lecture's Figure 1.17 (right) for any setting: observed points as circles,
the estimate's reprojections as dots, the residual vectors magnified by the
chosen gain, the RMS in the corner. Points that project outside the image are
grey crosses; the counts of those and of the points behind the camera are said
in words.

Rendering: an SVG inside ``add_html``. Measured on this 2-core machine (491
points): building the SVG string takes about 1.3 ms (one ``<path>`` per kind of
mark, formatted by a single ``%`` over all coordinates; about 42 KB), the same
figure drawn with cv2 point by point 4.2 ms plus 1.3 ms for JPEG (160 KB) or
15 ms for PNG. The SVG is also sharp at any size on a projector, and the
browser draws it. Above ``MAX_DRAWN_POINTS`` an even subset is drawn (said in
the legend); the RMS is always of all points.
"""

from __future__ import annotations

import numpy as np

from app.lab.result import LabResult
from calib.conventions import ImageAxes

from .html_view import HtmlViewHandles, build_html, show
from .style import COLORS, esc

__all__ = ["build", "update", "render_svg", "MAX_DRAWN_POINTS"]

NAME = "image"  # its key in LabResult.prerendered (app.views.pages)

# More marks than this make the page heavy (10,000 points: ~0.9 MB of SVG) without showing more.
MAX_DRAWN_POINTS = 2500
# Marker sizes in image pixels at 768 px width; scaled with the image width.
_CIRCLE_R = 5.0
_DOT_R = 1.8
# Crosses for points outside the image are drawn up to this fraction of the size beyond the border.
_OUTSIDE_MARGIN = 0.12


def build(gui) -> HtmlViewHandles:
    """Add the image view to the current container of ``gui``."""
    return build_html(gui, "image-view")


def update(handles: HtmlViewHandles, result: LabResult) -> None:
    show(handles, result.prerendered.get(NAME) or render_svg(result))  # rendered in a compute worker, or here


def _subset(n: int) -> np.ndarray:
    if n <= MAX_DRAWN_POINTS:
        return np.arange(n)
    return np.linspace(0, n - 1, MAX_DRAWN_POINTS).round().astype(int)


# Mark coordinates are written as integers in tenths of a pixel inside a scale(0.1) group:
# integer formatting is about 2.5 times faster than "%.1f", and as precise.
_TENTHS = 10


def _ints(p: np.ndarray) -> tuple:
    q = np.asarray(p, float)
    q = q[np.isfinite(q).all(axis=1)]
    return tuple(np.rint(q * _TENTHS).astype(np.int64).ravel().tolist())


def _circles(p: np.ndarray, r: float) -> str:
    if not len(p):
        return ""
    r = int(round(r * _TENTHS))
    arc = f"m-{r} 0a{r} {r} 0 1 0 {2 * r} 0a{r} {r} 0 1 0 -{2 * r} 0"
    v = _ints(p)
    return (("M%d %d" + arc) * (len(v) // 2)) % v


def _dots(p: np.ndarray) -> str:
    # A zero-length segment with round caps is a dot: one path for all of them.
    v = _ints(p)
    return ("M%d %dh0" * (len(v) // 2)) % v if v else ""


def _segments(a: np.ndarray, b: np.ndarray) -> str:
    v = _ints(np.hstack([a, b]).reshape(-1, 2))
    return ("M%d %dL%d %d" * (len(v) // 4)) % v if v else ""


def _crosses(p: np.ndarray, r: float) -> str:
    if not len(p):
        return ""
    r = int(round(r * _TENTHS))
    cross = f"m-{r} -{r}l{2 * r} {2 * r}m0 -{2 * r}l-{2 * r} {2 * r}"
    v = _ints(p)
    return (("M%d %d" + cross) * (len(v) // 2)) % v


def _marks(d: str, color: str, width: float, extra: str = "", clip: bool = False) -> str:
    """One path of marks (coordinates in tenths), its stroke ``width`` in image pixels."""
    path = (f'<path transform="scale({1 / _TENTHS:g})" d="{d}" stroke="{color}" '
            f'stroke-width="{width * _TENTHS:.1f}" fill="none" {extra}/>')
    return f'<g clip-path="url(#cl-clip)">{path}</g>' if clip else path


def render_svg(result: LabResult) -> str:
    """The image view of ``result`` as one HTML string (an SVG and a legend)."""
    W, H = result.width_px, result.height_px
    s = W / 768.0  # marker and text scale
    fs = 18.0 * s
    pad_l, pad_t, pad_r, pad_b = 44 * s, 30 * s, 16 * s, 62 * s  # the legend goes under the image
    v_up = ImageAxes(result.state.image_axes) is ImageAxes.V_UP
    observed = np.asarray(result.observed_px, float)
    idx = _subset(len(observed))
    parts = [f'<svg viewBox="{-pad_l:.1f} {-pad_t:.1f} {W + pad_l + pad_r:.1f} {H + pad_t + pad_b:.1f}" '
             'width="100%" xmlns="http://www.w3.org/2000/svg" '
             # Fit the panel's width, and half the window's height (the derivation shares the column).
             'style="display:block; max-height: calc(50vh - 96px)">',
             f'<defs><clipPath id="cl-clip"><rect x="{-W * _OUTSIDE_MARGIN:.0f}" y="{-H * _OUTSIDE_MARGIN:.0f}" '
             f'width="{W * (1 + 2 * _OUTSIDE_MARGIN):.0f}" height="{H * (1 + 2 * _OUTSIDE_MARGIN):.0f}"/></clipPath></defs>',
             f'<rect x="0" y="0" width="{W}" height="{H}" fill="#ffffff" stroke="#222" stroke-width="{1.5 * s:.2f}"/>']
    # Axes: origin top-left, u right, v down (or v up from the bottom-left: Figure 1.17's frame).
    parts.append(f'<g font-size="{fs:.1f}" fill="#222">'
                 f'<text x="0" y="{-8 * s:.1f}">0</text>'
                 f'<text x="{W}" y="{-8 * s:.1f}" text-anchor="end">u = {W}</text>'
                 f'<text x="{W / 2:.0f}" y="{-8 * s:.1f}" text-anchor="middle">u →</text>'
                 f'<text x="{-6 * s:.1f}" y="{(H if v_up else 0) + fs * 0.35:.1f}" text-anchor="end">0</text>'
                 f'<text x="{-6 * s:.1f}" y="{(0 if v_up else H) + fs * 0.35:.1f}" text-anchor="end">{H}</text>'
                 f'<text x="{-6 * s:.1f}" y="{H / 2:.0f}" text-anchor="end">v {"↑" if v_up else "↓"}</text></g>')
    obs = result.observations
    if obs is not None:
        out = obs.ideal_px[obs.outside]
        if len(out):
            parts.append(_marks(_crosses(out[_subset(len(out))], 4 * s), COLORS["outside"], 1.5 * s, clip=True))
        if result.used_index is not None and len(result.used_index) < int(obs.visible.sum()):
            unused = np.setdiff1d(np.flatnonzero(obs.visible), result.used_index)
            parts.append(_marks(_circles(obs.pixels_px[unused][_subset(len(unused))], _CIRCLE_R * s),
                                COLORS["unused"], 1.2 * s))
    gain = float(result.state.residual_gain)
    if result.reprojected_px is not None and len(idx):
        rep = result.reprojected_px[idx]
        tip = rep + gain * (observed[idx] - rep)
        parts.append(_marks(_segments(rep, tip), COLORS["residual"], 1.6 * s, 'stroke-linecap="round"', clip=True))
    outlier = np.zeros(len(observed), bool)
    if obs is not None and result.used_index is not None:
        outlier = obs.outlier[result.used_index]
    normal = idx[~outlier[idx]]
    parts.append(_marks(_circles(observed[normal], _CIRCLE_R * s), COLORS["observed"], 1.5 * s))
    if outlier.any():
        parts.append(_marks(_circles(observed[idx[outlier[idx]]], _CIRCLE_R * 1.6 * s), COLORS["outlier"], 2.5 * s))
    if result.reprojected_px is not None and len(idx):
        parts.append(_marks(_dots(result.reprojected_px[idx]), COLORS["reprojected"], 2 * _DOT_R * s,
                            'stroke-linecap="round"'))
    # The RMS in the corner, on a white plate so that it stays readable over the points.
    rms = result.rms_px
    rms_text = f"RMS {rms:.3f} px" if rms is not None else "no estimate"
    parts.append(f'<g font-size="{fs * 1.35:.1f}" font-weight="700"><rect x="{W - 250 * s:.1f}" y="{6 * s:.1f}" '
                 f'width="{244 * s:.1f}" height="{fs * 1.9:.1f}" fill="#ffffff" fill-opacity="0.85" stroke="#222" '
                 f'stroke-width="{s:.2f}"/><text x="{W - 14 * s:.1f}" y="{6 * s + fs * 1.35:.1f}" text-anchor="end" '
                 f'fill="{COLORS["reprojected"] if rms is None else "#111"}" data-calib="rms-svg">{rms_text}</text></g>')
    if result.error:
        parts.append(f'<text x="{W / 2:.0f}" y="{H / 2:.0f}" text-anchor="middle" font-size="{fs * 1.2:.1f}" '
                     f'fill="{COLORS["error"]}" font-weight="700">No estimate: see the message in the '
                     'Derivation tab</text>')
    parts.append(_legend(result, len(idx), gain, H, fs))
    parts.append("</svg>")
    value = "" if rms is None else f"{rms:.6g}"
    return (f'<div class="cl" data-calib="image-view" data-rms="{value}" data-n="{len(observed)}">'
            f'<span data-calib="rms" data-value="{value}" hidden></span>' + "".join(parts) + "</div>")


def _legend(result: LabResult, drawn: int, gain: float, H: float, fs: float) -> str:
    """Two lines of SVG text under the image: what the marks are, and the points left out."""
    n = len(result.observed_px)
    first = [(COLORS["observed"], f"○ observed ({n})"), (COLORS["reprojected"], "● reprojected"),
             (COLORS["residual"], f"— residual × {gain:g}")]
    second = [("#222", f"{result.source}, {result.state.method}")]
    obs = result.observations
    if obs is not None:
        if obs.outlier.any():
            first.append((COLORS["outlier"], f"○ outliers ({int(obs.outlier.sum())})"))
        second.append((COLORS["outside"], f"× outside the image: {int(obs.outside.sum())}"))
        second.append(("#222", f"behind the camera: {int(obs.behind.sum())}"))
    if drawn < n:
        second.append(("#222", f"(drawn: {drawn} of {n})"))

    def line(items, y):
        spans = "".join(f'<tspan fill="{c}">{esc(t)}</tspan><tspan>   </tspan>' for c, t in items)
        return f'<text x="0" y="{y:.1f}" font-size="{fs:.1f}" xml:space="preserve">{spans}</text>'

    return line(first, H + fs * 1.4) + line(second, H + fs * 2.8)
