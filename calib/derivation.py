"""Derivations: what every method returns, read by the app, the CLI and homework.

A :class:`Derivation` is the method's name, its ordered :class:`Step` s (the
lecture's equation number, a title, a LaTeX formula and the numbers computed
there), the final :class:`Estimate`, and warnings said in words. Nothing that
reads a derivation recomputes a step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .camera import Camera

__all__ = [
    "Step",
    "Line",
    "Sheet",
    "Estimate",
    "Derivation",
    "reprojection",
    "residual_summary",
    "jsonable",
]


@dataclass(frozen=True, eq=False)
class Step:
    """One step of a derivation.

    Attributes
    ----------
    eq : str
        The lecture's equation number, e.g. ``"2"`` or ``"5"``; ``""`` for a
        check or a step the lecture does not number.
    title : str
        What the step does, in words.
    latex : str
        The formula, LaTeX.
    values : dict
        The numbers computed here by name: floats, ints, strings, arrays.
    note : str
        A remark for the student (a typo in the slide, a choice made here).
    """

    eq: str
    title: str
    latex: str
    values: dict[str, Any] = field(default_factory=dict)
    note: str = ""

    def to_dict(self) -> dict:
        return {
            "eq": self.eq,
            "title": self.title,
            "latex": self.latex,
            "values": jsonable(self.values),
            "note": self.note,
        }


@dataclass(frozen=True)
class Line:
    """The words of one step: the lecture's equation number, a title, the formula, a standing note.

    ``title`` may hold ``{name}`` fields, filled when the step is made (e.g.
    the size of the system).
    """

    eq: str
    title: str
    latex: str
    note: str = ""


class Sheet(Mapping[str, Line]):
    r"""A method's words, apart from its arithmetic: key -> :class:`Line`.

    The arithmetic emits ``SHEET.step("5", values)``; the title, the LaTeX and
    the standing note come from here. A key is the equation number where the
    step has one of its own (``"5"``), else a name (``"2-solve"``, ``"checks"``).

    >>> sheet = Sheet({"2": Line("2", "The {rows} x 12 system", r"\mathcal{P}\mathbf{m} = 0")})
    >>> s = sheet.step("2", {"n_points": 6}, rows=12)
    >>> s.eq, s.title
    ('2', 'The 12 x 12 system')
    """

    def __init__(self, lines: Mapping[str, Line]):
        self._lines = dict(lines)

    def __getitem__(self, key: str) -> Line:
        return self._lines[key]

    def __iter__(self):
        return iter(self._lines)

    def __len__(self) -> int:
        return len(self._lines)

    def step(
        self,
        key: str,
        values: dict[str, Any] | None = None,
        *,
        note: str | None = None,
        **title_fields: Any,
    ) -> "Step":
        """The step ``key`` with its computed ``values``; ``note`` replaces the standing note."""
        line = self._lines[key]
        title = line.title.format(**title_fields) if title_fields else line.title
        return Step(
            line.eq, title, line.latex, dict(values or {}), line.note if note is None else note
        )


@dataclass(frozen=True, eq=False)
class Estimate:
    """The result of a method.

    Attributes
    ----------
    camera : Camera
        The recovered camera (its R may be slightly non-orthonormal for m34).
    M : (3, 4) ndarray
        The projection matrix as the method found it (unit norm for
        homogeneous, m34 = 1 for m34), before rescaling.
    reprojected_px : (N, 2) ndarray
        The estimate's projections of the points used.
    residuals_px : (N, 2) ndarray
        observed - reprojected.
    rms_px : float
        sqrt(mean |residual|^2), per point, Euclidean, pixels.
    sigma : dict or None
        One standard deviation by parameter name (refine only).
    covariance : ndarray or None
        With ``sigma_names`` its order.
    """

    camera: Camera
    M: np.ndarray
    reprojected_px: np.ndarray
    residuals_px: np.ndarray
    rms_px: float
    sigma: dict[str, float] | None = None
    covariance: np.ndarray | None = None
    sigma_names: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class Derivation:
    """A method's ordered steps and its estimate."""

    method: str
    steps: tuple[Step, ...]
    estimate: Estimate
    warnings: tuple[str, ...] = ()
    options: dict[str, Any] = field(default_factory=dict)

    def step(self, eq: str) -> Step:
        """The first step with equation number ``eq``."""
        for s in self.steps:
            if s.eq == eq:
                return s
        raise KeyError(f"no step for eq. ({eq}) in the {self.method} derivation")

    def value(self, name: str) -> Any:
        """The last value called ``name`` computed in any step."""
        for s in reversed(self.steps):
            if name in s.values:
                return s.values[name]
        raise KeyError(name)

    def summary(self) -> dict:
        """The flat JSON object of ``calib-lab solve --json``."""
        cam = self.estimate.camera
        out = {
            "method": self.method,
            "n_points": int(len(self.estimate.residuals_px)),
            "K": cam.K.tolist(),
            "R": cam.R_cam_world.tolist(),
            "t": cam.t_cam_world_mm.tolist(),
            "M": self.estimate.M.tolist(),
            "alpha": float(cam.alpha),
            "beta": float(cam.beta),
            "theta": float(cam.theta),
            "theta_deg": cam.theta_deg,
            "u0": float(cam.u0),
            "v0": float(cam.v0),
            "kappa": list(cam.kappa),
            "center_px": cam.distortion_center_px.tolist(),
            "rms_px": float(self.estimate.rms_px),
            "options": jsonable(self.options),
            "warnings": list(self.warnings),
        }
        if self.estimate.sigma is not None:
            # An undetermined parameter's sigma is inf: null in JSON (which has no infinity).
            out["sigma"] = {k: float(v) if np.isfinite(v) else None
                            for k, v in self.estimate.sigma.items()}
        return out

    def to_dict(self) -> dict:
        """Everything: the summary, the steps and the residuals."""
        out = self.summary()
        out["steps"] = [s.to_dict() for s in self.steps]
        out["residuals_px"] = self.estimate.residuals_px.tolist()
        return out


def reprojection(observed_px: np.ndarray, reprojected_px: np.ndarray) -> tuple[np.ndarray, float]:
    """Residuals (observed - reprojected) and their RMS (per point, Euclidean, pixels)."""
    residuals = np.asarray(observed_px, float) - np.asarray(reprojected_px, float)
    rms = (
        float(np.sqrt(np.einsum("ij,ij->", residuals, residuals) / len(residuals)))
        if len(residuals)
        else float("nan")
    )
    return residuals, rms


def residual_summary(residuals_px: np.ndarray) -> dict[str, float]:
    """The values of every method's reprojection step: RMS, largest and median residual (px)."""
    r = np.asarray(residuals_px, float)
    norms = np.sqrt(np.einsum("ij,ij->i", r, r))
    if not len(norms):
        return {
            "rms_px": float("nan"),
            "max_residual_px": float("nan"),
            "median_residual_px": float("nan"),
        }
    return {
        "rms_px": float(np.sqrt(np.mean(norms**2))),
        "max_residual_px": float(norms.max()),
        "median_residual_px": float(np.median(norms)),
    }


def jsonable(value: Any) -> Any:
    """Arrays to nested lists, numpy scalars to Python ones, recursively."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
