"""The server's heap: a fixed mmap threshold, so that the messages' large buffers do not fragment it.

Every update of every lab allocates buffers of 40-200 KB and frees them soon
after: the image view's SVG string, viser's msgpack frame and its zstd output
per browser. glibc's allocator serves a block above ``M_MMAP_THRESHOLD``
(128 KB) with its own ``mmap``, returned to the system on ``free``; but its
threshold is dynamic: each freed mmapped block raises it to that block's size
(up to 32 MB), after which such buffers come from the heap's arenas, where
blocks of ever-changing sizes leave free holes that are seldom returned. In
``calib-lab bench --only soak``-like runs (30 clients, 150 s, a loaded 2-core
machine) the Python objects, the allocator's blocks in use and viser's
per-client buffers were all flat, while the allocator's free memory grew: the
server's RSS rose about 4 MB/min after the first minute; with the threshold
fixed at 64 KB (which also switches the dynamic adjustment off) it was flat
(-0.9 MB/min).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

__all__ = ["MMAP_THRESHOLD_BYTES", "fix_mmap_threshold"]

MMAP_THRESHOLD_BYTES = 64 * 1024
_M_MMAP_THRESHOLD = -3  # glibc's malloc.h


@functools.lru_cache(maxsize=1)
def fix_mmap_threshold() -> bool:
    """Set glibc's mmap threshold to :data:`MMAP_THRESHOLD_BYTES` in this process (once).

    Returns whether it was set: False where the C library is not glibc (macOS,
    musl, Windows), which keep their own allocators' behaviour.
    """
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name) if name else None
        mallopt = libc.mallopt if libc is not None else None
    except (OSError, AttributeError):
        return False
    if mallopt is None:
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES))
