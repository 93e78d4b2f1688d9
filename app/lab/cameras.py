"""The lab's cameras: the one a state describes, and a random plausible one.

>>> import numpy as np
>>> from app.lab.state import LabState
>>> s = random_camera(LabState.from_scene("two-faces", method="m34"), np.random.default_rng(1))
>>> s.method, s.scene
('m34', 'two-faces')
"""

from __future__ import annotations

import numpy as np

from calib.camera import Camera
from calib.errors import CalibError
from calib.observations import observe
from calib.rotation import pose_from_orbit
from scenes import Rig, load_scene

from .state import RANGES, LabState

__all__ = ["true_camera", "random_camera"]

# How many random cameras to draw before giving up on one that sees the whole rig.
_RANDOM_TRIES = 60


def true_camera(state: LabState, rig: Rig) -> Camera:
    """The camera of ``state``: intrinsics (eq. 4), an orbit pose about the rig, kappa (eq. 17)."""
    view = rig.view
    R, t = pose_from_orbit(view["target_mm"], state.azimuth_deg, state.elevation_deg,
                           state.distance_mm, state.roll_deg, up_world=view["up"],
                           forward_world=view["forward"])
    return Camera(alpha=state.alpha, beta=state.beta, u0=state.u0, v0=state.v0, R_cam_world=R,
                  t_cam_world_mm=t, theta=float(np.radians(state.theta_deg)), kappa=state.kappa,
                  width_px=int(state.width_px), height_px=int(state.height_px))


def random_camera(state: LabState, rng: np.random.Generator, *, rig: Rig | None = None) -> LabState:
    """A random plausible camera that sees the whole rig; noise, method and display stay.

    Intrinsics near the scene's, a pose within a cone about the scene's view;
    up to ``_RANDOM_TRIES`` draws, else the scene's own camera.
    """
    rig = rig if rig is not None else load_scene(state.scene)
    base = LabState.from_scene(state.scene) if rig.name == state.scene else state
    for _ in range(_RANDOM_TRIES):
        alpha = float(np.round(rng.uniform(0.7, 1.5) * base.alpha))
        trial = state.replace(
            alpha=RANGES["alpha"].clip(alpha),
            beta=RANGES["beta"].clip(float(np.round(alpha * rng.uniform(0.95, 1.05)))),
            theta_deg=float(np.round(rng.choice([90.0, rng.uniform(86.0, 94.0)]), 1)),
            u0=float(np.round(state.width_px / 2 + rng.uniform(-0.08, 0.08) * state.width_px, 1)),
            v0=float(np.round(state.height_px / 2 + rng.uniform(-0.08, 0.08) * state.height_px, 1)),
            azimuth_deg=float(np.round(base.azimuth_deg + rng.uniform(-30.0, 30.0), 1)),
            elevation_deg=RANGES["elevation_deg"].clip(
                float(np.round(base.elevation_deg + rng.uniform(-15, 20), 1))),
            distance_mm=RANGES["distance_mm"].clip(
                float(np.round(base.distance_mm * alpha / base.alpha * rng.uniform(1.0, 1.3), 0))),
            roll_deg=float(np.round(rng.uniform(-15.0, 15.0), 1)),
        )
        try:
            obs = observe(true_camera(trial, rig), rig.points_world_mm, sigma_px=0.0)
        except CalibError:
            continue
        if obs.visible.all():
            return trial
    return state.with_scene(state.scene)
