"""Bench section ``lab``: server-side time from a slider change to all views sent.

A real :class:`app.server.LabServer` with browser-less websocket clients
(:class:`app.bench.headless_client.HeadlessClient`): each connection builds a full
BrowserLab on real viser handles; each client "drags" the alpha slider by
sending viser's own GUI update messages at 20 per second. For every value
sent, the latency is the time from its sending to the end of the first render
that includes it (all views written to their handles, messages queued for the
socket): a value dropped because a newer one arrived counts until the newer
one is shown. Reported: p50 and p95 over all values, at 491 and 10,000
points with one client, and at 491 points with 30 clients dragging at once.

Targets on a 2-core machine: p95 <= 30 ms (491 points, one client),
<= 150 ms (30 clients).
"""

from __future__ import annotations

import statistics
import threading
import time
import warnings

import numpy as np

from scenes import Rig, load_scene

from .harness import (clients_in_child, latencies_of_increasing, percentile, pool_cpu_s,
                      record_alpha_renders)

__all__ = ["run", "rig_with", "drag"]

DRAG_HZ = 20.0  # how often a browser sends a dragged slider (viser notes)
TARGETS_MS = {1: 30.0, 30: 150.0}
_CONNECT_TIMEOUT_S = 120.0


# The drag's last messages may reach a server that is shutting down; viser warns, nothing is wrong.
warnings.filterwarnings("ignore", message="Queued a GuiUpdateMessage on a closed connection")


def rig_with(n_points: int) -> Rig:
    """The two-faces rig with ``n_points`` dots (its first ones, or a denser grid on the same
    faces)."""
    base = load_scene("two-faces")
    if n_points <= len(base.points_world_mm):
        idx = slice(0, n_points)
        return Rig(f"two-faces-{n_points}", base.title, base.description, base.points_world_mm[idx],
                   base.normals_world[idx], base.mesh, base.view, base.intrinsics)
    per_face = int(np.ceil(np.sqrt(n_points / 2)))
    s = np.linspace(15.0, 240.0, per_face)
    a, b = (g.ravel() for g in np.meshgrid(s, s, indexing="ij"))
    z0 = np.column_stack([a, b, np.zeros_like(a)])  # the Z = 0 face
    x0 = np.column_stack([np.zeros_like(a), a, b])  # the X = 0 face
    pts = np.concatenate([z0, x0])[:n_points]
    normals = np.concatenate([np.tile([0.0, 0.0, -1.0], (len(z0), 1)),
                              np.tile([-1.0, 0.0, 0.0], (len(x0), 1))])
    return Rig(f"two-faces-{n_points}", base.title, base.description, pts, normals[:n_points],
               base.mesh, base.view, base.intrinsics)


def _clients_process(port: int, n_clients: int, duration_s: float, conn) -> None:
    """In a child process: connect ``n_clients`` headless browsers, drag alpha when told, report
    when."""
    from app.bench.headless_client import HeadlessClient

    clients = [HeadlessClient(port) for _ in range(n_clients)]  # in order: client ids 0, 1, ...
    conn.send("connected")
    uuids = conn.recv()
    sent: list[list[tuple[float, float]]] = [[] for _ in clients]
    n_steps = int(duration_s * DRAG_HZ)

    def drive(i: int) -> None:
        rng = np.random.default_rng(i)
        t0 = time.perf_counter() + rng.uniform(0, 1 / DRAG_HZ)  # the students do not move in step
        for k in range(n_steps):
            time.sleep(max(0.0, t0 + k / DRAG_HZ - time.perf_counter()))
            # increasing: the value shown tells which were included
            value = 800.0 + 2.0 * k + 1e-3 * i
            # CLOCK_MONOTONIC: the same clock in both processes
            sent[i].append((value, time.perf_counter()))
            clients[i].send_gui_update(uuids[i], value)

    threads = [threading.Thread(target=drive, args=(i,)) for i in range(len(clients))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    conn.send((sent, sum(c.bytes_received for c in clients), time.process_time()))
    conn.recv()  # the server has finished: now the connections may close
    for c in clients:
        c.close()


def drag(n_clients: int, n_points: int, duration_s: float) -> dict:
    """Connect ``n_clients``, let each drag alpha for ``duration_s``; latencies in seconds.

    The clients run in another process, as browsers run on other machines:
    the server's process spends its time on the server only.
    """
    from app.server import LabServer
    from app.viser_private import control_id

    # Every simulated browser comes from 127.0.0.1: the caps sized for them (app.connections).
    server = LabServer(host="127.0.0.1", port=0, rig=rig_with(n_points),
                       max_connections=n_clients + 10, max_connections_per_address=n_clients + 10)
    with clients_in_child(server, _clients_process, n_clients, duration_s,
                          timeout_s=_CONNECT_TIMEOUT_S) as (here, labs):
        shown = record_alpha_renders(labs)
        cpu0, pool0 = time.process_time(), pool_cpu_s(server)
        here.send([control_id(lab.controls.inputs["alpha"]) for lab in labs])
        if not here.poll(duration_s + _CONNECT_TIMEOUT_S):
            raise RuntimeError("the headless clients did not finish")
        sent, n_bytes, clients_cpu_s = here.recv()
        for lab in labs:
            lab.session.wait_idle(_CONNECT_TIMEOUT_S)
        cpu_s, pool_cpu_s_used = time.process_time() - cpu0, pool_cpu_s(server) - pool0
        latencies = [x for i in range(len(labs))
                     for x in latencies_of_increasing(sent[i], shown[i])]
        computes = [lab.session.last_result.compute_ms / 1e3 for lab in labs
                    if lab.session.last_result is not None]
        rendered = sum(len(r) for r in shown)
        return {"latencies_s": latencies, "sent": sum(len(s) for s in sent), "rendered": rendered,
                "compute_s": statistics.median(computes) if computes else float("nan"),
                "bytes": n_bytes, "server_cpu_s": cpu_s, "pool_cpu_s": pool_cpu_s_used,
                "clients_cpu_s": clients_cpu_s}


def run(quick: bool) -> list[dict]:
    duration = 2.0 if quick else 6.0
    cases = [(1, 491), (1, 10_000), (30, 491)]
    rows = []
    for n_clients, n_points in cases:
        out = drag(n_clients, n_points, duration)
        lat = out["latencies_s"]
        row = {"case": f"slider drag to views sent, {n_clients} "
                       f"client{'s' if n_clients > 1 else ''}",
               "n": n_points, "clients": n_clients,
               "p50_s": percentile(lat, 50), "p95_s": percentile(lat, 95),
               "compute_s": out["compute_s"], "sent": out["sent"], "rendered": out["rendered"],
               "MB_sent": round(out["bytes"] / 1e6, 2), "server_cpu_s": out["server_cpu_s"],
               "pool_cpu_s": out["pool_cpu_s"], "clients_cpu_s": out["clients_cpu_s"]}
        target = TARGETS_MS.get(n_clients) if n_points == 491 else None
        if target is not None:
            row["target_p95_ms"] = target
            row["met"] = bool(row["p95_s"] * 1e3 <= target)
        rows.append(row)
    return rows
