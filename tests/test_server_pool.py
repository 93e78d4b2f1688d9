"""A self-healing compute pool: a killed worker is replaced, the survivor serves meanwhile,
the log says so once.

Real worker processes (:class:`app.lab.pool.ComputePool`), killed with SIGKILL
as the out-of-memory killer or a student's script would; each caller gets its
own answer.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import threading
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
        # The next calls go on: one finds the dead worker (and computes here), the
        # survivor serves the rest.
        for k in range(6):
            assert pool.compute(state.replace(alpha=900.0 + k)).error is None
        _until(lambda: len(pool.pids) == 2 and pool.restarted == 1,
               "the dead worker to be replaced")
    now = pool.pids
    assert first[0] not in now and first[1] in now
    assert all(_alive(pid) for pid in now)
    # Both workers serve: the pool's free pipes are the two processes'.
    pipes = [pool._free.get(timeout=WAIT_S) for _ in range(2)]
    for pipe in pipes:
        pool._free.put(pipe)
    assert sorted(pool._proc_of[p].pid for p in pipes) == sorted(now)
    for k in range(4):
        assert pool.compute(state.replace(alpha=1000.0 + k)).error is None
    gone = [r for r in caplog.records if "is gone" in r.getMessage()]
    assert len(gone) == 1, [r.getMessage() for r in gone]


def pid_prerender(result) -> dict:
    """What a worker adds to each result: its process id (which process served a call)."""
    return {"pid": str(os.getpid())}


def test_seven_kills_in_a_minute_end_with_workers_serving_again(caplog):
    """Beyond RESTARTS_PER_MINUTE deaths a restart waits (1 s, then 2 s) but comes: it heals."""
    pool = ComputePool(workers=2, prerender=pid_prerender)
    state = LabState.from_scene()
    try:
        with caplog.at_level(logging.WARNING, logger="app.lab.pool"):
            for k in range(7):
                _until(lambda: pool.pids, "a worker to kill")
                pid = pool.pids[0]
                _kill(pid)
                while pid in pool.pids:  # a call finds it dead (and computes here, never wrong)
                    assert pool.compute(state.replace(alpha=900.0 + k)).error is None
        _until(lambda: pool.restarted == 7 and len(pool.pids) == 2, "both workers to be back",
               timeout_s=30.0)
        served = {pool.compute(state.replace(alpha=1000.0 + k)).prerendered.get("pid")
                  for k in range(8)}
        assert served == {str(pid) for pid in pool.pids}  # both new workers serve; none here
        waits = [re.search(r"starting another (now|in \d+ s)", r.getMessage()).group(1)
                 for r in caplog.records if "is gone" in r.getMessage()]
        assert waits == ["now"] * pool_module.RESTARTS_PER_MINUTE + ["in 1 s", "in 2 s"]
    finally:
        pool.close()


def slow_prerender(result) -> dict:
    """A prerender that keeps the worker busy, so that the next caller waits for it."""
    time.sleep(0.3)
    return {}


def _ask_together(pool: ComputePool, alphas) -> tuple[dict, list[threading.Thread]]:
    """``pool.compute`` of each alpha, from a thread each (started); the results by alpha,
    and the threads."""
    out = {}

    def ask(alpha: float) -> None:
        out[alpha] = pool.compute(LabState.from_scene().replace(alpha=alpha))

    threads = [threading.Thread(target=ask, args=(a,)) for a in alphas]
    for t in threads:
        t.start()
    return out, threads


def test_callers_of_a_worker_killed_mid_computation_get_their_results(caplog):
    pool = ComputePool(workers=1, prerender=slow_prerender)
    try:
        assert pool.compute(LabState.from_scene()).error is None  # the worker is up
        with caplog.at_level(logging.WARNING, logger="app.lab.pool"):
            out, threads = _ask_together(pool, [950.0, 960.0])
            _until(lambda: pool._free.empty(), "a caller to be in the worker")
            _kill(pool.pids[0])
            for t in threads:
                t.join(WAIT_S)
            assert {a: r.state.alpha for a, r in out.items()} == {950.0: 950.0, 960.0: 960.0}
            assert all(r.error is None for r in out.values())  # computed here meanwhile
            _until(lambda: len(pool.pids) == 1 and pool.restarted == 1,
                   "the dead worker to be replaced")
        assert pool.compute(LabState.from_scene()).error is None
        gone = [r for r in caplog.records if "is gone" in r.getMessage()]
        assert len(gone) == 1, [r.getMessage() for r in gone]
    finally:
        pool.close()


def test_serve_computes_in_its_own_process_for_this_machine_and_in_workers_for_a_class_or_network():
    from app.cli.serve import _compute_workers
    from app.server import COMPUTE_WORKERS

    for host in ("127.0.0.1", "localhost", "::1", "127.0.0.2"):
        assert _compute_workers(host, None) == 0
        assert _compute_workers(host, object()) == COMPUTE_WORKERS  # a class on this machine
    for host in ("0.0.0.0", "::", "192.0.2.1", "lab.example"):
        assert _compute_workers(host, None) == COMPUTE_WORKERS
