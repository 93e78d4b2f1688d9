"""Bench section ``soak``: a classroom for a minute and more, with everything the students do.

A real :class:`app.server.LabServer` (with its compute workers) and 30
browser-less websocket clients (:class:`app.bench.headless_client.HeadlessClient`)
in another process, as browsers are on other machines. Every few seconds each
client switches to one of the four methods, now and then to another scene,
and drags one control at 20 updates a second, back and forth over its range
(:func:`dragged_value`): alpha, kappa1 (distortion), the noise sigma or the
distance. A latency is the time from a value's sending
to the end of the first render that includes it (or a later value of the same
control), as in :mod:`app.bench.lab`; a method or scene switch is load, not a
measured value.

Reported: p50 / p95 / p99 / max latency, errors (internal errors in the labs,
and clients whose connection failed), renders per client, where a render's
time goes (compute in a worker, the views' render in the server, the rest:
waiting for a slot and for the GIL), and the memory slope of the server
process and of the workers (MB/min, a least-squares line through RSS samples
after the first minute, or after the first half in a quick run).

Beside the latencies, the fair-share bound measured in the same run
(:func:`fair_share_bound_ms`: clients x CPU per render / cores + the median
service time) and p95 over it. Targets, on any machine: zero errors, p95 at
most 1.25 x the bound, memory slopes under 1.5 MB/min after the first minute.

What the section records of each render (the dragged controls' values, when
it ended, its compute and render times) goes into arrays allocated and
written before the clock starts (:class:`_Renders`): kept as the lab's
``LabState`` objects (2.5 KB each once unpickled from a worker) it grew the
very memory it measures by about 10 MB/min with 30 clients. The samples
end when the clients are done, before their record of what they sent arrives.
"""

from __future__ import annotations

import os
import sys
import threading
import time

import numpy as np

from .harness import clients_in_child, percentile, pool_cpu_s

__all__ = ["run", "soak", "dragged_value", "sweep_start", "SCENE_SWITCH"]

DRAG_HZ = 20.0
PHASE_S = 3.0  # one control dragged, one method, for this long
METHODS = ("homogeneous", "m34", "radial", "refine")
# not "plane": it is the planar failure of eq. 2 on purpose
SCENES = ("two-faces", "corner", "cloud")
# The dragged controls: (name, low, high). A student drags back and forth: from low to high and back
# in SWEEP_UPDATES updates each way, so the classroom is the same in every minute of the run (a
# one-way drift, the first version of this bench, put every client's every control at its far end
# together by the third minute: a far, noisy, long-focal camera for all, refine's evaluations up 3-5
# times, and the figures depended on the run's length). The ranges are those the drift covered in 3
# minutes.
DRAGS = (("alpha", 800.0, 1670.0), ("kappa1", -0.3, 0.135), ("sigma_px", 0.2, 1.94),
         ("distance_mm", 450.0, 1320.0))
SWEEP_UPDATES = 116  # two phases of one control: low to high in about 6 s of dragging
TARGET_P95_OVER_BOUND = 1.25
TARGET_SLOPE_MB_PER_MIN = 1.5
_CONNECT_TIMEOUT_S = 180.0
# its entries in a client's record of what it sent: (SCENE_SWITCH, index in SCENES, t)
SCENE_SWITCH = "scene"
_SAMPLE_S = 2.0


def _plan(i: int, phase: int) -> tuple[str, str | None, tuple[str, float, float]]:
    """Client ``i``'s method, scene switch (or None) and dragged control in ``phase``: all four
    methods in turn.

    The clients on one method at once drag different controls (``i // 4`` in the
    control's index): with ``i`` there, every refine lab dragged the same
    control for 12 s, the noise's among them, and the classroom's cost came in waves.
    """
    method = METHODS[(i + phase) % len(METHODS)]
    scene = SCENES[(i + phase // 4) % len(SCENES)] if phase % 4 == 0 else None
    return method, scene, DRAGS[(i // len(METHODS) + phase + phase // 4) % len(DRAGS)]


def dragged_value(low: float, high: float, count: int, client: int) -> float:
    """Update ``count`` of a sweep from ``low`` to ``high`` and back (:data:`SWEEP_UPDATES` each
    way).

    A value never repeats within a client and control (the latencies match a
    render to the message whose value it shows): every update adds 1e-9 and
    every client its own 1e-7, far below the controls' steps and far apart from
    the sweep's (``(high - low) / SWEEP_UPDATES``).
    """
    leg, k = divmod(count, SWEEP_UPDATES)
    fraction = k / SWEEP_UPDATES if leg % 2 == 0 else 1.0 - k / SWEEP_UPDATES
    return low + (high - low) * fraction + 1e-9 * count + 1e-7 * client


def sweep_start(client: int, n_clients: int) -> int:
    """Where client ``client``'s sweeps start: the clients spread evenly over one sweep (there and
    back).

    Students are not in step. Started together, the 30 clients dragged sigma
    (or the distance) to its far end at the same moment, and the classroom's
    cost per render swung between 3.9 and 9.9 ms from one 3-s window to the
    next (the far, noisy cloud is refine's slowest case): a round's length
    then varied by a factor of two, though its mean stayed that of the run.
    """
    return (client * 2 * SWEEP_UPDATES) // max(n_clients, 1)


def _clients_process(port: int, n_clients: int, duration_s: float, conn) -> None:
    """In a child process: connect, then run every client's plan; report what was sent and when."""
    from app.bench.headless_client import HeadlessClient

    clients = []
    for _ in range(n_clients):
        clients.append(HeadlessClient(port))
    conn.send("connected")
    ids = conn.recv()  # per client: {control: uuid}
    sent: list[list[tuple[str, float, float]]] = [[] for _ in clients]
    failed = [0]

    def drive(i: int) -> None:
        rng = np.random.default_rng(i)
        t0 = time.perf_counter() + rng.uniform(0, PHASE_S)  # the students do not move in step
        n_phases = int(duration_s / PHASE_S)
        count = {name: sweep_start(i, n_clients) for name, _, _ in DRAGS}
        phase = -1
        try:
            for phase in range(n_phases):
                start = t0 + phase * PHASE_S
                time.sleep(max(0.0, start - time.perf_counter()))
                method, scene, (name, low, high) = _plan(i, phase)
                # it resets the camera's controls to the scene's: recorded (_latencies)
                if scene is not None:
                    sent[i].append((SCENE_SWITCH, float(SCENES.index(scene)), time.perf_counter()))
                    clients[i].send_gui_update(ids[i]["scene"], scene)
                clients[i].send_gui_update(ids[i]["method"], method)
                for k in range(int(PHASE_S * DRAG_HZ) - 2):
                    time.sleep(max(0.0, start + (k + 1) / DRAG_HZ - time.perf_counter()))
                    value = dragged_value(low, high, count[name], i)
                    count[name] += 1
                    # CLOCK_MONOTONIC: same in both processes
                    sent[i].append((name, value, time.perf_counter()))
                    clients[i].send_gui_update(ids[i][name], value)
        except Exception as exc:  # a connection failed: counted as an error, and said
            failed[0] += 1
            print(f"soak: client {i}'s connection failed in phase {phase}: "
                  f"{type(exc).__name__}: {exc}",
                  file=sys.stderr, flush=True)

    threads = [threading.Thread(target=drive, args=(i,)) for i in range(len(clients))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    conn.send((sent, failed[0], sum(c.bytes_received for c in clients), time.process_time()))
    conn.recv()
    for c in clients:
        c.close()


def _rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def _slope_mb_per_min(samples: list[tuple[float, float]], after_s: float) -> float:
    """Least-squares slope (MB/min) of (t, MB) samples taken after ``after_s``."""
    pts = np.array([(t, m) for t, m in samples if t >= after_s and np.isfinite(m)])
    if len(pts) < 3:
        return float("nan")
    return float(np.polyfit(pts[:, 0] / 60.0, pts[:, 1], 1)[0])


class _Renders:
    """One lab's renders, in arrays of a fixed ``capacity`` allocated and written up front.

    Row ``i``: the dragged controls' values (:data:`DRAGS`' order) of render
    ``i``'s state, its end time (``time.perf_counter``), its compute and render
    times (ms). Renders beyond ``capacity`` are only counted (``extra``).
    """

    def __init__(self, capacity: int):
        self.values = np.full((capacity, len(DRAGS)), np.nan)
        self.scenes = np.full(capacity, -1)  # index into SCENES (-1: another)
        self.times = np.full((capacity, 3), np.nan)  # end, compute ms, render ms
        self.n = 0
        self.extra = 0

    def add(self, state, end: float, compute_ms: float, render_ms: float) -> None:
        i = self.n
        if i == len(self.times):
            self.extra += 1
            return
        for k, (name, _, _) in enumerate(DRAGS):
            self.values[i, k] = getattr(state, name)
        self.scenes[i] = SCENES.index(state.scene) if state.scene in SCENES else -1
        self.times[i] = (end, compute_ms, render_ms)
        self.n = i + 1

    def shows(self, name: str) -> list[tuple[float, float, int]]:
        """(value of control ``name``, end time, scene) of each render, in order."""
        k = [d[0] for d in DRAGS].index(name)
        return list(zip(self.values[: self.n, k].tolist(), self.times[: self.n, 0].tolist(),
                        self.scenes[: self.n].tolist()))

    def column(self, j: int) -> np.ndarray:
        return self.times[: self.n, j]


def _capacity(duration_s: float) -> int:
    """Renders one lab can make: at most one per message its client sends (a drag's, a method's, a
    scene's)."""
    return int(duration_s * (DRAG_HZ + 2.0 / PHASE_S)) + 64


def _latencies(sent, shown: list[_Renders]) -> list[float]:
    """Per value sent: time to the first render showing it, a later value of its control, or the
    next scene.

    Values never repeat within a client and control, so a render shows message
    ``j`` of a control when the value it holds is that of message ``j`` or a
    later one. A scene switch sets the camera's controls to the new scene's
    values, so a value sent before it and not yet shown never will be: it is
    superseded as by a later value, and served by the first render of the new
    scene (counted so, the last values of a drag before a switch waited for
    the next drag of their control, 6.4 s). The first render serving message
    ``j + 1`` is never earlier than that of message ``j``: one pass per control.
    """
    out = []
    for msgs, renders in zip(sent, shown):
        switches = [(t, int(value)) for field, value, t in msgs if field == SCENE_SWITCH]
        for name in {m[0] for m in msgs} - {SCENE_SWITCH}:
            seq = [(value, t) for field, value, t in msgs if field == name]
            index = {value: j for j, (value, _) in enumerate(seq)}
            shows = [(index.get(value, -1), t_end, scene)
                     for value, t_end, scene in renders.shows(name)]
            r, s = 0, 0
            for j, (_, t_sent) in enumerate(seq):
                while s < len(switches) and switches[s][0] < t_sent:
                    s += 1
                t_switch, new_scene = switches[s] if s < len(switches) else (float("inf"), -2)
                while r < len(shows):
                    shown_j, t_end, scene = shows[r]
                    if t_end >= t_sent and (shown_j >= j
                                            or (t_end >= t_switch and scene == new_scene)):
                        break
                    r += 1
                if r == len(shows):
                    break
                out.append(shows[r][1] - t_sent)
    return out


def soak(n_clients: int, duration_s: float, *, steady_after_s: float, **server_options) -> dict:
    """Run the classroom; every figure of the section, unrounded (``server_options``:
    LabServer's)."""
    from app.server import LabServer
    from app.viser_private import control_id

    # Every simulated browser comes from 127.0.0.1: the caps sized for them (app.connections).
    server = LabServer(host="127.0.0.1", port=0, max_connections=n_clients + 10,
                       max_connections_per_address=n_clients + 10, **server_options)
    samples: dict[str, list[tuple[float, float]]] = {"server": [], "workers": []}
    stop = threading.Event()
    try:
        with clients_in_child(server, _clients_process, n_clients, duration_s,
                              timeout_s=_CONNECT_TIMEOUT_S) as (here, labs):
            shown = [_Renders(_capacity(duration_s)) for _ in labs]
            for i, lab in enumerate(labs):
                real = lab._render

                def render(result, real=real, out=shown[i]):
                    t = time.perf_counter()
                    real(result)
                    end = time.perf_counter()
                    out.add(result.state, end, result.compute_ms, (end - t) * 1e3)

                lab.session._render = render
            errors0 = sum(lab.session.errors for lab in labs)
            t_start = time.perf_counter()

            def sample() -> None:
                while not stop.is_set():
                    t = time.perf_counter() - t_start
                    samples["server"].append((t, _rss_mb(os.getpid())))
                    pids = server.pool.pids if server.pool else []
                    samples["workers"].append((t, sum(_rss_mb(p) for p in pids)))
                    stop.wait(_SAMPLE_S)

            sampler = threading.Thread(target=sample, daemon=True)
            sampler.start()
            cpu0, pool0 = time.process_time(), pool_cpu_s(server)
            here.send([{name: control_id(lab.controls.inputs[name]) for name, _, _ in DRAGS}
                       | {"method": control_id(lab.controls.method),
                          "scene": control_id(lab.controls.scene)}
                       for lab in labs])
            if not here.poll(duration_s + _CONNECT_TIMEOUT_S):
                raise RuntimeError("the headless clients did not finish")
            # The clients are done: the memory samples end before their record of what was sent
            # (about 70,000 tuples, 10 MB once unpickled) arrives, which is the bench's, not the
            # server's.
            stop.set()
            sampler.join(5.0)
            sent, failed, n_bytes, clients_cpu_s = here.recv()
            for lab in labs:
                lab.session.wait_idle(_CONNECT_TIMEOUT_S)
            n_sent = sum(m[0] != SCENE_SWITCH for s in sent for m in s)
            return {"latencies_s": _latencies(sent, shown), "sent": n_sent,
                    "rendered": sum(r.n + r.extra for r in shown), "clients": n_clients,
                    "duration_s": duration_s,
                    "errors": sum(lab.session.errors for lab in labs) - errors0 + failed,
                    "render_ms": np.concatenate([r.column(2) for r in shown]),
                    "compute_ms": np.concatenate([r.column(1) for r in shown]), "bytes": n_bytes,
                    "server_cpu_s": time.process_time() - cpu0,
                    "pool_cpu_s": pool_cpu_s(server) - pool0,
                    "clients_cpu_s": clients_cpu_s,
                    "slope_server": _slope_mb_per_min(samples["server"], steady_after_s),
                    "slope_workers": _slope_mb_per_min(samples["workers"], steady_after_s),
                    "rss_server_mb": (samples["server"][-1][1] if samples["server"]
                                      else float("nan")),
                    "rss_workers_mb": (samples["workers"][-1][1] if samples["workers"]
                                       else float("nan")),
                    "restarts": server.pool.restarted if server.pool else 0}
    finally:
        stop.set()


def fair_share_bound_ms(n_clients: int, cpu_ms_per_render: float, service_ms: float,
                        cores: int) -> float:
    """The latency a fair machine gives a value when every client drags at once.

    With both cores full, a render costs ``cpu_ms_per_render`` of CPU (the
    server's and the workers'); one render for each of ``n_clients`` takes
    ``n_clients * cpu_ms_per_render / cores``, and a value waits at most about
    that round and then its own render, ``service_ms`` (the median time from a
    render's start to its end, compute and views). Measured in the same run,
    it moves with the machine: a slower machine's bound is larger by as much.
    """
    return n_clients * cpu_ms_per_render / cores + service_ms


def summary(out: dict) -> dict:
    """The figures of one soak, rounded for a row: latencies, CPU per render, bound, slopes."""
    lat, n, rendered = out["latencies_s"], out["clients"], max(out["rendered"], 1)
    server_ms, workers_ms = out["server_cpu_s"] / rendered * 1e3, out["pool_cpu_s"] / rendered * 1e3
    service = np.asarray(out["compute_ms"]) + np.asarray(out["render_ms"])
    service_ms = percentile(service, 50)
    cores = os.cpu_count() or 1
    bound_ms = fair_share_bound_ms(n, server_ms + workers_ms, service_ms, cores)
    # On a shared machine the lab gets less than its cores: the cores it did get (the server's, the
    # workers' and the clients' CPU over the run) give the bound it could have met.
    cores_had = (out["server_cpu_s"] + out["pool_cpu_s"] + out["clients_cpu_s"]) / out["duration_s"]
    p95_ms = percentile(lat, 95) * 1e3
    return {
        "p50_s": percentile(lat, 50), "p95_s": p95_ms / 1e3, "p99_s": percentile(lat, 99),
        "max_s": max(lat) if lat else float("nan"),
        "bound_ms": round(bound_ms, 1), "p95_over_bound": round(p95_ms / bound_ms, 2),
        "errors": out["errors"], "sent": out["sent"], "rendered": out["rendered"],
        "renders_per_client_per_30s": round(out["rendered"] / n / out["duration_s"] * 30.0, 1),
        # CPU per render: what moves a classroom's latency from one machine to another.
        "server_cpu_ms_per_render": round(server_ms, 2),
        "workers_cpu_ms_per_render": round(workers_ms, 2),
        "service_ms": round(service_ms, 2), "cores": cores, "cores_had": round(cores_had, 2),
        "bound_on_cores_had_ms": round(
            fair_share_bound_ms(n, server_ms + workers_ms, service_ms, min(cores, cores_had)), 1),
        "compute_p50_s": percentile(out["compute_ms"], 50) / 1e3,
        "render_p50_s": percentile(out["render_ms"], 50) / 1e3,
        "server_cpu_s": round(out["server_cpu_s"], 1), "pool_cpu_s": round(out["pool_cpu_s"], 1),
        "clients_cpu_s": round(out["clients_cpu_s"], 1), "MB_sent": round(out["bytes"] / 1e6, 1),
        "server_MB_per_min": round(out["slope_server"], 2),
        "workers_MB_per_min": round(out["slope_workers"], 2),
        "server_rss_MB": round(out["rss_server_mb"], 0),
        "workers_rss_MB": round(out["rss_workers_mb"], 0),
        "worker_restarts": out["restarts"],
    }


def met(row: dict) -> bool:
    """The targets: zero errors, p95 within 1.25 x the bound, memory slopes under 1.5 MB/min."""
    slopes = (row["server_MB_per_min"], row["workers_MB_per_min"])
    return bool(row["errors"] == 0 and row["p95_over_bound"] <= TARGET_P95_OVER_BOUND
                and all(np.isfinite(slopes)) and max(slopes) < TARGET_SLOPE_MB_PER_MIN)


def run(quick: bool, duration_s: float | None = None) -> list[dict]:
    """The section's row; ``duration_s`` sets the run's length (``bench --soak-seconds``)."""
    # Six minutes: the slope after the first minute is fitted over five. The server's heaps fill for
    # about three (glibc's free chunks of 16-64 KB between the live ones); a three-minute run
    # measured only that (1.6-1.8 MB/min where the same classroom's six minutes gave 0.83, levelling
    # off).
    n_clients, duration, steady = (6, 12.0, 6.0) if quick else (30, 360.0, 60.0)
    if duration_s is not None:
        duration, steady = float(duration_s), min(60.0, float(duration_s) / 2)
    out = soak(n_clients, duration, steady_after_s=steady)
    load1, load5, _ = os.getloadavg()
    case = (f"soak: {n_clients} clients, {duration:.0f} s, 4 methods, {len(SCENES)} scenes, "
            "kappa, noise")
    row = {"case": case,
           "n": n_clients, "clients": n_clients, **summary(out), "slope_after_s": steady,
           "load_avg": f"{load1:.1f} {load5:.1f}", "target_p95_over_bound": TARGET_P95_OVER_BOUND,
           "target_MB_per_min": TARGET_SLOPE_MB_PER_MIN}
    row["met"] = met(row)
    return [row]
