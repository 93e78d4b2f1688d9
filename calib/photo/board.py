"""A flat board's corners (or dots) in photographs, found by OpenCV, for Zhang's method.

Each photograph is bounded in bytes and in pixels before it is decoded
(:func:`calib.photo.imagefile.decode_photo_grey`: a small file declaring
30000 x 30000 is refused from its header). Then, for a chessboard,
``cv2.findChessboardCorners`` and ``cv2.cornerSubPix`` (an 11 x 11 half-window, as
OpenCV's calibration sample); for a grid of dots, ``cv2.findCirclesGrid``
(symmetric or asymmetric). A photograph where the board is not found, or that
cannot be read, is a :class:`BoardView` with its reason: it is named and left
out, never fatal.

The board's points come in the detector's order (:func:`board_points_for`),
row by row, X along a row, Z = 0: the order of :func:`calib.methods.zhang.board_points`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pathlib import Path

from ..errors import CalibError
from ..methods import zhang
from ..methods.zhang import board_points
from ..textfile import read_file_bytes
from .imagefile import MAX_PHOTO_BYTES, decode_photo_grey

__all__ = ["BoardView", "find_board", "detect_views", "read_views", "solve_views",
           "board_points_for", "parse_pattern",
           "KINDS", "SUBPIX_WINDOW", "SUBPIX_CRITERIA"]

KINDS = ("chessboard", "circles", "acircles")
SUBPIX_WINDOW = (11, 11)  # half-size, as OpenCV's sample (a 23 x 23 window)
SUBPIX_CRITERIA = (30, 0.001)  # at most 30 iterations, or a move below 0.001 px


@dataclass(frozen=True, eq=False)
class BoardView:
    """One photograph: its name, size, and the board's pixels, or why there are none.

    Attributes
    ----------
    name : str
    size_px : (int, int) or None
        Width and height (None when it could not be read).
    corners_px : (n, 2) ndarray or None
        In :func:`board_points_for`'s order.
    reason : str
        Empty when found; else why the view is left out, in one line.
    """

    name: str
    size_px: tuple[int, int] | None
    corners_px: np.ndarray | None
    reason: str = ""

    @property
    def found(self) -> bool:
        return self.corners_px is not None


def parse_pattern(text: str) -> tuple[int, int]:
    """'9x6' -> (9, 6): inner corners (or dots) per row and per column."""
    parts = str(text).lower().replace(" ", "").split("x")
    try:
        cols, rows = (int(p) for p in parts)
    except ValueError:
        raise CalibError(f"a board is given as COLUMNSxROWS of inner corners, e.g. 9x6; got "
                         f"{text!r}", parameter="board") from None
    if not (2 <= cols <= 100 and 2 <= rows <= 100):
        raise CalibError(f"a board has 2 to 100 inner corners a side, got {cols} x {rows}",
                         parameter="board")
    return cols, rows


def board_points_for(pattern, square_mm: float, kind: str = "chessboard") -> np.ndarray:
    """(X, Y) mm of the detector's points: a grid, or OpenCV's asymmetric dots grid."""
    if kind == "acircles":
        cols, rows = pattern
        i, j = np.divmod(np.arange(cols * rows), cols)
        return np.column_stack([(2 * j + i % 2) * square_mm, i * square_mm]).astype(float)
    return board_points(pattern, square_mm)


def find_board(image: np.ndarray, pattern, kind: str = "chessboard") -> np.ndarray | None:
    """The board's pixels (n, 2) in a grey image, or None where OpenCV does not find it."""
    import cv2

    size = tuple(int(v) for v in pattern)
    if kind == "chessboard":
        found, corners = cv2.findChessboardCorners(image, size)
        if not found:
            return None
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, *SUBPIX_CRITERIA)
        corners = cv2.cornerSubPix(image, corners, SUBPIX_WINDOW, (-1, -1), criteria)
        return corners.reshape(-1, 2).astype(float)
    if kind not in KINDS:
        raise CalibError(f"unknown board kind {kind!r}; choose one of {', '.join(KINDS)}",
                         parameter="kind")
    flags = cv2.CALIB_CB_SYMMETRIC_GRID if kind == "circles" else cv2.CALIB_CB_ASYMMETRIC_GRID
    found, centers = cv2.findCirclesGrid(image, size, flags=flags)
    return centers.reshape(-1, 2).astype(float) if found else None


def detect_views(photos, pattern, kind: str = "chessboard") -> list[BoardView]:
    """A :class:`BoardView` per (name, bytes) photograph, in order; none is fatal.

    ``bytes`` may instead be the :class:`CalibError` met reading the file (the view is left
    out with it). A photograph of a different size from the first readable one is left out
    too (one camera, one image size).
    """
    views: list[BoardView] = []
    first_size = None
    for name, data in photos:
        try:
            if isinstance(data, CalibError):
                raise data
            image = decode_photo_grey(data, name)
        except CalibError as exc:
            views.append(BoardView(name, None, None, str(exc)))
            continue
        size = (int(image.shape[1]), int(image.shape[0]))
        if first_size is not None and size != first_size:
            views.append(BoardView(name, size, None, f"{name}: {size[0]} x {size[1]} px, not "
                                   f"the first photograph's {first_size[0]} x {first_size[1]} "
                                   "(one camera, one image size)"))
            continue
        first_size = first_size or size
        corners = find_board(image, pattern, kind)
        reason = "" if corners is not None else (
            f"{name}: no {pattern[0]} x {pattern[1]} {kind} found (is all of the board in the "
            "picture, and the board's size its inner corners?)")
        views.append(BoardView(name, size, corners, reason))
    return views


def read_views(paths, pattern, kind: str = "chessboard") -> list[BoardView]:
    """:func:`detect_views` of photograph files, each read once and at most
    :data:`calib.photo.imagefile.MAX_PHOTO_BYTES` of it; a file that cannot be read is a view
    left out with its reason."""
    photos = []
    for path in paths:
        try:
            data = read_file_bytes(path, "photograph", max_bytes=MAX_PHOTO_BYTES)
        except CalibError as exc:
            data = exc
        photos.append((Path(path).name, data))
    return detect_views(photos, pattern, kind)


def solve_views(views, pattern, square_mm: float, kind: str = "chessboard", **options):
    """Zhang's method (:func:`calib.methods.zhang.solve`) on the views where the board was
    found, named by their photographs.

    Raises
    ------
    CalibError
        No view found (the ones left out named, with why); one view (Zhang's rank argument,
        :data:`calib.sheets.zhang.ONE_VIEW`).
    """
    found = [v for v in views if v.found]
    if not found:
        left_out = "; ".join(v.reason for v in views) or "none given"
        raise CalibError(f"the board was found in none of the {len(views)} photographs "
                         f"(left out: {left_out})")
    derivation = zhang.solve(board_points_for(pattern, square_mm, kind),
                             [v.corners_px for v in found], view_names=[v.name for v in found],
                             image_size_px=found[0].size_px, **options)
    derivation.options.update(pattern=list(pattern), square_mm=float(square_mm), kind=kind,
                              left_out={v.name: v.reason for v in views if not v.found})
    return derivation
