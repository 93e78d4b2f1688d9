"""``calib-lab detect PHOTO``: find a rig's dots in a photograph and write them as a points file.

Thin: :func:`calib.photo.imagefile.read_photo_grey` (its size bounded from the header before it
is decoded), :func:`calib.photo.detect_dots` (the sub-pixel
centroids, each refused blob with its reason), :func:`calib.photo.match_dots`
(each detection paired with the rig point predicted nearest by a camera guess,
refitted to the pairs and matched again), then the matched pairs as ``X Y Z u v``
lines (:func:`calib.pointsfile.format_points`), which ``calib-lab solve`` reads:

    calib-lab render --scene two-faces --kappa -0.2 --out photo.png
    calib-lab detect photo.png --scene two-faces --out points.csv
    calib-lab solve points.csv --method refine

The guess takes the same camera options as ``calib-lab render`` (default: the
scene's own camera); the image size is the photo's.
"""

from __future__ import annotations

import argparse
import re
from collections import Counter
from pathlib import Path

from .numbers import whole
from .render import add_camera_options, camera_from_args

__all__ = ["add_parser", "run"]

# How many refused blobs and missed dots are listed one by one (all are counted by reason).
_LISTED = 8


def add_parser(parser: argparse.ArgumentParser) -> None:
    from scenes import DEFAULT_SCENE

    parser.add_argument("photo", help="the photograph (a grey or colour image file, "
                                      "e.g. calib-lab render's PNG)")
    parser.add_argument("--scene", default=DEFAULT_SCENE,
                        help="the rig photographed (default %(default)s)")
    parser.add_argument("--out", required=True, metavar="FILE",
                        help="the matched points, 'X Y Z u v' a line")
    parser.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    parser.add_argument("--polarity", choices=("dark", "bright"), default="dark",
                        help="dark dots on bright plates (default), or the reverse")
    parser.add_argument("--refit-rounds", type=whole(0, 20), default=3,
                        help="refit the guess to the pairs and match again, at most this often "
                             "(default 3)")
    add_camera_options(parser, "the camera guess (for the matching)")


def _by_reason(reasons: list[str]) -> str:
    """'3 too small, 1 not an ellipse': counts by kind (a reason less its figures after ':' or in
    brackets)."""
    kinds = Counter(re.sub(r"\s*\(.*?\)", "", r.split(":")[0]) for r in reasons)
    return ", ".join(f"{n} {kind}" for kind, n in kinds.most_common())


def run(args: argparse.Namespace) -> int:
    from calib.errors import CalibError
    from calib.photo import detect_dots, match_dots
    from calib.pointsfile import format_points

    from calib.photo.imagefile import read_photo_grey
    from calib.textfile import check_output_file, write_output_file

    check_output_file(args.out, "points", overwrite=args.force)
    path = Path(args.photo)
    image = read_photo_grey(path)
    height, width = image.shape
    rig, guess = camera_from_args(args, (width, height))
    centroids, info = detect_dots(image, polarity=args.polarity)
    matching = match_dots(centroids, rig.points_world_mm, guess, normals_world=rig.normals_world,
                          refit_rounds=args.refit_rounds)
    matched, pixels = matching.by_point(centroids)
    points = rig.points_world_mm[matched]
    print(f"{path.name}: {width} x {height} px; {len(centroids)} dots found, "
          f"{len(info.rejected)} blobs rejected; "
          f"{len(points)} of the {len(rig.points_world_mm)} points of scene {rig.name} matched "
          f"(gate {matching.gate_px:.1f} px, {matching.rounds} refit(s) of the guess)")
    if info.rejected:
        print(f"rejected: {_by_reason([r.reason for r in info.rejected])}")
        for r in info.rejected[:_LISTED]:
            print(f"  blob at ({r.centroid_px[0]:.1f}, {r.centroid_px[1]:.1f}), "
                  f"area {r.area_px:.0f} px: {r.reason}")
    if matching.missed:
        print(f"missed: {_by_reason([reason for _, reason in matching.missed])}")
        for i, reason in matching.missed[:_LISTED]:
            print(f"  point {i} {tuple(float(x) for x in rig.points_world_mm[i])}: {reason}")
    if matching.unmatched:
        print(f"found but not matched: {_by_reason([reason for _, reason in matching.unmatched])}")
        for k, reason in matching.unmatched[:_LISTED]:
            print(f"  dot at ({centroids[k, 0]:.1f}, {centroids[k, 1]:.1f}): {reason}")
    if not len(points):
        raise CalibError(f"{path.name}: no dot matched a rig point "
                         "(is --scene right? the camera guess?)")
    write_output_file(args.out, format_points(points, pixels), "points", overwrite=args.force)
    print(f"wrote {args.out}: {len(points)} points (X Y Z u v); "
          f"calibrate with: calib-lab solve {args.out} "
          "--method refine")
    return 0
