"""The results table's model: true versus recovered, one row per parameter of
:mod:`calib.parameters`.

Rows are keyed by the library's names (alpha, beta, theta, u0, v0, rx, ry, rz,
tx, ty, tz, kappa1..3) and hold values in the unit each parameter is shown in
(``PARAMETERS[name].shown``: degrees for theta and the rotation vector). The
rotation is ``rx, ry, rz``, the rotation vector of ``R_cam_world`` (of its
nearest rotation, as a linear estimate's R is orthonormal only up to noise),
the parameters refine adjusts, so its ``Estimate.sigma`` (same names, library
units) gives their uncertainty directly.

>>> from app.lab.state import LabState
>>> from app.lab.cameras import true_camera
>>> from scenes import load_scene
>>> s = LabState.from_scene("two-faces")
>>> rows = comparison_rows(s, true_camera(s, load_scene(s.scene)), None)
>>> [r.name for r in rows][:6], rows[2].true, rows[2].label
(['alpha', 'beta', 'theta', 'u0', 'v0', 'rx'], 90.0, 'θ (deg)')
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from calib.camera import Camera
from calib.conventions import ImageAxes
from calib.derivation import Derivation
from calib.parameters import (CAMERA_PARAMETERS, PARAMETERS, ROTATION, TRANSLATION, kappa_names,
                              label)
from calib.rotation import nearest_rotation, rotvec_from_matrix

from .state import LabState

__all__ = ["ParamRow", "comparison_rows", "shown_parameters", "NEAR_ZERO"]

# A true value below this fraction of its parameter's scale is "about zero": its relative error
# means nothing (a true t_x of 3.9e-15 mm gave 1.68e+16 %), and the table shows a dash.
NEAR_ZERO = 1e-3


@dataclass(frozen=True)
class ParamRow:
    """One row of the results table: a parameter's truth (if known), estimate and sigma, shown
    units."""

    name: str
    true: float | None
    estimate: float | None
    sigma: float | None = None
    # the size its truth is compared with (|t| for t_x); None: |true| itself
    scale: float | None = None

    @property
    def unit(self) -> str:
        return PARAMETERS[self.name].unit

    @property
    def label(self) -> str:
        """Symbol and unit, ``α (px)``."""
        return label(self.name)

    @property
    def abs_error(self) -> float | None:
        if self.true is None or self.estimate is None:
            return None
        return float(self.estimate - self.true)

    @property
    def rel_error(self) -> float | None:
        """|error| / |true|; None where the truth is about zero against its scale (NEAR_ZERO)."""
        err = self.abs_error
        if err is None or abs(self.true) <= NEAR_ZERO * (self.scale or 0.0) or self.true == 0:
            return None
        return float(abs(err) / abs(self.true))


@functools.lru_cache(maxsize=256)
def _rotation_vector(R_bytes: bytes) -> tuple[float, float, float]:
    """rx, ry, rz (radians) of a 3 x 3 matrix as float64 bytes (the true pose repeats while K
    moves)."""
    R = nearest_rotation(np.frombuffer(R_bytes).reshape(3, 3))
    return tuple(float(w) for w in rotvec_from_matrix(R))


def shown_parameters(camera: Camera) -> dict[str, float]:
    """A camera's parameters (without kappa) by name, in the units they are shown in."""
    w = _rotation_vector(np.ascontiguousarray(camera.R_cam_world, dtype=float).tobytes())
    t = camera.t_cam_world_mm
    library = {"alpha": camera.alpha, "beta": camera.beta, "theta": camera.theta, "u0": camera.u0,
               "v0": camera.v0, "rx": w[0], "ry": w[1], "rz": w[2], "tx": t[0], "ty": t[1],
               "tz": t[2]}
    return {name: PARAMETERS[name].shown(library[name]) for name in CAMERA_PARAMETERS}


def _truth_in_axes(state: LabState, camera: Camera) -> dict[str, float | None]:
    """The true parameters as a method recovers them in the chosen image axes (shown units).

    In the v-up frame v' = H - v: K' = F K with F = diag(1, -1, 1) + H e2 e3^T,
    which a right-handed decomposition reads as v0' = H - v0 and
    theta' = 180 deg - theta; R and t are then not comparable (the frame is
    left-handed; the derivation's checks say so).
    """
    truth: dict[str, float | None] = dict(shown_parameters(camera))
    if ImageAxes(state.image_axes) is ImageAxes.V_UP:
        theta = PARAMETERS["theta"].shown(np.pi - camera.theta)
        truth.update(v0=state.height_px - camera.v0, theta=theta)
        truth.update(dict.fromkeys(ROTATION + TRANSLATION))
    return truth


def _padded(kappa: tuple[float, ...], q: int, known: bool) -> list[float | None]:
    """kappa1..q: a camera's own terms, 0 beyond them; None throughout when there is no camera."""
    return [(kappa[p] if p < len(kappa) else 0.0) if known else None for p in range(q)]


def comparison_rows(state: LabState, camera: Camera | None,
                    derivation: Derivation | None) -> tuple[ParamRow, ...]:
    """True versus recovered, every parameter (truth None for a points file, estimate None on
    failure)."""
    truth = (_truth_in_axes(state, camera) if camera is not None
             else dict.fromkeys(CAMERA_PARAMETERS))
    est: dict[str, float | None] = dict.fromkeys(CAMERA_PARAMETERS)
    sigma: dict[str, float] = {}
    est_kappa: tuple[float, ...] = ()
    if derivation is not None:
        est = dict(shown_parameters(derivation.estimate.camera))
        est_kappa = tuple(derivation.estimate.camera.kappa)
        sigma = dict(derivation.estimate.sigma or {})
    true_kappa = tuple(camera.kappa) if camera is not None else ()
    q = max(len(true_kappa), len(est_kappa))
    names = CAMERA_PARAMETERS + kappa_names(q)
    truth.update(zip(kappa_names(q), _padded(true_kappa, q, camera is not None)))
    est.update(zip(kappa_names(q), _padded(est_kappa, q, derivation is not None)))
    scales = _scales(truth, names)
    return tuple(
        ParamRow(n, _float(truth[n]), _float(est[n]),
                 None if n not in sigma else abs(PARAMETERS[n].shown(sigma[n])), scales.get(n))
        for n in names
    )


def _scales(truth: dict[str, float | None], names: tuple[str, ...]) -> dict[str, float]:
    """What "about zero" is measured against: a vector's components by the vector's length, kappa
    by 1.

    t_x, t_y, t_z by |t| and rx, ry, rz by |omega| (a component of a vector is
    small only against the vector); kappa_p by 1, its range's size.
    """
    out: dict[str, float] = {}
    for group in (ROTATION, TRANSLATION):
        values = [truth[n] for n in group if truth.get(n) is not None]
        if len(values) == len(group):
            out.update(dict.fromkeys(group, float(np.linalg.norm(values))))
    out.update({n: 1.0 for n in names if n.startswith("kappa")})
    return out


def _float(x) -> float | None:
    return None if x is None else float(x)
