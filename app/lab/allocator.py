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

Elsewhere (macOS, musl, Windows) nothing is changed.
"""

from __future__ import annotations

import ctypes
import sys

__all__ = ["return_large_buffers", "MMAP_THRESHOLD_BYTES"]

MMAP_THRESHOLD_BYTES = 64 * 1024
_M_MMAP_THRESHOLD = -3  # mallopt's parameter number, from glibc's malloc.h


def return_large_buffers(threshold_bytes: int = MMAP_THRESHOLD_BYTES) -> bool:
    """Serve allocations of ``threshold_bytes`` and more by ``mmap`` in this process; True where it took effect."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, int(threshold_bytes)))
