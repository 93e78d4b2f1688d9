"""``calib-lab bench``: time the methods (and whatever else registers a section) and print figures
and ratios.

Sections are listed in :data:`app.bench.SECTIONS`; ``--only NAME[,NAME]``
runs some of them. ``--json`` prints one object,
``{"results": [{"section", "case", "n", "ratio", ...}, ...], ...}``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys

from calib.errors import CalibError


def add_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of the table")
    parser.add_argument("--only", metavar="NAME[,NAME]",
                        help="run only these sections (default: all)")
    parser.add_argument("--quick", action="store_true",
                        help="fewer sizes and repeats: a few seconds")
    parser.add_argument("--soak-seconds", type=float, metavar="S",
                        help="the soak's length (default 360; the memory slope is fitted after "
                             "min(60, S/2) s)")


def _sections(only: str | None) -> list[str]:
    from app.bench import SECTIONS

    if only is None:
        return list(SECTIONS)
    names = [name.strip() for name in only.split(",") if name.strip()]
    unknown = [name for name in names if name not in SECTIONS]
    if unknown or not names:
        raise CalibError(f"unknown bench section {', '.join(map(repr, unknown)) or repr(only)}; "
                         f"choose from {', '.join(SECTIONS)}")
    return names


def _cell(key: str, value) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    if key.endswith("_s"):
        return f"{value * 1e3:.3f}"  # shown in ms
    if key == "ratio" or key.startswith("ratio_"):
        return f"{value:.2f}x"
    if isinstance(value, int):
        return f"{value:,}"
    return f"{value:.3g}"


def format_table(rows: list[dict]) -> str:
    """One table per section: columns in the order they first appear; times in ms."""
    out = []
    for section in dict.fromkeys(r["section"] for r in rows):
        mine = [r for r in rows if r["section"] == section]
        keys = [k for k in dict.fromkeys(k for r in mine for k in r) if k != "section"]
        header = [k[:-2] + "_ms" if k.endswith("_s") else k for k in keys]
        cells = [[_cell(k, r.get(k, "")) for k in keys] for r in mine]
        widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(header)]
        out.append(f"[{section}]")
        out.append("  ".join(h.rjust(w) for h, w in zip(header, widths)))
        out.extend("  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells)
        out.append("")
    return "\n".join(out).rstrip()


def _cpu_model() -> str:
    """The processor's name as the kernel gives it (Linux), else the platform's: the figures depend
    on it."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from app.bench import SECTIONS

    names = _sections(args.only)
    soak_s = getattr(args, "soak_seconds", None)
    if soak_s is not None and not 10.0 <= soak_s <= 3600.0:
        raise CalibError(f"--soak-seconds must lie in 10..3600, got {soak_s:g}")
    rows = []
    # What the sections' servers print (viser's banner, "Server stopped") goes to stderr: stdout is
    # the table, or with --json exactly one JSON object.
    with contextlib.redirect_stdout(sys.stderr):
        for name in names:
            options = {"duration_s": soak_s} if name == "soak" and soak_s is not None else {}
            rows.extend({"section": name, **row}
                        for row in SECTIONS[name](bool(args.quick), **options))
    if args.json:
        print(json.dumps({"results": rows, "sections": names, "quick": bool(args.quick),
                          "machine": {"python": platform.python_version(), "numpy": np.__version__,
                                      "cpus": os.cpu_count(), "cpu": _cpu_model()}}, indent=2))
    else:
        print(format_table(rows))
        print("\nratio = reference time / ours (above 1: ours is faster); times are medians, in ms")
    return 0
