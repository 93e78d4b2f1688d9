"""Every parameter of the camera model, named once: symbol, unit, display factor, limits.

The results table, the derivation panel, the homework tab, the Monte Carlo
study and the command line all read this table; none writes a label, a unit
or a limit of its own.

Names are the lecture's (eq. 4, eq. 17). Inside the library angles are radians
(:mod:`calib.conventions`); ``factor`` turns an inside value into the shown
one (degrees for theta and the rotation vector).

The rotation has one name per component: ``rx, ry, rz``, the rotation vector
of ``R_cam_world`` (axis times angle, radians; shown in degrees), the
parameters refine adjusts and the Monte Carlo study reports.

>>> from calib.parameters import PARAMETERS, shown
>>> PARAMETERS["theta"].unit, round(shown("theta", 1.5707963267948966), 6)
('deg', 90.0)
>>> PARAMETERS["alpha"].label
'α (px)'
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import CalibError

__all__ = [
    "Parameter",
    "PARAMETERS",
    "CAMERA_PARAMETERS",
    "ROTATION",
    "TRANSLATION",
    "INTRINSICS",
    "MAX_KAPPA_TERMS",
    "GROUPS",
    "SYMBOLS",
    "kappa_names",
    "parameter_names",
    "shown",
    "label",
    "symbol",
    "check_distortion_terms",
]

# The lecture: lambda = 1 + sum_{p=1}^{q} kappa_p d^(2p), "with q <= 3".
MAX_KAPPA_TERMS = 3
_DEG = float(np.degrees(1.0))


@dataclass(frozen=True)
class Parameter:
    """One parameter of the camera model.

    Attributes
    ----------
    name : str
        The library's name (``alpha``, ``theta``, ``rx``, ``kappa1``).
    symbol : str
        Unicode symbol for tables (``α``).
    latex : str
        LaTeX symbol (``\\alpha``).
    unit : str
        The unit it is shown in (``px``, ``deg``, ``mm``; ``""`` dimensionless).
    factor : float
        shown value = factor * library value (radians to degrees for angles).
    description : str
        What it is, in words.
    low, high : float
        The range a user may set, in shown units (the lab's sliders, the
        homework's checks); ``-inf, inf`` where none applies.
    """

    name: str
    symbol: str
    latex: str
    unit: str
    factor: float
    description: str
    low: float = -np.inf
    high: float = np.inf

    @property
    def label(self) -> str:
        """Symbol and unit, for a table header or a row: ``α (px)``."""
        return f"{self.symbol} ({self.unit})" if self.unit else self.symbol

    def shown(self, value: float) -> float:
        """The library value in the unit shown."""
        return float(value) * self.factor

    def library(self, shown_value: float) -> float:
        """The shown value in the library's unit."""
        return float(shown_value) / self.factor


def _kappa(p: int) -> Parameter:
    sub = "₁₂₃"[p - 1]
    return Parameter(
        f"kappa{p}",
        f"κ{sub}",
        rf"\kappa_{p}",
        "",
        1.0,
        f"radial distortion coefficient of d^{2 * p} (eq. 17)",
        -1.0,
        1.0,
    )


_ALL = (
    # Bounds a student can reach: 300 px is a wide-angle lens at 768 px, 4000 px a telephoto;
    # theta within 30 degrees of a right angle ("theta is always in the neighborhood of pi/2").
    Parameter("alpha", "α", r"\alpha", "px", 1.0, "focal length along u, pixels", 300.0, 4000.0),
    Parameter("beta", "β", r"\beta", "px", 1.0, "focal length along v, pixels", 300.0, 4000.0),
    Parameter(
        "theta",
        "θ",
        r"\theta",
        "deg",
        _DEG,
        "angle between the image axes (90 deg: no skew)",
        60.0,
        120.0,
    ),
    Parameter("u0", "u₀", "u_0", "px", 1.0, "principal point, u", 0.0, 1920.0),
    Parameter("v0", "v₀", "v_0", "px", 1.0, "principal point, v", 0.0, 1440.0),
    Parameter("rx", "ω_x", r"\omega_x", "deg", _DEG, "rotation vector of R, x component"),
    Parameter("ry", "ω_y", r"\omega_y", "deg", _DEG, "rotation vector of R, y component"),
    Parameter("rz", "ω_z", r"\omega_z", "deg", _DEG, "rotation vector of R, z component"),
    Parameter("tx", "t_x", "t_x", "mm", 1.0, "translation, x (camera frame)"),
    Parameter("ty", "t_y", "t_y", "mm", 1.0, "translation, y (camera frame)"),
    Parameter("tz", "t_z", "t_z", "mm", 1.0, "translation, z: the world origin's depth"),
    *(_kappa(p) for p in range(1, MAX_KAPPA_TERMS + 1)),
)

PARAMETERS: dict[str, Parameter] = {p.name: p for p in _ALL}
INTRINSICS = ("alpha", "beta", "theta", "u0", "v0")
ROTATION = ("rx", "ry", "rz")
TRANSLATION = ("tx", "ty", "tz")
CAMERA_PARAMETERS = INTRINSICS + ROTATION + TRANSLATION
# Names for several parameters at once (refine's fix option).
GROUPS: dict[str, tuple[str, ...]] = {
    "rotation": ROTATION,
    "t": TRANSLATION,
    "principal_point": ("u0", "v0"),
    "kappa": tuple(f"kappa{p}" for p in range(1, MAX_KAPPA_TERMS + 1)),
}

# Symbols of the other quantities a derivation shows (its intermediates), by their value names.
SYMBOLS: dict[str, str] = {
    **{p.name: p.symbol for p in _ALL},
    "theta": "θ (rad)",
    "theta_deg": "θ (deg)",
    "rho": "ρ",
    "epsilon": "ε",
    "cos_theta": "cos θ",
    "a1": "a₁",
    "a2": "a₂",
    "a3": "a₃",
    "b": "b",
    "a1_x_a3": "a₁ × a₃",
    "a2_x_a3": "a₂ × a₃",
    "norm_a1_x_a3": "|a₁ × a₃|",
    "norm_a2_x_a3": "|a₂ × a₃|",
    "r1": "r₁",
    "r2": "r₂",
    "r3": "r₃",
    "m34": "m₃₄",
    "m1": "m₁",
    "m2": "m₂",
    "m3": "m₃",
    "m14": "m₁₄",
    "m24": "m₂₄",
    "norm_m3": "|m₃|",
    "kappa": "κ",
    "singular_values": "singular values",
    "rms_px": "RMS (px)",
    "n_points": "n",
    "R": "R",
    "K": "K",
    "M": "M",
    "t": "t",
}


def kappa_names(q: int) -> tuple[str, ...]:
    """``kappa1 .. kappa{q}``."""
    return tuple(f"kappa{p}" for p in range(1, int(q) + 1))


def parameter_names(q: int) -> tuple[str, ...]:
    """The full camera model with q kappa terms: intrinsics, rotation, translation, kappa."""
    return CAMERA_PARAMETERS + kappa_names(q)


def shown(name: str, value: float) -> float:
    """``value`` (library units) in the unit parameter ``name`` is shown in."""
    return PARAMETERS[name].shown(value)


def label(name: str) -> str:
    """``α (px)`` for a parameter; the name itself for anything else."""
    p = PARAMETERS.get(name)
    return p.label if p is not None else name


def symbol(name: str) -> str:
    """The symbol of a parameter or of a derivation's quantity; words for anything else."""
    return SYMBOLS.get(name, name.replace("_", " "))


def check_distortion_terms(q, *, minimum: int = 0) -> int:
    """q, the number of kappa terms, as an int in ``minimum .. MAX_KAPPA_TERMS``.

    Raises
    ------
    CalibError
        Naming the parameter ``distortion_terms`` (the command line maps it to its flag).
    """
    ok = (
        isinstance(q, (int, np.integer))
        and not isinstance(q, bool)
        and minimum <= q <= MAX_KAPPA_TERMS
    )
    if not ok:
        choices = ", ".join(str(k) for k in range(minimum, MAX_KAPPA_TERMS + 1))
        raise CalibError(
            f"the number of distortion terms q must be one of {choices} "
            f"(the lecture's q <= {MAX_KAPPA_TERMS}), got {q!r}",
            parameter="distortion_terms",
        )
    return int(q)
