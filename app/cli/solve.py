"""``calib-lab solve FILE``: calibrate from a points file and print the derivation.

Beside the derivation: the points with the largest residuals and the largest
influence (:func:`calib.influence.diagnose`), by the file's line numbers; the
conditioning judgement (:func:`calib.conditioning.judgement`);
``--export`` writes the calibration for OpenCV (:mod:`calib.opencv`);
``--compare opencv`` runs OpenCV's calibrateCamera on the same points, seeded
with the linear K, and prints both side by side.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from calib.conventions import WORLD_AXES, ImageAxes, mirror_world, pixels_in_axes
from calib.methods import METHODS, solve
from calib.pointsfile import DELIMITERS, image_size_for, outside_image, read_normals, read_points

from .numbers import real, whole

# How many points the report names by residual and by influence.
DIAGNOSED_POINTS = 5
MAX_IMAGE_SIDE_PX = 1_000_000  # beyond any sensor; the size only places the center and corners


def add_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="points file: one 'X Y Z u v' a line (mm, pixels), separated "
                                     "by spaces, commas, semicolons or tabs; an optional header "
                                     "naming the columns; '#' starts a comment")
    parser.add_argument("--method", default="homogeneous", choices=list(METHODS))
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of the report")
    parser.add_argument("--delimiter", default="auto", choices=list(DELIMITERS),
                        help="the column separator (default: detected from the first data line)")
    parser.add_argument("--columns", metavar="C,C,C,C,C",
                        help="the X, Y, Z, u, v columns by number from 1 (e.g. 1,2,3,6,7: a stereo "
                             "file's second camera) or by the header's names (e.g. X,Y,Z,u2,v2)")
    parser.add_argument("--image-axes", default=ImageAxes.V_DOWN.value,
                        choices=[a.value for a in ImageAxes],
                        help="v-down: the file's pixels as they are (origin top-left); "
                             "v-up: v' = height - v, the frame of the lecture's Figure 1.17")
    parser.add_argument("--mirror-world", choices=WORLD_AXES, metavar="X|Y|Z",
                        help="negate one world axis of the rig (a rig measured with left-handed "
                             "axes, e.g. Z into the rig, pairs with the image only through a "
                             "mirror: det R = -1)")
    parser.add_argument("--image-size", nargs=2, type=whole(1, MAX_IMAGE_SIDE_PX, "px"),
                        metavar=("W", "H"),
                        help="the image's size in pixels (default: the file's "
                             "'# image size: W x H' comment; else 768 x 576 where every point "
                             "fits, else the points' extent; the report says which)")
    parser.add_argument("--fix", metavar="NAME,...",
                        help="refine: parameters held fixed, e.g. theta (no skew), kappa2, u0, "
                             "rotation, t")
    parser.add_argument("--start", choices=("homogeneous", "m34", "radial"),
                        help="refine: the linear method it starts from (default homogeneous)")
    parser.add_argument("--distortion-terms", type=int, metavar="q",
                        help="radial, refine: the number q of kappa terms (radial 1..3, "
                             "refine 0..3; default 2)")
    parser.add_argument("--loss", choices=("linear", "huber", "soft_l1", "cauchy"),
                        help="refine: the robust loss (default linear: least squares); the others "
                             "down-weight residuals beyond --loss-scale")
    parser.add_argument("--loss-scale", type=real(1e-6, 1e6, "px"), metavar="PX",
                        help="refine: the residual (px) beyond which a robust loss down-weights "
                             "(default 1)")
    parser.add_argument("--circle-radius", type=real(1e-6, 1e6, "mm"), metavar="MM",
                        help="refine: the points are centers of round dots of this radius, whose "
                             "image centroids were measured (needs --normals)")
    parser.add_argument("--normals", metavar="FILE",
                        help="refine with --circle-radius: each dot's plate normal, one 'nx ny nz' "
                             "a line in the points' order")
    parser.add_argument("--center", nargs=2, type=float, metavar=("U", "V"),
                        help="radial: the distortion center in pixels (instead of --center-from)")
    parser.add_argument("--center-from", choices=("image", "linear"),
                        help="radial: the distortion center is the image center (default) or the "
                             "homogeneous estimate's (u0, v0)")
    parser.add_argument("--normalize", action="store_true",
                        help="homogeneous, m34, radial: Hartley-normalize points and pixels before "
                             "the linear solve")
    parser.add_argument("--export", metavar="FILE",
                        help="write the calibration for OpenCV (.yml, .yaml or .json: "
                             "camera_matrix, distortion_coefficients with k1..k3 fitted to the "
                             "lecture's model, rvec, tvec, ...)")
    parser.add_argument("--force", action="store_true",
                        help="overwrite the --export file if it exists")
    parser.add_argument("--compare", choices=("opencv",),
                        help="also run OpenCV's calibrateCamera on the same points, seeded with "
                             "the linear K, and print both side by side")


def _columns(text: str | None):
    """--columns as numbers where they are numbers, else header names."""
    if text is None:
        return None
    return [int(c) if c.strip().isdigit() else c.strip() for c in text.split(",")]


def _options(args: argparse.Namespace, n_points: int) -> dict:
    """The method's options: only what was given (a method rejects options it does not take)."""
    options = {}
    if args.fix is not None:
        options["fix"] = tuple(name.strip() for name in args.fix.split(",") if name.strip())
    if args.start is not None:
        options["start"] = args.start
    if args.distortion_terms is not None:
        options["distortion_terms"] = args.distortion_terms
    if args.center is not None:
        options["center"] = tuple(args.center)
    if args.center_from is not None:
        options["center_from"] = args.center_from
    if args.normalize:
        options["normalize"] = True
    if args.loss is not None:
        options["loss"] = args.loss
    if args.loss_scale is not None:
        options["loss_scale_px"] = args.loss_scale
    if args.circle_radius is not None:
        options["circle_radius_mm"] = args.circle_radius
    if args.normals is not None:
        options["normals_world"] = read_normals(args.normals, n_points)
    return options


def _diagnostics(derivation, points_world_mm, labels) -> dict:
    """The points with the largest residuals and the largest influence, named by their file
    lines."""
    from calib.influence import diagnose

    by_residual, by_influence = diagnose(derivation, points_world_mm, DIAGNOSED_POINTS)

    def rows(items):
        return [{"index": p.index, "label": labels[p.index], "residual_px": p.residual_px,
                 "shift_px": p.shift_px if np.isfinite(p.shift_px) else None} for p in items]

    return {"largest_residuals": rows(by_residual), "largest_influence": rows(by_influence)}


def _image_size_notes(pf, size: tuple[int, int], size_from: str, *, given: bool) -> list[str]:
    """What the report says of the image size: taken from the points' extent, points outside it."""
    notes = []
    if size_from == "extent":
        notes.append(f"the file states no image size and its points do not fit in 768 x 576: took "
                     f"{size[0]} x {size[1]} from their extent (give --image-size W H)")
    outside = np.flatnonzero(outside_image(pf.pixels_px, size))
    if outside.size:
        lines = (", ".join(str(pf.line_numbers[i]) for i in outside[:5])
                 + (", ..." if outside.size > 5 else ""))
        said = {"option": "--image-size", "stated": "the file's image size", "default": "768 x 576",
                "extent": "the points' extent"}["option" if given else size_from]
        notes.append(f"{outside.size} of {len(pf.line_numbers)} points lie outside the "
                     f"{size[0]} x {size[1]} image ({said}): lines {lines}")
    return notes


def _compare_opencv(points, pixels, derivation, image_size) -> dict:
    """OpenCV's calibrateCamera on the same points, seeded with the homogeneous method's K."""
    from calib.opencv import calibrate_opencv

    K0 = solve("homogeneous", points, pixels, image_size_px=image_size).estimate.camera.K
    q = len(derivation.estimate.camera.kappa)
    rms, K, dist, rvec, tvec = calibrate_opencv(points, pixels, K0, image_size, min(q, 3))
    return {"rms_px": rms, "K": K.tolist(), "distortion_coefficients": dist.tolist(),
            "rvec": rvec.tolist(), "tvec": tvec.tolist(), "distortion_terms": min(q, 3)}


def _export_limits(derivation, points, pixels) -> tuple[str, ...]:
    """What an OpenCV export leaves out of this fit, in words with the number behind them."""
    if derivation.options.get("circle_radius_mm") is None:
        return ()
    from calib.derivation import reprojection

    centres = reprojection(pixels, derivation.estimate.camera.project(points)[0])[1]
    return (f"the fit modelled each round dot's image centroid (--circle-radius "
            f"{derivation.options['circle_radius_mm']:g} mm); OpenCV projects the dots' centres, "
            f"which miss the measured centroids by RMS {centres:.4g} px against the fit's "
            f"{derivation.estimate.rms_px:.4g} px",)


def _behind(comparison: dict, points) -> int:
    """How many points OpenCV's solution puts at negative depth."""
    import cv2

    R = cv2.Rodrigues(np.asarray(comparison["rvec"], dtype=float))[0]
    depth = np.asarray(points, dtype=float) @ R[2] + comparison["tvec"][2]
    return int(np.sum(depth <= 0))


def run(args: argparse.Namespace) -> int:
    from calib.conditioning import judgement

    from .report import format_comparison, format_diagnostics, format_export, format_report

    if args.export is not None:  # refused before the work, not after it
        from calib.opencv import check_export_path

        check_export_path(args.export, overwrite=args.force)
    pf = read_points(args.file, delimiter=args.delimiter, columns=_columns(args.columns))
    (width, height), size_from = image_size_for(pf.pixels_px, args.image_size or pf.image_size_px)
    size_notes = _image_size_notes(pf, (width, height), size_from,
                                   given=args.image_size is not None)
    pixels = pixels_in_axes(pf.pixels_px, height, args.image_axes)
    points = mirror_world(pf.points_world_mm, args.mirror_world)
    options = _options(args, len(points))
    derivation = solve(args.method, points, pixels, labels=pf.labels,
                       image_size_px=(width, height), **options)
    est = derivation.estimate
    warnings = judgement(derivation, points) + size_notes
    diagnostics = _diagnostics(derivation, points, pf.labels)
    export = comparison = None
    if args.export is not None:
        from calib.opencv import to_opencv, write_opencv

        export = to_opencv(est.camera, est.rms_px, M=est.M, points_world_mm=points,
                           world_axis_negated=args.mirror_world, image_axes=args.image_axes,
                           limits=_export_limits(derivation, points, pixels))
        write_opencv(args.export, export, overwrite=args.force)
    if args.compare == "opencv":
        comparison = _compare_opencv(points, pixels, derivation, (width, height))
        behind = _behind(comparison, points)
        comparison["points_behind"] = behind
        if behind:
            warnings.append(f"OpenCV's solution puts {behind} of {len(points)} points behind its "
                            f"camera (negative depth): its RMS {comparison['rms_px']:.4g} px is of "
                            "a camera that cannot see them, not a rival answer")
    if args.json:
        out = derivation.summary()
        out["image_axes"] = args.image_axes
        out["image_size_px"] = [width, height]
        out["image_size_from"] = "option" if args.image_size is not None else size_from
        out["mirror_world"] = args.mirror_world
        out["warnings"] = warnings
        out.update(diagnostics)
        if export is not None:
            out["export"] = {"file": args.export,
                             "distortion_coefficients": export.distortion_coefficients.tolist(),
                             "mismatch_px": export.mismatch_px,
                             "world_axis_negated": export.world_axis_negated or None,
                             "image_axes": export.image_axes, "notes": export.frame_words()}
        if comparison is not None:
            out["opencv"] = comparison
        print(json.dumps(out, indent=2))
        return 0
    text = format_report(derivation, source=pf.source, image_axes=args.image_axes,
                         warnings=warnings, mirror_world=args.mirror_world)
    parts = [text, format_diagnostics(diagnostics)]
    if export is not None:
        parts.append(format_export(args.export, export))
    if comparison is not None:
        parts.append(format_comparison(derivation, comparison))
    print("\n".join(parts))
    return 0
