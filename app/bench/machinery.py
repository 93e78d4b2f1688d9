"""Bench section ``machinery``: what each piece of the server's machinery buys, switched off.

Every run is the soak's classroom (:func:`app.bench.soak.soak`: 30 clients
dragging, all methods and scenes) in a fresh process, so that a process-wide
setting (the allocator's, viser's class-level installs) is in force or not
from its start. The runs alternate: all on, then one piece off, ..., with an
all-on run after every two pieces, all in one run of the section on the
same machine (which six engineers share: its load average is in every row).
A piece's row compares it with the mean of the all-on runs beside it.

``gain_cpu`` is the CPU per render (server and workers) without the piece
over that with it, less one; ``gain_p95`` the same for p95. A piece that buys
less than 5 % of either has no place (issue 26).
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import os

import numpy as np

__all__ = ["run", "PIECES", "measure"]

# The pieces still in the code, and how a run switches each off in its own process.
PIECES = ("allocator", "prop casts", "loop-only wake", "cross-client sync", "prerendering")
_SECONDS, _QUICK_SECONDS = 40.0, 8.0
_CLIENTS, _QUICK_CLIENTS = 30, 4


def _switch_off(piece: str) -> dict:
    """In a run's process: switch ``piece`` off; returns the LabServer options it needs."""
    from app import server
    from app.lab import pool

    if piece == "allocator":
        server.ComputePool = functools.partial(pool.ComputePool, large_buffers_returned=False)
        server.return_large_buffers = lambda: False
        server.trim_periodically = lambda stop: None
    elif piece == "prop casts":
        server.use_cached_prop_casts = lambda: False
    elif piece == "cross-client sync":
        from app import controls

        controls.stop_cross_client_sync = lambda handle: None
    elif piece == "prerendering":
        server.prerender = None
    elif piece == "loop-only wake":
        server.wake_from_the_loop_only = lambda: False
    elif piece == "workers":  # one browser, computing in the server's process
        return {"compute_workers": 0}
    elif piece != "all on":
        raise ValueError(piece)
    return {}


def _one(piece: str, n_clients: int, seconds: float, conn) -> None:
    import sys

    from . import soak

    sys.stdout = sys.stderr  # viser's banners: the parent's stdout is the table or the JSON

    options = _switch_off(piece)
    out = soak.soak(n_clients, seconds, steady_after_s=seconds / 2, **options)
    conn.send(soak.summary(out))


def measure(piece: str, n_clients: int, seconds: float) -> dict:
    """A soak with ``piece`` off ("all on": none) in a fresh process; its summary and the load."""
    ctx = mp.get_context("spawn")
    here, there = ctx.Pipe()
    proc = ctx.Process(
        target=_one, args=(piece, n_clients, seconds, there)
    )  # not a daemon: it has a child
    proc.start()
    try:
        row = here.recv()
    finally:
        proc.join(60.0)
    row["load_avg"] = " ".join(f"{x:.1f}" for x in os.getloadavg()[:2])
    return row


def _cpu(row: dict) -> float:
    return row["server_cpu_ms_per_render"] + row["workers_cpu_ms_per_render"]


def _compare(piece: str, off: dict, on: list[dict], n_clients: int) -> dict:
    cpu_on, p95_on = float(np.mean([_cpu(r) for r in on])), float(np.mean([r["p95_s"] for r in on]))
    return {
        "case": f"{piece} off, {n_clients} clients",
        "n": n_clients,
        "cpu_ms_per_render_on": round(cpu_on, 2),
        "cpu_ms_per_render_off": round(_cpu(off), 2),
        "p95_on_s": p95_on,
        "p95_off_s": off["p95_s"],
        "gain_cpu": round(_cpu(off) / cpu_on - 1.0, 3),
        "gain_p95": round(off["p95_s"] / p95_on - 1.0, 3),
        "renders_on": int(np.mean([r["rendered"] for r in on])),
        "renders_off": off["rendered"],
        "errors_off": off["errors"],
        "load_avg": off["load_avg"],
        "load_avg_on": ", ".join(r["load_avg"] for r in on),
    }


def run(quick: bool, pieces=PIECES) -> list[dict]:
    n, seconds = (_QUICK_CLIENTS, _QUICK_SECONDS) if quick else (_CLIENTS, _SECONDS)
    rows = []
    on = [measure("all on", n, seconds)]
    for k in range(
        0, len(pieces), 2
    ):  # all on, two pieces off, all on, ...: each beside an all-on run
        offs = {piece: measure(piece, n, seconds) for piece in pieces[k : k + 2]}
        on.append(measure("all on", n, seconds))
        rows.extend(_compare(piece, off, on[-2:], n) for piece, off in offs.items())
    # One browser on this machine: the workers against computing in the server's process.
    single = [
        measure("all on", 1, seconds),
        measure("workers", 1, seconds),
        measure("all on", 1, seconds),
    ]
    rows.append(_compare("workers", single[1], [single[0], single[2]], 1))
    return rows
