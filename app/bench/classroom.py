"""Bench section ``class``: the lecturer's drag to every follower's views, and the server's CPU
per update.

A real class server (:class:`app.server.LabServer` with an
:class:`app.classroom.Classroom`) and browser-less websocket clients in another
process (:class:`app.bench.headless_client.HeadlessClient`): one lecturer
(who typed the token) drags alpha at 20 messages a second; 1, 30 or 100
students follow. For each value sent and each follower, the latency is the time
from its sending to the end of the first rendering in that follower's page
that shows it or a newer value. The server's CPU (this process, and the
compute workers) per lecturer update shows what following costs: the lecturer's
state is computed once whatever the class size, and drawn once in the class's
shared 3D scene (``shared_scene_cpu_ms_per_round``: on the server's scene, one
set of messages for every browser). Per follower there remain the controls that
changed and the GUI views, written from strings prerendered once
(``follow_cpu_ms_per_round`` is the whole broadcast thread: the shared scene
and every follower's page), and what grows with the class is mostly viser's own
per-browser work in its event loop: encoding (msgpack, zstd) and sending each
browser's messages, which no sharing on the server side avoids.

Each row also says what a page costs the server to join (``join_cpu_ms_per_page``:
the server process's CPU from before the first page connects until every lab is
built and idle, per page; ``join_MB_per_page``: its resident memory grown over
the same span, per page) and the machine's load average (1 minute) at the
start and the end of the row: the machine is shared, and the load sets the
latency as much as the code does.

Targets on a 2-core machine: p95 <= 150 ms (30 followers), <= 300 ms (100), when it is quiet.
"""

from __future__ import annotations

import os
import threading
import time

from .harness import clients_in_child, latencies_of_increasing, percentile, pool_cpu_s
from .lab import DRAG_HZ

__all__ = ["run", "follow_drag"]

TARGETS_MS = {30: 150.0, 100: 300.0}
_TIMEOUT_S = 180.0


def _clients_process(port: int, n_followers: int, duration_s: float, conn) -> None:
    """In a child process: the lecturer and the followers connect; the lecturer claims, then
    drags."""
    from app.bench.headless_client import HeadlessClient

    lecturer = HeadlessClient(port)
    time.sleep(0.5)  # the lecturer first: client id 0
    followers = [HeadlessClient(port) for _ in range(n_followers)]
    conn.send("connected")
    token_id, enter_id, token = conn.recv()
    lecturer.send_gui_update(token_id, token)
    time.sleep(0.2)
    lecturer.send_gui_update(enter_id, True)
    alpha_id = conn.recv()  # the lecturer's panel is there
    sent = []
    t0 = time.perf_counter()
    for k in range(int(duration_s * DRAG_HZ)):
        time.sleep(max(0.0, t0 + k / DRAG_HZ - time.perf_counter()))
        value = 800.0 + 2.0 * k
        sent.append((value, time.perf_counter()))
        lecturer.send_gui_update(alpha_id, value)
    conn.send((sent, sum(c.bytes_received for c in followers), time.process_time()))
    conn.recv()
    for c in [lecturer, *followers]:
        c.close()


def follow_drag(n_followers: int, duration_s: float) -> dict:
    """One lecturer drags alpha for ``duration_s`` with ``n_followers`` following; latencies in
    seconds."""
    from app.classroom import Classroom
    from app.server import LabServer
    from app.viser_private import control_id

    classroom = Classroom()
    # Every simulated browser comes from 127.0.0.1: the caps sized for them (app.connections).
    caps = n_followers + 10
    server = LabServer(host="127.0.0.1", port=0, classroom=classroom, max_connections=caps,
                       max_connections_per_address=caps)
    join_cpu0, join_rss0 = time.process_time(), _rss_bytes()
    with clients_in_child(server, _clients_process, n_followers, duration_s, n_labs=n_followers + 1,
                          timeout_s=_TIMEOUT_S) as (here, labs):
        join_cpu_s, join_bytes = time.process_time() - join_cpu0, _rss_bytes() - join_rss0
        deadline = time.monotonic() + _TIMEOUT_S
        lecturer, followers = labs[0], labs[1:]
        here.send((control_id(lecturer.student.token), control_id(lecturer.student.enter),
                   classroom.token))
        while lecturer.lecturer is None:
            if time.monotonic() > deadline:
                raise RuntimeError("the lecturer's token was not accepted")
            time.sleep(0.05)
        classroom.broadcast.wait_idle(_TIMEOUT_S)
        shown: list[list[tuple[float, float]]] = [[] for _ in followers]
        lock = threading.Lock()
        for i, lab in enumerate(followers):
            real = lab.show_followed

            def show(result, real=real, out=shown[i]):
                real(result)
                with lock:
                    out.append((result.state.alpha, time.perf_counter()))

            lab.show_followed = show
        published0 = classroom.broadcast.rounds
        follow0, shared0 = classroom.broadcast.cpu_s, classroom.broadcast.shared_cpu_s
        computed0 = lecturer.session.computed
        cpu0, pool0 = time.process_time(), pool_cpu_s(server)
        here.send(control_id(lecturer.controls.inputs["alpha"]))
        if not here.poll(duration_s + _TIMEOUT_S):
            raise RuntimeError("the headless clients did not finish")
        sent, n_bytes, clients_cpu_s = here.recv()
        lecturer.session.wait_idle(_TIMEOUT_S)
        classroom.broadcast.wait_idle(_TIMEOUT_S)
        cpu_s, pool_s = time.process_time() - cpu0, pool_cpu_s(server) - pool0
        latencies = [x for renders in shown for x in latencies_of_increasing(sent, renders)]
        updates = max(lecturer.session.computed - computed0, 1)
        return {"latencies_s": latencies, "sent": len(sent), "lecturer_updates": updates,
                "broadcast_rounds": classroom.broadcast.rounds - published0,
                "server_cpu_s": cpu_s, "pool_cpu_s": pool_s,
                "follow_cpu_s": classroom.broadcast.cpu_s - follow0,
                "shared_scene_cpu_s": classroom.broadcast.shared_cpu_s - shared0,
                "clients_cpu_s": clients_cpu_s,
                "bytes": n_bytes, "join_cpu_s_per_page": join_cpu_s / len(labs),
                "join_bytes_per_page": join_bytes / len(labs)}


def _rss_bytes() -> int:
    """This process's resident memory (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return 0


def run(quick: bool) -> list[dict]:
    duration = 2.0 if quick else 5.0
    rows = []
    for n in ((1, 30) if quick else (1, 30, 100)):
        load_before = os.getloadavg()[0]
        out = follow_drag(n, duration)
        lat = out["latencies_s"]
        rounds = max(out["broadcast_rounds"], 1)
        row = {"case": ("lecturer's drag to every follower's views, "
                        f"{n} follower{'s' if n > 1 else ''}"),
               "n": n, "followers": n, "p50_ms": percentile(lat, 50) * 1e3,
               "p95_ms": percentile(lat, 95) * 1e3,
               "lecturer_updates": out["lecturer_updates"],
               "broadcast_rounds": out["broadcast_rounds"],
               "server_cpu_ms_per_update": 1e3 * out["server_cpu_s"] / out["lecturer_updates"],
               "pool_cpu_ms_per_update": 1e3 * out["pool_cpu_s"] / out["lecturer_updates"],
               "follow_cpu_ms_per_round": 1e3 * out["follow_cpu_s"] / rounds,
               "shared_scene_cpu_ms_per_round": 1e3 * out["shared_scene_cpu_s"] / rounds,
               "MB_sent": round(out["bytes"] / 1e6, 2),
               "join_cpu_ms_per_page": 1e3 * out["join_cpu_s_per_page"],
               "join_MB_per_page": out["join_bytes_per_page"] / 1e6,
               "load_average_before": load_before, "load_average_after": os.getloadavg()[0]}
        if n in TARGETS_MS:
            row["target_p95_ms"] = TARGETS_MS[n]
            row["met"] = bool(row["p95_ms"] <= TARGETS_MS[n])
        rows.append(row)
    return rows
