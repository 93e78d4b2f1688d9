"""The soak benchmark's drags: every value distinct, inside its control's range, the whole range swept."""

from __future__ import annotations

import numpy as np

from app.bench.soak import DRAG_HZ, DRAGS, SWEEP_UPDATES, dragged_value
from app.lab.state import RANGES


def test_a_drag_sweeps_its_range_back_and_forth_and_never_repeats_a_value():
    updates = int(5 * 60 * DRAG_HZ)  # five minutes of one control, more than any run drags it
    for name, low, high in DRAGS:
        for client in (0, 29):
            values = np.array([dragged_value(low, high, k, client) for k in range(updates)])
            assert len(np.unique(values)) == updates
            assert RANGES[name].min <= values.min() and values.max() <= RANGES[name].max
            assert values.min() < low + 1e-4 and values.max() > high - 1e-4
            turns = np.flatnonzero(np.diff(np.sign(np.diff(values))))  # back and forth, at the sweep's ends
            assert len(turns) >= updates // SWEEP_UPDATES - 1
