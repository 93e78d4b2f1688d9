"""``calib-lab solve-board IMAGES... --board 9x6 --square 25``: Zhang's method on photographs.

Thin: :func:`calib.photo.board.read_views` (each photograph bounded in bytes and in
pixels before it is decoded, the board's corners found by OpenCV; a photograph
without the board named and left out), :func:`calib.photo.board.solve_views`
(:mod:`calib.methods.zhang`: the homographies, V b = 0, the closed-form K, the poses,
the joint refinement), then the derivation, the views' residuals and the worst view.
``--export`` writes OpenCV's FileStorage (:func:`calib.opencv.board_text`);
``--compare opencv`` runs ``cv2.calibrateCamera`` on the same corners beside it.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from .numbers import real

__all__ = ["add_parser", "run"]


def add_parser(parser: argparse.ArgumentParser) -> None:
    from calib.photo.board import KINDS

    parser.add_argument("images", nargs="+", metavar="IMAGE",
                        help="photographs of one flat board in several poses (JPEG or PNG)")
    parser.add_argument("--board", required=True, metavar="COLSxROWS",
                        help="the board's inner corners (dots) per row and per column, e.g. 9x6")
    parser.add_argument("--square", type=real(1e-6, 1e6, "mm"), default=1.0, metavar="MM",
                        help="the side of a square (the dots' spacing), mm (default 1: the "
                             "intrinsics do not depend on it, the poses' t is in its unit)")
    parser.add_argument("--kind", choices=KINDS, default="chessboard",
                        help="chessboard (findChessboardCorners + cornerSubPix), circles or "
                             "acircles (findCirclesGrid, symmetric or asymmetric)")
    parser.add_argument("--fix", metavar="NAME,...", default="skew",
                        help="held fixed in the refinement: skew (the default, as OpenCV), "
                             "k1, k2, p1, p2, k3, distortion (all five); '' frees everything")
    parser.add_argument("--no-refine", action="store_true",
                        help="stop at the closed-form K and poses (no distortion)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of the report")
    parser.add_argument("--export", metavar="FILE",
                        help="write the calibration as OpenCV's FileStorage (.yml, .yaml, .json): "
                             "camera_matrix, distortion_coefficients, extrinsic_parameters")
    parser.add_argument("--force", action="store_true", help="overwrite the --export file")
    parser.add_argument("--compare", choices=("opencv",),
                        help="also run OpenCV's calibrateCamera on the same corners, side by side")


def _compare(derivation, views) -> dict:
    """cv2.calibrateCamera on the same corners, its own start, the same model."""
    from calib.opencv import calibrate_opencv_views
    from calib.photo.board import board_points_for

    found = [v for v in views if v.found]
    opts = derivation.options
    board = board_points_for(opts["pattern"], opts["square_mm"], opts["kind"])
    rms, K, dist, rvecs, tvecs = calibrate_opencv_views(board, [v.corners_px for v in found],
                                                        found[0].size_px)
    est = derivation.estimate
    return {"rms_px": rms, "K": K.tolist(), "distortion": dist.tolist(),
            "differences": {"rms_px": est.rms_px - rms, "fx": est.K[0, 0] - K[0, 0],
                            "fy": est.K[1, 1] - K[1, 1], "cx": est.K[0, 2] - K[0, 2],
                            "cy": est.K[1, 2] - K[1, 2]}}


def _report(derivation, views, comparison, export) -> str:
    from .report import format_steps

    est = derivation.estimate
    found = [v for v in views if v.found]
    lines = [f"Calib Lab: Zhang's method on {len(found)} of {len(views)} photographs "
             f"({derivation.options['n_points']} points each)"]
    lines += [f"left out: {v.reason}" for v in views if not v.found]
    K0 = est.linear_K
    lines += ["", "Linear (closed-form) K, before refinement:",
              f"  fx = {K0[0, 0]:.4f}  fy = {K0[1, 1]:.4f}  cx = {K0[0, 2]:.4f}  "
              f"cy = {K0[1, 2]:.4f}  skew = {K0[0, 1]:.4f} px", ""]
    lines += format_steps(derivation.steps)
    K = est.K
    lines += ["", "Estimate",
              f"  fx = {K[0, 0]:.4f}  fy = {K[1, 1]:.4f}  cx = {K[0, 2]:.4f}  cy = {K[1, 2]:.4f}"
              f"  skew = {K[0, 1]:.4f} px",
              "  k1, k2, p1, p2, k3 = " + ", ".join(f"{k:.6g}" for k in est.distortion)]
    if est.sigma:
        lines.append("  sigma: " + ", ".join(f"{k} {v:.3g}" for k, v in est.sigma.items()))
    lines.append(f"  RMS reprojection error = {est.rms_px:.4f} px")
    lines += ["", "Views (RMS px)"]
    lines += [f"  {name:24s} {rms:.4f}" + ("   <- worst" if name == est.worst_view else "")
              for name, rms in zip(est.view_names, est.view_rms_px)]
    lines.append(f"  worst view {est.worst_view}: {np.max(est.view_rms_px):.4f} px; the RMS of "
                 f"the others' points {derivation.value('rms_without_worst_px'):.4f} px")
    if comparison is not None:
        K_cv = np.asarray(comparison["K"])
        rows = [("fx px", K[0, 0], K_cv[0, 0]), ("fy px", K[1, 1], K_cv[1, 1]),
                ("cx px", K[0, 2], K_cv[0, 2]), ("cy px", K[1, 2], K_cv[1, 2])]
        rows += list(zip(("k1", "k2", "p1", "p2", "k3"), est.distortion,
                         comparison["distortion"]))
        rows.append(("RMS px", est.rms_px, comparison["rms_px"]))
        lines += ["", "Beside OpenCV calibrateCamera (the same corners, its own start, "
                      "k1, k2, p1, p2, k3, no skew)",
                  f"  {'':8s} {'Calib Lab':>16s} {'OpenCV':>16s} {'difference':>12s}"]
        lines += [f"  {n:8s} {a:16.6f} {b:16.6f} {a - b:12.2e}" for n, a, b in rows]
    if export is not None:
        lines += ["", f"Exported for OpenCV: {export}"]
    lines += [f"warning: {w}" for w in derivation.warnings]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from calib.photo.board import parse_pattern, read_views, solve_views

    pattern = parse_pattern(args.board)
    if args.export is not None:  # refused before the work, not after it
        from calib.opencv import check_export_path

        check_export_path(args.export, overwrite=args.force)
    fix = tuple(name.strip() for name in args.fix.split(",") if name.strip())
    views = read_views(args.images, pattern, args.kind)
    derivation = solve_views(views, pattern, args.square, args.kind, fix=fix,
                             refine=not args.no_refine)
    comparison = _compare(derivation, views) if args.compare == "opencv" else None
    est = derivation.estimate
    if args.export is not None:
        from calib.opencv import board_text, write_board

        text = board_text(est.K, est.distortion, est.rvecs, est.tvecs,
                          next(v.size_px for v in views if v.found), est.rms_px, args.export)
        write_board(args.export, text, overwrite=args.force)
    if args.json:
        out = derivation.summary()
        out["left_out"] = {v.name: v.reason for v in views if not v.found}
        if comparison is not None:
            out["opencv"] = comparison
        if args.export is not None:
            out["export"] = args.export
        print(json.dumps(out, indent=2))
        return 0
    print(_report(derivation, views, comparison, args.export))
    return 0
