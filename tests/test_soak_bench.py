"""The soak benchmark's drags: every value distinct, inside its control's range, the whole range
swept."""

from __future__ import annotations

import numpy as np

from app.bench.soak import DRAG_HZ, DRAGS, SWEEP_UPDATES, dragged_value, sweep_start
from app.lab.state import RANGES


def test_a_drag_sweeps_its_range_back_and_forth_and_never_repeats_a_value():
    updates = int(5 * 60 * DRAG_HZ)  # five minutes of one control, more than any run drags it
    for name, low, high in DRAGS:
        for client in (0, 29):
            values = np.array([dragged_value(low, high, k, client) for k in range(updates)])
            assert len(np.unique(values)) == updates
            assert RANGES[name].min <= values.min() and values.max() <= RANGES[name].max
            assert values.min() < low + 1e-4 and values.max() > high - 1e-4
            # back and forth, at the sweep's ends
            turns = np.flatnonzero(np.diff(np.sign(np.diff(values))))
            assert len(turns) >= updates // SWEEP_UPDATES - 1


def test_the_clients_are_not_in_step_their_drags_spread_over_the_range():
    """At any update count, 30 clients' values of one control cover its range, evenly: the load is
    steady."""
    n = 30
    for name, low, high in DRAGS:
        for k in (0, 37, 500):
            values = np.array([dragged_value(low, high, sweep_start(c, n) + k, c)
                               for c in range(n)])
            fractions = np.sort((values - low) / (high - low))
            assert fractions[0] < 0.1 and fractions[-1] > 0.9
            assert abs(np.mean(fractions) - 0.5) < 0.05
    assert sweep_start(0, n) == 0 and len({sweep_start(c, n) for c in range(n)}) == n


def test_the_clients_on_one_method_drag_different_controls_and_each_client_does_every_pair():
    from app.bench.soak import METHODS, _plan

    for phase in range(16):
        for method in METHODS:
            drags = {_plan(i, phase)[2][0] for i in range(30) if _plan(i, phase)[0] == method}
            assert len(drags) >= 3
    for i in (0, 7, 29):
        assert (len({(_plan(i, p)[0], _plan(i, p)[2][0]) for p in range(16)})
                == len(METHODS) * len(DRAGS))


def test_a_value_reset_by_a_scene_switch_is_served_by_the_new_scenes_first_render():
    """The last values of a drag before a scene switch are superseded (the switch resets the
    control)."""
    from types import SimpleNamespace

    from app.bench.soak import SCENE_SWITCH, SCENES, _latencies, _Renders

    def state(kappa1, scene):
        return SimpleNamespace(alpha=970.0, kappa1=kappa1, sigma_px=0.5, distance_mm=520.0,
                               scene=scene)

    old, new = SCENES[0], SCENES[1]
    sent = [[("kappa1", -0.2, 1.00), ("kappa1", -0.1, 1.05), (SCENE_SWITCH, 1.0, 1.10),
             ("kappa1", -0.3, 7.00)]]
    renders = _Renders(16)
    renders.add(state(-0.2, old), 1.02, 0.0, 0.0)  # shows message 0
    # the new scene's kappa1: message 1 will never be shown
    renders.add(state(0.0, new), 1.30, 0.0, 0.0)
    renders.add(state(0.0, new), 4.00, 0.0, 0.0)
    renders.add(state(-0.3, new), 7.10, 0.0, 0.0)  # message 2
    assert np.allclose(_latencies(sent, [renders]), [0.02, 0.25, 0.10])


def test_the_soak_is_judged_against_its_own_fair_share_bound(capsys):
    """bound = clients x CPU per render / cores + the median service; p95 over it; the targets of
    issue 26."""
    from app.bench.soak import met, summary
    from app.cli.main import main

    out = {"latencies_s": list(np.linspace(0.0, 0.2, 101)), "clients": 30, "rendered": 1000,
           "server_cpu_s": 2.0, "pool_cpu_s": 3.0, "clients_cpu_s": 0.5, "duration_s": 10.0,
           "compute_ms": np.full(1000, 3.0), "render_ms": np.full(1000, 1.0), "errors": 0,
           "sent": 1,
           "bytes": 0, "slope_server": 1.0, "slope_workers": 0.2, "rss_server_mb": 1.0,
           "rss_workers_mb": 1.0, "restarts": 0}
    row = summary(out)
    cores = row["cores"]
    # 5 ms of CPU per render, 4 ms service
    assert row["bound_ms"] == round(30 * 5.0 / cores + 4.0, 1)
    assert row["p95_over_bound"] == round(190.0 / row["bound_ms"], 2)
    assert row["cores_had"] == 0.55
    assert met(row) == (row["p95_over_bound"] <= 1.25)
    assert not met({**row, "errors": 1}) and not met({**row, "server_MB_per_min": 1.6})
    assert main(["bench", "--only", "soak", "--soak-seconds", "1"]) == 2
    assert capsys.readouterr().err.startswith("error: --soak-seconds must lie in 10..3600")
