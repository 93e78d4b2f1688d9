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


def test_a_value_reset_by_a_scene_switch_is_served_by_the_new_scenes_first_render():
    """The last values of a drag before a scene switch are superseded (the switch resets the control)."""
    from types import SimpleNamespace

    from app.bench.soak import SCENE_SWITCH, SCENES, _latencies, _Renders

    def state(kappa1, scene):
        return SimpleNamespace(alpha=970.0, kappa1=kappa1, sigma_px=0.5, distance_mm=520.0, scene=scene)

    old, new = SCENES[0], SCENES[1]
    sent = [[("kappa1", -0.2, 1.00), ("kappa1", -0.1, 1.05), (SCENE_SWITCH, 1.0, 1.10), ("kappa1", -0.3, 7.00)]]
    renders = _Renders(16)
    renders.add(state(-0.2, old), 1.02, 0.0, 0.0)  # shows message 0
    renders.add(state(0.0, new), 1.30, 0.0, 0.0)  # the new scene's kappa1: message 1 will never be shown
    renders.add(state(0.0, new), 4.00, 0.0, 0.0)
    renders.add(state(-0.3, new), 7.10, 0.0, 0.0)  # message 2
    assert np.allclose(_latencies(sent, [renders]), [0.02, 0.25, 0.10])
