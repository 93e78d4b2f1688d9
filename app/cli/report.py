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
            text = np.array2string(arr, precision=6, suppress_small=False, max_line_width=110,
                                   threshold=60)
            return text if arr.ndim < 2 else "\n      " + text.replace("\n", "\n      ")
    return str(value)


def format_steps(steps) -> list[str]:
    """Each step: its number, equation, title, values and note, a line each."""
    lines = []
    for i, step in enumerate(steps, start=1):
        eq = f"eq. ({step.eq})" if step.eq else "check"
        lines.append(f"[{i}] {eq}: {step.title}")
        for name, value in step.values.items():
            lines.append(f"    {name} = {_fmt(value)}")
        if step.note:
            lines.append(f"    note: {step.note}")
    return lines


def format_report(derivation: Derivation, source: str = "", image_axes: str = "v-down", *,
                  warnings: list[str] | None = None, mirror_world: str | None = None) -> str:
    """The steps, the estimate and the warnings (``warnings``: the derivation's, or these
    instead)."""
    est = derivation.estimate
    cam = est.camera
    mirrored = f", world axis {mirror_world} mirrored" if mirror_world else ""
    lines = [f"Calib Lab: method {derivation.method!r} on {source or 'input'} "
             f"({len(est.residuals_px)} points, image axes {image_axes}{mirrored})", ""]
    lines += format_steps(derivation.steps)
    lines += ["", "Estimate",
              f"  alpha = {cam.alpha:.4f} px   beta = {cam.beta:.4f} px   "
              f"theta = {cam.theta_deg:.4f} deg",
              f"  u0 = {cam.u0:.4f} px   v0 = {cam.v0:.4f} px",
              "  K =\n    " + np.array2string(cam.K, precision=4,
                                              suppress_small=True).replace("\n", "\n    "),
              "  R =\n    " + np.array2string(cam.R_cam_world, precision=6,
                                              suppress_small=True).replace("\n", "\n    "),
              "  t = " + np.array2string(cam.t_cam_world_mm, precision=4) + " mm"]
    if cam.kappa:
        lines.append("  kappa = " + ", ".join(f"{k:.6g}" for k in cam.kappa))
    if est.sigma:
        lines.append("  sigma: " + ", ".join(f"{k} {v:.3g}" for k, v in est.sigma.items()))
    lines.append(f"  RMS reprojection error = {est.rms_px:.4f} px")
    for w in derivation.warnings if warnings is None else warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines)


def format_diagnostics(diagnostics: dict) -> str:
    """The points with the largest residuals and the largest influence
    (``app.cli.solve._diagnostics``)."""
    def row(p: dict) -> str:
        shift = "n/a" if p["shift_px"] is None else f"{p['shift_px']:.4g} px"
        return (f"    {p['label']}: residual {p['residual_px']:.4g} px, leaving it out moves the "
                f"fit {shift}")

    lines = ["", "Points to check",
             "  largest residuals:"] + [row(p) for p in diagnostics["largest_residuals"]]
    if diagnostics["largest_influence"]:
        lines += ["  largest influence (first-order leave-one-out: the RMS move of the rig's "
                  "reprojection):"]
        lines += [row(p) for p in diagnostics["largest_influence"]]
    return "\n".join(lines)


def format_export(path: str, cal) -> str:
    """What ``--export`` wrote (a :class:`calib.opencv.OpenCVCalibration`)."""
    k1, k2, _, _, k3 = cal.distortion_coefficients
    return "\n".join(["", f"Exported for OpenCV: {path}",
                      f"  k1 = {k1:.6g}, k2 = {k2:.6g}, k3 = {k3:.6g} (p1 = p2 = 0), fitted to the "
                      "lecture's lambda over the whole image",
                      "  largest mismatch against the lecture's model over the image: "
                      f"{cal.mismatch_px:.3g} px",
                      *(f"  note: {line}" for line in cal.frame_words())])


def format_comparison(derivation: Derivation, opencv: dict) -> str:
    """Calib Lab's estimate beside OpenCV's calibrateCamera on the same points."""
    cam = derivation.estimate.camera
    K_cv = np.asarray(opencv["K"])
    dist = opencv["distortion_coefficients"]
    rows = [("alpha (fx) px", cam.alpha, K_cv[0, 0]), ("beta (fy) px", cam.beta, K_cv[1, 1]),
            ("u0 (cx) px", cam.u0, K_cv[0, 2]), ("v0 (cy) px", cam.v0, K_cv[1, 2]),
            ("skew K[0,1] px", cam.K[0, 1], K_cv[0, 1])]
    lines = ["", "Beside OpenCV calibrateCamera (seeded with the homogeneous K; "
                 f"k1..k{opencv['distortion_terms']} free, no tangential, no skew)",
             f"  {'':18s} {'Calib Lab ' + derivation.method:>22s} {'OpenCV':>16s}"]
    lines += [f"  {name:18s} {ours:22.4f} {theirs:16.4f}" for name, ours, theirs in rows]
    kappa = ", ".join(f"{k:.6g}" for k in cam.kappa) or "none"
    lines += [f"  distortion         Calib Lab kappa = {kappa} (lambda of the observed point, "
              "eq. 17)",
              "                     OpenCV k1, k2, p1, p2, k3 = "
              f"{', '.join(f'{k:.6g}' for k in dist)} (a polynomial in the ideal radius)",
              f"  {'RMS px':18s} {derivation.estimate.rms_px:22.6f} {opencv['rms_px']:16.6f}"]
    return "\n".join(lines)
