"""Limits that keep one browser from costing the others: a token bucket (pure, no viser).

>>> r = RateLimit(per_s=0.0, burst=2)
>>> r.allow(), r.allow(), r.allow()
(True, True, False)
"""

from __future__ import annotations

import threading
import time

__all__ = ["RateLimit"]


class RateLimit:
    """At most ``burst`` actions at once, refilled at ``per_s`` a second (a token bucket)."""

    def __init__(self, per_s: float, burst: int):
        self.per_s, self.burst = float(per_s), int(burst)
        self._tokens = float(burst)
        self._t = time.monotonic()
        self._lock = threading.Lock()

    def allow(self) -> bool:
        with self._lock:
            now = time.monotonic()
            self._tokens = min(self.burst, self._tokens + (now - self._t) * self.per_s)
            self._t = now
            if self._tokens >= 1.0:
                self._tokens -= 1.0
                return True
            return False
