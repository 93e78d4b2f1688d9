"""Waiting in tests for what a server's threads do: a condition polled until it holds, or a clear
failure."""

from __future__ import annotations

import time

WAIT_S = 60.0


def until(predicate, what: str, timeout_s: float = WAIT_S) -> None:
    """Poll ``predicate()`` every 20 ms until it is true; fail naming ``what`` after
    ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def holds(predicate, timeout_s: float = WAIT_S) -> bool:
    """Poll ``predicate()`` every 50 ms: whether it held within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False
