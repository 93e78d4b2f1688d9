"""``calib-lab experiment``: not built yet."""

from __future__ import annotations

import argparse


def add_parser(parser: argparse.ArgumentParser) -> None:
    pass


def run(args: argparse.Namespace) -> int:
    from calib.errors import CalibError

    raise CalibError("'calib-lab experiment' is not built yet")
