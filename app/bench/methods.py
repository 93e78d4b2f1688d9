"""Bench section ``methods``: the study's fast paths beside the readable solves of the slide.

For every method and n (491 points, the Oulu rig's size; 10,000; 100,000),
on one synthetic realistic view with 0.5 px noise, from arrays to the
decomposition and the RMS (no input validation in either):

``ours_s``
    The fast path of :mod:`calib.study` that the Monte Carlo uses:

    - homogeneous: the Gram matrix P^T P with two refinement steps
      (:func:`calib.study.fast_null_vector.null_vector`; ``path`` says
      whether it fell back to the SVD);
    - m34: eq. (12) from the same Gram matrix by corrected semi-normal
      equations (:func:`calib.study.batched.m34_least_squares`).
``textbook_s``
    The readable path, as the lecture and :mod:`calib.methods` write it:

    - homogeneous: ``np.linalg.svd(P, full_matrices=False)`` of the 2n x 12
      matrix of eq. (2), m = the last right singular vector;
    - m34: ``np.linalg.lstsq`` (an SVD solver) of the raw 2n x 11 system of
      eq. (12), columns as they are.

    Both then run the *same* decomposition and RMS.
``solve_s``
    The library's ``solve`` (validation, the readable solver, the derivation's
    steps): what a student's call costs.
``ratio``
    textbook_s / ours_s, each the median over repeats of a block of
    consecutive calls (as ``timeit``): the steady state of repeated solves.
``ratio_cold``
    The same from single calls alternating with the other implementation,
    so that each starts with caches flushed by the other.
``max_abs_diff_m``
    The accuracy of the fast m against the textbook's: max |m_ours - m_textbook|
    over the 12 entries of M scaled to unit norm, up to sign.
"""

from __future__ import annotations

import numpy as np

from calib.camera import Camera
from calib.decompose import decompose_homogeneous, decompose_m34
from calib.methods import homogeneous as homogeneous_method
from calib.methods import m34 as m34_method
from calib.methods._linear import estimate_from
from calib.rotation import pose_from_orbit
from calib.study.batched import m34_least_squares
from calib.study.fast_null_vector import null_vector
from calib.validate import homogeneous

from . import median_times_s

__all__ = ["run", "SIZES", "fast_homogeneous", "fast_m34", "textbook_homogeneous", "textbook_m34"]

# n = 491 is the Oulu rig of the lecture's Figure 1.17.
SIZES = (491, 10_000, 100_000)
QUICK_SIZES = (491, 10_000)
NOISE_PX = 0.5
# Repeats per size: enough for a stable median, the whole section well under a minute.
REPEATS = {491: 31, 10_000: 11, 100_000: 3}
QUICK_REPEATS = 3
# Consecutive calls per timing (as timeit): ``ratio`` is the steady state of repeated solves;
# ``ratio_cold`` times single calls alternating with the other implementation (caches flushed).
NUMBER = {491: 20, 10_000: 10, 100_000: 1}
SEED = 2


def synthetic_view(n: int, *, seed: int = SEED) -> tuple[np.ndarray, np.ndarray]:
    """n points in a 250 mm box seen whole by a 768 x 576 camera (the lecture's), 0.5 px noise."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(0.0, 250.0, (n, 3))
    R, t = pose_from_orbit(np.full(3, 125.0), azimuth_deg=40.0, elevation_deg=20.0,
                           distance_mm=700.0)
    camera = Camera(alpha=970.0, beta=963.0, u0=372.0, v0=277.0, R_cam_world=R, t_cam_world_mm=t)
    return X, camera.project(X)[0] + NOISE_PX * rng.standard_normal((n, 2))


def _unit(m: np.ndarray) -> np.ndarray:
    m = np.asarray(m, float).ravel()
    m = m / np.linalg.norm(m)
    return m if m[np.argmax(np.abs(m))] > 0 else -m


def fast_homogeneous(points_world_mm: np.ndarray, pixels_px: np.ndarray) -> tuple[np.ndarray, str]:
    """Eq. (2) by the Gram fast path, then the decomposition and RMS; returns M (unit norm) and
    the path."""
    Xh = homogeneous(points_world_mm)
    m, _, path = null_vector(Xh, pixels_px)
    M = m.reshape(3, 4)
    estimate_from(M, decompose_homogeneous(M, Xh), Xh, pixels_px)
    return M, path


def textbook_homogeneous(points_world_mm: np.ndarray, pixels_px: np.ndarray) -> np.ndarray:
    """Eq. (2) by a full SVD, then the library's decomposition and RMS; returns M (unit norm)."""
    Xh = homogeneous(points_world_mm)
    P = homogeneous_method.design_matrix(Xh, pixels_px)
    _, _, Vt = np.linalg.svd(P, full_matrices=False)
    M = _unit(Vt[-1]).reshape(3, 4)
    estimate_from(M, decompose_homogeneous(M, Xh), Xh, pixels_px)
    return M


def fast_m34(points_world_mm: np.ndarray, pixels_px: np.ndarray) -> tuple[np.ndarray, str]:
    """Eq. (12) from the Gram matrix, then the decomposition and RMS; returns M (m34 = 1)."""
    Xh = homogeneous(points_world_mm)
    m = m34_least_squares(Xh, pixels_px[None])[0]
    M = np.append(m, 1.0).reshape(3, 4)
    estimate_from(M, decompose_m34(M, Xh), Xh, pixels_px)
    return M, "gram"


def textbook_m34(points_world_mm: np.ndarray, pixels_px: np.ndarray) -> np.ndarray:
    """Eq. (12) by ``lstsq`` on the raw columns, then the library's decomposition and RMS;
    returns M."""
    Xh = homogeneous(points_world_mm)
    A, U = m34_method.design_matrix(Xh, pixels_px)
    m = np.linalg.lstsq(A, U, rcond=None)[0]
    M = np.append(m, 1.0).reshape(3, 4)
    estimate_from(M, decompose_m34(M, Xh), Xh, pixels_px)
    return M


CASES = {
    "homogeneous": (fast_homogeneous, textbook_homogeneous, homogeneous_method.solve),
    "m34": (fast_m34, textbook_m34, m34_method.solve),
}


def run(quick: bool) -> list[dict]:
    """One row per (method, n): the fast path's time, the textbook's, their ratio and the
    difference in m.

    Timed on one BLAS thread, as ``calib-lab`` runs (``OPENBLAS_NUM_THREADS=1``,
    set in :mod:`app.cli.main`): on a busy two-core machine OpenBLAS's threads
    wait for each other, and a threaded SVD's time then says more about the
    load than about the method.
    """
    rows = []
    for n in QUICK_SIZES if quick else SIZES:
        X, uv = synthetic_view(n)
        repeats = QUICK_REPEATS if quick else REPEATS[n]
        for case, (ours, textbook, solve) in CASES.items():
            ours_M, path = ours(X, uv)
            textbook_M = textbook(X, uv)
            fns = {"ours": lambda: ours(X, uv), "textbook": lambda: textbook(X, uv),
                   "solve": lambda: solve(X, uv)}
            t = median_times_s(fns, repeats=repeats, number=NUMBER[n])
            cold = median_times_s({k: fns[k] for k in ("ours", "textbook")}, repeats=repeats)
            rows.append({
                "case": case, "n": n, "ratio": t["textbook"] / t["ours"], "ours_s": t["ours"],
                "textbook_s": t["textbook"], "solve_s": t["solve"],
                "ratio_cold": cold["textbook"] / cold["ours"],
                "max_abs_diff_m": float(np.max(np.abs(_unit(ours_M) - _unit(textbook_M)))),
                "path": path,
                "repeats": repeats, "blas_threads": 1,
            })
    return rows
