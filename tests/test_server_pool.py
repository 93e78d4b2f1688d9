"""A self-healing compute pool: a killed worker is replaced, the survivor serves meanwhile, the log says so once.

Real worker processes (:class:`app.lab.pool.ComputePool`), killed with SIGKILL
as the out-of-memory killer or a student's script would.
"""

from __future__ import annotations

import logging
import os
import signal
import time

import pytest

from app.lab import pool as pool_module
from app.lab.pool import ComputePool
from app.lab.state import LabState
from waiting import until as _until

WAIT_S = 60.0


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.fixture
def pool():
    p = ComputePool(workers=2)
    yield p
    p.close()


def _kill(pid: int) -> None:
    os.kill(pid, signal.SIGKILL)
    _until(lambda: not _alive(pid), f"worker {pid} to die")


def test_a_killed_worker_is_replaced_and_the_pool_serves_from_two_again(pool, caplog):
    state = LabState.from_scene()
    assert pool.compute(state).error is None
    first = pool.pids
    assert len(first) == 2
    with caplog.at_level(logging.WARNING, logger="app.lab.pool"):
        _kill(first[0])
        # The next calls go on: one finds the dead worker (and computes here), the survivor serves the rest.
        for k in range(6):
            assert pool.compute(state.replace(alpha=900.0 + k)).error is None
        _until(lambda: len(pool.pids) == 2 and pool.restarted == 1, "the dead worker to be replaced")
    now = pool.pids
    assert first[0] not in now and first[1] in now
    assert all(_alive(pid) for pid in now)
    # Both workers serve: two calls held at once reach two different processes.
    seen = set()
    conns = [pool._free.get(timeout=WAIT_S) for _ in range(2)]
    for conn in conns:
        seen.add(pool._proc_of[conn].pid)
        pool._free.put(conn)
    assert seen == set(now)
    for k in range(4):
        assert pool.compute(state.replace(alpha=1000.0 + k)).error is None
    gone = [r for r in caplog.records if "is gone" in r.getMessage()]
    assert len(gone) == 1, [r.getMessage() for r in gone]


def test_a_worker_that_keeps_dying_is_not_restarted_in_a_loop(pool, monkeypatch, caplog):
    monkeypatch.setattr(pool_module, "RESTARTS_PER_MINUTE", 1)
    state = LabState.from_scene()
    with caplog.at_level(logging.WARNING, logger="app.lab.pool"):
        for _ in range(2):
            pids = pool.pids
            for pid in pids:
                _kill(pid)
            for _ in range(4):
                assert pool.compute(state).error is None  # never wrong: computed here when no worker is left
            _until(lambda: pool._alive == len(pool.pids), "the restart budget to settle")
    assert pool.restarted == 1
    assert pool._alive <= 1
    assert pool.compute(state).error is None
