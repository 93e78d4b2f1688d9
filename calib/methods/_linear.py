"""What the linear methods share: assembling the estimate from a decomposition."""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..conventions import DEFAULT_HEIGHT_PX, DEFAULT_WIDTH_PX
from ..decompose import Decomposition
from ..derivation import Estimate, Step, reprojection
from ..validate import check_in_front


def estimate_from(
    M: np.ndarray,
    dec: Decomposition,
    points_h: np.ndarray,
    pixels_px: np.ndarray,
    labels=None,
    image_size_px: tuple[int, int] = (DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX),
) -> tuple[Estimate, Step]:
    """The camera, its reprojections by M and the RMS step shared by the linear methods."""
    camera = Camera(alpha=dec.alpha, beta=dec.beta, theta=dec.theta, u0=dec.u0, v0=dec.v0,
                    R_cam_world=dec.R_cam_world, t_cam_world_mm=dec.t_cam_world_mm,
                    width_px=int(image_size_px[0]), height_px=int(image_size_px[1]))
    h = M @ points_h.T  # (3, n): long rows are several times faster than n rows of 3
    check_in_front(dec.scale * h[2], labels)
    reprojected = (h[:2] / h[2]).T
    residuals, rms = reprojection(pixels_px, reprojected)
    norms = np.sqrt(np.einsum("ij,ij->i", residuals, residuals))
    step = Step("1", "Reprojection by M and the RMS error", r"\mathrm{RMS} = \sqrt{\tfrac{1}{n}\sum_i \left\|(u_i, v_i) - \left(\tfrac{\mathbf{m}_1\cdot\mathbf{P}_i}{\mathbf{m}_3\cdot\mathbf{P}_i}, \tfrac{\mathbf{m}_2\cdot\mathbf{P}_i}{\mathbf{m}_3\cdot\mathbf{P}_i}\right)\right\|^2}",
                {"rms_px": rms, "max_residual_px": float(norms.max()), "median_residual_px": float(np.median(norms))})
    return Estimate(camera=camera, M=M, reprojected_px=reprojected, residuals_px=residuals, rms_px=rms), step
