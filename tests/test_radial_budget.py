"""Radial's stage 2 budget (eqs. 27-28): no fit that fits is cut short by its evaluation limit.

The limit (``calib.methods.radial._MAX_NFEV``) stops fits that run off to a
degenerate scale (rho -> 0 or -> 1e6) at an RMS of tens of pixels; those cost
the lab 110 ms each at the old limit of 2000 for the same refusal. Over the
lab's own settings (the soak's drags, its three scenes, radial and refine's
cross-check), every fit whose algebraic RMS is under 10 px ends well within it.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

import calib.methods.radial as radial
from app.bench.soak import DRAGS, SCENES
from app.lab.compute import compute
from app.lab.state import LabState


def test_no_fit_that_fits_reaches_the_evaluation_limit(monkeypatch: pytest.MonkeyPatch):
    fits = []

    def recorded(*args, **kwargs):
        fit = least_squares(*args, **kwargs)
        fits.append((fit.nfev, float(np.sqrt(2 * np.mean(fit.fun**2)))))
        return fit

    monkeypatch.setattr(radial, "least_squares", recorded)
    rng = np.random.default_rng(5)
    for k in range(240):
        name, low, high = DRAGS[rng.integers(len(DRAGS))]
        state = LabState.from_scene(SCENES[k % len(SCENES)]).replace(
            method=("radial", "refine")[k % 2], **{name: float(rng.uniform(low, high))})
        compute(state, draft=True)
    nfev, rms = np.array(fits).T
    assert len(fits) > 200
    fitting = rms < 10.0
    assert fitting.sum() > 150
    assert nfev[fitting].max() < radial._MAX_NFEV / 1.5
    assert np.all(rms[nfev >= radial._MAX_NFEV] > 10.0)
