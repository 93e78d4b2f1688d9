"""Bench section "board": Zhang's method on photographs, beside OpenCV's calibrateCamera.

On OpenCV's 13 chessboard photographs (``$CALIB_LAB_DATA/opencv-chessboard/``,
default ``../shared/data`` beside the repository): per image, the median wall
time of decoding it (bounded, :func:`calib.photo.imagefile.decode_photo_grey`)
and of finding the board (:func:`calib.photo.board.find_board`:
findChessboardCorners + cornerSubPix); then, on the same corners in the same
run, the median time of Zhang's method as a student reads it
(:func:`calib.methods.zhang.solve`: homographies, V b = 0, closed-form K, the
joint least squares and its covariance), of its closed-form part alone, and of
``cv2.calibrateCamera`` (same model, k1, k2, p1, p2, k3), their ratio, and the
differences of RMS and fx, fy, cx, cy. A synthetic case (20 views of a 9 x 6
board, 0.3 px noise, distortion) runs everywhere, photographs or not.

``python -m app.bench.board`` prints the rows.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

__all__ = ["run", "main"]

REPEATS = 15
QUICK_REPEATS = 3
PATTERN = (9, 6)
SQUARE_MM = 25.0


def _photos() -> list[Path]:
    from app.data_folder import data_dir

    return sorted((data_dir() / "opencv-chessboard").glob("left*.jpg"))


def _solve_rows(case: str, board, views, names, size, repeats: int) -> dict:
    """Ours (whole, closed form alone) beside calibrateCamera on the same corners."""
    from calib.methods import zhang
    from calib.opencv import calibrate_opencv_views

    from . import median_times_s

    def ours():
        return zhang.solve(board, views, view_names=names, image_size_px=size)

    def cv():
        return calibrate_opencv_views(board, views, size)

    times = median_times_s({"zhang": ours, "linear": lambda: zhang.linear(
        board, views, view_names=names, image_size_px=size), "opencv": cv}, repeats=repeats)
    d, (rms_cv, K_cv, _, _, _) = ours(), cv()
    K = d.estimate.K
    return {"case": case, "n": int(len(views) * len(board)), "views": len(views),
            "zhang_s": times["zhang"], "zhang_linear_s": times["linear"],
            "opencv_s": times["opencv"], "ratio": times["opencv"] / times["zhang"],
            "rms_px": round(d.estimate.rms_px, 6), "opencv_rms_px": round(rms_cv, 6),
            "d_rms_px": float(d.estimate.rms_px - rms_cv),
            "max_d_fx_fy_cx_cy_px": float(np.max(np.abs(
                [K[0, 0] - K_cv[0, 0], K[1, 1] - K_cv[1, 1], K[0, 2] - K_cv[0, 2],
                 K[1, 2] - K_cv[1, 2]]))),
            "worst_view": d.estimate.worst_view,
            "iterations": int(d.value("iterations"))}


def _photo_rows(files, repeats: int) -> list[dict]:
    from calib.photo.board import board_points_for, find_board
    from calib.photo.imagefile import decode_photo_grey

    from . import median_times_s

    rows, views, names, size = [], [], [], None
    for f in files:
        data = f.read_bytes()
        image = decode_photo_grey(data, f.name)
        times = median_times_s({"decode": lambda: decode_photo_grey(data, f.name),
                                "detect": lambda: find_board(image, PATTERN)}, repeats=repeats)
        corners = find_board(image, PATTERN)
        rows.append({"case": f"detect {f.name}", "n": 0 if corners is None else len(corners),
                     "decode_s": times["decode"], "detect_s": times["detect"],
                     "found": corners is not None})
        if corners is not None:
            views.append(corners)
            names.append(f.name)
            size = (image.shape[1], image.shape[0])
    board = board_points_for(PATTERN, SQUARE_MM)
    rows.append(_solve_rows(f"zhang on {len(views)} photographs, 9 x 6", board, views, names,
                            size, repeats))
    return rows


def run(quick: bool) -> list[dict]:
    from calib.methods import zhang

    repeats = QUICK_REPEATS if quick else REPEATS
    files = _photos()
    rows = (_photo_rows(files, repeats) if files else
            [{"case": "photographs not found (set CALIB_LAB_DATA to the folder holding "
                      "opencv-chessboard/)", "n": 0}])
    board = zhang.board_points(PATTERN, SQUARE_MM)
    K = np.array([[800.0, 0.0, 330.0], [0.0, 790.0, 245.0], [0.0, 0.0, 1.0]])
    views = zhang.synthetic_views(K, board, n_views=20, tilt_deg=30.0, noise_px=0.3,
                                  distortion=(-0.2, 0.05, 0.001, -0.0005, 0.01),
                                  rng=np.random.default_rng(0))
    rows.append(_solve_rows("zhang on 20 synthetic views, 9 x 6, 0.3 px noise", board, views,
                            None, (640, 480), repeats))
    return rows


def main(argv: list[str] | None = None) -> int:
    quick = "--quick" in (sys.argv[1:] if argv is None else argv)
    for row in run(quick):
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
