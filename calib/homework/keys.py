"""The worked key of a problem: a derivation, read from the library's own steps.

The key computes nothing itself. ``decompose-m34`` runs
:func:`calib.decompose.decompose_m34` (eqs. 13-16) on the given M,
``decompose-homogeneous`` runs :func:`calib.decompose.decompose_homogeneous`
(eqs. 3-9) with the stated sign of t_z, and ``dlt`` runs the homogeneous
method :func:`calib.methods.homogeneous.solve` (eqs. 1-9) on the given
correspondences. Each answer is then read from the step that computed it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..decompose import decompose_homogeneous, decompose_m34
from ..derivation import Step, jsonable
from ..errors import CalibError
from ..methods import solve
from .items import items_of
from .problems import Problem

__all__ = ["Key", "key_for"]


@dataclass(frozen=True, eq=False)
class Key:
    """A problem's answers and the steps that found them.

    Attributes
    ----------
    problem : Problem
    values : dict
        Answer item -> float (scalars) or ndarray (vectors; M as (3, 4)).
    steps : tuple of Step
        The derivation's steps, in order.
    warnings : tuple of str
    """

    problem: Problem
    values: dict[str, Any]
    steps: tuple[Step, ...]
    warnings: tuple[str, ...] = ()

    @property
    def kind(self) -> str:
        return self.problem.kind

    def step_for(self, name: str) -> Step | None:
        """The step that computed the answer ``name`` (the last one holding it)."""
        for step in reversed(self.steps):
            if name in step.values:
                return step
        return None

    def answers_dict(self) -> dict:
        """The answers as an answer file's JSON object (lists and floats)."""
        out = {}
        for it in items_of(self.kind):
            value = self.values[it.name]
            out[it.name] = (
                jsonable(np.asarray(value))
                if it.size > 1
                else (int(value) if it.rule == "exact" else float(value))
            )
        return out

    def to_dict(self) -> dict:
        """``homework key --json``: the answers at the top level (a valid answer file), then the
        steps."""
        return {
            "problem": self.problem.id,
            "kind": self.kind,
            **self.answers_dict(),
            "steps": [s.to_dict() for s in self.steps],
            "warnings": list(self.warnings),
        }


def _read(steps, names) -> dict[str, Any]:
    """The last value of each name in ``steps``."""
    out = {}
    for name in names:
        for step in reversed(steps):
            if name in step.values:
                out[name] = step.values[name]
                break
        else:
            raise KeyError(f"no step computed {name!r}")
    return out


def _m_from_given(given: dict) -> np.ndarray:
    """M with m34 = 1 from the rows (m1^T m14), (m2^T m24), (m3^T 1) of eq. (13)."""
    return np.array(
        [[*given["m1"], given["m14"]], [*given["m2"], given["m24"]], [*given["m3"], 1.0]]
    )


def _derive(problem: Problem) -> tuple[tuple[Step, ...], tuple[str, ...]]:
    """The steps and warnings of the library's derivation for ``problem``."""
    g = problem.given
    if problem.kind == "decompose-m34":
        dec = decompose_m34(_m_from_given(g), tz_positive=True)
        return tuple(dec.steps), tuple(dec.warnings)
    if problem.kind == "decompose-homogeneous":
        dec = decompose_homogeneous(g["M"], tz_positive=g["tz_positive"])
        return tuple(dec.steps), tuple(dec.warnings)
    derivation = solve(
        "homogeneous", g["points_world_mm"], g["pixels_px"], image_size_px=tuple(g["image_size_px"])
    )
    return tuple(derivation.steps), tuple(derivation.warnings)


def key_for(problem: Problem) -> Key:
    """The worked key of ``problem`` (see the module docstring).

    Raises
    ------
    CalibError
        When the given numbers describe no camera (an edited file: m3 = 0, a
        planar rig, ...).
    """
    with np.errstate(
        divide="ignore", invalid="ignore"
    ):  # a degenerate M is reported below, in words
        steps, warnings = _derive(problem)
    values = _read(steps, [it.name for it in items_of(problem.kind)])
    for name, value in values.items():
        values[name] = (
            np.asarray(value, dtype=float)
            if np.ndim(value)
            else (int(value) if name == "epsilon" else float(value))
        )
    bad = [n for n, v in values.items() if not np.all(np.isfinite(v))]
    if bad:
        raise CalibError(
            f"problem {problem.id}: the given numbers describe no camera ({', '.join(bad)} "
            "come out infinite or undefined)"
        )
    return Key(problem, values, steps, warnings)
