"""Reading and writing correspondence files: one ``X Y Z u v`` a line.

Values are separated by white space or commas; ``#`` starts a comment; blank
lines are skipped. X, Y, Z in mm (world frame), u, v in pixels (see
:mod:`calib.conventions` for the image axes).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import CalibError
from .textfile import read_text_file

__all__ = ["PointsFile", "parse_points", "read_points", "format_points"]

_SPLIT = re.compile(r"[,\s]+")


@dataclass(frozen=True, eq=False)
class PointsFile:
    """Correspondences read from a file, with their line numbers for messages."""

    points_world_mm: np.ndarray
    pixels_px: np.ndarray
    line_numbers: tuple[int, ...]
    source: str

    @property
    def labels(self) -> list[str]:
        return [f"{self.source} line {n}" for n in self.line_numbers]


def parse_points(text: str, source: str = "input", max_points: int | None = None) -> PointsFile:
    """Parse ``X Y Z u v`` lines.

    Raises
    ------
    CalibError
        Naming the line of a malformed or non-finite entry, an empty file, or
        more than ``max_points`` points.
    """
    rows, lines = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        fields = [f for f in _SPLIT.split(body) if f]
        if len(fields) != 5:
            raise CalibError(f"{source} line {number}: expected 5 numbers X Y Z u v, got {len(fields)}: {body[:60]!r}")
        try:
            values = [float(f) for f in fields]
        except ValueError:
            bad = next(f for f in fields if not _is_float(f))
            raise CalibError(f"{source} line {number}: {bad[:30]!r} is not a number") from None
        if not np.all(np.isfinite(values)):
            raise CalibError(f"{source} line {number}: non-finite value (NaN or infinity)")
        rows.append(values)
        lines.append(number)
        if max_points is not None and len(rows) > max_points:
            raise CalibError(f"{source}: more than {max_points} points; the limit keeps the lab responsive")
    if not rows:
        raise CalibError(f"{source}: no points found (expected lines 'X Y Z u v')")
    data = np.array(rows)
    return PointsFile(data[:, :3], data[:, 3:], tuple(lines), source)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_points(path: str | Path, max_points: int | None = None) -> PointsFile:
    """Read a points file (see :func:`parse_points`)."""
    text = read_text_file(path, "points")
    return parse_points(text, source=Path(path).name, max_points=max_points)


def format_points(points_world_mm: np.ndarray, pixels_px: np.ndarray) -> str:
    """The inverse of :func:`parse_points`: a header and one line a point."""
    lines = ["# X_mm Y_mm Z_mm u_px v_px"]
    lines += [" ".join(f"{x:.9g}" for x in row) for row in np.column_stack([points_world_mm, pixels_px])]
    return "\n".join(lines) + "\n"
