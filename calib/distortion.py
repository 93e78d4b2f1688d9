"""The lecture's radial distortion model (eqs. 17-18).

The observed point p is the ideal (pinhole) point pulled towards the
distortion center c:

    (p - c) = (p_ideal - c) / lambda,    lambda = 1 + sum_{p=1}^{q} kappa_p d^(2p)

with d^2 the squared radius of the *observed* point in normalized coordinates
(eq. 18, with x = p - c):

    d^2 = u^2 / alpha^2 + v^2 / beta^2 + 2 u v cos(theta) / (alpha beta)

so ``d^2 = |N x|^2`` with ``N = [[1/alpha, cos(theta)/beta], [0, sin(theta)/beta]]``,
the inverse of K's upper-left 2 x 2 block.

Undistorting (observed -> ideal) is explicit: multiply by lambda. Distorting
(ideal -> observed) means solving, per point, for the observed radius r:

    f(r) = r (1 + kappa_1 r^2 + kappa_2 r^4 + kappa_3 r^6) = r_ideal

f must increase over the radii the image covers; where it does not, two
observed points share an ideal one and the model is not invertible there.
"""

from __future__ import annotations

import numpy as np

from .errors import CalibError

__all__ = [
    "normalizing_matrix",
    "d2_from_centered",
    "lambda_from_d2",
    "undistort",
    "distort",
    "observed_radius",
    "max_invertible_radius",
]


def normalizing_matrix(alpha: float, beta: float, theta: float) -> np.ndarray:
    """N with d^2 = |N (p - c)|^2 (eq. 18); the inverse of K[:2, :2]."""
    return np.array([[1.0 / alpha, np.cos(theta) / beta], [0.0, np.sin(theta) / beta]])


def d2_from_centered(x_px: np.ndarray, alpha: float, beta: float, theta: float) -> np.ndarray:
    """Eq. (18): squared normalized radius of centered pixels ``x_px`` (N, 2)."""
    u, v = x_px[:, 0], x_px[:, 1]
    return u**2 / alpha**2 + v**2 / beta**2 + 2.0 * u * v * np.cos(theta) / (alpha * beta)


def lambda_from_d2(d2: np.ndarray, kappa) -> np.ndarray:
    """lambda = 1 + sum_p kappa_p d^(2p) (eq. 17), Horner's rule."""
    lam = np.zeros_like(np.asarray(d2, dtype=float))
    for k in reversed(tuple(kappa)):
        lam = (lam + k) * d2
    return 1.0 + lam


def undistort(observed_px, center_px, kappa, alpha, beta, theta) -> np.ndarray:
    """Observed -> ideal pixels: ``c + lambda (p - c)``."""
    c = np.asarray(center_px, dtype=float)
    x = np.asarray(observed_px, dtype=float) - c
    lam = lambda_from_d2(d2_from_centered(x, alpha, beta, theta), kappa)
    return c + lam[:, None] * x


def _f_and_slope(r: np.ndarray, kappa) -> tuple[np.ndarray, np.ndarray]:
    """f(r) = r lambda(r^2) and f'(r) = 1 + sum_p (2p + 1) kappa_p r^(2p), by Horner's rule in
    r^2."""
    r2 = r * r
    return _f(r, r2, kappa), _slope(r2, kappa)


# Horner's rule from the highest term ((0 + kappa_q) r^2 is kappa_q r^2), in place: Newton calls
# these
# once per step, and the slope only when a step follows.
def _f(r: np.ndarray, r2: np.ndarray, kappa) -> np.ndarray:
    """f(r) = r lambda(r^2), given r and r^2."""
    if not len(kappa):
        return r * 1.0
    f = kappa[-1] * r2
    for p in range(len(kappa) - 1, 0, -1):
        f += kappa[p - 1]
        f *= r2
    f += 1.0
    f *= r
    return f


def _slope(r2: np.ndarray, kappa) -> np.ndarray:
    """f'(r) = 1 + sum_p (2p + 1) kappa_p r^(2p), given r^2."""
    if not len(kappa):
        return np.ones_like(r2)
    slope = (2 * len(kappa) + 1) * kappa[-1] * r2
    for p in range(len(kappa) - 1, 0, -1):
        slope += (2 * p + 1) * kappa[p - 1]
        slope *= r2
    slope += 1.0
    return slope


def max_invertible_radius(kappa, r_limit: float) -> float:
    """The largest observed radius up to which f(r) increases (at most ``r_limit``).

    f'(r) = 1 + 3 kappa_1 r^2 + 5 kappa_2 r^4 + 7 kappa_3 r^6 is a cubic in
    s = r^2; its smallest positive root, if any, ends the invertible range.

    Where f' is certainly positive on (0, r_limit] (every camera a student
    sets up, :func:`_positive_on_unit_interval`), that is the answer, without
    a root finder. Otherwise the cubic is solved in x = s / r_limit^2,
    so that only roots in (0, 1] matter, and a leading term too small to change
    f' on [0, r_limit] (a kappa_3 of 1e-70, a denormal) is dropped first: left
    in, it sends ``numpy.roots`` to huge or non-finite roots and spoils the
    small ones.
    """
    kappa = tuple(float(k) for k in kappa)
    if not any(kappa):
        return float(r_limit)
    s_limit = float(r_limit) ** 2
    # f'(r) as a polynomial in x, lowest power first: c_p = (2p + 1) kappa_p s_limit^p.
    coeffs = [1.0] + [(2 * p + 1) * k * s_limit**p for p, k in enumerate(kappa, start=1)]
    if _positive_on_unit_interval(coeffs):
        return float(r_limit)
    scale = max(abs(c) for c in coeffs)
    while (
        len(coeffs) > 1 and abs(coeffs[-1]) <= 1e-15 * scale
    ):  # below rounding of the largest term
        coeffs.pop()
    roots = np.roots(coeffs[::-1]) if len(coeffs) > 1 else np.array([])
    x = [
        z.real
        for z in np.atleast_1d(roots)
        if abs(z.imag) <= 1e-9 * max(1.0, abs(z)) and 0 < z.real <= 1
    ]
    return float(np.sqrt(min(x) * s_limit)) if x else float(r_limit)


def _positive_on_unit_interval(coeffs: list[float]) -> bool:
    """True when sum_p c_p x^p > 0 for every x in [0, 1] is certain (c_0 = 1 > 0).

    The polynomial is bounded below on [0, 1] by c_0 + sum of its negative
    coefficients; when that is positive no root can lie there. Else, if it is
    concave on [0, 1] (its second derivative is at most 2 c_2 + sum_{p >= 3}
    p (p - 1) max(c_p, 0) there), it lies above the chord from x = 0 to 1, so
    a value at x = 1 clearly above zero (beyond rounding) is enough (a
    positive kappa_1 against a large negative kappa_2, where an optimizer
    often goes). Otherwise the caller solves for the roots.
    """
    if coeffs[0] + sum(c for c in coeffs[1:] if c < 0) > 0:
        return True
    if len(coeffs) < 3:
        return False
    curvature = 2 * coeffs[2] + sum(
        p * (p - 1) * max(c, 0.0) for p, c in enumerate(coeffs[3:], start=3)
    )
    return curvature <= 0 and sum(coeffs) > 1e-9 * sum(abs(c) for c in coeffs)


def distort(ideal_px, center_px, kappa, alpha, beta, theta, r_max=None) -> np.ndarray:
    """Ideal -> observed pixels, solving eq. (17) per point.

    Parameters
    ----------
    ideal_px : (N, 2) array_like
        Pinhole projections.
    center_px : (2,) array_like
        Distortion center c.
    kappa : sequence of float
        kappa_1 .. kappa_q, q <= 3.
    alpha, beta, theta : float
        Intrinsics defining d^2 (eq. 18).
    r_max : float, optional
        Normalized radius the model must be invertible up to (the image
        corners'); by default the largest radius asked for.

    Returns
    -------
    (N, 2) ndarray
        Observed pixels.

    Raises
    ------
    CalibError
        When f(r) stops increasing before ``r_max``, or a point's ideal radius
        is beyond the largest f can reach, or is not finite.

    Notes
    -----
    The observed point lies on the ray from c through the ideal one, since
    d^2 is a quadratic form: p - c = s (p_ideal - c) with r = s r_ideal. r is
    found by Newton's method safeguarded with bisection on [0, r_ok], where f
    increases, so it converges for every point f can reach.
    """
    kappa = tuple(float(k) for k in kappa)
    c = np.asarray(center_px, dtype=float)
    x = np.asarray(ideal_px, dtype=float) - c
    if not any(kappa) or len(x) == 0:
        return x + c
    r_ideal = np.sqrt(np.maximum(d2_from_centered(x, alpha, beta, theta), 0.0))
    r = observed_radius(r_ideal, kappa, r_max)
    scale = np.divide(r, r_ideal, out=np.ones_like(r), where=r_ideal > 0)
    return c + scale[:, None] * x


def observed_radius(r_ideal: np.ndarray, kappa, r_max=None) -> np.ndarray:
    """The observed radius r of each ideal one: f(r) = r lambda(r^2) = r_ideal (eq. 17).

    The root on f's increasing branch from 0 (see :func:`distort`, which scales each point's
    ray by r / r_ideal; normalized coordinates, d^2 = r^2).

    Raises
    ------
    CalibError
        As :func:`distort`.
    """
    kappa = tuple(float(k) for k in kappa)
    # A point at z = 0 (an optimizer's trial) has no radius to solve for.
    if not np.all(np.isfinite(r_ideal)):
        raise CalibError(
            "cannot distort a point with a non-finite ideal pixel (it projects to infinity)"
        )
    limit = float(np.max(r_ideal)) * 1.5 + 1e-9 if r_max is None else float(r_max)
    r_ok = max_invertible_radius(kappa, limit)
    f_ok, _ = _f_and_slope(np.array([r_ok]), kappa)
    if r_max is not None or np.any(r_ideal > f_ok[0]):
        # f's turning point may lie beyond the first range: look much further.
        r_ok = max_invertible_radius(kappa, limit * 4.0 + 10.0)
        if r_max is not None and r_ok < r_max:
            raise CalibError(
                f"kappa = {list(kappa)} makes the distortion non-invertible inside the image: "
                f"lambda(d) r stops increasing at normalized radius {r_ok:.3f} < {r_max:.3f} "
                "(the image corner)"
            )
        f_ok, _ = _f_and_slope(np.array([r_ok]), kappa)
    if np.any(r_ideal > f_ok[0] * (1 + 1e-12)):
        raise CalibError(
            f"kappa = {list(kappa)} cannot produce some points: their ideal radius exceeds the "
            f"largest the distortion reaches ({f_ok[0]:.3f}, normalized)"
        )
    r = _newton(r_ideal, kappa, r_ok)
    return _safeguarded_newton(r_ideal, kappa, r_ok) if r is None else r


# Plain Newton from r = r_ideal converges in 4-6 steps for every camera a student sets up;
# after this many it hands over to the safeguarded search.
_NEWTON_STEPS = 12


def _newton(r_ideal: np.ndarray, kappa: tuple[float, ...], r_ok: float) -> np.ndarray | None:
    """f(r) = r_ideal by plain Newton, or None if a step leaves [0, r_ok] or it does not converge.

    On [0, r_ok] f increases (f' > 0), so a root found there is the one the
    safeguarded search finds.
    """
    r = np.minimum(r_ideal, r_ok)
    tol = 1e-15 * np.maximum(r_ideal, 1.0)
    if r.size == 0:
        return r
    for _ in range(_NEWTON_STEPS):
        r2 = r * r
        g = _f(r, r2, kappa)
        g -= r_ideal  # f - r_ideal
        if (np.abs(g) <= tol).all():
            return r
        g /= _slope(r2, kappa)
        r = r - g
        if not (r.min() >= 0.0 and r.max() <= r_ok):  # False for a NaN too
            return None
    return None


def _safeguarded_newton(r_ideal: np.ndarray, kappa: tuple[float, ...], r_ok: float) -> np.ndarray:
    """f(r) = r_ideal by Newton safeguarded with bisection on [0, r_ok], where f increases."""
    lo = np.zeros_like(r_ideal)
    hi = np.full_like(r_ideal, r_ok)
    r = np.minimum(r_ideal, r_ok)
    tol = 1e-15 * np.maximum(r_ideal, 1.0)
    for _ in range(100):
        f, slope = _f_and_slope(r, kappa)
        g = f - r_ideal
        if np.all(np.abs(g) <= tol):
            break
        lo = np.where(g < 0, r, lo)
        hi = np.where(g > 0, r, hi)
        step = r - g / np.where(slope > 0, slope, 1.0)
        # A converged point stays where it is (a bisection step would move it off its root).
        r = np.where(
            np.abs(g) <= tol,
            r,
            np.where((step > lo) & (step < hi) & (slope > 0), step, 0.5 * (lo + hi)),
        )
    return r
