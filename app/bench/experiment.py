"""Benchmark section "experiment": the Monte Carlo timing, batched against trial by trial.

100 trials x 8 noise levels on the two-faces rig with all four methods
(:func:`calib.study.run_experiment`): the wall time and the time per method
(``homogeneous_s``, ``m34_s``, ``radial_s``, ``refine_s``). Beside, per method,
the readable single solve (:mod:`calib.methods`) timed trial by trial on
``LOOP_TRIALS`` images, and the ratio of the two per trial: what the batched
solvers of :mod:`calib.study.batched` buy.

``run(quick)`` returns the rows of ``calib-lab bench`` (the registry's entry
point); ``measure()`` the figures by name and ``report(figures)`` them as text
(``python -m app.bench.experiment``).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

TITLE = "Monte Carlo experiment"
SCENE = "two-faces"
TRIALS = 100
QUICK_TRIALS = 20
LOOP_TRIALS = 10  # single solves per method, at NOISE_PX
QUICK_LOOP_TRIALS = 3
NOISE_PX = 0.5
REPEATS = 3


def _single_solves(camera, X) -> dict:
    """Each method's readable solve of one image, with the options the study gives it."""
    from calib.methods import homogeneous, m34, radial, refine

    center = (camera.width_px / 2.0, camera.height_px / 2.0)  # the study's default radial center
    return {"homogeneous": lambda uv: homogeneous.solve(X, uv),
            "m34": lambda uv: m34.solve(X, uv),
            "radial": lambda uv: radial.solve(X, uv, distortion_terms=1, center=center),
            "refine": lambda uv: refine.solve(X, uv, distortion_terms=0)}


def measure(trials: int = TRIALS, repeats: int = REPEATS, loop_trials: int = LOOP_TRIALS) -> dict:
    from calib.study import DEFAULT_NOISE_PX, default_methods, run_experiment
    from calib.study import runner
    from scenes import load_scene

    rig = load_scene(SCENE)
    camera = rig.default_camera()
    X = rig.points_world_mm
    methods = default_methods()
    levels = len(DEFAULT_NOISE_PX)
    walls, per_method = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = run_experiment(camera, X, trials=trials, methods=methods, seed=0)
        walls.append(time.perf_counter() - t0)
        per_method.append(res.elapsed_s)
    figures = {"trials": trials, "levels": levels, "n_points": res.n_points, "methods": methods,
               "wall_s": statistics.median(walls),
               "radial_batched": runner.radial_batch is not None,
               "loop_trials": loop_trials}
    uv = camera.project(X)[0] + NOISE_PX * np.random.default_rng(0).standard_normal(
        (loop_trials, len(X), 2))
    for method, solve in _single_solves(camera, X).items():
        batched = statistics.median(e[method] for e in per_method)
        solve(uv[0])  # warm-up: the first call pays for imports and caches
        t0 = time.perf_counter()
        for pixels in uv:
            solve(pixels)
        figures[method] = {"batched_s": batched, "batched_per_trial_s": batched / (trials * levels),
                           "looped_per_trial_s": (time.perf_counter() - t0) / loop_trials}
    return figures


def run(quick: bool = False) -> list[dict]:
    """Rows for ``calib-lab bench`` (``ratio`` = single-solve time / batched time per trial)."""
    f = measure(trials=QUICK_TRIALS if quick else TRIALS, repeats=1 if quick else REPEATS,
                loop_trials=QUICK_LOOP_TRIALS if quick else LOOP_TRIALS)
    rows = [{"case": f"Monte Carlo, batched {'+'.join(f['methods'])}, {f['levels']} noise levels",
             "n": f["trials"], "points": f["n_points"], "wall_s": f["wall_s"],
             **{f"{m}_s": f[m]["batched_s"] for m in f["methods"]},
             "radial_batched": f["radial_batched"]}]
    for m in f["methods"]:
        rows.append({"case": f"{m} per trial: single solve vs batched",
                     "n": f["trials"] * f["levels"],
                     "single_s": f[m]["looped_per_trial_s"],
                     "batched_s": f[m]["batched_per_trial_s"],
                     "ratio": f[m]["looped_per_trial_s"] / f[m]["batched_per_trial_s"],
                     "single_timed_on": f["loop_trials"]})
    return rows


def report(f: dict) -> str:
    lines = [f"[{TITLE}] {SCENE} ({f['n_points']} points), {f['trials']} trials x "
             f"{f['levels']} noise levels",
             f"  all four methods: {f['wall_s']:.3f} s wall (median of {REPEATS})"
             + ("" if f["radial_batched"]
                else "; radial trial by trial (calib.study.batched_radial absent)")]
    for m in f["methods"]:
        g = f[m]
        lines.append(f"    {m:12s} {g['batched_s']:.3f} s batched "
                     f"({1e3 * g['batched_per_trial_s']:.3f} ms a trial); "
                     f"single solve {1e3 * g['looped_per_trial_s']:.2f} ms a trial: ratio "
                     f"{g['looped_per_trial_s'] / g['batched_per_trial_s']:.1f}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(report(measure()))
