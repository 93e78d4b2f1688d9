"""Benchmark section "experiment": the Monte Carlo timing.

100 trials x 8 noise levels on the two-faces rig: the batched methods
(homogeneous, m34, refine) with their time per method, and the trial-by-trial
ones (radial, when registered) timed on fewer trials and scaled; beside, the
single-solve refine per trial (on one BLAS thread, as the experiment runs),
so the batch's gain is a ratio.

``run(quick)`` returns the rows of ``calib-lab bench`` (the registry's entry
point); ``measure()`` the figures by name and ``report(figures)`` them as text
(``python -m app.bench.experiment``).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

TITLE = "Monte Carlo experiment"
TRIALS = 100
QUICK_TRIALS = 20
LOOP_TRIALS = 10  # for the methods solved trial by trial
SINGLE_SOLVES = 10
REPEATS = 3


def measure(trials: int = TRIALS, repeats: int = REPEATS) -> dict:
    from calib.experiment import BATCHED_METHODS, DEFAULT_NOISE_PX, default_methods, run_experiment, scene_camera
    from calib.methods import solve
    from scenes import load_scene

    rig = load_scene("two-faces")
    camera = scene_camera(rig)
    X = rig.points_world_mm
    levels = len(DEFAULT_NOISE_PX)
    walls, per_method = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = run_experiment(camera, X, trials=trials, methods=BATCHED_METHODS, seed=0)
        walls.append(time.perf_counter() - t0)
        per_method.append(res.elapsed_s)
    figures = {"trials": trials, "levels": levels, "n_points": res.n_points,
               "batched_methods": BATCHED_METHODS, "batched_wall_s": statistics.median(walls)}
    for m in BATCHED_METHODS:
        figures[f"{m}_s"] = statistics.median(e[m] for e in per_method)
    looped = [m for m in default_methods() if m not in BATCHED_METHODS]
    if looped:
        res = run_experiment(camera, X, trials=LOOP_TRIALS, methods=tuple(looped), seed=0)
        for m in looped:
            figures[f"{m}_per_trial_s"] = res.elapsed_s[m] / (LOOP_TRIALS * levels)
            figures[f"{m}_scaled_s"] = figures[f"{m}_per_trial_s"] * trials * levels
    uv = camera.project(X)[0] + 0.5 * np.random.default_rng(0).standard_normal((SINGLE_SOLVES, len(X), 2))
    t0 = time.perf_counter()
    for pixels in uv:
        solve("refine", X, pixels, distortion_terms=0)
    single = (time.perf_counter() - t0) / SINGLE_SOLVES
    figures["refine_single_solve_per_trial_s"] = single
    figures["refine_batched_per_trial_s"] = figures["refine_s"] / (trials * levels)
    figures["ratio_single_over_batched_refine"] = single / figures["refine_batched_per_trial_s"]
    return figures


def run(quick: bool = False) -> list[dict]:
    """Rows for ``calib-lab bench`` (``ratio`` = single-solve time / batched time per trial)."""
    f = measure(trials=QUICK_TRIALS if quick else TRIALS, repeats=1 if quick else REPEATS)
    rows = [{"case": f"Monte Carlo, batched {'+'.join(f['batched_methods'])}, {f['levels']} noise levels",
             "n": f["trials"], "points": f["n_points"], "wall_s": f["batched_wall_s"],
             **{f"{m}_s": f[f"{m}_s"] for m in f["batched_methods"]}},
            {"case": "refine per trial: single solve vs batched", "n": f["trials"] * f["levels"],
             "single_s": f["refine_single_solve_per_trial_s"], "batched_s": f["refine_batched_per_trial_s"],
             "ratio": f["ratio_single_over_batched_refine"]}]
    for key in [k for k in f if k.endswith("_per_trial_s") and not k.startswith("refine")]:
        m = key[: -len("_per_trial_s")]
        rows.append({"case": f"Monte Carlo, {m} trial by trial (timed on {LOOP_TRIALS} trials, scaled)",
                     "n": f["trials"], "per_trial_s": f[key], "scaled_s": f[f"{m}_scaled_s"]})
    return rows


def report(f: dict) -> str:
    lines = [f"[{TITLE}] two-faces ({f['n_points']} points), {f['trials']} trials x {f['levels']} noise levels",
             f"  batched {', '.join(f['batched_methods'])}: {f['batched_wall_s']:.3f} s wall (median of {REPEATS})"]
    for m in f["batched_methods"]:
        lines.append(f"    {m:12s} {f[f'{m}_s']:.3f} s")
    for key in [k for k in f if k.endswith("_per_trial_s") and not k.startswith("refine")]:
        m = key[: -len("_per_trial_s")]
        lines.append(f"  {m} (trial by trial): {1e3 * f[key]:.2f} ms a trial, {f[f'{m}_scaled_s']:.2f} s for the same run")
    lines.append(f"  refine: single solve {1e3 * f['refine_single_solve_per_trial_s']:.2f} ms a trial, batched "
                 f"{1e3 * f['refine_batched_per_trial_s']:.3f} ms a trial: ratio {f['ratio_single_over_batched_refine']:.1f}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(report(measure()))
