"""LabSession: one browser's lab, its state, and one worker that keeps the views current.

Callbacks only change the state (:meth:`LabSession.update`); the worker thread
recomputes from the *newest* state and renders it. States that were superseded
before the worker got to them are never computed (latest value wins), so a
drag stays smooth however slow one computation is, and the views always end on
the last state. Longer jobs (the Monte Carlo experiment, parsing an upload) run
in the same worker (:meth:`LabSession.submit`), never in a callback.

An exception in one lab's computation or rendering is caught, logged (its
traceback once per lab and kind of failure, not once per update), and reported
to that lab only (``report_error``); the worker, and the server with every
other lab, carry on.

While a control moves (a change that follows the one before within
:data:`SETTLE_S`), the newest state is computed as a *draft*
(``compute_fn(..., draft=True)``): the estimate, every step and the views the
eye follows, without the diagnosis and refine's instruments (about a quarter
of a computation, and the largest thing sent); those views keep the last
resting setting's content, marked so. When no change has come for
:data:`SETTLE_S`, the same state is computed in full and shown: the views
always end on the full result of the last state.

Every change passes the lab's boundary first (:func:`app.lab.boundary.check_state`):
a value a browser sent outside its control's range is clamped, one that is not
among its control's options (or not a number) is refused, and the page says so
in one line (``report_error``), until the next state is shown after it.

>>> from app.lab.state import LabState
>>> seen = []
>>> lab = LabSession(LabState.from_scene(), render=seen.append).start()
>>> _ = lab.update(alpha=1000.0); lab.wait_idle(10.0)
True
>>> seen[-1].state.alpha
1000.0
>>> lab.close()
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from typing import Callable

import numpy as np

from calib.errors import CalibError
from calib.pointsfile import PointsFile
from scenes import Rig

from .boundary import Note, check_state
from .compute import compute
from .result import LabResult
from .state import LabState

__all__ = ["LabSession"]

log = logging.getLogger(__name__)

# Latencies kept for the benchmark (a few minutes of dragging at 20 updates per second).
_LATENCY_HISTORY = 20_000

# A change within this long of the one before is part of a movement (a drag: a browser sends a
# slider's values 10-60 times a second); the full result comes once no change
# has come for this long.
SETTLE_S = 0.25

# How many labs may compute and render at once, across all browsers. Each lab keeps its own
# worker, but with 30 labs busy at once, 30 threads sharing the GIL would all finish late
# (every update taking 30 times as long). One at a time, first come first served, each
# update is done sooner: 30 clients dragging, p95 300 ms with 1 slot, 350 ms with 2, and
# before slots (and taking the state only once the slot is granted) 830 ms
# (``calib-lab bench --only lab`` on a loaded 2-core machine; most of a render holds the GIL).
class FairSlots:
    """A semaphore that serves waiters first come, first served (threading's makes no promise).

    Without the order, a few labs are served again and again while one waits
    for seconds; with it, every lab waits about one round.
    """

    def __init__(self, n: int):
        self._free = n
        self._lock = threading.Lock()
        self._waiting: collections.deque[threading.Event] = collections.deque()

    def __enter__(self) -> "FairSlots":
        with self._lock:
            if self._free > 0 and not self._waiting:
                self._free -= 1
                return self
            ticket = threading.Event()
            self._waiting.append(ticket)
        ticket.wait()  # release() hands its slot straight to the first waiter
        return self

    def __exit__(self, *exc) -> None:
        with self._lock:
            if self._waiting:
                self._waiting.popleft().set()
            else:
                self._free += 1


CPU_SLOTS = FairSlots(1)


class LabSession:
    """One lab: state, data, a worker thread, and what it rendered.

    Parameters
    ----------
    state : LabState
        The initial state.
    render : callable
        ``render(result)``: pushes a :class:`LabResult` to the views; runs in
        the worker thread.
    report_error : callable, optional
        ``report_error(message)`` shows an internal error in this lab's page;
        ``report_error(None)`` clears it.
    data : PointsFile, optional
        A points file to calibrate (with ``state.use_file``).
    rig : Rig, optional
        A rig that is not a stored scene (see :func:`app.lab.compute.compute`).
    compute_fn : callable
        ``compute_fn(state, data, rig=rig)``; :func:`compute` by default
        (tests slow it down or make it fail).
    compute_slots : FairSlots, optional
        When ``compute_fn`` runs in other processes (:class:`app.lab.pool.ComputePool`):
        a lab computes and renders holding one of these slots (one per worker
        process) instead of :data:`CPU_SLOTS`, so that this process renders one
        lab while a worker computes another. By default computing and
        rendering hold the one :data:`CPU_SLOTS` slot (they share this
        process's GIL).
    name : str
        For the thread's name and the log.
    """

    def __init__(
        self,
        state: LabState,
        *,
        render: Callable[[LabResult], None],
        report_error: Callable[[str | None], None] | None = None,
        data: PointsFile | None = None,
        rig: Rig | None = None,
        compute_fn: Callable[..., LabResult] = compute,
        compute_slots: FairSlots | None = None,
        name: str = "lab",
    ):
        self._render = render
        self._report_error = report_error
        self._compute = compute_fn
        self._compute_slots = compute_slots
        self._rig = rig
        self._name = name
        self._cond = threading.Condition()
        self._state = state
        self._data = data
        self._version = 1  # the initial state is pending
        self._done = 0
        self._pending_since: float | None = time.perf_counter()
        self._changed_at = (-float("inf"), -float("inf"))  # the last two changes
                                                           # (perf_counter): a movement?
        self._draft_of: int | None = None  # the version last shown as a draft, until its
                                           # full result is shown
        self._jobs: collections.deque[Callable[[], None]] = collections.deque()
        self._busy = False
        self._closed = False
        self._error_shown = False
        self._notice: tuple[str, int] | None = None  # a boundary's line, and the
                                                     # version it belongs to
        self._logged: set[tuple[str, str]] = set()  # (kind, detail) already in the log:
                                                    # once per lab
        self._thread = threading.Thread(target=self._run, name=f"calib-lab-{name}", daemon=True)
        self.computed = 0
        self.rendered = 0
        self.settled = 0  # of those rendered: a shown draft's full result, once its control rested
        self.errors = 0
        # Written in place (no allocation per render: a deque of floats grew the server 0.2 MB a
        # minute under the 30-client soak until full); read through latencies_ms.
        self._latency_ring_ms = np.full(_LATENCY_HISTORY, np.nan)
        self._latency_count = 0
        self.last_result: LabResult | None = None

    @property
    def latencies_ms(self) -> np.ndarray:
        """The last (at most ``_LATENCY_HISTORY``) times from a change to its render's end,
        oldest first (ms)."""
        n, ring = self._latency_count, self._latency_ring_ms
        return ring[:n].copy() if n <= len(ring) else np.roll(ring, -(n % len(ring)))

    # -- what callbacks call -------------------------------------------------------------
    def start(self) -> "LabSession":
        self._thread.start()
        return self

    @property
    def state(self) -> LabState:
        with self._cond:
            return self._state

    @property
    def data(self) -> PointsFile | None:
        with self._cond:
            return self._data

    def update(self, **changes) -> LabState:
        """Replace some fields of the state and mark the lab dirty; returns the new state.

        The values are a browser's: each is checked against its control (see
        :mod:`app.lab.boundary`), clamped or refused with a line in the page.
        """
        return self.transform(lambda s: s.replace(**changes), fields=changes.keys())

    def transform(self, fn: Callable[[LabState], LabState], *, fields=None) -> LabState:
        """state <- fn(state), atomically (for changes that read the state: reset, random camera).

        The new state passes the boundary as :meth:`update`'s does; a
        :class:`CalibError` from ``fn`` (a scene that is not shipped) is
        refused with its line and leaves the state as it was. ``fields``: the
        only fields ``fn`` changes, if known (:func:`app.lab.boundary.check_state`).
        """
        with self._cond:
            old = self._state
            try:
                asked = fn(old)
            except CalibError as exc:
                new, notes = old, [Note("change", "refused", str(exc))]
            else:
                new, notes = check_state(old, asked, has_data=self._data is not None, fields=fields,
                                         scene_allowed=None if self._rig is None
                                         else (lambda name: True))
            if new != old:
                self._state = new
                self._mark_dirty()
            if notes:
                self._notice = ("Not applied as sent: " + "; ".join(n.message for n in notes) + ".",
                                self._version)
        if notes:
            self._tell(notes)
        return new

    def refuse(self, field: str, message: str) -> None:
        """A browser's value refused before it could become a state (viser could not read it): said
        as the boundary's."""
        with self._cond:
            self._notice = (f"Not applied as sent: {message}.", self._version)
        self._tell([Note(field, "refused", message)])

    def set_data(self, data: PointsFile | None, **changes) -> None:
        """Replace the points file (and some state fields) and mark the lab dirty."""
        with self._cond:
            self._data = data
            self._state = self._state.replace(**changes)
            self._mark_dirty()

    def submit(self, job: Callable[[], None]) -> None:
        """Run ``job()`` in this lab's worker (after any pending recomputation)."""
        with self._cond:
            self._jobs.append(job)
            self._cond.notify()

    def wait_idle(self, timeout: float = 30.0) -> bool:
        """Block until every change and job so far is done, in full (tests, benchmark);
        False on timeout."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while (self._busy or self._jobs or self._done != self._version
                   or self._draft_of == self._version):
                left = deadline - time.monotonic()
                if left <= 0 or self._closed:
                    return False
                self._cond.wait(left)
            return True

    def close(self, timeout: float = 5.0) -> None:
        """Stop the worker (its current step finishes first)."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    # -- the worker ----------------------------------------------------------------------
    def _mark_dirty(self) -> None:  # holds self._cond
        self._version += 1
        now = time.perf_counter()
        self._changed_at = (self._changed_at[1], now)
        if self._pending_since is None:
            self._pending_since = now
        self._cond.notify()

    def _full_due_in(self) -> float | None:  # holds self._cond
        """Seconds until the shown draft is due its full result (<= 0: now); None:
        no draft waits."""
        if self._draft_of != self._version:
            return None
        return self._changed_at[1] + SETTLE_S - time.perf_counter()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._closed and not self._jobs and self._done == self._version:
                    due = self._full_due_in()
                    if due is not None and due <= 0:
                        break
                    self._cond.wait(due)
                if self._closed:
                    return
                self._busy = True
                due = self._full_due_in()
                # the newest state first (the views stay live), and a rested draft's full
                # result before any job
                recompute = self._done != self._version or (due is not None and due <= 0)
                job = None if recompute else self._jobs.popleft()
            version = None
            try:
                if recompute:
                    version = self._recompute()
                else:
                    self._guarded("a background job", job)  # long (an experiment): no slot held
            finally:
                with self._cond:
                    if version is not None:
                        self._done = version
                    self._busy = False
                    self._cond.notify_all()

    def _take_state(self):
        """The newest state, taken once a slot is ours: whatever arrived while waiting is included.

        Also whether it is a draft: its change followed the one before within
        :data:`SETTLE_S`, and came less than that ago (a control still moving).
        """
        with self._cond:
            since, self._pending_since = self._pending_since, None
            before, last = self._changed_at
            draft = last - before < SETTLE_S and time.perf_counter() - last < SETTLE_S
            return self._state, self._data, self._version, since, draft

    def _recompute(self) -> int | None:
        """Compute and render the newest state; returns the version shown (None:
        closed meanwhile)."""
        # The state is taken once the slot is granted, so it is as fresh as can be. Computed in this
        # process, the one CPU_SLOTS slot covers computing and rendering (they share its GIL).
        # Computed in a worker process, the slot (the worker) is given back before the rendering:
        # the worker takes the next lab while this one renders (30 clients dragging: 8,800 renders
        # in 40 s instead of 7,700-8,100, p95 144-159 ms instead of 160-169). A separate render slot
        # made the shown values older (p95 450 ms instead of 250).
        in_process = self._compute_slots is None
        with CPU_SLOTS if in_process else self._compute_slots:
            if self._closed:  # the browser left while this lab waited: give the
                              # slot to the next one
                return None
            state, data, version, since, draft = self._take_state()
            result = self._computed(state, data, draft)
            if in_process and result is not None:
                self._show(result, since, version)
        if not in_process and result is not None:
            self._show(result, since, version)
        with self._cond:
            if result is not None and self._draft_of == version and not draft:
                self.settled += 1
            self._draft_of = version if getattr(result, "draft", False) else None
        return version

    def _computed(self, state: LabState, data: PointsFile | None,
                  draft: bool = False) -> LabResult | None:
        result = self._guarded("the computation",
                               lambda: self._compute(state, data, rig=self._rig, draft=draft))
        if result is not None:
            self.computed += 1
        return result

    def _tell(self, notes: list[Note]) -> None:
        """Show a boundary's line now (a refused value changes nothing: no render will
        follow) and log it once."""
        for note in notes:
            if (note.action, note.field) not in self._logged:
                self._logged.add((note.action, note.field))
                log.warning("calib-lab %s: %s a value from the browser: %s "
                            "(not logged again for this lab)",
                            self._name, note.action, note.message)
        with self._cond:
            notice = self._notice
        if notice is not None:
            self._error_shown = True
            self._call_report(notice[0])

    def _show(self, result: LabResult, since: float | None, version: int = 0) -> None:
        if self._guarded("updating the page", lambda: self._render(result), ok=True):
            self.rendered += 1
            self.last_result = result
            if since is not None:
                self._latency_ring_ms[self._latency_count % _LATENCY_HISTORY] = (
                    time.perf_counter() - since) * 1e3
                self._latency_count += 1
            with self._cond:
                notice, self._notice = self._notice, None
                if notice is not None and version < notice[1]:  # an older state: the
                                                                # line stays for the next
                    self._notice, notice = notice, None
                    keep = True
                else:
                    keep = False
            if notice is not None:  # the state the line speaks of is shown: the line
                                    # stays until the next
                self._error_shown = True
                self._call_report(notice[0])
            elif self._error_shown and not keep:
                self._error_shown = False
                self._call_report(None)

    def _guarded(self, what: str, fn: Callable, ok: bool = False):
        """Run ``fn``; on any exception log it, show it in this lab only and return None."""
        try:
            out = fn()
            return True if ok else out
        except Exception as exc:  # one lab's bug must not stop the others: report it and go on
            self.errors += 1
            kind = (what, type(exc).__name__)
            if kind not in self._logged:  # the traceback once per lab and kind: not once
                                          # per update of a drag
                self._logged.add(kind)
                log.exception("calib-lab %s: error in %s (the same kind of error is not logged "
                              "again for this lab)", self._name, what)
            self._error_shown = True
            self._call_report(f"Internal error in {what}: {type(exc).__name__}: {exc}. "
                              "The lab keeps running; change a control to retry.")
            return None

    def _call_report(self, message: str | None) -> None:
        if self._report_error is None:
            return
        try:
            self._report_error(message)
        except Exception:  # the page may be gone (browser closed): nothing more to tell
            log.exception("calib-lab %s: could not show an error", self._name)
