"""ComputePool: :func:`app.lab.compute.compute` in worker processes, so that the server's GIL
renders and sends.

One server process holds one GIL: with 30 browsers dragging a slider, the
computations (about 2 ms each), the rendering of the views and viser's sending
all took turns on one core while the machine's second core stayed idle. The
computation is a pure function of picklable values (a :class:`LabState`, a
points file, a rig), so it runs just as well in another process; the server
keeps the rendering (the handles live there).

What crosses the process boundary per update: the state (about 0.5 KB) one
way, the :class:`LabResult` without its rig (the mesh) the other. A rig that
is not a stored scene and a points file are sent to a worker once and then
named by a key (:class:`_Ref`); a worker that has not seen the key yet says so
(:class:`_Missing`) and gets the object with the next call.

>>> from app.lab.state import LabState
>>> pool = ComputePool(workers=1)              # doctest: +SKIP
>>> pool.compute(LabState.from_scene()).error  # doctest: +SKIP
>>> pool.close()                               # doctest: +SKIP
"""

from __future__ import annotations

import collections
import dataclasses
import itertools
import logging
import multiprocessing
import queue
import threading
import time

from calib.pointsfile import PointsFile
from scenes import Rig, load_scene

from .allocator import return_large_buffers
from .compute import compute
from .result import LabResult
from .session import FairSlots
from .state import LabState

__all__ = ["ComputePool", "RESTARTS_PER_MINUTE", "MAX_BACKOFF_S", "backoff_s"]

# A worker dies of a kill or of memory; more than a few a minute means something kills them on
# purpose: beyond these, each restart waits twice as long as the one before (backoff_s), at most
# MAX_BACKOFF_S.
RESTARTS_PER_MINUTE = 5
MAX_BACKOFF_S = 30.0

log = logging.getLogger(__name__)

# How long a call waits for a free worker before computing in the calling process (a worker
# restarting).
_WAIT_FOR_WORKER_S = 2.0
# Objects (rigs, points files) a worker keeps by key: a few labs' files and the benchmark's rigs.
_WORKER_CACHE_SIZE = 16
_cache: collections.OrderedDict[int, object] = collections.OrderedDict()  # in a worker process only


@dataclasses.dataclass(frozen=True)
class _Ref:
    """An object sent by key: ``obj`` is None until a worker asked for it."""

    key: int
    obj: object = None


@dataclasses.dataclass(frozen=True)
class _Missing:
    key: int


def _resolve(ref: _Ref | None):
    if ref is None:
        return None
    if ref.obj is not None:
        _cache[ref.key] = ref.obj
        while len(_cache) > _WORKER_CACHE_SIZE:
            _cache.popitem(last=False)
        return ref.obj
    if ref.key not in _cache:
        raise KeyError(ref.key)
    _cache.move_to_end(ref.key)
    return _cache[ref.key]


def backoff_s(recent: int) -> float:
    """How long a restart waits after ``recent`` deaths in the last minute: 0, then 1, 2, 4 ... s.

    >>> [backoff_s(n) for n in (0, 4, 5, 6, 7, 50)]
    [0.0, 0.0, 1.0, 2.0, 4.0, 30.0]
    """
    excess = recent - RESTARTS_PER_MINUTE
    return 0.0 if excess < 0 else min(MAX_BACKOFF_S, 2.0 ** min(excess, 16))


def _work(state: LabState, data: _Ref | None, rig: _Ref | None, prerender=None,
          draft: bool = False):
    """In a worker: compute (and prerender), and return the result without its rig (the caller has
    it)."""
    try:
        data_obj, rig_obj = _resolve(data), _resolve(rig)
    except KeyError as exc:
        return _Missing(exc.args[0])
    result = compute(state, data_obj, rig=rig_obj, draft=draft)
    pages = {}
    if prerender is not None:
        try:
            pages = prerender(result)
        except Exception:  # the server renders it again and reports the error in that lab's page
            log.exception("calib-lab: prerendering failed in a compute worker")
    return dataclasses.replace(result, rig=None, prerendered=pages), result.rig is not None


def _serve(conn, large_buffers_returned: bool = True) -> None:
    """A worker process: compute what arrives on ``conn`` until it closes.

    (Run as batch tasks with a niceness of 6, the workers bought nothing measurable: CPU per
    render 2 % and 21 % lower without, p95 17 % higher and 12 % lower, in two runs of
    ``calib-lab bench --only machinery``.)
    """
    if large_buffers_returned:
        return_large_buffers()  # its memory levels off as the server's does
    while True:
        try:
            request = conn.recv()
        except (EOFError, OSError):  # the server has gone
            return
        try:
            out = _work(*request)
        except Exception as exc:  # a bug: the server's lab reports it (and the worker carries on)
            out = _Failed(f"{type(exc).__name__}: {exc}")
        conn.send(out)


@dataclasses.dataclass(frozen=True)
class _Failed:
    message: str


class ComputeWorkerError(RuntimeError):
    """An unexpected exception inside a compute worker (a bug), with its message."""


class ComputePool:
    """``compute(state, data, rig=rig)`` in ``workers`` processes; a drop-in for :func:`compute`.

    Each worker is a process with a pipe; a call takes a free worker's pipe
    (:attr:`slots` holds a lab to one call per worker), sends the state and
    waits on the pipe (this process's GIL is free meanwhile). A plain pipe
    per worker instead of ``concurrent.futures``: its manager and feeder
    threads cost about 0.8 ms of this process per call under the 30-client
    benchmark. (A second request waiting in each worker's pipe, tried to
    keep the workers busy, cost 11 % more CPU per render and tripled the
    soak's p95: ``calib-lab bench --only machinery``.)

    Parameters
    ----------
    workers : int
        Processes (the machine's cores, less the one the server renders on, is a good number).
    prerender : callable, optional
        ``prerender(result) -> dict`` run in the worker after the computation, into
        ``LabResult.prerendered`` (:func:`app.views.pages.prerender`); a module-level
        function (it is sent by name).

    Notes
    -----
    A worker that dies (killed, out of memory) is replaced: the call that
    found it dead computes in the calling process, a new worker is started
    in the background, and the other workers serve meanwhile; the log says so
    once per death. Beyond :data:`RESTARTS_PER_MINUTE` deaths a minute each
    restart waits longer (:func:`backoff_s`, at most :data:`MAX_BACKOFF_S`):
    a worker that keeps dying is not restarted in a loop, yet the pool always
    heals; with no worker left meanwhile every call computes in the calling
    process (slower, never wrong).
    """

    def __init__(self, workers: int = 2, *, prerender=None, large_buffers_returned: bool = True):
        self.workers = int(workers)
        self._prerender = prerender
        self._worker_args = (bool(large_buffers_returned),)
        self.slots = FairSlots(self.workers)  # LabSession's compute_slots: one lab per worker
        # not fork: the server's threads (viser's loop) are running
        self._ctx = multiprocessing.get_context("spawn")
        self._free: queue.SimpleQueue = queue.SimpleQueue()  # the pipes of the workers free now
        self._proc_of: dict = {}  # a worker's pipe (this end) -> its process
        # id(obj) -> (obj, key); obj kept so the id stays its own
        self._keys: dict[int, tuple[object, int]] = {}
        self._lock = threading.Lock()
        self._counter = itertools.count(1)
        self._broken = False
        self._closing = threading.Event()  # close(): no restart waits or starts any more
        self._alive = 0  # workers serving or starting
        self._restarts: collections.deque[float] = collections.deque()
        self.restarted = 0
        pipes = [self._start_worker() for _ in range(self.workers)]
        self._alive = len(pipes)
        for pipe in pipes:
            self._free.put(pipe)

    def _start_worker(self):
        """A new worker process; returns this end of its pipe."""
        here, there = self._ctx.Pipe()
        proc = self._ctx.Process(target=_serve, args=(there, *self._worker_args),
                                 name="calib-lab-compute", daemon=True)
        proc.start()
        there.close()
        with self._lock:
            self._proc_of[here] = proc
        return here

    @property
    def pids(self) -> list[int]:
        with self._lock:
            return [p.pid for p in self._proc_of.values()]

    def _replace(self, pipe, exc: BaseException) -> None:
        """``pipe``'s worker is dead: forget it, start another in the background after
        :func:`backoff_s`."""
        with self._lock:
            proc = self._proc_of.pop(pipe)
            self._alive -= 1
            now = time.monotonic()
            while self._restarts and now - self._restarts[0] > 60.0:
                self._restarts.popleft()
            delay = backoff_s(len(self._restarts))
            self._restarts.append(now)
        pipe.close()
        pid = proc.pid
        proc.join(0.1)  # reaped: no zombie
        when = f"in {delay:.0f} s, {len(self._restarts)} gone in a minute" if delay else "now"
        log.warning("calib-lab: compute worker %s is gone (%r); starting another %s "
                    "(%d serving meanwhile%s)", pid, exc, when,
                    self._alive, "" if self._alive else ": computing in the server process")
        threading.Thread(target=self._restart, args=(delay,), name="calib-lab-compute-restart",
                         daemon=True).start()

    def _restart(self, delay: float) -> None:
        """Start a worker after ``delay`` s; one that cannot start is tried again later, till
        close."""
        attempt = 0
        while not self._closing.wait(delay):
            with self._lock:
                self._alive += 1
            try:
                new = self._start_worker()
            except Exception:  # cannot start a process (out of memory, too many processes): later
                with self._lock:
                    self._alive -= 1
                attempt += 1
                delay = backoff_s(RESTARTS_PER_MINUTE + attempt)
                log.exception("calib-lab: could not start a compute worker; trying again in %.0f s",
                              delay)
                continue
            with self._lock:
                self.restarted += 1
            self._free.put(new)
            return

    def _ref(self, obj) -> _Ref | None:
        if obj is None:
            return None
        with self._lock:
            entry = self._keys.get(id(obj))
            if entry is None or entry[0] is not obj:
                entry = (obj, next(self._counter))
                self._keys[id(obj)] = entry
                # forget the oldest (dicts keep order)
                while len(self._keys) > 4 * _WORKER_CACHE_SIZE:
                    self._keys.pop(next(iter(self._keys)))
        return _Ref(entry[1])

    def compute(self, state: LabState, data: PointsFile | None = None, *, rig: Rig | None = None,
                draft: bool = False) -> LabResult:
        if self._broken or self._alive <= 0:
            return compute(state, data, rig=rig, draft=draft)
        data_ref = self._ref(data if state.use_file else None)
        rig_ref = self._ref(rig)
        pipe = self._free_pipe()
        if pipe is None:  # every worker died or is starting: do not keep the lab waiting
            return compute(state, data, rig=rig, draft=draft)
        try:
            for _ in range(3):  # at most: the data missing, then the rig missing
                pipe.send((state, data_ref, rig_ref, self._prerender, draft))
                out = pipe.recv()
                if not isinstance(out, _Missing):
                    break
                if data_ref is not None and out.key == data_ref.key:
                    data_ref = _Ref(data_ref.key, data)
                else:
                    rig_ref = _Ref(rig_ref.key, rig)
            else:
                raise ComputeWorkerError("a compute worker kept losing the objects it was sent")
        except (EOFError, OSError) as exc:  # the worker died, or the pool was closed
            if not self._broken:
                self._replace(pipe, exc)
            return compute(state, data, rig=rig, draft=draft)
        except BaseException:
            # a bug (or an object that does not pickle): the worker itself is fine
            self._free.put(pipe)
            raise
        self._free.put(pipe)
        if isinstance(out, _Failed):
            raise ComputeWorkerError(out.message)
        result, had_rig = out
        if had_rig:
            own = rig if rig is not None else load_scene(state.scene)
            # as compute drew it
            result = dataclasses.replace(result, rig=own.with_depth(state.rig_depth))
        return result

    def _free_pipe(self):
        """A free worker's pipe, waiting up to ``_WAIT_FOR_WORKER_S``; None if none comes."""
        try:
            return self._free.get(timeout=_WAIT_FOR_WORKER_S)
        except queue.Empty:
            return None

    def close(self, timeout: float = 5.0) -> None:
        self._broken = True  # late callers compute in-process
        self._closing.set()
        with self._lock:
            procs = list(self._proc_of.values())
        for proc in procs:
            proc.terminate()
        for proc in procs:  # reaped: no zombie outlives the pool
            proc.join(timeout)
