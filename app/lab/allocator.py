"""Large buffers straight from the operating system, and back to it when freed (glibc's malloc).

A server's memory should level off. Every update builds and drops buffers of
tens to hundreds of kilobytes (the views' HTML, a pickled result, a websocket
frame) in many threads; glibc serves them from per-thread heaps and keeps what
is freed there for reuse, so the resident size of the server crept up by
2.5-5.6 MB a minute under ``calib-lab bench --only soak`` with no object of
ours left behind (the Python heap and the labs' objects stayed flat). Buffers
from ``MMAP_THRESHOLD_BYTES`` up taken by ``mmap`` are returned on ``free``:
glibc's own ``M_MMAP_THRESHOLD`` (also the ``MALLOC_MMAP_THRESHOLD_``
environment variable), set here once per process. A fixed threshold also stops
glibc from raising it after each large free, which is what let the heaps grow.
What smaller buffers leave free inside the heaps is handed back every few
seconds by ``malloc_trim(0)`` (:func:`trim_periodically`, one thread per
server: a few milliseconds each time).

What it buys, this release (``calib-lab bench --only machinery``'s pieces, 30
clients for 3 minutes each, one after the other): the server's memory slope
2.67 MB/min with it against 4.55 without, its resident size 194 against
218 MB at the end; CPU per render within the runs' spread (-4 % and +6 %).

Elsewhere (macOS, musl, Windows) nothing is changed.
"""

from __future__ import annotations

import ctypes
import sys
import threading

__all__ = ["return_large_buffers", "trim_periodically", "MMAP_THRESHOLD_BYTES", "TRIM_INTERVAL_S"]

MMAP_THRESHOLD_BYTES = 64 * 1024
TRIM_INTERVAL_S = 5.0
_M_MMAP_THRESHOLD = -3  # mallopt's parameter number, from glibc's malloc.h


def _glibc():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt, libc.malloc_trim  # not glibc (musl): AttributeError
    except (OSError, AttributeError):
        return None
    libc.mallopt.argtypes, libc.mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    libc.malloc_trim.argtypes, libc.malloc_trim.restype = (ctypes.c_size_t,), ctypes.c_int
    return libc


def return_large_buffers(threshold_bytes: int = MMAP_THRESHOLD_BYTES) -> bool:
    """Serve allocations of ``threshold_bytes`` and more by ``mmap`` in this process; True where
    it took effect."""
    libc = _glibc()
    return libc is not None and bool(libc.mallopt(_M_MMAP_THRESHOLD, int(threshold_bytes)))


def trim_periodically(stop: threading.Event,
                      interval_s: float = TRIM_INTERVAL_S) -> threading.Thread | None:
    """A daemon thread that gives the heaps' free pages back every ``interval_s`` until ``stop``
    is set."""
    libc = _glibc()
    if libc is None:
        return None

    def run() -> None:
        while not stop.wait(interval_s):
            libc.malloc_trim(0)

    thread = threading.Thread(target=run, name="calib-lab-malloc-trim", daemon=True)
    thread.start()
    return thread
