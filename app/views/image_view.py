"""The image view: what the true camera sees, and how well the estimate reprojects it.

The lecture's Figure 1.17 (right) for any setting: observed points as circles,
the estimate's reprojections as dots, the residual vectors magnified by an
automatic gain (the median residual drawn about 25 px long whatever the noise;
the lab's residual control multiplies it, its default being x 1; the gain is
written in the legend), the RMS in the corner. Points that project outside the image are
grey crosses; the counts of those and of the points behind the camera are said
in words. The points that pull the fit most (the largest leave-one-out
influence, ``LabResult.diagnosis``) are ringed. A failed method draws no
estimate and no words over the dots: the status says what failed.

Rendering: an SVG inside ``add_html``. Measured on this 2-core machine (491
points): building the SVG string takes about 1.3 ms (one ``<path>`` per kind of
mark, formatted by a single ``%`` over all coordinates; about 42 KB), the same
figure drawn with cv2 point by point 4.2 ms plus 1.3 ms for JPEG (160 KB) or
15 ms for PNG. The SVG is also sharp at any size on a projector, and the
browser draws it. The words (axes, RMS, legend) are HTML around the SVG, so
that the page's CSS sizes them in screen pixels whatever the panel's width
(presentation mode makes them larger), and the legend wraps in a narrow panel.
Above ``MAX_DRAWN_POINTS`` an even subset is drawn (said in
the legend); the RMS is always of all points.
"""

from __future__ import annotations

import numpy as np

from app.lab.moments import ROUNDING_RMS_PX
from app.lab.result import LabResult
from app.lab.state import LabState
from calib.conventions import ImageAxes

from .html_view import HtmlViewHandles, build_html, show
from .style import COLORS, esc

__all__ = ["build", "update", "render_svg", "residual_gain", "typical_residual_px",
           "pulling_points", "MAX_DRAWN_POINTS", "AUTO_TARGET_PX", "MAX_GAIN", "RINGED_POINTS"]

NAME = "image"  # its key in LabResult.prerendered (app.views.pages)

# More marks than this make the page heavy (10,000 points: ~0.9 MB of SVG) without showing more.
MAX_DRAWN_POINTS = 2500
# The observed circles' radius in image pixels at 768 px width (scaled with the image width); the
# dots' and lines' widths are the page's CSS, in screen pixels.
_CIRCLE_R = 5.5
# A mark's kind -> its colour in COLORS (the others are named alike).
_MARK_COLOR = {"dot": "reprojected"}
# The rings around the points that pull the fit most: how many, and their radius in observed
# circles.
RINGED_POINTS = 3
_RING_SCALE = 3.0
# A pull under this (px, RMS over the rig) moves nothing a student could see: such points are not
# ringed (at noise 0 every influence is round-off).
_MIN_PULL_PX = 0.01
# The margin around the image, a fraction of its size: crosses for points just outside show there.
_PAD = 0.05
# The automatic gain draws the median residual this long, in image pixels at 768 px width (about as
# many screen pixels in the lab's left column); never more than MAX_GAIN.
AUTO_TARGET_PX = 25.0
MAX_GAIN = 1000.0
# The residual control's default is "x 1" of the automatic gain.
_DEFAULT_GAIN = float(LabState.__dataclass_fields__["residual_gain"].default)


def build(gui) -> HtmlViewHandles:
    """Add the image view to the current container of ``gui``."""
    return build_html(gui, "image-view")


def update(handles: HtmlViewHandles, result: LabResult) -> None:
    # rendered in a compute worker, or here
    show(handles, result.prerendered.get(NAME) or render_svg(result))


def _subset(n: int) -> np.ndarray:
    if n <= MAX_DRAWN_POINTS:
        return np.arange(n)
    return np.linspace(0, n - 1, MAX_DRAWN_POINTS).round().astype(int)


# Mark coordinates are written as integers in tenths of a pixel inside a scale(0.1) group:
# integer formatting is about 2.5 times faster than "%.1f", and as precise.
_TENTHS = 10


def _ints(p: np.ndarray) -> tuple:
    q = np.rint(np.asarray(p, float) * _TENTHS)
    # rare: the row filter (a reduction over an axis) only then, 15 us a call
    if not np.isfinite(q).all():
        q = q[np.isfinite(q).all(axis=1)]
    return tuple(q.astype(np.int64).ravel().tolist())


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


def _marks(d: str, kind: str, extra: str = "", clip: bool = False) -> str:
    """One path of marks (coordinates in tenths of an image pixel) of ``kind``.

    Stroke widths come from the page's CSS (``.cl-m-<kind>``, in
    :mod:`app.views.style`) in screen pixels (``vector-effect:
    non-scaling-stroke``), so that presentation mode only swaps the CSS; the
    colour is also an attribute, for the SVG seen without the page.
    """
    color = COLORS[_MARK_COLOR.get(kind, kind)]
    path = (f'<path class="cl-m cl-m-{kind}" transform="scale({1 / _TENTHS:g})" d="{d}" '
            f'stroke="{color}" '
            f'fill="none" {extra}/>')
    return f'<g clip-path="url(#cl-clip)">{path}</g>' if clip else path


def typical_residual_px(result: LabResult) -> float:
    """The median residual length ``median_i |x_i - x^_i|`` in pixels (0 for none).

    The median, not the RMS: one outlier must not shrink every other vector.
    It is the method's own (``median_residual_px`` of its reprojection step,
    :func:`calib.derivation.residual_summary`), not computed a second time.
    """
    if result.derivation is None or result.reprojected_px is None:
        return 0.0
    value = float(result.derivation.value("median_residual_px"))
    return value if np.isfinite(value) else 0.0


def residual_gain(typical_px: float, multiplier: float = 1.0) -> float:
    """The drawn magnification: the typical residual drawn ``AUTO_TARGET_PX`` long, times
    ``multiplier``.

    ``gain = multiplier * AUTO_TARGET_PX / typical``, rounded to two significant
    digits (a number a student can read), and at most ``MAX_GAIN``: residuals at
    rounding level (noise 0, an exact model) stay invisible instead of being
    blown up into scribbles of round-off.
    """
    if not np.isfinite(typical_px) or typical_px <= 0:
        return float(MAX_GAIN)
    g = min(AUTO_TARGET_PX / typical_px, MAX_GAIN) * float(multiplier)
    return float(f"{g:.2g}")


def gain_multiplier(state) -> float:
    """The lab's residual control read as a multiplier of the automatic gain (its default value =
    x 1)."""
    return float(state.residual_gain) / _DEFAULT_GAIN


def _image_frame(W: int, H: int, v_up: bool) -> str:
    """Axis labels around the image box, as HTML placed in % of the box (the page's CSS sets their
    size)."""
    def lab(text: str, x: float, y: float, cls: str) -> str:
        return f'<span class="cl-ax {cls}" style="left:{x:.2f}%;top:{y:.2f}%">{esc(text)}</span>'

    # the image's corners in % of the box
    px, py = 100 * _PAD / (1 + 2 * _PAD), 100 * _PAD / (1 + 2 * _PAD)
    return (lab("0", px, 0, "cl-ax-top") + lab("u →", 50, 0, "cl-ax-top cl-ax-mid")
            + lab(f"u = {W}", 100 - px, 0, "cl-ax-top cl-ax-end")
            + lab("0", 0, 100 - py if v_up else py, "cl-ax-left")
            + lab("v ↑" if v_up else "v ↓", 0, 50, "cl-ax-left")
            + lab(str(H), 0, py if v_up else 100 - py, "cl-ax-left"))


def render_svg(result: LabResult) -> str:
    """The image view of ``result`` as one HTML string: the marks as an SVG, the words as HTML
    around it."""
    W, H = result.width_px, result.height_px
    s = W / 768.0  # marker scale (image pixels)
    mx, my = _PAD * W, _PAD * H
    v_up = ImageAxes(result.state.image_axes) is ImageAxes.V_UP
    observed = np.asarray(result.observed_px, float)
    idx = _subset(len(observed))
    parts = [f'<svg viewBox="{-mx:.1f} {-my:.1f} {W + 2 * mx:.1f} {H + 2 * my:.1f}" '
             'xmlns="http://www.w3.org/2000/svg" preserveAspectRatio="none">',
             f'<defs><clipPath id="cl-clip"><rect x="{-mx:.0f}" y="{-my:.0f}" '
             f'width="{W + 2 * mx:.0f}" '
             f'height="{H + 2 * my:.0f}"/></clipPath></defs>',
             f'<rect class="cl-m-frame" x="0" y="0" width="{W}" height="{H}" fill="#ffffff" '
             'stroke="#222"/>']
    obs = result.observations
    if obs is not None:
        out = obs.ideal_px[obs.outside]
        if len(out):
            parts.append(_marks(_crosses(out[_subset(len(out))], 4 * s), "outside", clip=True))
        if result.used_index is not None and len(result.used_index) < int(obs.visible.sum()):
            unused = np.setdiff1d(np.flatnonzero(obs.visible), result.used_index)
            parts.append(_marks(_circles(obs.pixels_px[unused][_subset(len(unused))],
                                         _CIRCLE_R * s), "unused"))
    rep_all = result.reprojected_px
    gain = (float(result.state.residual_gain) if result.state.residual_scale == "fixed"
            else residual_gain(typical_residual_px(result) / s, gain_multiplier(result.state)))
    if rep_all is not None and len(idx):
        rep = rep_all[idx]
        tip = rep + gain * (observed[idx] - rep)
        parts.append(_marks(_segments(rep, tip), "residual", clip=True))
    outlier = np.zeros(len(observed), bool)
    if obs is not None and result.used_index is not None:
        outlier = obs.outlier[result.used_index]
    normal = idx[~outlier[idx]]
    parts.append(_marks(_circles(observed[normal], _CIRCLE_R * s), "observed"))
    if outlier.any():
        parts.append(_marks(_circles(observed[idx[outlier[idx]]], _CIRCLE_R * 1.6 * s), "outlier"))
    if rep_all is not None and len(idx):
        parts.append(_marks(_dots(rep_all[idx]), "dot"))
    pulling = pulling_points(result)
    if len(pulling):
        parts.append(_marks(_circles(observed[pulling], _CIRCLE_R * _RING_SCALE * s), "influence",
                            extra=f'data-points="{" ".join(map(str, pulling.tolist()))}"'))
    parts.append("</svg>")
    rms = result.rms_px
    # The RMS in the corner on a white plate; a failure draws nothing there (the status says it).
    plate = ("" if rms is None
             else f'<div class="cl-rms" data-calib="rms-svg">{esc(f"RMS {rms:.3f} px")}</div>')
    aspect = f"{(W + 2 * mx) / (H + 2 * my):.4f}"
    box = (f'<div class="cl-imgframe"><div class="cl-imgbox" style="--cl-aspect:{aspect}">'
           + "".join(parts)
           + _image_frame(W, H, v_up) + plate + "</div></div>")
    value = "" if rms is None else f"{rms:.6g}"
    return (f'<div class="cl cl-imageview" data-calib="image-view" data-rms="{value}" '
            f'data-n="{len(observed)}" '
            f'data-gain="{gain:g}">'
            f'<span data-calib="rms" data-value="{value}" hidden></span>' + box
            + _legend(result, len(idx), gain, len(pulling)) + "</div>")


def pulling_points(result: LabResult) -> np.ndarray:
    """Indices (into the points given to the method) of the ``RINGED_POINTS`` that pull the fit
    most.

    Read from ``result.diagnosis`` (largest leave-one-out influence first);
    a point whose pull is under ``_MIN_PULL_PX`` is not named.
    """
    if result.diagnosis is None or result.reprojected_px is None:
        return np.zeros(0, int)
    _, by_influence = result.diagnosis
    return np.array([p.index for p in by_influence[:RINGED_POINTS] if p.shift_px >= _MIN_PULL_PX],
                    int)


def _legend(result: LabResult, drawn: int, gain: float, ringed: int = 0) -> str:
    """What the marks are, and the points left out: HTML under the image, wrapping at a narrow
    panel."""
    n = len(result.observed_px)
    auto = ("auto" if gain_multiplier(result.state) == 1.0
            else f"auto × {gain_multiplier(result.state):g}")
    if result.state.residual_scale == "fixed":
        auto = "fixed"
    items = [("observed", f"○ observed ({n})")]
    if result.reprojected_px is not None:  # no estimate: no dots, no residuals
        items += [("reprojected", "● reprojected"),
                  ("residual", f"— residuals × {gain:g} ({auto})")]
    obs = result.observations
    if obs is not None and obs.outlier.any():
        items.append(("outlier", f"○ outliers ({int(obs.outlier.sum())})"))
    if ringed:
        items.append(("influence", f"◯ pulls the fit most ({ringed})"))
    elif result.draft and result.rms_px is not None and result.rms_px > ROUNDING_RMS_PX:
        # A draft has no diagnosis: the entry waits for the rest in the same room, so the legend
        # (and the panel's scrollbar at 1280 x 720) does not change height when a drag starts and
        # ends. At round-off no point pulls the fit visibly: no rings at rest either, so no entry
        # waits.
        items.append(("influence", "◯ pulls the fit most (…)"))
    second = [("text", f"{result.source}, {result.state.method}")]
    if obs is not None:  # said only when there are any
        if obs.outside.any():
            second.append(("outside", f"× outside the image: {int(obs.outside.sum())}"))
        if obs.behind.any():
            second.append(("text", f"behind the camera: {int(obs.behind.sum())}"))
    if drawn < n:
        second.append(("text", f"(drawn: {drawn} of {n})"))

    def line(entries, cls):
        return (f'<div class="cl-legend {cls}">'
                + "".join(f'<span style="color:{COLORS[k]}"{_gain_attr(k)}>{esc(t)}</span>'
                          for k, t in entries)
                + "</div>")

    return line(items, "cl-legend-marks") + line(second, "cl-legend-counts")


def _gain_attr(kind: str) -> str:
    return ' data-calib="residual-gain"' if kind == "residual" else ""
