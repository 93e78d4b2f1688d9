"""The one setting that finds the course's real data outside the repository.

``CALIB_LAB_DATA`` names the folder holding ``oulu/`` and ``opencv-chessboard/``; by default it
is ``../shared/data`` beside the repository (tests/conftest.py reads the same setting).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["data_dir"]

_REPO = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    """The data folder: ``$CALIB_LAB_DATA``, else ``../shared/data`` beside the repository."""
    return Path(os.environ.get("CALIB_LAB_DATA", _REPO.parent / "shared" / "data"))
