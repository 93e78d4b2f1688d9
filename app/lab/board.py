"""The board lab's model: "a board in N poses" (synthetic) or photographs, through Zhang's method.

A :class:`BoardSetting` is every control of the Board tab (a frozen value);
:func:`compute_board` turns it, with the photographs a browser uploaded
(:class:`calib.photo.board.BoardView`), into a :class:`BoardResult`: the
derivation (:mod:`calib.methods.zhang`) or the one-line error with the steps
so far, the true camera and poses of a synthetic scene, and the view picked.
No viser here: it is tested without a browser.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from calib.errors import CalibError
from calib.methods import zhang

__all__ = ["BoardSetting", "BoardResult", "compute_board", "MODES", "TRUE_K", "IMAGE_SIZE_PX",
           "MAX_VIEWS"]

MODES = ("synthetic", "photographs")
MAX_VIEWS = 20
IMAGE_SIZE_PX = (640, 480)
TRUE_K = np.array([[800.0, 0.0, 330.0], [0.0, 790.0, 245.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class BoardSetting:
    """The Board tab's controls.

    ``mode`` synthetic: a ``cols`` x ``rows`` board of ``square_mm`` squares in ``n_views``
    poses tilted by ``tilt_deg`` (``parallel``: all with the first one's orientation),
    ``noise_px`` of Gaussian noise, radial distortion ``k1``; photographs: the uploaded
    ones. ``view`` is the view shown (0-based, clipped to the views there are).
    """

    mode: str = "synthetic"
    cols: int = 9
    rows: int = 6
    square_mm: float = 25.0
    n_views: int = 5
    tilt_deg: float = 30.0
    noise_px: float = 0.3
    k1: float = -0.2
    parallel: bool = False
    seed: int = 0
    view: int = 0

    def replace(self, **changes) -> "BoardSetting":
        return replace(self, **changes)


@dataclass(frozen=True, eq=False)
class BoardResult:
    """What the Board tab shows, all computed here.

    Attributes
    ----------
    setting : BoardSetting
    derivation : BoardDerivation or None
        None when the method refused (``error``).
    error : str
        One line, empty when solved.
    steps : tuple of Step
        The derivation's steps, or those made before the error.
    views_px : list of (n, 2) ndarray
        The observed points per view (found corners for photographs).
    view_names : list of str
    left_out : dict
        Photographs left out, by name, with why.
    truth : dict or None
        Synthetic only: K, distortion, rvecs, tvecs.
    view : int
        The view shown, clipped.
    """

    setting: BoardSetting
    derivation: object
    error: str
    steps: tuple
    views_px: list
    view_names: list
    board_mm: np.ndarray
    left_out: dict = field(default_factory=dict)
    truth: dict | None = None
    image_size_px: tuple[int, int] = IMAGE_SIZE_PX
    view: int = 0


def _synthetic(s: BoardSetting):
    board = zhang.board_points((s.cols, s.rows), s.square_mm)
    dist = np.array([s.k1, 0.0, 0.0, 0.0, 0.0])
    n = int(np.clip(s.n_views, 1, MAX_VIEWS))
    rvecs, tvecs = zhang.synthetic_poses(TRUE_K, board, n_views=n, tilt_deg=s.tilt_deg,
                                         parallel=s.parallel)
    views = zhang.synthetic_views(TRUE_K, board, n_views=n, tilt_deg=s.tilt_deg,
                                  distortion=dist, noise_px=s.noise_px, parallel=s.parallel,
                                  rng=np.random.default_rng(s.seed))
    truth = {"K": TRUE_K, "distortion": dist, "rvecs": rvecs, "tvecs": tvecs}
    return board, views, [f"view {j + 1}" for j in range(n)], truth, IMAGE_SIZE_PX


def compute_board(setting: BoardSetting, photos=()) -> BoardResult:
    """Zhang's method on the setting's views; an error is a result too (its line, its steps)."""
    from calib.photo.board import board_points_for

    left_out = {}
    truth = None
    if setting.mode == "photographs":
        found = [v for v in photos if v.found]
        left_out = {v.name: v.reason for v in photos if not v.found}
        board = board_points_for((setting.cols, setting.rows), setting.square_mm)
        views, names = [v.corners_px for v in found], [v.name for v in found]
        size = found[0].size_px if found else IMAGE_SIZE_PX
        for v in found:
            if len(v.corners_px) != len(board):  # found with another board size
                views, names = [], []
    else:
        board, views, names, truth, size = _synthetic(setting)
    view = int(np.clip(setting.view, 0, max(len(views) - 1, 0)))
    common = dict(setting=setting, views_px=views, view_names=names, board_mm=board,
                  left_out=left_out, truth=truth, image_size_px=size, view=view)
    if not views:
        why = ("no photograph yet: upload JPEG or PNG photographs of the board"
               if setting.mode == "photographs" else "no view")
        return BoardResult(derivation=None, error=why, steps=(), **common)
    try:
        d = zhang.solve(board, views, view_names=names, image_size_px=size)
    except CalibError as exc:
        return BoardResult(derivation=None, error=str(exc), steps=exc.steps, **common)
    return BoardResult(derivation=d, error="", steps=d.steps, **common)
