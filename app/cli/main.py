"""``calib-lab``: the console entry point.

Subcommands live in their own modules (``app/cli/<name>.py``), each with
``add_parser(subparsers)`` and ``run(args) -> int``; they are imported only
when used, so that ``calib-lab solve`` never loads the browser lab.
A :class:`calib.errors.CalibError` becomes ``error: <message>`` on stderr and
exit status 2; no traceback reaches a user. The library names the parameter
at fault (``CalibError.parameter``, e.g. ``distortion_terms``); :data:`FLAGS`
says which flag that is here, and the line reads
``error: --distortion-terms: <message>``.
"""

from __future__ import annotations

import os

# Every solve here is small (12 x 12 eigenproblems, n x 12 products, many at once
# in the lab's per-browser workers): OpenBLAS's own threads only fight over the
# two cores (measured 10-40x slower on a busy machine). Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import sys  # noqa: E402

from calib.errors import CalibError  # noqa: E402

SUBCOMMANDS = {
    "serve": "start the browser lab (the default)",
    "solve": "calibrate from a points file (X Y Z u v a line)",
    "solve-board": "calibrate from photographs of a flat board in several poses (Zhang)",
    "bench": "time the methods (and the lab) and print figures and ratios",
    "experiment": "Monte Carlo: bias and spread of every method versus noise",
    "homework": "generate, key, check and grade the lecture's homework",
    "lessons": "list the guided lessons (open one with serve --lesson NAME)",
    "render": "a synthetic photograph of a scene's rig as a camera sees it (PNG)",
    "detect": "find a rig's dots in a photograph and write them as a points file",
}


# The library's parameter names -> this command line's flags (one table for every subcommand).
FLAGS: dict[str, str] = {
    "method": "--method", "methods": "--method",
    "distortion_terms": "--distortion-terms",
    "center": "--center", "center_from": "--center-from",
    "fix": "--fix", "start": "--start", "normalize": "--normalize",
    "image_size_px": "--image-size", "image_axes": "--image-axes",
    "noise_px": "--noise", "trials": "--trials", "kappa": "--kappa", "scene": "--scene",
    "seed": "--seed",
    "kind": "--kind", "radial_center": "--radial-center",
    "lesson": "--lesson",
    "loss": "--loss", "loss_scale_px": "--loss-scale", "circle_radius_mm": "--circle-radius",
    "normals_world": "--normals", "mirror_world": "--mirror-world", "delimiter": "--delimiter",
    "columns": "--columns",
    "board": "--board", "square": "--square",
    "blur_px": "--blur", "dot_radius_mm": "--radius", "polarity": "--polarity",
}


def error_line(exc: CalibError) -> str:
    """``error: --flag: message`` for an error about a parameter with a flag, else
    ``error: message``."""
    flag = FLAGS.get(exc.parameter or "")
    return f"error: {flag}: {exc}" if flag else f"error: {exc}"


def _module(command: str) -> str:
    """The module of a subcommand: ``solve-board`` lives in ``app/cli/solve_board.py``."""
    return command.replace("-", "_")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, as for every bad input
        self.exit(2, f"error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="calib-lab",
                     description="Calib Lab: linear camera calibration from a known 3D rig.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    for name, help_text in SUBCOMMANDS.items():
        module = importlib.import_module(f"app.cli.{_module(name)}")
        module.add_parser(sub.add_parser(name, help=help_text, description=help_text))
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    try:
        args = parser.parse_args(argv or ["serve"])
    except SystemExit as exc:  # a bad option has had its one line (status 2); --help its text (0)
        return int(exc.code or 0)
    module = importlib.import_module(f"app.cli.{_module(args.command)}")
    try:
        return int(module.run(args) or 0)
    except CalibError as exc:
        print(error_line(exc), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
