"""LabResult: everything the views of one lab show, computed once from one state
(:mod:`app.lab.compute`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from calib.camera import Camera
from calib.derivation import Derivation, Step
from calib.influence import PointInfluence
from calib.observations import Observations
from scenes import Rig

from .photo import Photo
from .state import LabState
from .table import ParamRow

__all__ = ["LabResult"]


@dataclass(frozen=True, eq=False)
class LabResult:
    """Everything the views of one lab show, computed once from one state.

    Attributes
    ----------
    state : LabState
    source : str
        What was calibrated, in words ("scene two-faces", "points file foo.txt").
    rig : Rig or None
        The synthetic rig (None for a points file).
    true_camera : Camera or None
        The camera that took the synthetic image (None for a points file).
    observations : Observations or None
        Every rig point's fate (None for a points file).
    used_index : (n,) int ndarray or None
        Indices into the rig's points of the points given to the method.
    points_world_mm : (n, 3) ndarray
        The points given to the method.
    observed_px : (n, 2) ndarray
        Their observed pixels in the v-down frame of the screen.
    derivation : Derivation or None
        None when the method failed (see ``error``).
    reprojected_px : (n, 2) ndarray or None
        The estimate's reprojections, v-down frame.
    rows : tuple of ParamRow
        True versus recovered, for the results table (:mod:`app.lab.table`).
    error : str or None
        A one-line message when something a user can fix went wrong.
    failed_steps : tuple of Step
        When the method failed: its derivation as far as it got (e.g. up to
        eq. 2 for a planar rig), carried by the error.
    moments : tuple of str
        Teaching moments, in words (:mod:`app.lab.moments`; the derivation's
        warnings among them).
    options : dict
        The options passed to the method.
    method_options : tuple of str
        The lab options the current method takes.
    compute_ms : float
    photo : Photo or None
        The photograph and its dots when the points come from one (:mod:`app.lab.photo`).
    diagnosis : tuple or None
        ``(largest residuals, largest influence)``, each a tuple of
        :class:`calib.influence.PointInfluence` (indices into the points given
        to the method), from :func:`calib.influence.diagnose`; computed once in
        :mod:`app.lab.compute` for the results table and the image view's
        rings. None without an estimate or when it could not be computed.
    prerendered : dict
        View name -> its content, rendered from this result where it was computed
        (a worker process: :class:`app.lab.pool.ComputePool`), so that the server
        only sends it; empty when computed in the server (the views render then).
    draft : bool
        Computed while a control was moving (:mod:`app.lab.session`): without the
        diagnosis (``diagnosis`` is None) and without refine's instruments, which
        keep showing the last resting setting, marked so, until the control rests
        and the full result follows. Everything else is the full result's.
    """

    state: LabState
    source: str
    rig: Rig | None
    true_camera: Camera | None
    observations: Observations | None
    used_index: np.ndarray | None
    points_world_mm: np.ndarray
    observed_px: np.ndarray
    derivation: Derivation | None
    reprojected_px: np.ndarray | None
    rows: tuple[ParamRow, ...] = ()
    error: str | None = None
    failed_steps: tuple[Step, ...] = ()
    moments: tuple[str, ...] = ()
    options: dict = field(default_factory=dict)
    method_options: tuple[str, ...] = ()
    compute_ms: float = 0.0
    photo: "Photo | None" = None
    diagnosis: tuple[tuple[PointInfluence, ...], tuple[PointInfluence, ...]] | None = None
    prerendered: dict = field(default_factory=dict)
    draft: bool = False

    @property
    def has_truth(self) -> bool:
        return self.true_camera is not None

    @property
    def rms_px(self) -> float | None:
        return None if self.derivation is None else float(self.derivation.estimate.rms_px)

    @property
    def width_px(self) -> int:
        return int(self.state.width_px)

    @property
    def height_px(self) -> int:
        return int(self.state.height_px)
