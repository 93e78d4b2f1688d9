"""Bench section ``flood``: one client floods a control with values; what the others feel of it.

A real :class:`app.server.LabServer` (with its compute workers) and, in
another process, a few benign browser-less clients dragging alpha at 20
values a second (as :mod:`app.bench.lab` does) and one more client that,
halfway through, sends alpha values as fast as its socket takes them. The
benign clients' latencies (a value's sending to the end of the first render
that includes it) before the flood are the baseline; ``ratio`` is their p95
during the flood over it. Measured in one run, on the same machine, so a
shared machine's load weighs on both halves alike.
"""

from __future__ import annotations

import socket
import threading
import time


from .harness import clients_in_child, latencies_of_increasing, percentile, record_alpha_renders

__all__ = ["run", "flood"]

DRAG_HZ = 20.0
N_BENIGN = 6
_SETTLE_S = 0.5  # the flood's first half-second is left out of both halves (the flood's own start)
_CONNECT_TIMEOUT_S = 120.0


def _clients_process(port: int, n_clients: int, duration_s: float, conn) -> None:
    """In a child: ``n_clients - 1`` drags for ``duration_s``, a flood in the second half."""
    from app.bench.headless_client import HeadlessClient

    clients = [HeadlessClient(port) for _ in range(n_clients)]  # the last one floods
    # A flooder on another machine costs this one nothing once the server stops reading it; here its
    # socket's send buffer is kept small: it waits as soon as the server does, as it would there.
    clients[-1]._ws.socket.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 64 * 1024)
    conn.send("connected")
    uuids = conn.recv()
    sent: list[list[tuple[float, float]]] = [[] for _ in clients]
    t0 = time.perf_counter() + 0.2
    flooded = [0]

    def drive(i: int) -> None:
        for k in range(int(duration_s * DRAG_HZ)):
            time.sleep(max(0.0, t0 + (k + i / n_clients) / DRAG_HZ - time.perf_counter()))
            value = (
                800.0 + 2.0 * k + 1e-3 * i
            )  # increasing: the value shown tells which were included
            sent[i].append(
                (value, time.perf_counter())
            )  # CLOCK_MONOTONIC: the same clock in both processes
            clients[i].send_gui_update(uuids[i], value)

    def flood() -> None:
        time.sleep(max(0.0, t0 + duration_s / 2 - time.perf_counter()))
        end, k = t0 + duration_s, 0
        while time.perf_counter() < end:
            clients[-1].send_gui_update(uuids[-1], 800.0 + (k % 800))
            k += 1
        flooded[0] = k

    threads = [threading.Thread(target=drive, args=(i,)) for i in range(n_clients - 1)]
    threads.append(threading.Thread(target=flood))
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    conn.send((sent[:-1], flooded[0], t0))
    conn.recv()  # the server has finished: now the connections may close
    for c in clients:
        c.close()


def _cpu_at(t0: float, duration_s: float) -> threading.Thread:
    """A thread reading this process's CPU time at ``t0``, halfway and at the end (``.used``)."""
    thread = threading.Thread(daemon=True)
    thread.used = []

    def run() -> None:
        for t in (t0, t0 + duration_s / 2, t0 + duration_s):
            time.sleep(max(0.0, t - time.perf_counter()))
            thread.used.append(time.process_time())

    thread.run = run
    thread.start()
    return thread


def flood(n_benign: int = N_BENIGN, duration_s: float = 12.0, **server_options) -> dict:
    """Benign latencies (s) before and during one client's flood, and the flood's values."""
    from app.server import LabServer
    from app.viser_private import control_id

    server = LabServer(host="127.0.0.1", port=0, **server_options)
    with clients_in_child(
        server, _clients_process, n_benign + 1, duration_s, timeout_s=_CONNECT_TIMEOUT_S
    ) as (here, labs):
        shown = record_alpha_renders(labs)
        here.send([control_id(lab.controls.inputs["alpha"]) for lab in labs])
        cpu = _cpu_at(time.perf_counter() + 0.2, duration_s)
        if not here.poll(duration_s + _CONNECT_TIMEOUT_S):
            raise RuntimeError("the headless clients did not finish")
        sent, flooded, t0 = here.recv()
        for lab in labs[:-1]:
            lab.session.wait_idle(_CONNECT_TIMEOUT_S)
        half = t0 + duration_s / 2
        before, during = [], []
        for i in range(n_benign):
            early = [(v, t) for v, t in sent[i] if t < half]
            late = [(v, t) for v, t in sent[i] if t >= half + _SETTLE_S]
            before += latencies_of_increasing(early, shown[i])
            during += latencies_of_increasing(late, shown[i])
        cpu.join()
        return {
            "before_s": before,
            "during_s": during,
            "flooded": flooded,
            "duration_s": duration_s,
            "server_cpu_before_s": cpu.used[1] - cpu.used[0],
            "server_cpu_during_s": cpu.used[2] - cpu.used[1],
            "flooder_rendered": len(shown[-1]),
            "errors": sum(lab.session.errors for lab in labs),
        }


def run(quick: bool) -> list[dict]:
    out = flood(N_BENIGN, 6.0 if quick else 12.0)
    p95_before, p95_during = percentile(out["before_s"], 95), percentile(out["during_s"], 95)
    return [
        {
            "case": f"{N_BENIGN} clients dragging, one more flooding alpha in the second half",
            "n": N_BENIGN,
            "p95_before_s": p95_before,
            "p95_during_s": p95_during,
            "p95_during_over_before": round(p95_during / p95_before, 2)
            if p95_before > 0
            else float("nan"),
            "flood_values_per_s": round(out["flooded"] / (out["duration_s"] / 2)),
            "flooder_renders": out["flooder_rendered"],
            "errors": out["errors"],
            "server_cpu_s_before": round(out["server_cpu_before_s"], 2),
            "server_cpu_s_during": round(out["server_cpu_during_s"], 2),
            "target_p95_during_over_before": 2.0,
            "met": bool(p95_during <= 2.0 * p95_before),
        }
    ]
