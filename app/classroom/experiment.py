"""The class experiment: every student's estimate of the same camera, pooled (pure, no viser).

Thirty students solving the lecturer's camera, each with their own noise, are a
Monte Carlo run of thirty trials. For every chosen parameter p the pool holds

- the estimates x_i and each student's predicted standard deviation s_i
  (refine's ``Estimate.sigma``; for a method that predicts none, the bound
  sigma sqrt(diag((J^T J)^-1)) at the truth from :mod:`calib.study`);
- the class mean x̄ = (1/n) sum x_i against the truth x*, and the spread
  sd = sqrt(sum (x_i - x̄)^2 / (n - 1)) against the predicted s (the median of the s_i);
- the coverage: the share of students with |x_i - x*| <= s_i. For an unbiased
  Gaussian estimate with the right s it is P(|Z| <= 1) = 68.3 %; a bias (a linear
  method with distortion) or an s too small shows as less.

>>> r = [Report("a", {"alpha": 970.5}, {"alpha": 1.0}),
...      Report("b", {"alpha": 968.0}, {"alpha": 1.0})]
>>> p = pool_reports(r, {"alpha": 970.0}, ("alpha",))["alpha"]
>>> p.n, p.mean, p.coverage
(2, 969.25, 0.5)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Report", "ParamPool", "pool_reports", "position", "COVERAGE_EXPECTED",
           "histogram_edges"]

# P(|Z| <= 1) for a standard normal Z: what the coverage of +-1 sigma should be.
COVERAGE_EXPECTED = math.erf(1 / math.sqrt(2))
# Histogram bins: the predicted spread sets their width, so that the bell of the prediction
# and the class's bars are drawn on one scale.
_BINS_PER_SIGMA = 2
_HALF_WIDTH_SIGMA = 4
# Bounds (one estimate alpha = 1e7 made 10 M bins, 1e9 a MemoryError): at most this many bars, and
# an estimate beyond Tukey's far fences (3 IQR) or this many bins from the truth is counted apart.
_MAX_BINS = 64
_FAR_IQR = 3.0
_FAR_BINS = 10_000


@dataclass(frozen=True)
class Report:
    """One student's result in a round: estimates and predicted sigmas by parameter (library
    units)."""

    student: str
    estimate: dict[str, float]
    sigma: dict[str, float]


@dataclass(frozen=True)
class ParamPool:
    """The class's estimates of one parameter (library units).

    Attributes
    ----------
    name : str
    truth : float
    values, sigmas : (n,) ndarray
        The estimates and their predicted standard deviations (finite ones only).
    mean, sd : float
        Class mean and sample standard deviation (NaN below 1 and 2 reports).
    predicted : float
        The median predicted sigma.
    coverage : float
        Share of students with |x_i - truth| <= s_i (NaN without reports).
    edges : (B + 1,) ndarray
    counts : (B,) int ndarray
        The histogram of ``values`` over ``edges`` (:func:`histogram_edges`).
    below, above : int
        The outlying estimates, outside ``edges``: counted here, in no bin.
    """

    name: str
    truth: float
    values: np.ndarray
    sigmas: np.ndarray
    mean: float
    sd: float
    predicted: float
    coverage: float
    edges: np.ndarray
    counts: np.ndarray
    below: int = 0
    above: int = 0

    @property
    def n(self) -> int:
        return int(len(self.values))

    @property
    def n_covered(self) -> int:
        return int(np.sum(np.abs(self.values - self.truth) <= self.sigmas))


def _core(values: np.ndarray) -> np.ndarray:
    """The values inside Tukey's far fences (Q1 - 3 IQR, Q3 + 3 IQR); all below four values."""
    if len(values) < 4:
        return values
    q1, q3 = np.percentile(values, [25, 75])
    reach = _FAR_IQR * (q3 - q1)
    return values[(values >= q1 - reach) & (values <= q3 + reach)]


def histogram_edges(truth: float, predicted: float, values: np.ndarray) -> np.ndarray:
    """Bin edges about the truth, width predicted / 2, over +-4 predicted and the class but
    outliers.

    An estimate beyond Tukey's far fences of the class, or farther than
    :data:`_FAR_BINS` bins from the truth, is outlying: it widens no bin and is
    counted apart (:class:`ParamPool` ``below`` and ``above``). More than
    :data:`_MAX_BINS` bins are merged into wider ones (a whole number of them).
    """
    width = predicted / _BINS_PER_SIGMA if np.isfinite(predicted) and predicted > 0 else math.nan
    core = _core(values[np.isfinite(values)])
    if not np.isfinite(width):  # no prediction: bins from the data alone
        spread = float(np.ptp(core)) if len(core) > 1 else 0.0
        width = spread / 10 if np.isfinite(spread) and spread > 0 else max(abs(truth) * 1e-3, 1e-9)
    width = max(width, abs(truth) * 1e-12)  # edges that still increase in floating point
    core = core[np.abs(core - truth) <= _FAR_BINS * width]
    half = _HALF_WIDTH_SIGMA * _BINS_PER_SIGMA * width
    lo = min(truth - half, float(np.min(core))) if len(core) else truth - half
    hi = max(truth + half, float(np.max(core))) if len(core) else truth + half
    k_lo, k_hi = math.floor((lo - truth) / width), math.ceil((hi - truth) / width)
    merge = max(1, math.ceil((k_hi - k_lo) / _MAX_BINS))
    k_lo = math.floor(k_lo / merge)
    k_hi = max(math.ceil(k_hi / merge), k_lo + 1)
    return truth + width * merge * np.arange(k_lo, k_hi + 1, dtype=float)


def _pool_one(name: str, truth: float, reports: list[Report]) -> ParamPool:
    pairs = [(r.estimate.get(name), r.sigma.get(name)) for r in reports]
    pairs = [(float(x), float(s)) for x, s in pairs
             if x is not None and s is not None and np.isfinite(x) and np.isfinite(s) and s >= 0]
    values = np.array([x for x, _ in pairs], dtype=float)
    sigmas = np.array([s for _, s in pairs], dtype=float)
    n = len(values)
    with np.errstate(over="ignore", invalid="ignore"):  # an estimate near 1e308: mean, spread inf
        mean = float(np.mean(values)) if n else math.nan
        sd = float(np.std(values, ddof=1)) if n > 1 else math.nan
    predicted = float(np.median(sigmas)) if n else math.nan
    coverage = float(np.mean(np.abs(values - truth) <= sigmas)) if n else math.nan
    edges = histogram_edges(truth, predicted, values)
    inside = (values >= edges[0]) & (values <= edges[-1])
    counts = np.histogram(values[inside], bins=edges)[0]
    below, above = int(np.sum(values < edges[0])), int(np.sum(values > edges[-1]))
    return ParamPool(name, float(truth), values, sigmas, mean, sd, predicted, coverage, edges,
                     counts, below, above)


def pool_reports(reports, truth: dict[str, float], names) -> dict[str, ParamPool]:
    """Pool the students' reports for each parameter in ``names`` (a report missing one is left
    out of it)."""
    reports = list(reports)
    return {name: _pool_one(name, float(truth[name]), reports) for name in names}


def position(pool: ParamPool, value: float) -> float:
    """The share of the class whose estimate lies below ``value`` (ties count half): 0.5 is the
    middle."""
    if pool.n == 0 or not np.isfinite(value):
        return math.nan
    below = np.sum(pool.values < value) + 0.5 * np.sum(pool.values == value)
    return float(below / pool.n)
