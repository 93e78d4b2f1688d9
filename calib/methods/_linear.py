"""What the linear methods share: assembling the estimate from a decomposition."""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..conventions import DEFAULT_HEIGHT_PX, DEFAULT_WIDTH_PX
from ..decompose import Decomposition
from ..derivation import Estimate, Sheet, Step, residual_summary
from ..sheets.homogeneous import SHEET as HOMOGENEOUS
from ..validate import check_in_front


def estimate_from(
    M: np.ndarray,
    dec: Decomposition,
    points_h: np.ndarray,
    pixels_px: np.ndarray,
    labels=None,
    image_size_px: tuple[int, int] = (DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX),
    *,
    sheet: Sheet = HOMOGENEOUS,
) -> tuple[Estimate, Step]:
    """The camera, its reprojections by M, and the method's ``"rms"`` step from ``sheet``.

    Fails (:func:`calib.validate.check_in_front`) when some points lie behind
    the recovered camera.
    """
    camera = Camera(
        alpha=dec.alpha,
        beta=dec.beta,
        theta=dec.theta,
        u0=dec.u0,
        v0=dec.v0,
        R_cam_world=dec.R_cam_world,
        t_cam_world_mm=dec.t_cam_world_mm,
        width_px=int(image_size_px[0]),
        height_px=int(image_size_px[1]),
    )
    h = M @ points_h.T  # (3, n): rows m1 . P_i, m2 . P_i, m3 . P_i
    check_in_front(dec.scale * h[2], labels)
    reprojected = (h[:2] / h[2]).T
    residuals = np.asarray(pixels_px, float) - reprojected
    summary = residual_summary(residuals)
    estimate = Estimate(
        camera=camera,
        M=M,
        reprojected_px=reprojected,
        residuals_px=residuals,
        rms_px=summary["rms_px"],
    )
    return estimate, sheet.step("rms", summary)
