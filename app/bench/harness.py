"""What the benchmarks that drive simulated browsers share: the child process, the CPU clocks, the
latencies.

The browsers (:class:`app.bench.headless_client.HeadlessClient`) run in another
process, as browsers run on other machines: the server's process spends its
time on the server only.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import time

import numpy as np

__all__ = ["clients_in_child", "pool_cpu_s", "percentile", "latencies_of_increasing",
           "record_alpha_renders"]


@contextlib.contextmanager
def clients_in_child(server, target, n_clients: int, duration_s: float, *,
                     n_labs: int | None = None, timeout_s: float = 120.0):
    """Run ``target(port, n_clients, duration_s, conn)`` in a child process against ``server``.

    The child sends ``"connected"`` once its clients are up; this waits for it
    and for the server to have built ``n_labs`` labs (default ``n_clients``),
    each idle, and yields ``(conn, labs)`` (labs in connection order). On exit
    the server stops, the child is told ``"done"`` and joined.
    """
    ctx = mp.get_context("spawn")  # not fork: the server's threads are running
    here, there = ctx.Pipe()
    child = ctx.Process(target=target, args=(server.port, n_clients, duration_s, there),
                        daemon=True)
    child.start()
    try:
        if not here.poll(timeout_s) or here.recv() != "connected":
            raise RuntimeError("the headless clients did not connect")
        wanted = n_clients if n_labs is None else n_labs
        deadline = time.monotonic() + timeout_s
        while len(server.labs) < wanted:
            if time.monotonic() > deadline:
                raise RuntimeError(f"only {len(server.labs)} of {wanted} labs were built")
            time.sleep(0.05)
        labs = [server.labs[k] for k in sorted(server.labs)]
        for lab in labs:
            lab.session.wait_idle(timeout_s)
        yield here, labs
    finally:
        server.stop()
        try:
            here.send("done")
        except (BrokenPipeError, OSError):
            pass
        child.join(10.0)
        if child.is_alive():
            child.terminate()


def record_alpha_renders(labs) -> list[list[tuple[float, float]]]:
    """From now on, per lab: (alpha shown, time.perf_counter() at its end) of each render."""
    shown: list[list[tuple[float, float]]] = [[] for _ in labs]
    for i, lab in enumerate(labs):
        real = lab._render

        def render(result, real=real, out=shown[i]):
            real(result)
            out.append((result.state.alpha, time.perf_counter()))

        lab.session._render = render
    return shown


def pool_cpu_s(server) -> float:
    """CPU time (user + system) of the server's compute processes so far, from /proc (0 without
    them)."""
    pool = getattr(server, "pool", None)
    total = 0.0
    for pid in (pool.pids if pool is not None else []):
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:  # not Linux, or the worker is gone
            continue
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime
    return total


def percentile(values, q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if len(values) else float("nan")


def latencies_of_increasing(sent: list[tuple[float, float]],
                            renders: list[tuple[float, float]]) -> list[float]:
    """Per value sent (value, time), the time to the first render (value shown, time) that includes
    it.

    The values of a drag increase, so a render includes a value when it shows
    that value or a later one; a value dropped for a newer one counts until the
    newer one is shown.
    """
    out = []
    for value, t_sent in sent:
        t_end = next((t for shown, t in renders if shown >= value - 1e-9 and t >= t_sent), None)
        if t_end is not None:
            out.append(t_end - t_sent)
    return out
