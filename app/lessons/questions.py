"""A lesson's questions: the answer is a quantity the lab computes, never a number in the file.

A question names its answer (``answer = "smallest_singular_value"``); the
expected value is read from the derivation of the step's setting (or its
estimate, or the true camera of a synthetic scene) by :data:`ANSWERS`, and a
student's text is checked against it with the question's tolerance.

>>> from app.lab.compute import compute
>>> from app.lab.state import LabState
>>> q = Question("How many equations?", "n_equations", Tolerance("absolute", 0.0), "Two per point.")
>>> r = compute(LabState.from_scene("two-faces"))
>>> expected_answer(q, r)
1024.0
>>> check_answer(q, "1024", r)[0], check_answer(q, "1023", r)[0]
(True, False)
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from calib.derivation import Derivation
from calib.instruments import correlation_matrix

__all__ = ["Tolerance", "Question", "Quantity", "ANSWERS", "QuestionError", "expected_answer",
           "check_answer", "parse_number", "typed_answer", "MAX_ANSWER_CHARS"]


class QuestionError(ValueError):
    """A question that cannot be answered from the given result (wrong method, failed solve)."""


@dataclass(frozen=True)
class Tolerance:
    """How close an answer must be: ``relative`` (a fraction of |expected|) or ``absolute``."""

    kind: str
    value: float

    def accepts(self, given: float, expected: float) -> bool:
        err = abs(given - expected)
        if self.kind == "relative":
            return err <= self.value * abs(expected) or err <= 1e-12 * max(1.0, abs(expected))
        return err <= self.value or err <= 1e-12 * max(1.0, abs(expected))

    def __str__(self) -> str:
        return f"{self.value * 100:g} %" if self.kind == "relative" else f"{self.value:g}"


@dataclass(frozen=True)
class Question:
    """A step's question: the prompt, the NAME of the computed answer, its tolerance, why when
    wrong."""

    prompt: str
    answer: str
    tolerance: Tolerance
    explain: str


@dataclass(frozen=True)
class Quantity:
    """A quantity a question may ask for: what it is, and how it is read from a lab's result."""

    description: str
    read: Callable[[Derivation, Any], float]


# ---- how the quantities are read ---------------------------------------------------------------

def _value(name: str) -> Callable[[Derivation, Any], float]:
    """The last scalar called ``name`` in the derivation's steps."""
    def read(d: Derivation, _result) -> float:
        try:
            return float(np.asarray(d.value(name)))
        except KeyError:
            raise QuestionError(f"the {d.method} derivation has no value {name!r}") from None
    return read


def _singular(index: int) -> Callable[[Derivation, Any], float]:
    """sigma_k of the homogeneous system (eq. 2), k = index + 1, descending order."""
    def read(d: Derivation, _result) -> float:
        s = np.asarray(_array(d, "singular_values"))
        if d.method != "homogeneous" or len(s) != 12:
            raise QuestionError(f"sigma_{index + 1} is a singular value of the 2n x 12 system of "
                                f"eq. (2): use the homogeneous method (this is {d.method})")
        return float(s[index])
    return read


def _array(d: Derivation, name: str):
    try:
        return d.value(name)
    except KeyError:
        raise QuestionError(f"the {d.method} derivation has no value {name!r}") from None


def _shape(axis: int) -> Callable[[Derivation, Any], float]:
    def read(d: Derivation, _result) -> float:
        return float(_array(d, "shape")[axis])
    return read


def _camera(attr: str, scale: float = 1.0) -> Callable[[Derivation, Any], float]:
    def read(d: Derivation, _result) -> float:
        return float(getattr(d.estimate.camera, attr)) * scale
    return read


def _translation(axis: int) -> Callable[[Derivation, Any], float]:
    def read(d: Derivation, _result) -> float:
        return float(d.estimate.camera.t_cam_world_mm[axis])
    return read


def _kappa(p: int) -> Callable[[Derivation, Any], float]:
    def read(d: Derivation, _result) -> float:
        k = d.estimate.camera.kappa
        return float(k[p - 1]) if len(k) >= p else 0.0
    return read


def _sigma(name: str) -> Callable[[Derivation, Any], float]:
    """One standard deviation from refine's covariance."""
    def read(d: Derivation, _result) -> float:
        sigma = d.estimate.sigma or {}
        if name not in sigma:
            raise QuestionError(f"sigma of {name} comes from refine's covariance "
                                f"(this is {d.method}"
                                + (", where it is held fixed)" if sigma else ")"))
        return float(sigma[name])
    return read


def _correlation(a: str, b: str) -> Callable[[Derivation, Any], float]:
    def read(d: Derivation, _result) -> float:
        est = d.estimate
        if est.covariance is None or a not in est.sigma_names or b not in est.sigma_names:
            raise QuestionError(f"the correlation of {a} and {b} comes from refine's covariance "
                                f"(this is {d.method})")
        corr = correlation_matrix(est.covariance)
        return float(corr[est.sigma_names.index(a), est.sigma_names.index(b)])
    return read


def _row(name: str, what: str) -> Callable[[Derivation, Any], float]:
    """From the results table of a lab result: the estimate's error, or the truth."""
    def read(_d: Derivation, result) -> float:
        rows = {r.name: r for r in getattr(result, "rows", ())}
        row = rows.get(name)
        value = None if row is None else (row.abs_error if what == "error" else row.true)
        if value is None:
            raise QuestionError(f"{name}'s {'error' if what == 'error' else 'true value'} "
                                "needs a synthetic scene (the true camera) and a lab result, "
                                "not a points file")
        return float(value)
    return read


def _build() -> dict[str, Quantity]:
    plain = {
        "n_points": "points used (eq. 1 or 10)",
        "smallest_singular_value": "sigma_12 of P (eq. 2), |P m| at the solution",
        "condition_sigma1_over_sigma11": "sigma_1 / sigma_11 of P (eq. 2): how well m is "
                                         "pinned down",
        "condition_before": "sigma_1 / sigma_11 of P before Hartley normalization",
        "condition_after": "sigma_1 / sigma_11 of P after Hartley normalization",
        "condition_ratio": "how much Hartley normalization divides the condition number by",
        "rho": "the scale rho = epsilon / |a3| (eq. 5)",
        "epsilon": "the sign epsilon (eq. 5 or the radial method's choice)",
        "norm_a1_x_a3": "|a1 x a3| (eq. 7)",
        "norm_a2_x_a3": "|a2 x a3| (eq. 7)",
        "cos_theta": "cos theta (eq. 8 or 22)",
        "det_R": "det R of the recovered rotation",
        "max_abs_RtR_minus_I": "max |R^T R - I|: how far R is from a rotation",
        "rms_px": "RMS reprojection error (px)",
        "max_residual_px": "largest reprojection error (px)",
        "rank": "rank of K (eq. 12)",
        "condition": "sigma_1 / sigma_11 of K (eq. 12)",
        "condition_of_normal_equations": "the condition number of K^T K (eq. 12 as written)",
        "norm_m3": "|m3| (eq. 14)",
        "m34": "m34 = 1 / |m3| (eq. 14)",
        "r1_dot_r2": "r1 . r2 of the m34 decomposition: 0 for a rotation",
        "theta_implied_deg": "the skew angle the m34 rows imply (deg)",
        "norm_a1": "|a1| (eq. 22)",
        "norm_a2": "|a2| (eq. 22)",
        "beta_over_alpha": "beta / alpha = |a2| / |a1| (eq. 22)",
        "alpha_over_rho": "alpha / rho (eq. 23)",
        "points_agreeing": "points whose sign agrees with the chosen epsilon",
        "alpha_start": "alpha from the linear start of eq. (27)",
        "tz_start": "t_z from the linear start of eq. (27)",
        "residual_rms_px": "RMS of the nonlinear fit of eq. (28) (px)",
        "iterations": "Levenberg-Marquardt iterations of refine",
        "sigma_px": "the noise level refine estimates from its residuals (px)",
        "start_rms_px": "RMS of refine's linear start (px)",
    }
    answers = {name: Quantity(desc, _value(name)) for name, desc in plain.items()}
    answers.update({
        "n_equations": Quantity("rows of the method's linear system (2n for eqs. 2 and 12, "
                                "n for eq. 20)", _shape(0)),
        "n_columns": Quantity("columns of the method's linear system (12, 11 or 8)", _shape(1)),
        "sigma_1": Quantity("largest singular value of P (eq. 2)", _singular(0)),
        "sigma_11": Quantity("second smallest singular value of P (eq. 2)", _singular(10)),
        "sigma_12": Quantity("smallest singular value of P (eq. 2)", _singular(11)),
        "alpha": Quantity("estimated alpha (px)", _camera("alpha")),
        "beta": Quantity("estimated beta (px)", _camera("beta")),
        "theta_deg": Quantity("estimated skew angle theta (deg)", _camera("theta_deg")),
        "u0": Quantity("estimated u0 (px)", _camera("u0")),
        "v0": Quantity("estimated v0 (px)", _camera("v0")),
        "tx": Quantity("estimated t_x (mm)", _translation(0)),
        "ty": Quantity("estimated t_y (mm)", _translation(1)),
        "tz": Quantity("estimated t_z (mm)", _translation(2)),
        "correlation_alpha_tz": Quantity("correlation of alpha and t_z in refine's covariance",
                                         _correlation("alpha", "tz")),
        "correlation_alpha_beta": Quantity("correlation of alpha and beta in refine's covariance",
                                           _correlation("alpha", "beta")),
    })
    for p in (1, 2, 3):
        answers[f"kappa{p}"] = Quantity(f"estimated kappa_{p}", _kappa(p))
    for name, unit in (("alpha", "px"), ("beta", "px"), ("theta_deg", "deg"), ("u0", "px"),
                       ("v0", "px"), ("tx", "mm"), ("ty", "mm"), ("tz", "mm"), ("kappa1", "")):
        answers[f"sigma_{name}"] = Quantity(
            f"one sigma of {name} from refine's covariance {unit}".rstrip(), _sigma(name))
    for name, row in (("alpha", "alpha"), ("beta", "beta"), ("theta_deg", "theta_deg"),
                      ("u0", "u0"), ("v0", "v0"), ("tz", "tz_mm")):
        answers[f"error_{name}"] = Quantity(f"estimate minus truth of {name}", _row(row, "error"))
        answers[f"true_{name}"] = Quantity(f"the true camera's {name}", _row(row, "true"))
    return answers


ANSWERS: dict[str, Quantity] = _build()


# ---- expected answers and checks ---------------------------------------------------------------

def _derivation(derivation_or_result) -> tuple[Derivation, Any]:
    if isinstance(derivation_or_result, Derivation):
        return derivation_or_result, None
    derivation = getattr(derivation_or_result, "derivation", None)
    if derivation is None:
        error = getattr(derivation_or_result, "error", None)
        raise QuestionError(f"no derivation to answer from: {error}" if error
                            else "no derivation to answer from")
    return derivation, derivation_or_result


def expected_answer(question: Question, derivation_or_result, answers=None) -> float:
    """The value the lab computes for ``question.answer``.

    Parameters
    ----------
    question : Question
    derivation_or_result : Derivation or app.lab.compute.LabResult
        A result also gives the truth (``error_*``, ``true_*`` answers).
    answers : dict, optional
        The quantities by name; :data:`ANSWERS` by default (another lab's table, e.g. the
        board lesson's :data:`app.lessons.board_lesson.BOARD_ANSWERS`).

    Raises
    ------
    QuestionError
        When the quantity is not in this derivation (another method, a failed solve).
    """
    quantity = (ANSWERS if answers is None else answers).get(question.answer)
    if quantity is None:
        raise QuestionError(f"unknown answer name {question.answer!r}")
    derivation, result = _derivation(derivation_or_result)
    value = quantity.read(derivation, result)
    if not math.isfinite(value):
        raise QuestionError(f"{question.answer} is not finite here ({value})")
    return value


# A number as a student types it, matched in one pass: possessive quantifiers (``++``, ``*+``) never
# give back what they took, so the work is linear in the text (the old two-pattern parse was
# quadratic: "1" + 24,000 spaces + "x" held the GIL, and every lab, for 13 s).
_NUMBER = re.compile(r"(?P<mantissa>[+-]?+(?:\d++(?:[.,]\d*+)?+|[.,]\d++))"
                     r"(?:[eE](?P<e>[+-]?+\d++)"
                     r"|\s*+(?:[x×*·]|\\times|\\cdot)\s*+10\s*+\^"
                     r"\s*+\{?+\s*+(?P<power>[+-]?+\d++)\s*+\}?+)?+")
# Digit groups a student separates with a space ("1 024"): the space dropped before parsing.
_DIGIT_GROUP_SPACE = re.compile(r"(?<=\d) (?=\d{3}\b)")
# An answer is one number: "-1.234 567 x 10^{-12}" has 21 characters; a longer text is not parsed.
MAX_ANSWER_CHARS = 64


def parse_number(text: str) -> float | None:
    """A number as a student types it, or None.

    Accepts ``970.3``, ``-1.2e-3``, ``1.2 x 10^-3`` (also ``×``, ``*``, ``·``,
    ``\\times``), a decimal comma (``0,5``), a Unicode minus and thin spaces
    between digit groups (``1 024``). Refuses NaN and infinity. Linear in the
    length of ``text`` (callers bound it first: :data:`MAX_ANSWER_CHARS`).
    """
    s = str(text).strip().replace("\u2212", "-").replace("\u2009", "").replace("\u202f", "")
    m = _NUMBER.fullmatch(_DIGIT_GROUP_SPACE.sub("", s))
    if m is None:
        return None
    mantissa = m.group("mantissa").replace(",", ".")
    exponent = m.group("e") or m.group("power")
    value = float(mantissa if exponent is None else f"{mantissa}e{exponent}")
    return value if math.isfinite(value) else None


def typed_answer(value: float, tolerance: Tolerance, digits: int = 4) -> str:
    """``value`` as a student would type it: ``digits`` significant digits, more if the tolerance
    needs them."""
    for k in range(digits, 17):
        text = f"{value:.{k}g}"
        if tolerance.accepts(float(text), value):
            return text
    return repr(float(value))


def check_answer(question: Question, given_text: str, result, answers=None) -> tuple[bool, str]:
    """Check a student's answer against the lab's value.

    Returns
    -------
    (ok, message)
        The message says what was wrong: not a number, too high or too low
        (with the question's explanation), or confirms the lab's value.
    """
    if len(str(given_text)) > MAX_ANSWER_CHARS:
        return False, (f"an answer is one number, at most {MAX_ANSWER_CHARS} characters; this one "
                       f"has {len(str(given_text)):,}: type the number only")
    given = parse_number(given_text)
    if given is None:
        shown = str(given_text).strip()
        return False, (f"{shown!r} is not a number: type digits only, e.g. 970.3, -0.25 or 1.2e-3"
                       if shown else "type a number first")
    expected = expected_answer(question, result, answers)
    shown_expected = typed_answer(expected, question.tolerance, digits=6)
    if question.tolerance.accepts(given, expected):
        return True, f"Right: the lab computes {question.answer} = {shown_expected}."
    direction = "high" if given > expected else "low"
    return False, f"Not quite: {given_text.strip()} is too {direction} " \
                  f"(tolerance {question.tolerance}). " \
                  f"{question.explain}".rstrip()
