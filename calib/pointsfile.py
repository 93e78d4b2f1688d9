"""Reading and writing correspondence files: one ``X Y Z u v`` a line, as people have them.

X, Y, Z in mm (world frame), u, v in pixels (see :mod:`calib.conventions` for
the image axes). What a file may look like:

- values separated by white space, commas, semicolons or tabs: detected from the
  first data line, or given (``delimiter``); with semicolons a decimal comma
  (``1,5``, a European spreadsheet's export) is read as a decimal point;
- ``#`` starts a comment; blank lines, and lines of separators only (a spreadsheet's
  ``,,,,,``), are skipped; a UTF-8 byte-order mark and Windows line endings are accepted;
- fields may be quoted (``"1.5"``, a spreadsheet's CSV);
- an optional header line naming the columns, in any order and any case
  (``X, Y, Z, u, v``; a unit suffix such as ``X_mm`` or ``u_px`` is allowed; quoted names;
  also as a comment before the data, ``# X_mm,Y_mm,Z_mm,u_px,v_px``, as the Oulu file has it);
- a comment stating the image size, ``# image size: 3000 x 3000`` (the writer puts one);
- more than five columns (e.g. a stereo pair ``X Y Z u1 v1 u2 v2``): ``columns``
  picks five, by number (counting from 1) or by header name.

Every refusal names the line and says what was expected.

>>> pf = parse_points("x;y;z;u;v\\n0;0;0;384,5;288\\n")
>>> pf.pixels_px.tolist()
[[384.5, 288.0]]
>>> stereo = "X Y Z u1 v1 u2 v2\\n1 2 3 4 5 6 7\\n"
>>> parse_points(stereo, columns=("X", "Y", "Z", "u2", "v2")).pixels_px.tolist()
[[6.0, 7.0]]
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import CalibError
from .textfile import read_text_file
from .validate import MAX_ABS_COORD

__all__ = [
    "PointsFile",
    "parse_points",
    "read_points",
    "read_normals",
    "format_points",
    "image_size_for",
    "outside_image",
    "DELIMITERS",
    "COLUMNS",
    "DEFAULT_IMAGE_SIZE_PX",
]

COLUMNS = ("X", "Y", "Z", "u", "v")
# Name -> the separator it stands for; "auto" detects one from the first data line.
DELIMITERS = {"auto": None, "space": " ", "comma": ",", "semicolon": ";", "tab": "\t"}
_WHITE_OR_COMMA = re.compile(r"[,\s]+")
# A number as a points file writes it. Python's float() also takes "1_0", "0x" is refused by both;
# the strict form keeps a typo from being read as another number. Possessive quantifiers (++, *+)
# never give back what they took: linear in a field's length (``\d+\.?\d*`` was quadratic on a
# long run of digits ending in a letter, a 2 MB upload's worth of work for hours).
_NUMBER = re.compile(
    r"[+-]?+(?:\d++(?:\.\d*+)?+|\.\d++)(?:[eE][+-]?+\d++)?+"
    r"|[+-]?+(?:nan|inf|infinity)",
    re.IGNORECASE,
)
# '# image size: W x H' (also 'image_size = W, H'); only a comment's first characters are searched.
_IMAGE_SIZE = re.compile(
    r"image[ _-]?size\s?[:=]?\s?(\d{1,6})\s?[x\u00d7,]?\s?(\d{1,6})", re.IGNORECASE
)
_IMAGE_SIZE_SEARCHED = 120
# The lecture's example camera (Figure 1.17): the size taken where a file says none and its
# points fit.
DEFAULT_IMAGE_SIZE_PX = (768, 576)
_HEADER_NAME = re.compile(r"^([a-z]+\d*)(?:[_ ]?\(?(?:mm|px|pixels?|m)\)?)?$", re.IGNORECASE)


@dataclass(frozen=True, eq=False)
class PointsFile:
    """Correspondences read from a file, with their line numbers for messages."""

    points_world_mm: np.ndarray
    pixels_px: np.ndarray
    line_numbers: tuple[int, ...]
    source: str
    image_size_px: tuple[int, int] | None = None  # as a comment of the file states it

    @property
    def labels(self) -> list[str]:
        return [f"{self.source} line {n}" for n in self.line_numbers]


def _detect(body: str) -> str | None:
    """The separator of a data line: semicolon or tab when present, else commas and white space."""
    for sep in (";", "\t"):
        if sep in body:
            return sep
    return None


def _unquote(field: str) -> str:
    """A field without the double or single quotes a spreadsheet's CSV puts around it."""
    if len(field) >= 2 and field[0] == field[-1] and field[0] in "\"'":
        return field[1:-1].strip()
    return field


def _split(body: str, sep: str | None) -> list[str]:
    if sep is None or sep in (",", " "):
        return [_unquote(f) for f in _WHITE_OR_COMMA.split(body) if f]
    fields = [_unquote(f.strip()) for f in body.split(sep)]
    if fields and fields[-1] == "":
        fields.pop()  # a trailing separator
    if sep == ";":  # a semicolon file may write decimal commas
        fields = [f.replace(",", ".") if "." not in f else f for f in fields]
    return fields


def _number(field: str) -> float | None:
    return float(field) if _NUMBER.fullmatch(field) else None


def _header(fields: list[str]) -> list[str] | None:
    """The column names of a header line (lower-cased, units dropped), or None if it is not one.

    A header names X, Y and Z and at least one u and one v column (``u``, ``u1``, ``u_px``).
    """
    names = []
    for f in fields:
        m = _HEADER_NAME.match(f.strip())
        if m is None:
            return None
        names.append(m.group(1).lower())
    has = set(names)
    if (
        {"x", "y", "z"} <= has
        and any(n.startswith("u") for n in has)
        and any(n.startswith("v") for n in has)
    ):
        return names
    return None


def _pick(columns, header: list[str] | None, width: int, where: str) -> list[int]:
    """Indices (from 0) of the X, Y, Z, u, v columns."""
    if columns is None:
        if header is not None and {"x", "y", "z", "u", "v"} <= set(header):
            return [header.index(c) for c in ("x", "y", "z", "u", "v")]
        if width != 5:
            hint = (
                " (with more columns, name them in a header line X Y Z u v, or pick five: the "
                "command line's --columns)"
                if width > 5
                else ""
            )
            raise CalibError(f"{where}: expected 5 numbers X Y Z u v, got {width}{hint}")
        return list(range(5))
    columns = list(columns)
    if len(columns) != 5:
        raise CalibError(
            f"columns must name five columns (X Y Z u v), got {len(columns)}", parameter="columns"
        )
    out = []
    for c in columns:
        if isinstance(c, str) and not c.strip().isdigit():
            if header is None or c.strip().lower() not in header:
                known = ", ".join(header) if header else "none: the file has no header"
                raise CalibError(
                    f"no column named {c!r} (the header's names: {known})", parameter="columns"
                )
            out.append(header.index(c.strip().lower()))
        else:
            k = int(c)
            if not 1 <= k <= width:
                raise CalibError(
                    f"column {k} does not exist: the lines have {width} (columns count from 1)",
                    parameter="columns",
                )
            out.append(k - 1)
    return out


def parse_points(
    text: str,
    source: str = "input",
    max_points: int | None = None,
    *,
    delimiter: str = "auto",
    columns: Sequence[int | str] | None = None,
) -> PointsFile:
    """Parse ``X Y Z u v`` lines (see the module's docstring for the forms accepted).

    Parameters
    ----------
    text : str
    source : str
        The file's name, for messages and labels.
    max_points : int, optional
        Refuse more points than this.
    delimiter : {"auto", "space", "comma", "semicolon", "tab"}
    columns : sequence of 5 int or str, optional
        The X, Y, Z, u, v columns by number (from 1) or by header name.

    Raises
    ------
    CalibError
        Naming the line of a malformed, non-finite or absurdly large entry, an
        empty file, or more than ``max_points`` points.
    """
    if delimiter not in DELIMITERS:
        raise CalibError(
            f"delimiter must be one of {', '.join(DELIMITERS)}, got {delimiter!r}",
            parameter="delimiter",
        )
    sep = DELIMITERS[delimiter]
    text = text.removeprefix("\ufeff")
    rows, lines = [], []
    image_size: tuple[int, int] | None = None
    header: list[str] | None = None
    picked: list[int] | None = None
    for number, line in enumerate(text.splitlines(), start=1):
        body, _, comment = line.partition("#")
        body = body.strip()
        stated = _IMAGE_SIZE.search(comment[:_IMAGE_SIZE_SEARCHED]) if comment else None
        if stated is not None and image_size is None:
            image_size = (int(stated.group(1)), int(stated.group(2)))
            if min(image_size) < 1:
                raise CalibError(
                    f"{source} line {number}: the image size must be two positive pixel "
                    f"counts W x H, got {image_size[0]} x {image_size[1]}"
                )
        if not body and picked is None and header is None and comment.strip():
            header = _header(_split(comment.strip(), _detect(comment)))  # '# X_mm,Y_mm,...'
            continue
        if delimiter == "auto" and picked is None and header is None:
            sep = _detect(body)
        fields = _split(body, sep)
        if not fields or not any(fields):
            continue  # blank, or separators only (',,,,,')
        where = f"{source} line {number}"
        values = [_number(f) for f in fields]
        if picked is None and header is None and all(v is None for v in values):
            header = _header(fields)
            if header is not None:
                continue
        if picked is None:
            picked = _pick(columns, header, len(fields), where)
        width = len(header) if header is not None else 5
        if columns is None and len(fields) != width:
            hint = (
                " (semicolons here, but the first data line set another separator)"
                if ";" in body
                else ""
            )
            names = "X Y Z u v" if width == 5 else "the header's " + " ".join(header)
            raise CalibError(
                f"{where}: expected {width} numbers {names}, got {len(fields)}: {body[:60]!r}{hint}"
            )
        if len(fields) <= max(picked):
            raise CalibError(
                f"{where}: expected at least {max(picked) + 1} values (the columns picked for "
                f"X Y Z u v), got {len(fields)}: {body[:60]!r}"
            )
        bad = next((f for f, v in zip(fields, values) if v is None), None)
        if bad is not None:
            hint = (
                " (the values look separated by semicolons: give the delimiter)"
                if ";" in bad
                else ""
            )
            raise CalibError(f"{where}: {bad[:30]!r} is not a number{hint}")
        row = [values[k] for k in picked]
        if not np.all(np.isfinite(row)):
            raise CalibError(f"{where}: non-finite value (NaN or infinity)")
        if max(abs(x) for x in row) > MAX_ABS_COORD:
            raise CalibError(
                f"{where}: a coordinate beyond {MAX_ABS_COORD:g} (mm or px): no rig or image "
                "is that large"
            )
        rows.append(row)
        lines.append(number)
        if max_points is not None and len(rows) > max_points:
            raise CalibError(
                f"{source}: more than {max_points} points; the limit keeps the lab responsive"
            )
    if not rows:
        raise CalibError(f"{source}: no points found (expected lines 'X Y Z u v')")
    data = np.array(rows)
    return PointsFile(data[:, :3], data[:, 3:], tuple(lines), source, image_size)


def read_points(
    path: str | Path,
    max_points: int | None = None,
    *,
    delimiter: str = "auto",
    columns: Sequence[int | str] | None = None,
) -> PointsFile:
    """Read a points file (see :func:`parse_points`)."""
    text = read_text_file(path, "points")
    return parse_points(
        text, source=Path(path).name, max_points=max_points, delimiter=delimiter, columns=columns
    )


def read_normals(path: str | Path, n_points: int) -> np.ndarray:
    """One plate normal 'nx ny nz' a line (the points file's separators and comments; a header
    is skipped).

    Raises
    ------
    CalibError
        Naming the line of a malformed or zero normal, or a count unequal to the points'.
    """
    rows = []
    name = str(path)
    for number, line in enumerate(
        read_text_file(path, "normals").removeprefix("\ufeff").splitlines(), start=1
    ):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        values = [_number(f) for f in _split(body, _detect(body))]
        if not rows and all(v is None for v in values):
            continue  # a header naming the columns
        if len(values) != 3 or any(v is None for v in values):
            raise CalibError(
                f"{name} line {number}: expected 3 numbers nx ny nz, got {body[:60]!r}",
                parameter="normals_world",
            )
        if not (np.all(np.isfinite(values)) and np.linalg.norm(values) > 0):
            raise CalibError(
                f"{name} line {number}: a normal must be finite and not zero",
                parameter="normals_world",
            )
        rows.append(values)
    if len(rows) != n_points:
        raise CalibError(
            f"{name}: {len(rows)} normals for {n_points} points (one a line, in the points' order)",
            parameter="normals_world",
        )
    return np.array(rows, dtype=float)


def image_size_for(
    pixels_px: np.ndarray, stated: tuple[int, int] | None = None
) -> tuple[tuple[int, int], str]:
    """The image size (W, H) in pixels for data that may not say it, and where it came from.

    ``stated`` (the file's comment, or the user's) wins; otherwise the lecture's
    768 x 576 where every point lies inside it; otherwise the points' extent,
    rounded up to a multiple of 8 pixels.

    Returns
    -------
    size : (int, int)
    source : {"stated", "default", "extent"}

    >>> image_size_for(np.array([[10.0, 20.0], [2999.5, 2000.0]]))
    ((3000, 2008), 'extent')
    """
    if stated is not None:
        return (int(stated[0]), int(stated[1])), "stated"
    uv = np.asarray(pixels_px, dtype=float)
    w, h = DEFAULT_IMAGE_SIZE_PX
    finite = uv[np.all(np.isfinite(uv), axis=1)]
    if finite.size == 0 or (
        finite.min() >= 0 and finite[:, 0].max() < w and finite[:, 1].max() < h
    ):
        return DEFAULT_IMAGE_SIZE_PX, "default"
    extent = np.maximum(np.floor(finite.max(axis=0)) + 1, 1)  # the last pixel column and row
    return (int(-(-extent[0] // 8) * 8), int(-(-extent[1] // 8) * 8)), "extent"


def outside_image(pixels_px: np.ndarray, image_size_px: tuple[int, int]) -> np.ndarray:
    """Which pixels lie outside ``[0, W) x [0, H)`` (a boolean per point)."""
    uv = np.asarray(pixels_px, dtype=float)
    w, h = image_size_px
    return ~((uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h))


def format_points(
    points_world_mm: np.ndarray, pixels_px: np.ndarray, image_size_px: tuple[int, int] | None = None
) -> str:
    """The inverse of :func:`parse_points`: a header, a line a point, the image size if given."""
    lines = (
        [] if image_size_px is None else [f"# image size: {image_size_px[0]} x {image_size_px[1]}"]
    )
    lines += ["# X_mm Y_mm Z_mm u_px v_px"]
    lines += [
        " ".join(f"{x:.9g}" for x in row) for row in np.column_stack([points_world_mm, pixels_px])
    ]
    return "\n".join(lines) + "\n"
