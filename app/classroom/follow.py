"""Follow me: the lecturer's newest result, rendered to every follower by one thread.

The lecturer's lab computes its state once (in the compute pool, with its
views' HTML prerendered there); :meth:`Broadcast.publish` hands the result
here and returns at once. One thread takes the *newest* result, draws it
once in the class's shared 3D scene (``shared``: viser sends it to every
browser), and shows it in every follower's page (their controls set to the
lecturer's values, their views written from the same prerendered strings). A
result superseded while a round of rendering runs is never shown (latest
value wins), so with many followers the views skip intermediate values of a
drag rather than fall behind. One follower's failure is logged and shown to
nobody else.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Callable

__all__ = ["Broadcast"]

log = logging.getLogger(__name__)


class Broadcast:
    """Render the newest published value to every target from ``targets()``.

    Parameters
    ----------
    targets : callable
        ``targets() -> list`` of objects with ``show_followed(value)``, read at
        the start of each round (who follows now).
    shared : callable, optional
        ``shared(value)``, once per round before the targets (what they all
        show); skipped while there are none (:meth:`refresh` when one comes).
    """

    def __init__(self, targets: Callable[[], list], shared: Callable[[object], None] | None = None):
        self._targets = targets
        self._shared = shared
        self._cond = threading.Condition()
        self._value = None
        self._version = 0
        self._done = 0
        self._closed = False
        self.rounds = 0
        self.shown = 0
        # this thread's CPU time in rounds (``shared_cpu_s`` of it drawing ``shared``)
        self.cpu_s = 0.0
        self.shared_cpu_s = 0.0
        self._thread = threading.Thread(target=self._run, name="calib-lab-follow", daemon=True)
        self._thread.start()

    @property
    def latest(self):
        with self._cond:
            return self._value

    def publish(self, value) -> None:
        with self._cond:
            self._value = value
            self._version += 1
            self._cond.notify_all()

    def refresh(self) -> None:
        """A round with the newest value again (a follower joined or came back: it and
        ``shared`` catch up)."""
        with self._cond:
            if self._value is not None:
                self._version += 1
                self._cond.notify_all()

    def wait_idle(self, timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._done != self._version and not self._closed:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._thread.join(5.0)

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._closed and self._done == self._version:
                    self._cond.wait()
                if self._closed:
                    return
                value, version = self._value, self._version
            t0 = time.thread_time()
            targets = self._targets()
            # nobody to show it to: no messages to every browser
            if self._shared is not None and targets:
                t1 = time.thread_time()
                try:
                    self._shared(value)
                except Exception:  # the followers' views still follow
                    log.exception("calib-lab class: could not draw the lecturer's view in the "
                                  "class's scene")
                self.shared_cpu_s += time.thread_time() - t1
            for target in targets:
                try:
                    target.show_followed(value)
                    self.shown += 1
                except Exception:  # one follower's page must not stop the others
                    log.exception("calib-lab class: could not show the lecturer's view to a "
                                  "follower")
            self.cpu_s += time.thread_time() - t0
            with self._cond:
                self._done = version
                self.rounds += 1
                self._cond.notify_all()
