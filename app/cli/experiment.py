"""``calib-lab experiment``: Monte Carlo bias and spread of every method versus the pixel noise.

Thin: parse, call :func:`calib.experiment.run_experiment`, print the table,
write the PNG / CSV asked for.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None


def _names(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def add_parser(parser: argparse.ArgumentParser) -> None:
    from calib.experiment import DEFAULT_NOISE_PX, DEFAULT_TRIALS
    from scenes import DEFAULT_SCENE

    parser.add_argument("--trials", type=int, default=DEFAULT_TRIALS, help="noise draws per level (default %(default)s)")
    parser.add_argument("--noise", type=_floats, default=list(DEFAULT_NOISE_PX), metavar="LIST",
                        help="noise levels, px per coordinate, comma-separated (default "
                             + ",".join(f"{x:g}" for x in DEFAULT_NOISE_PX) + ")")
    parser.add_argument("--scene", default=DEFAULT_SCENE, help="rig and its default camera (default %(default)s)")
    parser.add_argument("--method", type=_names, default=None, metavar="LIST",
                        help="methods, comma-separated (default: homogeneous,m34,refine and radial if present)")
    parser.add_argument("--out", action="append", default=[], metavar="FILE.png|FILE.csv",
                        help="write the plot (.png) or the table (.csv); may be given twice")
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise (default %(default)s)")
    parser.add_argument("--kappa", type=_floats, default=[], metavar="LIST",
                        help="give the scene's camera radial distortion kappa1[,kappa2,...] (eq. 17)")
    parser.add_argument("--distortion-terms", type=int, default=None, metavar="q",
                        help="refine's number of kappa terms (default: as many as --kappa)")
    parser.add_argument("--fix", type=_names, default=[], metavar="NAME,...",
                        help="parameters refine holds fixed, e.g. theta")


def run(args: argparse.Namespace) -> int:
    from calib.errors import CalibError
    from calib.experiment import format_table, run_experiment, scene_camera, write_csv
    from scenes import load_scene

    outputs = [Path(p) for p in args.out]
    for path in outputs:
        if path.suffix.lower() not in (".png", ".csv"):
            raise CalibError(f"--out {path}: the file must end in .png (the plot) or .csv (the table)")
    rig = load_scene(args.scene)
    if len(args.kappa) > 3:
        raise CalibError(f"--kappa: the lecture's model has at most three terms (q <= 3), got {len(args.kappa)}")
    camera = scene_camera(rig, kappa=args.kappa)
    result = run_experiment(camera, rig.points_world_mm, noise_px=args.noise, trials=args.trials,
                            methods=args.method, seed=args.seed, distortion_terms=args.distortion_terms,
                            fix=tuple(args.fix), scene=rig.name)
    for path in outputs:  # files first: a closed pipe on the table must not lose them
        try:
            if path.suffix.lower() == ".png":
                from calib.plot import experiment_figure_png

                path.write_bytes(experiment_figure_png(result))
            else:
                write_csv(result, path)
        except OSError as exc:
            raise CalibError(f"--out {path}: cannot write ({exc.strerror})") from None
    print(format_table(result))
    for path in outputs:
        print(f"wrote {path}")
    return 0
