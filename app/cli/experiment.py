"""``calib-lab experiment``: Monte Carlo bias and spread of every method versus the pixel noise.

Thin: parse, call :func:`calib.study.run_experiment`, print the table,
write the PNG / CSV asked for. A library error naming one of
``run_experiment``'s parameters is shown with the flag that set it
(:data:`app.cli.main.FLAGS`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .numbers import SEED, reals, whole
from .render import checked_kappa


def _names(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def _center(text: str):
    """A name, or U,V as numbers; run_experiment judges either (its error names --radial-center)."""
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError:
        return text


def add_parser(parser: argparse.ArgumentParser) -> None:
    from calib.study import DEFAULT_NOISE_PX, DEFAULT_TRIALS, METHODS
    from scenes import DEFAULT_SCENE

    parser.add_argument("--trials", type=whole(), default=DEFAULT_TRIALS,
                        help="noise draws per level (default %(default)s)")
    parser.add_argument("--noise", type=reals(max_items=50), default=list(DEFAULT_NOISE_PX),
                        metavar="LIST",
                        help="noise levels, px per coordinate, comma-separated (default "
                             + ",".join(f"{x:g}" for x in DEFAULT_NOISE_PX) + ")")
    parser.add_argument("--scene", default=DEFAULT_SCENE,
                        help="rig and its default camera (default %(default)s)")
    parser.add_argument("--method", type=_names, default=None, metavar="LIST",
                        help=f"methods, comma-separated (default: {','.join(METHODS)})")
    parser.add_argument("--out", action="append", default=[], metavar="FILE.png|FILE.csv",
                        help="write the plot (.png) or the table (.csv); may be given twice")
    parser.add_argument("--force", action="store_true", help="overwrite an --out file that exists")
    parser.add_argument("--seed", type=SEED, default=0,
                        help="seed of the noise (default %(default)s)")
    parser.add_argument("--kappa", type=reals(), default=[], metavar="LIST",
                        help="give the scene's camera radial distortion "
                             "kappa1[,kappa2,...] (eq. 17)")
    parser.add_argument("--distortion-terms", type=int, default=None, metavar="q",
                        help="refine's and radial's number of kappa terms (default: "
                             "as many as --kappa)")
    parser.add_argument("--fix", type=_names, default=[], metavar="NAME,...",
                        help="parameters refine holds fixed, e.g. theta")
    parser.add_argument("--radial-center", type=_center, default="image",
                        metavar="image|principal-point|U,V",
                        help="the radial method's distortion center: the image center (default), "
                             "the true principal point, or U,V in pixels")


def run(args: argparse.Namespace) -> int:
    from calib.errors import CalibError
    from calib.study import format_table, run_experiment, to_csv
    from calib.textfile import check_output_file, write_output_file
    from scenes import load_scene

    outputs = [Path(p) for p in args.out]
    for path in outputs:
        if path.suffix.lower() not in (".png", ".csv"):
            raise CalibError(f"--out {path}: the file must end in "
                             ".png (the plot) or .csv (the table)")
        check_output_file(path, "experiment", overwrite=args.force)
    if len({p.resolve() for p in outputs}) < len(outputs):
        raise CalibError("--out names the same file twice")
    rig = load_scene(args.scene)
    camera = rig.default_camera(kappa=checked_kappa(args.kappa))
    result = run_experiment(camera, rig.points_world_mm, noise_px=args.noise, trials=args.trials,
                            methods=args.method, seed=args.seed,
                            distortion_terms=args.distortion_terms,
                            fix=tuple(args.fix), radial_center=args.radial_center, scene=rig.name)
    for path in outputs:  # files first: a closed pipe on the table must not lose them
        if path.suffix.lower() == ".png":
            from calib.study.plot import experiment_figure_png

            write_output_file(path, experiment_figure_png(result), "plot", overwrite=args.force)
        else:
            write_output_file(path, to_csv(result), "table", overwrite=args.force)
    print(format_table(result))
    for path in outputs:
        print(f"wrote {path}")
    return 0
