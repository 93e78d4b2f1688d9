"""A derivation as readable text: the steps, then the estimate."""

from __future__ import annotations

import numpy as np

from calib.derivation import Derivation


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.10g}"
    if isinstance(value, np.ndarray) or isinstance(value, list):
        arr = np.asarray(value)
        if arr.dtype.kind in "fiu":
            text = np.array2string(arr, precision=6, suppress_small=False, max_line_width=110, threshold=60)
            return text if arr.ndim < 2 else "\n      " + text.replace("\n", "\n      ")
    return str(value)


def format_report(derivation: Derivation, source: str = "", image_axes: str = "v-down") -> str:
    est = derivation.estimate
    cam = est.camera
    lines = [f"Calib Lab: method {derivation.method!r} on {source or 'input'} "
             f"({len(est.residuals_px)} points, image axes {image_axes})", ""]
    for i, step in enumerate(derivation.steps, start=1):
        eq = f"eq. ({step.eq})" if step.eq else "check"
        lines.append(f"[{i}] {eq}: {step.title}")
        for name, value in step.values.items():
            lines.append(f"    {name} = {_fmt(value)}")
        if step.note:
            lines.append(f"    note: {step.note}")
    lines += ["", "Estimate",
              f"  alpha = {cam.alpha:.4f} px   beta = {cam.beta:.4f} px   theta = {cam.theta_deg:.4f} deg",
              f"  u0 = {cam.u0:.4f} px   v0 = {cam.v0:.4f} px",
              "  K =\n    " + np.array2string(cam.K, precision=4, suppress_small=True).replace("\n", "\n    "),
              "  R =\n    " + np.array2string(cam.R_cam_world, precision=6, suppress_small=True).replace("\n", "\n    "),
              "  t = " + np.array2string(cam.t_cam_world_mm, precision=4) + " mm"]
    if cam.kappa:
        lines.append("  kappa = " + ", ".join(f"{k:.6g}" for k in cam.kappa))
    if est.sigma:
        lines.append("  sigma: " + ", ".join(f"{k} {v:.3g}" for k, v in est.sigma.items()))
    lines.append(f"  RMS reprojection error = {est.rms_px:.4f} px")
    for w in derivation.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines)
