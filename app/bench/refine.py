"""Benchmark section "refine": the refine method beside OpenCV's calibrateCamera on the same data.

On the Oulu data (``$CALIB_LAB_DATA/oulu/points.csv``, default
``../shared/data`` beside the repository; a synthetic two-faces image with
distortion where it is absent): the median wall time of the lab's ``refine``
(q = 2; :func:`calib.methods.refine.solve` with ``fit=``
:func:`calib.study.batched_refine.fit`, the batched Levenberg-Marquardt on one
image: the linear start, the fit, the covariance and every step), of the same
followed by the plausibility review that :func:`calib.methods.solve` gives
every method (``reviewed``: for refine with q >= 1 a radial solve on 48 points
and a reprojection, about 1 ms, which calibrateCamera has no counterpart of),
of the plain one a student reads (``plain``, scipy's least_squares, reviewed),
and of ``cv2.calibrateCamera`` with k1, k2 (USE_INTRINSIC_GUESS, zero
tangential, fixed k3, one 3D view), their ratios and their RMS; the same for
the models made equal (no distortion, no skew); and the radial method's RMS
with its center at the image center and at refine's principal point.

``run(quick)`` returns the rows of ``calib-lab bench`` (the registry's entry
point); ``measure()`` the figures by name and ``report(figures)`` them as text
(``python -m app.bench.refine``).
"""

from __future__ import annotations

import os

import numpy as np

TITLE = "refine versus OpenCV calibrateCamera"
# Many short alternating runs: on a shared machine a median of a few is at the mercy of the load.
REPEATS = 25
QUICK_REPEATS = 5
# OpenCV stops on the iteration count rather than its default epsilon, as in the tests,
# so both optimizers reach the same minimum.
CV_CRITERIA_COUNT = 300
CV_CRITERIA_EPS = 1e-15


def _data() -> tuple[np.ndarray, np.ndarray, str]:
    from calib.pointsfile import read_points

    from app.data_folder import data_dir

    path = data_dir() / "oulu" / "points.csv"
    if path.is_file():
        pf = read_points(path)
        return pf.points_world_mm, pf.pixels_px, "Oulu"
    from scenes import load_scene

    rig = load_scene("two-faces")
    camera = rig.default_camera(kappa=(-0.2, 0.05))
    X = rig.points_world_mm
    uv = camera.project(X)[0] + 0.07 * np.random.default_rng(0).standard_normal((len(X), 2))
    return X, uv, "synthetic two-faces with kappa (-0.2, 0.05), 0.07 px noise (Oulu data not found)"


def _opencv(X, uv, K0, distortion: bool):
    import cv2

    flags = cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3
    if not distortion:
        flags |= cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2
    K0 = np.array(K0, dtype=float)
    K0[0, 1] = 0.0
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, CV_CRITERIA_COUNT, CV_CRITERIA_EPS)
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera([X.reshape(-1, 1, 3)], [uv.reshape(-1, 1, 2)],
                                                     (768, 576), K0, np.zeros(5), flags=flags,
                                                     criteria=criteria)
    return float(rms)


def measure(repeats: int = REPEATS) -> dict:
    """The figures: times (s), their ratios, RMS values (px), the data's description.

    On one BLAS thread, as ``calib-lab`` runs (``OPENBLAS_NUM_THREADS=1``, set
    in :mod:`app.cli.main`): on a busy two-core machine OpenBLAS's thread pool
    makes the small SVDs of ``least_squares`` many times slower.
    """
    from calib.methods import METHODS, refine
    from calib.methods import solve as plain_solve
    from calib.study.batched_refine import fit, solve

    from . import median_times_s

    X, uv, source = _data()
    K0 = solve("homogeneous", X, uv).estimate.camera.K
    figures = {"data": source, "n_points": len(X)}

    def timed(options: dict, distortion: bool) -> dict:
        """The four, timed alternately (median_times_s) so all see the same load."""
        return median_times_s({
            "refine": lambda: refine.solve(X, uv, fit=fit, **options),
            "reviewed": lambda: solve("refine", X, uv, **options),
            "plain": lambda: plain_solve("refine", X, uv, **options),
            "opencv": lambda: _opencv(X, uv, K0, distortion)}, repeats=repeats)

    q2, pinhole = {"distortion_terms": 2}, {"distortion_terms": 0, "fix": ("theta",)}
    t = timed(q2, True)
    d, rms_cv = solve("refine", X, uv, **q2), _opencv(X, uv, K0, True)
    figures.update(refine_q2_s=t["refine"], reviewed_q2_s=t["reviewed"], opencv_k1k2_s=t["opencv"],
                   plain_q2_s=t["plain"],
                   refine_q2_rms_px=d.estimate.rms_px, opencv_k1k2_rms_px=rms_cv,
                   refine_iterations=len(d.value("cost_per_iteration")) - 1)
    t = timed(pinhole, False)
    d0, rms_cv0 = solve("refine", X, uv, **pinhole), _opencv(X, uv, K0, False)
    figures.update(refine_pinhole_s=t["refine"], reviewed_pinhole_s=t["reviewed"],
                   plain_pinhole_s=t["plain"], opencv_pinhole_s=t["opencv"],
                   refine_pinhole_rms_px=d0.estimate.rms_px, opencv_pinhole_rms_px=rms_cv0,
                   pinhole_rms_difference_px=abs(d0.estimate.rms_px - rms_cv0),
                   load_average=os.getloadavg()[0])
    for case, cv in (("q2", "opencv_k1k2_s"), ("pinhole", "opencv_pinhole_s")):
        # OpenCV's time over ours: above 1, ours is faster (the bench's ratio)
        figures[f"ratio_{case}"] = figures[cv] / figures[f"refine_{case}_s"]
        figures[f"ratio_reviewed_{case}"] = figures[cv] / figures[f"reviewed_{case}_s"]
    if "radial" in METHODS:
        cam = d.estimate.camera
        figures["radial_rms_about_image_center_px"] = solve("radial", X, uv).estimate.rms_px
        figures["radial_rms_about_refined_principal_point_px"] = solve(
            "radial", X, uv, center=(cam.u0, cam.v0)).estimate.rms_px
        figures["refined_principal_point_px"] = (cam.u0, cam.v0)
    return figures


def run(quick: bool = False) -> list[dict]:
    """Rows for ``calib-lab bench`` (``ratio`` = OpenCV's time / the lab's refine's: above 1,
    refine is faster; ``ratio_reviewed`` with the plausibility review; ``plain_s`` the plain
    least_squares path a student reads)."""
    f = measure(repeats=QUICK_REPEATS if quick else REPEATS)
    n = f["n_points"]
    rows = []
    rows.append({"case": "refine q=2 vs OpenCV k1,k2", "n": n,
                 "refine_s": f["refine_q2_s"], "reviewed_s": f["reviewed_q2_s"],
                 "plain_s": f["plain_q2_s"], "opencv_s": f["opencv_k1k2_s"],
                 "ratio": f["ratio_q2"],
                 "ratio_reviewed": f["ratio_reviewed_q2"],
                 "refine_rms_px": f["refine_q2_rms_px"], "opencv_rms_px": f["opencv_k1k2_rms_px"],
                 "iterations": f["refine_iterations"], "data": f["data"]})
    rows.append({"case": "refine vs OpenCV, no distortion, no skew", "n": n,
                 "refine_s": f["refine_pinhole_s"], "reviewed_s": f["reviewed_pinhole_s"],
                 "plain_s": f["plain_pinhole_s"], "opencv_s": f["opencv_pinhole_s"],
                 "ratio": f["ratio_pinhole"],
                 "ratio_reviewed": f["ratio_reviewed_pinhole"],
                 "refine_rms_px": f["refine_pinhole_rms_px"],
                 "opencv_rms_px": f["opencv_pinhole_rms_px"],
                 "rms_difference_px": f["pinhole_rms_difference_px"],
                 "load_average": f["load_average"]})
    if "radial_rms_about_image_center_px" in f:
        u0, v0 = f["refined_principal_point_px"]
        rows.append({"case": "radial q=2: center at the image center / at refine's (u0, v0)",
                     "n": n, "rms_image_center_px": f["radial_rms_about_image_center_px"],
                     "rms_refined_center_px": f["radial_rms_about_refined_principal_point_px"],
                     "refined_u0_px": u0, "refined_v0_px": v0})
    return rows


def report(f: dict) -> str:
    """The figures of :func:`measure` as text (``python -m app.bench.refine``)."""
    lines = [f"[{TITLE}] data: {f['data']}, {f['n_points']} points, median of {REPEATS} runs",
             f"  refine q=2:       {1e3 * f['refine_q2_s']:8.2f} ms  RMS "
             f"{f['refine_q2_rms_px']:.6f} px ({f['refine_iterations']} iterations)",
             f"  OpenCV k1,k2:     {1e3 * f['opencv_k1k2_s']:8.2f} ms  RMS "
             f"{f['opencv_k1k2_rms_px']:.6f} px",
             f"  ratio OpenCV / refine: {f['ratio_q2']:.2f}",
             f"  refine q=2 with the plausibility review: {1e3 * f['reviewed_q2_s']:8.2f} ms",
             f"  plain refine q=2 (least_squares): {1e3 * f['plain_q2_s']:8.2f} ms",
             f"  refine pinhole, no skew: {1e3 * f['refine_pinhole_s']:8.2f} ms  RMS "
             f"{f['refine_pinhole_rms_px']:.9f} px",
             f"  OpenCV pinhole:          {1e3 * f['opencv_pinhole_s']:8.2f} ms  RMS "
             f"{f['opencv_pinhole_rms_px']:.9f} px",
             f"  ratio (pinhole): {f['ratio_pinhole']:.2f}, "
             f"|RMS difference| {f['pinhole_rms_difference_px']:.1e} px",
             f"  load average (1 min): {f['load_average']:.2f}"]
    if "radial_rms_about_image_center_px" in f:
        u0, v0 = f["refined_principal_point_px"]
        lines.append("  radial q=2 RMS: about the image center "
                     f"{f['radial_rms_about_image_center_px']:.4f} px, "
                     f"about refine's principal point ({u0:.2f}, {v0:.2f}) "
                     f"{f['radial_rms_about_refined_principal_point_px']:.4f} px")
    return "\n".join(lines)



if __name__ == "__main__":
    print(report(measure()))
