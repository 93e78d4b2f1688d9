"""The Results tab's way to OpenCV: the estimate as a download, and OpenCV's own
calibration beside it.

Two buttons under the results table:

- **Download for OpenCV (.yml)**: the current estimate in OpenCV's FileStorage
  layout (:func:`calib.opencv.to_opencv`, :func:`calib.opencv.write_opencv`).
  The lecture's distortion (lambda of the *observed* point, eq. 17-18) is the
  inverse of OpenCV's (a polynomial in the *ideal* radius): the file carries
  k1, k2, k3 fitted to the lab's model over the whole image, and the panel says
  them and the largest pixel mismatch. Refused in one line for a failed method
  or a mirrored camera (det R < 0), which no rotation vector describes.
- **Compare with OpenCV**: ``cv2.calibrateCamera`` on the lab's points, seeded
  with the homogeneous method's linear K (OpenCV refuses a non-planar rig
  without an initial K), beside the lab's estimate: K, distortion and RMS.

The buttons' callbacks only submit a job to the lab's session
(:class:`app.browser_lab.BrowserLab`); the work is :func:`export` and
:func:`compare`, pure functions of a :class:`LabResult`.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from app.lab.result import LabResult
from calib.conventions import pixels_in_axes
from calib.decompose import MIRRORED_PAIRING
from calib.errors import CalibError
from calib.methods import solve
from calib.decompose import mirrored_pairing
from calib.opencv import OpenCVCalibration, calibrate_opencv, to_opencv, write_opencv

from .html_view import HtmlViewHandles, build_html, show as show_html
from .style import esc

__all__ = ["OpenCVPanelHandles", "build", "update", "export", "compare", "show", "show_error",
           "DOWNLOAD_LABEL", "COMPARE_LABEL"]

DOWNLOAD_LABEL = "Download for OpenCV (.yml)"
COMPARE_LABEL = "Compare with OpenCV"
# The method whose K seeds OpenCV, as `calib-lab solve --compare opencv` does.
_SEED_METHOD = "homogeneous"
# OpenCV's radial terms: k1, k2 and k3 (k3 is the fifth distortion coefficient).
_K_INDEX = (0, 1, 4)
_NO_ESTIMATE = "No estimate for OpenCV: the method failed (the status says why)."


@dataclass
class OpenCVPanelHandles:
    download: object  # viser GuiButtonHandle
    compare: object
    view: HtmlViewHandles
    shown_for: object = None  # the LabState the panel's words were made for


def build(gui, *, on_download: Callable[[], None],
          on_compare: Callable[[], None]) -> OpenCVPanelHandles:
    """The two buttons and the panel they write to, in the current container of ``gui``."""
    download = gui.add_button(DOWNLOAD_LABEL, icon="download",
                              hint="The current estimate in OpenCV's FileStorage layout (YAML)")
    download.on_click(lambda _: on_download())
    cmp = gui.add_button(COMPARE_LABEL, icon="git-compare",
                         hint="OpenCV's calibrateCamera on the same points, "
                              "seeded with the linear K")
    cmp.on_click(lambda _: on_compare())
    return OpenCVPanelHandles(download, cmp, build_html(gui, "opencv", placeholder=""))


def show(h: OpenCVPanelHandles, content: str, result: LabResult | None) -> None:
    """Show ``content``, made from ``result``: it stays until the setting changes."""
    show_html(h.view, content)
    h.shown_for = None if result is None else result.state


def show_error(h: OpenCVPanelHandles, message: str, result: LabResult | None) -> None:
    show(h, f'<div class="cl" data-calib="opencv"><p class="cl-error" data-calib="opencv-error">'
            f"{esc(message)}</p></div>", result)


def update(h: OpenCVPanelHandles, result: LabResult) -> None:
    """A new setting makes the panel's words stale: they go (the buttons make them again)."""
    if h.shown_for is not None and result.state != h.shown_for:
        show_html(h.view, "")
        h.shown_for = None


def _estimate(result: LabResult | None):
    """The estimate OpenCV can take; refused for a failed method and for a mirrored pairing.

    A linear method forces det R = +1 on a mirrored pairing (and warns): its
    camera is then not K (R | t) of the data, so M itself is asked
    (:func:`calib.decompose.mirrored_pairing`), not R.
    """
    if result is None or result.derivation is None:
        raise CalibError(_NO_ESTIMATE)
    est = result.derivation.estimate
    if mirrored_pairing(est.M, result.points_world_mm) or np.linalg.det(est.camera.R_cam_world) < 0:
        raise CalibError(f"Nothing for OpenCV, which needs a rotation: {MIRRORED_PAIRING}.")
    return est


def _k_text(cal: OpenCVCalibration) -> str:
    return ", ".join(f"k{j} = {cal.distortion_coefficients[i]:.6g}"
                     for j, i in enumerate(_K_INDEX, start=1))


def export(result: LabResult | None) -> tuple[str, bytes, str]:
    """The estimate as an OpenCV ``.yml``: (file name, its bytes, what the panel says).

    Raises
    ------
    CalibError
        No estimate (the method failed), or one OpenCV cannot take: a
        mirrored pairing, or (:func:`calib.opencv.to_opencv`) an off-center
        distortion center.
    """
    est = _estimate(result)
    cal = to_opencv(est.camera, est.rms_px)
    name = f"calib-lab-{result.derivation.method}.yml"
    with tempfile.TemporaryDirectory(prefix="calib-lab-") as tmp:  # cv2.FileStorage writes
                                                                   # files only
        path = Path(tmp) / name
        write_opencv(path, cal)
        content = path.read_bytes()
    words = ('<div class="cl" data-calib="opencv" data-kind="export" '
             f'data-mismatch="{cal.mismatch_px:.6g}">'
             f"<p>Sent <b>{esc(name)}</b> (camera_matrix, distortion_coefficients, rvec, tvec, "
             "image size, rms).</p>"
             f'<p data-calib="opencv-k">OpenCV distortion {esc(_k_text(cal))} (p1 = p2 = 0), '
             "fitted to the lecture's λ over the whole image.</p>"
             '<p>Largest mismatch against the lecture\'s model over the image: '
             f'<b>{cal.mismatch_px:.3g} px</b>.</p>'
             "</div>")
    return name, content, words


def _opencv_run(result: LabResult, terms: int) -> tuple[float, np.ndarray, np.ndarray]:
    """calibrateCamera on the lab's points (in the method's image axes), seeded with
    the homogeneous K."""
    size = (result.width_px, result.height_px)
    X = result.points_world_mm
    uv = pixels_in_axes(result.observed_px, result.height_px, result.state.image_axes)
    K0 = solve(_SEED_METHOD, X, uv, image_size_px=size).estimate.camera.K
    rms, K, dist, _, _ = calibrate_opencv(X, uv, K0, size, terms)
    return rms, K, dist


def compare(result: LabResult | None) -> str:
    """The lab's estimate beside OpenCV's calibrateCamera on the same points, as the panel's HTML.

    The lab's k1..k3 are its kappa converted to OpenCV's model
    (:func:`calib.opencv.to_opencv`); where no conversion exists (an
    off-center distortion center) its kappa are said instead.

    Raises
    ------
    CalibError
        No estimate, a mirrored pairing, or OpenCV failing.
    """
    est = _estimate(result)
    camera = est.camera
    try:
        mine: OpenCVCalibration | None = to_opencv(camera, est.rms_px)
        why = ""
    except CalibError as exc:  # an off-center distortion center: no k of OpenCV's for it
        mine, why = None, str(exc)
    terms = min(len(camera.kappa), len(_K_INDEX))
    rms, K, dist = _opencv_run(result, terms)
    # (name, Calib Lab's, OpenCV's, format): K to the slide's four decimals, k to six digits.
    rows = [(f"{name} = K{i + 1}{j + 1}", camera.K[i, j], K[i, j], ".4f")
            for name, i, j in (("fx", 0, 0), ("fy", 1, 1), ("cx", 0, 2), ("cy", 1, 2),
                               ("skew", 0, 1))]
    rows += [(f"k{j}", None if mine is None else mine.distortion_coefficients[i], dist[i], ".6g")
             for j, i in enumerate(_K_INDEX, start=1)]
    rows.append(("RMS (px)", est.rms_px, rms, ".6f"))

    def cell(x, spec: str) -> str:
        return "–" if x is None else format(float(x), spec)

    body = "".join(f'<tr data-row="{esc(name)}"><td>{esc(name)}</td>'
                   f'<td data-kind="lab">{cell(a, spec)}</td>'
                   f'<td data-kind="opencv">{cell(b, spec)}</td></tr>' for name, a, b, spec in rows)
    kappa = ", ".join(f"{k:.6g}" for k in camera.kappa)
    if mine is None:
        lab_k = f"the lab's κ = {kappa or 'none'}; no OpenCV k for it: {why}"
    else:  # the mismatch includes the skew's share: OpenCV's projection has no skew
        lab_k = (f"the lab's κ = {kappa} as OpenCV's polynomial" if kappa
                 else "the lab's model has no distortion")
        lab_k += (f"; OpenCV's projection of the lab's camera is off by up to "
                  f"{mine.mismatch_px:.3g} px over the image")
    free = f"k1..k{terms} free" if terms else "no distortion terms (k1..k3 held at 0)"
    return (f'<div class="cl" data-calib="opencv" data-kind="compare" data-rms-opencv="{rms:.10g}">'
            f"<h4>Beside OpenCV calibrateCamera</h4>"
            f'<table class="cl-results" style="white-space:nowrap"><tr><th></th>'
            f"<th>Calib Lab ({esc(result.derivation.method)})</th><th>OpenCV</th></tr>"
            f"{body}</table>"
            f'<p class="cl-note">The same {len(result.points_world_mm)} points, OpenCV seeded '
            f"with the {_SEED_METHOD} method's K; {free}, tangential terms and skew held at 0. "
            f"Calib Lab's k1..k3: {esc(lab_k)}."
            "</p></div>")
