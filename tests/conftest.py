"""Shared fixtures.

The real data stays out of the repository. Tests find it through one setting,
the environment variable ``CALIB_LAB_DATA`` (default: ``../shared/data``
relative to the repository root), and skip, saying why, only where it is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as calib-lab itself runs (app/cli/main.py)

import numpy as np
import pytest
from hypothesis import settings

# In CI (CI=true) hypothesis draws the same examples every run, so that a green main stays green;
# locally it explores new ones each run. HYPOTHESIS_PROFILE overrides.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))

REPO = Path(__file__).resolve().parents[1]
DATA_DIR = Path(os.environ.get("CALIB_LAB_DATA", REPO.parent / "shared" / "data")).resolve()
OULU_POINTS = DATA_DIR / "oulu" / "points.csv"


@pytest.fixture(scope="session")
def oulu_path() -> Path:
    """The Oulu points file (lecture Figure 1.17), or a skip saying where it was looked for."""
    if not OULU_POINTS.is_file():
        pytest.skip(f"Oulu data not found at {OULU_POINTS} (set CALIB_LAB_DATA to the folder "
                    "holding oulu/)")
    return OULU_POINTS


@pytest.fixture(scope="session")
def oulu(oulu_path):
    """The Oulu correspondences as a :class:`calib.pointsfile.PointsFile`."""
    from calib.pointsfile import read_points

    return read_points(oulu_path)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


# The Monte Carlo experiment, the lab session and the worker pool tests: 30 of the suite's 50 s
# without a browser (a session test alone takes 6 s). Marked here, by file, so that
# `pytest -m "not slow and not browser"` is a quick everyday run; the README's command runs all.
SLOW_FILES = ("test_experiment.py", "test_lab_session.py", "test_lab_pool.py",
              "test_server_pool.py")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SLOW_FILES:
            item.add_marker(pytest.mark.slow)
