"""A pooled round stays bounded whatever one estimate: bins from the predicted spread.

Issue 28: one estimate alpha = 1e7 made 10 M histogram bins (12 s, 20 MB of HTML
per refresh), 1e9 a MemoryError, 1e308 a ValueError. The truth here is the
counting itself: every estimate is either in a bin or counted below or above,
and the ordinary ones are binned as numpy's histogram bins them.
"""

from __future__ import annotations

import numpy as np
import pytest

from app.classroom.experiment import Report, pool_reports
from app.classroom.lecturer_panel import pool_html

_MAX_BARS = 66  # 64, and one part bar at each end after merging


def _class(rng, outliers, *, truth=970.0, sigma=2.0, n=29):
    reports = [
        Report(str(i), {"alpha": truth + rng.normal(0, sigma)}, {"alpha": sigma}) for i in range(n)
    ]
    return reports + [
        Report(f"o{k}", {"alpha": x}, {"alpha": sigma}) for k, x in enumerate(outliers)
    ]


@pytest.mark.parametrize("outliers", [[1e7], [1e9], [1e308], [1e7, 1e9, 1e308], [-1e308, 1e308]])
def test_outlying_estimates_are_counted_apart_and_the_bins_stay_few(outliers):
    reports = _class(np.random.default_rng(7), outliers)
    p = pool_reports(reports, {"alpha": 970.0}, ("alpha",))["alpha"]
    x = np.array([r.estimate["alpha"] for r in reports])
    assert len(p.counts) <= _MAX_BARS and np.all(np.diff(p.edges) > 0)
    assert p.n == len(x) and p.counts.sum() + p.below + p.above == p.n
    assert (p.below, p.above) == (int(np.sum(x < p.edges[0])), int(np.sum(x > p.edges[-1])))
    assert p.below == sum(o < 0 for o in outliers) and p.above == sum(o > 0 for o in outliers)
    ordinary = x[: len(x) - len(outliers)]
    assert np.array_equal(
        p.counts, np.histogram(ordinary, p.edges)[0]
    )  # every ordinary one in its bin
    page = pool_html({"alpha": p}, "Round 1")
    assert len(page) < 20_000
    assert f'data-below="{p.below}" data-above="{p.above}"' in page


def test_a_class_biased_far_from_the_truth_is_still_drawn_in_few_bins():
    """A linear method with distortion: the class 300 predicted sigmas off, no outlier."""
    rng = np.random.default_rng(8)
    reports = [
        Report(str(i), {"alpha": 1570.0 + rng.normal(0, 2.0)}, {"alpha": 2.0}) for i in range(30)
    ]
    p = pool_reports(reports, {"alpha": 970.0}, ("alpha",))["alpha"]
    assert (p.below, p.above) == (0, 0) and p.counts.sum() == 30
    assert len(p.counts) <= _MAX_BARS and p.edges[0] <= 970.0 and p.edges[-1] >= 1570.0


def test_without_a_prediction_one_wild_estimate_sets_no_bin():
    """A predicted sigma of 0: bins from the class's spread, which an outlier does not widen."""
    reports = _class(np.random.default_rng(9), [1e308], sigma=0.0, n=20)
    reports = [
        Report(r.student, {"alpha": 970.0 + (k % 5) if k < 20 else 1e308}, r.sigma)
        for k, r in enumerate(reports)
    ]
    p = pool_reports(reports, {"alpha": 970.0}, ("alpha",))["alpha"]
    assert p.above == 1 and p.counts.sum() == 20 and len(p.counts) <= _MAX_BARS
    assert p.edges[-1] - p.edges[0] < 100.0  # the class's spread (4 px), not the outlier's
