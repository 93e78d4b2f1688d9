"""Sections of ``calib-lab bench``: a registry.

A section is a callable ``run(quick: bool) -> list[dict]`` returning one flat,
JSON-ready row per measured case. Rows share a few keys so that the table and
the JSON read the same everywhere:

``case`` (str) and ``n`` (int)
    What was timed, and on how many points (or trials, or clients).
``ratio`` (float, optional)
    Reference time / our time: above 1 means we are faster.
``*_s`` (float)
    Times in seconds (median of ``repeats``); the table shows them in ms.
anything else
    Accuracies, counts, notes: printed as they are.

``quick`` asks for a run of a few seconds (fewer sizes and repeats), for tests
and CI; the full run should stay under about a minute.

Adding a section: write ``app/bench/<name>.py`` with ``run(quick)`` and add
one line to :data:`SECTIONS`, ``"<name>": _lazy("<name>")``. Modules are
imported only when their section runs, so a section may import heavy things
(viser, OpenCV) without slowing the others.
"""

from __future__ import annotations

import importlib
import statistics
import time
from typing import Callable

__all__ = ["SECTIONS", "Section", "median_times_s"]

Section = Callable[[bool], list[dict]]


def _lazy(module: str) -> Section:
    """The ``run`` of ``app.bench.<module>``, imported on first call."""

    def run(quick: bool, **options) -> list[dict]:
        return importlib.import_module(f"app.bench.{module}").run(quick, **options)

    run.__name__ = f"{module}.run"
    return run


SECTIONS: dict[str, Section] = {
    "methods": _lazy("methods"),  # each linear solve beside the textbook SVD, n = 491 .. 100,000
    "refine": _lazy("refine"),  # refine beside OpenCV calibrateCamera on the Oulu data
                                # (and the radial centers)
    "experiment": _lazy("experiment"),  # Monte Carlo: 100 trials x 8 noise levels, batched
                                        # versus trial by trial
    "class": _lazy("classroom"),  # the lecturer's drag to 1, 30, 100 followers' views;
                                  # server CPU per update
    "lab": _lazy("lab"),  # slider change to all views sent: p50/p95, 491 and 10,000 points,
                          # 1 and 30 clients
    "photo": _lazy("photo"),  # render + detect of a 768 x 576 photo (target 50 ms), the lab's
                              # compute in photo mode
    "soak": _lazy("soak"),  # 30 clients, 6 minutes, all methods and scenes: p95 / bound,
                            # errors, slope
    "machinery": _lazy("machinery"),  # the server's machinery switched off piece by piece
    "flood": _lazy("flood"),  # one client floods values: the others' p95 during over before (<= 2)
    "browser": _lazy("browser"),  # 3D redraws per second while dragging, headless
                                  # Chromium at 1280 x 720
    "board": _lazy("board"),  # Zhang on 13 photographs: detection per image, the solve
                              # beside calibrateCamera
}


def median_times_s(fns: dict[str, Callable[[], object]], *, repeats: int, warmup: int = 1,
                   number: int = 1) -> dict[str, float]:
    """Median wall times (s) per call of several callables, run in turn within each repeat.

    Interleaving (ours, reference, ours, reference, ...) exposes every
    callable to the same load on a shared machine, so their ratio is steadier
    than that of two separate runs. Each timing covers ``number`` consecutive
    calls (as ``timeit`` does): with ``number=1`` every call starts with caches
    just flushed by the other callable's (a cold start), with more the figure
    is the steady state of repeated solves.
    """
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            for _ in range(number):
                fn()
            times[name].append((time.perf_counter() - start) / number)
    return {name: statistics.median(t) for name, t in times.items()}
