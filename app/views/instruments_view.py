r"""Refine's instruments, under the results: the parameters' correlations and the
projection uncertainty.

Both read the covariance :math:`\Sigma` of refine's estimate
(``Estimate.covariance``, order ``Estimate.sigma_names``); nothing here solves
anything. :mod:`calib.instruments` does the mathematics:

- the correlation matrix :math:`C_{ij} = \Sigma_{ij} / (\sigma_i \sigma_j)` as a
  heat map, rows and columns labelled by the parameters' symbols
  (:func:`calib.parameters.symbol`), blue for -1, white for 0, red for +1;
- the projection-uncertainty map: for each cell of a grid over the image, the
  1-sigma semi-major axis (pixels) of where the point seen there, at the rig's
  median depth, reprojects given :math:`\Sigma`
  (:func:`calib.instruments.projection_uncertainty_map`), with its colour scale.

The map is the costly part: about 3 ms for a 24 x 18 grid on a 768 x 576
image (one batched Jacobian); it is rendered with the other views in the
compute worker (:mod:`app.views.pages`) where there is one. For a linear
method there is no covariance and the view says so in one line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.lab.result import LabResult
from calib.instruments import (correlation_matrix, image_grid, projection_uncertainty_map,
                               rig_depth_mm)
from calib.methods.refine import params_from_camera
from calib.parameters import symbol

from .html_view import HtmlViewHandles, build_html, show_or_hold
from .style import esc

__all__ = ["build", "update", "render_html", "Maps", "maps_of", "correlation_svg",
           "uncertainty_svg", "GRID_STEP_PX"]

NAME = "instruments"  # its key in LabResult.prerendered (app.views.pages)

GRID_STEP_PX = 32.0  # a cell of the uncertainty map (pixels of the image)
_CELL = 30  # heat map cell, SVG units
_MAP_WIDTH = 560  # uncertainty map drawing width, SVG units


@dataclass(frozen=True)
class Maps:
    """What the two instruments show for one result.

    Attributes
    ----------
    names : tuple of str
        The covariance's parameters (``Estimate.sigma_names``).
    correlation : (k, k) ndarray
    sigma_px : (rows, cols) ndarray
        One sigma of the reprojection per grid cell (pixels; NaN behind the camera).
    grid_px : (rows * cols, 2) ndarray
        The cells' centers (pixels, in the method's image frame).
    depth_mm : float
        The camera depth of the back-projected points (the rig's median depth).
    size_px : (int, int)
        The image's width and height.
    v_up : bool
        The method's image frame has v up (the lecture's Figure 1.17): the map is drawn flipped,
        v-down as on the screen.
    observed_px : (n, 2) ndarray
        The observed points, screen frame (v down), drawn over the map: where the rig was seen.
    """

    names: tuple[str, ...]
    correlation: np.ndarray
    sigma_px: np.ndarray
    grid_px: np.ndarray
    depth_mm: float
    size_px: tuple[int, int]
    v_up: bool = False
    observed_px: np.ndarray | None = None


def build(gui) -> HtmlViewHandles:
    return build_html(gui, "instruments", "")


def update(handles: HtmlViewHandles, result: LabResult) -> None:
    show_or_hold(handles, result, NAME, render_html)  # a draft leaves it as it
                                                      # was (the costly part)


def maps_of(result: LabResult) -> Maps | None:
    """The instruments of ``result``; None without a covariance (a linear method,
    or a failed solve)."""
    d = result.derivation
    est = None if d is None else d.estimate
    if est is None or est.covariance is None or not est.sigma_names:
        return None
    cam = est.camera
    q = len(tuple(cam.kappa))
    params = params_from_camera(cam, q)
    depth = rig_depth_mm(params, result.points_world_mm)
    grid, shape = image_grid(cam.width_px, cam.height_px, GRID_STEP_PX)
    sigma = projection_uncertainty_map(params, est.covariance, q, depth, grid,
                                       names=est.sigma_names)
    return Maps(tuple(est.sigma_names), correlation_matrix(est.covariance), sigma.reshape(shape),
                grid, depth, (int(cam.width_px), int(cam.height_px)),
                result.state.image_axes == "v-up", np.asarray(result.observed_px, dtype=float))


def render_html(result: LabResult) -> str:
    maps = maps_of(result)
    if maps is None:
        return ('<div class="cl" data-calib="instruments" '
                'data-available="false"><p class="cl-note">'
                "Correlations and the projection-uncertainty map need a covariance: choose the "
                "method <b>refine</b>.</p></div>")
    return (f'<div class="cl" data-calib="instruments" data-available="true">'
            f"<h3>Parameter correlations (refine's covariance)</h3>{correlation_svg(maps)}"
            f"<h3>Projection uncertainty over the image</h3>{uncertainty_svg(maps)}</div>")


# ---- colours ------------------------------------------------------------------------------------

_HEX = tuple(f"{i:02x}" for i in range(256))

_RED, _BLUE = np.array((178, 24, 43), float), np.array((33, 102, 172), float)


def _diverging(c) -> list[str]:
    """Colours of the correlations ``c``: -1 blue, 0 white, +1 red (clipped); grey for
    NaN (no variance)."""
    c = np.atleast_1d(np.asarray(c, dtype=float))
    a = np.clip(np.nan_to_num(c), -1.0, 1.0)[:, None]
    end = np.where(a > 0, _RED, _BLUE)
    rgb = np.round(255.0 + (end - 255.0) * np.abs(a)).astype(int).tolist()
    return ["#cccccc" if not math.isfinite(v) else f"#{_HEX[r]}{_HEX[g]}{_HEX[b]}"
            for v, (r, g, b) in zip(c.tolist(), rgb)]


# A perceptually ordered sequential scale (viridis at five stops), interpolated.
_VIRIDIS = np.array(((68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)),
                    float)


def _sequential(t) -> list[str]:
    """Colours of the values ``t`` in [0, 1] (clipped), as ``#rrggbb``; grey for NaN.

    One array operation for the whole map (432 cells), not a call per cell.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    x = np.clip(np.nan_to_num(t, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0) * (len(_VIRIDIS) - 1)
    i = np.minimum(x.astype(int), len(_VIRIDIS) - 2)
    f = (x - i)[:, None]
    rgb = np.round(_VIRIDIS[i] + f * (_VIRIDIS[i + 1] - _VIRIDIS[i])).astype(int).tolist()
    return ["#cccccc" if not math.isfinite(v) else f"#{_HEX[r]}{_HEX[g]}{_HEX[b]}"
            for v, (r, g, b) in zip(t.tolist(), rgb)]


def _short(name: str) -> str:
    """A parameter's symbol without its unit (the matrix is dimensionless)."""
    return symbol(name).split(" (")[0]


# ---- the two drawings ---------------------------------------------------------------------------

def correlation_svg(maps: Maps) -> str:
    """The correlation matrix, one coloured cell per pair with its value, and the colour key."""
    k = len(maps.names)
    pad, n = 44, k * _CELL
    cells = []
    corr = maps.correlation.tolist()
    fills = _diverging(maps.correlation.ravel())
    for i in range(k):
        for j in range(k):
            c = corr[i][j]
            x, y = pad + j * _CELL, pad + i * _CELL
            ink = "#ffffff" if math.isfinite(c) and abs(c) > 0.6 else "#111111"
            text = ("" if not math.isfinite(c)
                    else f"{c:+.1f}".replace("+0.0", "0").replace("-0.0", "0"))
            cells.append(f'<rect x="{x}" y="{y}" width="{_CELL}" height="{_CELL}" '
                         f'fill="{fills[i * k + j]}" '
                         f'data-i="{i}" data-j="{j}" data-value="{c:.6g}"/>'
                         f'<text x="{x + _CELL / 2}" y="{y + _CELL / 2 + 4}" font-size="10" '
                         f'text-anchor="middle" fill="{ink}">{text}</text>')
    labels = []
    for i, name in enumerate(maps.names):
        s = esc(_short(name))
        labels.append(f'<text x="{pad - 5}" y="{pad + i * _CELL + _CELL / 2 + 5}" font-size="14" '
                      f'text-anchor="end">{s}</text>'
                      f'<text x="{pad + i * _CELL + _CELL / 2}" y="{pad - 8}" font-size="14" '
                      f'text-anchor="middle">{s}</text>')
    key_x = pad + n + 16
    levels = np.linspace(-1, 1, 21)
    stops = "".join(f'<rect x="{key_x}" y="{pad + n * (1 - (v + 1) / 2) - n / 20:.1f}" width="16" '
                    f'height="{n / 20 + 0.5:.1f}" fill="{fill}"/>'
                    for v, fill in zip(levels, _diverging(levels)))
    ticks = "".join(f'<text x="{key_x + 20}" '
                    f'y="{pad + n * (1 - (v + 1) / 2) + 4:.1f}" font-size="12">'
                    f'{v:+g}</text>'.replace("+0<", "0<") for v in (-1, -0.5, 0, 0.5, 1))
    width, height = key_x + 56, pad + n + 8
    return (f'<svg data-calib="correlation-map" data-n="{k}" viewBox="0 0 {width} {height}" '
            f'style="width:100%;max-width:{width * 1.3:.0f}px" role="img" '
            'aria-label="correlation matrix of the parameters">'
            f'{"".join(cells)}{"".join(labels)}{stops}{ticks}</svg>')


def uncertainty_svg(maps: Maps) -> str:
    """The image as a grid of cells coloured by one sigma (pixels), with the scale and its range."""
    rows, cols = maps.sigma_px.shape
    w_px, h_px = maps.size_px
    scale = _MAP_WIDTH / w_px
    finite = maps.sigma_px[np.isfinite(maps.sigma_px)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    span = hi - lo if hi > lo else 1.0
    step = GRID_STEP_PX * scale
    sigma = maps.sigma_px.ravel()  # row by row, as the grid
    u, v = maps.grid_px[:, 0], maps.grid_px[:, 1]
    x = (u - GRID_STEP_PX / 2) * scale
    y = ((h_px - v if maps.v_up else v) - GRID_STEP_PX / 2) * scale
    side = f"{step + 0.6:.1f}"
    cells = [f'<rect x="{xi:.1f}" y="{yi:.1f}" width="{side}" height="{side}" fill="{fill}" '
             f'data-u="{ui:g}" data-v="{vi:g}" data-value="{si:.6g}"/>'
             for xi, yi, fill, ui, vi, si in zip(x.tolist(), y.tolist(),
                                                 _sequential((sigma - lo) / span),
                                                 u.tolist(), v.tolist(), sigma.tolist())]
    h = h_px * scale
    # The observed points as one path of round dots (zero-length segments): a few bytes each.
    dots = "" if maps.observed_px is None else "".join(f"M{u * scale:.1f} {v * scale:.1f}h0"
                                                        for u, v in maps.observed_px.tolist())
    seen = (f'<path d="{dots}" stroke="#ffffff" stroke-opacity="0.6" stroke-width="2.2" '
            'stroke-linecap="round" data-calib="uncertainty-points"/>')
    bar_y = h + 14
    bar = "".join(f'<rect x="{i * _MAP_WIDTH / 40:.1f}" y="{bar_y}" '
                  f'width="{_MAP_WIDTH / 40 + 0.5:.1f}" height="14" fill="{fill}"/>'
                  for i, fill in enumerate(_sequential(np.arange(40) / 39)))
    labels = (f'<text x="0" y="{bar_y + 30}" font-size="13">{lo:.3g} px</text>'
              f'<text x="{_MAP_WIDTH}" y="{bar_y + 30}" font-size="13" '
              f'text-anchor="end">{hi:.3g} px</text>'
              f'<text x="{_MAP_WIDTH / 2}" y="{bar_y + 48}" font-size="13" text-anchor="middle">'
              "one sigma of the reprojection (semi-major axis), points at depth "
              f"{maps.depth_mm:.0f} mm</text>")
    frame = f'<rect x="0" y="0" width="{_MAP_WIDTH}" height="{h:.1f}" fill="none" stroke="#333"/>'
    return (f'<svg data-calib="uncertainty-map" data-min="{lo:.6g}" data-max="{hi:.6g}" '
            f'data-rows="{rows}" data-cols="{cols}" '
            f'viewBox="-2 -2 {_MAP_WIDTH + 4} {bar_y + 56:.1f}" style="width:100%;max-width:'
            f'{_MAP_WIDTH * 1.3:.0f}px" role="img" '
            'aria-label="projection uncertainty over the image">'
            f'<g shape-rendering="crispEdges">{"".join(cells)}</g>{seen}{frame}{bar}{labels}</svg>'
            '<p class="cl-note">Each cell: how far (pixels, one sigma) the point seen '
            'there at the rig\'s depth '
            "may reproject given the covariance; the white dots are the observed points: small "
            "where the rig was seen, growing away from it.</p>")
