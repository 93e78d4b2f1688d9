"""``calib-lab solve FILE``: calibrate from a points file and print the derivation."""

from __future__ import annotations

import argparse
import json

from calib.conventions import ImageAxes, pixels_in_axes
from calib.methods import METHODS, solve
from calib.pointsfile import read_points


def add_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="points file: one 'X Y Z u v' a line (mm, pixels); '#' starts a comment")
    parser.add_argument("--method", default="homogeneous", choices=list(METHODS))
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    parser.add_argument("--image-axes", default=ImageAxes.V_DOWN.value, choices=[a.value for a in ImageAxes],
                        help="v-down: the file's pixels as they are (origin top-left); v-up: v' = height - v, "
                             "the frame of the lecture's Figure 1.17")
    parser.add_argument("--image-size", nargs=2, type=int, default=(768, 576), metavar=("W", "H"))
    parser.add_argument("--fix", metavar="NAME,...",
                        help="refine: parameters held fixed, e.g. theta (no skew), kappa2, u0, rotation, t")
    parser.add_argument("--start", choices=("homogeneous", "m34", "radial"),
                        help="refine: the linear method it starts from (default homogeneous)")
    parser.add_argument("--distortion-terms", type=int, metavar="q",
                        help="radial, refine: the number q of kappa terms (radial 1..3, refine 0..3; default 2)")
    parser.add_argument("--center", nargs=2, type=float, metavar=("U", "V"),
                        help="radial: the distortion centre in pixels (instead of --center-from)")
    parser.add_argument("--center-from", choices=("image", "linear"),
                        help="radial: the distortion centre is the image centre (default) or the homogeneous "
                             "estimate's (u0, v0)")
    parser.add_argument("--normalize", action="store_true",
                        help="homogeneous, m34, radial: Hartley-normalize points and pixels before the linear solve")


def run(args: argparse.Namespace) -> int:
    from calib.errors import CalibError

    from .report import format_report

    pf = read_points(args.file)
    width, height = args.image_size
    if width <= 0 or height <= 0:
        raise CalibError(f"--image-size must be two positive pixel counts W H, got {width} {height}")
    pixels = pixels_in_axes(pf.pixels_px, height, args.image_axes)
    options = {}  # only what was given: a method rejects options it does not take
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
    derivation = solve(args.method, pf.points_world_mm, pixels, labels=pf.labels, image_size_px=(width, height),
                       **options)
    if args.json:
        out = derivation.summary()
        out["image_axes"] = args.image_axes
        print(json.dumps(out, indent=2))
    else:
        print(format_report(derivation, source=pf.source, image_axes=args.image_axes))
    return 0
