"""compute(state, data) -> LabResult: one lab's whole computation, pure and browser-free.

The chain is the lecture's, in terms of :mod:`calib` and :mod:`scenes` only:
scene -> true camera (:func:`app.lab.cameras.true_camera`) -> observations
(:func:`calib.observations.observe`) -> method (:func:`calib.methods.solve`)
-> :class:`calib.derivation.Derivation`. With a points file there is no truth:
the file's correspondences go straight to the method.

What the views need beyond the derivation is made here, once, by its own
module: the results table's rows (:mod:`app.lab.table`) and the teaching
moments (:mod:`app.lab.moments`). A :class:`calib.errors.CalibError` (what a
user can fix) becomes ``LabResult.error``, with the steps the method got
through and the moments read from the error's evidence; anything else is a bug
and propagates.

>>> from app.lab.state import LabState
>>> r = compute(LabState.from_scene("two-faces", sigma_px=0.0))
>>> r.error is None, abs(r.derivation.estimate.camera.alpha - 970.0) < 1e-6
(True, True)
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from calib.conventions import mirror_world, pixels_in_axes
from calib.errors import CalibError
from calib.influence import diagnose
from calib.methods import METHODS
from calib.study.batched_refine import solve  # the methods by name; refine's fit by the fast path
from calib.observations import observe
from calib.pointsfile import PointsFile
from scenes import Rig, load_scene

from .cameras import random_camera, true_camera
from .photo import photograph
from .moments import (NOT_INVERTIBLE, failure_moments, file_moments, observation_moments,
                      success_moments)
from .result import LabResult
from .state import LabState
from .table import ParamRow, comparison_rows

__all__ = ["LabResult", "ParamRow", "METHODS", "LAB_OPTIONS", "compute", "true_camera",
           "random_camera", "comparison_rows"]

# The method options the lab has controls for (a method gets those among its own options).
LAB_OPTIONS = ("normalize", "distortion_terms", "center_from", "center", "loss")
# How many points the diagnosis names (largest residuals, largest influence).
DIAGNOSED_POINTS = 5


def compute(state: LabState, data: PointsFile | None = None, *, rig: Rig | None = None,
            draft: bool = False) -> LabResult:
    """Run one lab: build the camera and its image (or take the file), solve, compare.

    Parameters
    ----------
    state : LabState
    data : PointsFile, optional
        Real correspondences; used when ``state.use_file`` is set.
    rig : Rig, optional
        A rig that is not among the stored scenes (the benchmark's 10,000
        points); by default ``load_scene(state.scene)``.
    draft : bool
        A control is moving: leave out the diagnosis (the leave-one-out
        influence, a Jacobian and its normal matrix per update) and say so in
        ``LabResult.draft``; the estimate and every step are the full result's.

    Returns
    -------
    LabResult
        ``error`` holds the message of a :class:`CalibError`; the rest is
        filled as far as the computation got.
    """
    t0 = time.perf_counter()
    if state.use_file and data is not None:
        result = _compute_file(state, data, draft)
    else:
        result = _compute_scene(state, rig if rig is not None else load_scene(state.scene), draft)
    return dataclasses.replace(result, compute_ms=(time.perf_counter() - t0) * 1e3, draft=draft)


def _options_for(state: LabState) -> tuple[dict, tuple[str, ...]]:
    """The lab's options the method takes (never one it does not), from the controls."""
    method = METHODS.get(state.method)  # an unknown one takes nothing, and solve says it is unknown
    takes = method.options if method is not None else ()
    given = state.radial_center == "given"
    values = {"normalize": bool(state.normalize), "distortion_terms": int(state.distortion_terms),
              "center_from": None if given else state.radial_center,
              "center": (float(state.radial_center_u),
                         float(state.radial_center_v)) if given else None,
              "loss": state.loss}
    names = tuple(n for n in LAB_OPTIONS if n in takes and values[n] is not None)
    return {n: values[n] for n in names}, names


def _solve(state: LabState, X: np.ndarray, uv_vdown: np.ndarray, labels=None, draft: bool = False
           ) -> tuple[dict, list[str]]:
    """Solve in the chosen image axes: LabResult's fields from ``derivation`` on; a
    failure's moments."""
    options, names = _options_for(state)
    uv = pixels_in_axes(uv_vdown, state.height_px, state.image_axes)
    try:
        d = solve(state.method, X, uv, labels=labels,
                  image_size_px=(state.width_px, state.height_px), **options)
    except CalibError as exc:
        return (dict(derivation=None, reprojected_px=None, error=str(exc),
                     failed_steps=tuple(exc.steps), options=options, method_options=names),
                failure_moments(state.method, exc, state.max_points, state.rig_depth))
    reprojected = pixels_in_axes(d.estimate.reprojected_px, state.height_px, state.image_axes)
    return dict(derivation=d, reprojected_px=reprojected, options=options, method_options=names,
                diagnosis=None if draft else _diagnosis(d, X)), []


def _diagnosis(d, X: np.ndarray):
    """The points that pull the fit (:func:`calib.influence.diagnose`), or None where
    it cannot be had."""
    if not len(X):
        return None
    try:
        return diagnose(d, X, DIAGNOSED_POINTS)
    except (CalibError, np.linalg.LinAlgError, ValueError):
        return None


def _compute_scene(state: LabState, rig: Rig, draft: bool) -> LabResult:
    rig = rig.with_depth(state.rig_depth)
    source, camera = f"scene {rig.name}", true_camera(state, rig)
    try:
        obs = observe(camera, rig.points_world_mm, sigma_px=state.sigma_px, seed=int(state.seed),
                      outlier_fraction=state.outlier_fraction)
    except CalibError as exc:  # eq. (17) not invertible over the image
        return LabResult(state, source, rig, camera, None, None, np.zeros((0, 3)), np.zeros((0, 2)),
                         None, None, rows=comparison_rows(state, camera, None), error=str(exc),
                         moments=(NOT_INVERTIBLE,))
    used = obs.used_indices(state.max_points or None, state.points_order)
    X, uv = obs.points_world_mm[used], obs.pixels_px[used]
    photo = None
    if state.points_source == "photo":
        photo = photograph(camera, rig, state, used)
        used, X, uv = photo.used, rig.points_world_mm[photo.used], photo.pixels_px
    fields, failure = _solve(state, X, uv, draft=draft)
    said = observation_moments(obs, camera, rig) + failure + (list(photo.moments)
                                                              if photo is not None else [])
    d = fields["derivation"]
    if d is not None:
        said += success_moments(state, camera, obs, d, uv, fields["reprojected_px"], X)
    return LabResult(state, source, rig, camera, obs, used, X, uv,
                     rows=comparison_rows(state, camera, d), moments=tuple(said), photo=photo,
                     **fields)


def _compute_file(state: LabState, data: PointsFile, draft: bool) -> LabResult:
    n = state.max_points or None
    X, uv = mirror_world(data.points_world_mm[:n], state.mirror_world), data.pixels_px[:n]
    fields, said = _solve(state, X, uv, data.labels[: len(X)], draft)
    d = fields["derivation"]
    if d is not None:
        said += file_moments(state, d, X, uv, fields["reprojected_px"])
    return LabResult(state, f"points file {data.source}", None, None, None, None, X, uv,
                     rows=comparison_rows(state, None, d), moments=tuple(said), **fields)
