"""Board detection on synthetic images: chessboard corners and dot grids come in board order."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calib.errors import CalibError
from calib.photo.board import board_points_for, detect_views, find_board, parse_pattern


def _dots(kind: str, pattern=(5, 4), spacing=40.0, origin=(100.0, 80.0)):
    grid = board_points_for(pattern, spacing, kind) + origin
    image = np.full((480, 640), 255, np.uint8)
    for u, v in grid:
        cv2.circle(image, (int(round(u * 16)), int(round(v * 16))), 10 * 16, 0, -1,
                   lineType=cv2.LINE_AA, shift=4)
    return image, grid


@pytest.mark.parametrize("kind", ["circles", "acircles"])
def test_dot_grids_are_found_in_the_board_points_order(kind):
    image, grid = _dots(kind)
    found = find_board(image, (5, 4), kind)
    assert found is not None and found.shape == grid.shape
    # The detector may start at either end; the order follows the grid either way.
    err = min(np.abs(found - grid).max(), np.abs(found[::-1] - grid).max())
    assert err < 0.2


def test_a_chessboard_is_found_to_subpixel_accuracy():
    square = 40
    cols, rows = 6, 5  # inner corners; 7 x 6 squares
    image = np.full((480, 640), 255, np.uint8)
    x0, y0 = 80, 60
    for i in range(rows + 1):
        for j in range(cols + 1):
            if (i + j) % 2 == 0:
                image[y0 + i * square:y0 + (i + 1) * square,
                      x0 + j * square:x0 + (j + 1) * square] = 0
    image = cv2.GaussianBlur(image, (5, 5), 1.0)
    found = find_board(image, (cols, rows))
    truth = board_points_for((cols, rows), square) + (x0 + square - 0.5, y0 + square - 0.5)
    assert found is not None
    err = min(np.abs(found - truth).max(), np.abs(found[::-1] - truth).max())
    assert err < 0.1


def test_views_of_another_size_and_unknown_kinds_are_named():
    ok, small = cv2.imencode(".png", np.full((100, 120), 255, np.uint8))
    ok, large = cv2.imencode(".png", np.full((200, 240), 255, np.uint8))
    views = detect_views([("a.png", small.tobytes()), ("b.png", large.tobytes())], (9, 6))
    assert "no 9 x 6 chessboard" in views[0].reason
    assert "not the first photograph's 120 x 100" in views[1].reason
    with pytest.raises(CalibError, match="unknown board kind"):
        find_board(np.zeros((10, 10), np.uint8), (3, 3), "hexagons")
    with pytest.raises(CalibError, match="COLUMNSxROWS"):
        parse_pattern("9 by 6")
