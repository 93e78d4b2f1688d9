"""app.lab.allocator: freed large buffers go back to the system (what keeps a long
class's memory level)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from app.lab.allocator import MMAP_THRESHOLD_BYTES, return_large_buffers

_SCRIPT = textwrap.dedent("""
    import sys
    import threading
    import time
    import numpy as np
    from app.lab.allocator import return_large_buffers, trim_periodically

    def rss_mb():
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) / 1024 for line in f if line.startswith("VmRSS:"))

    if sys.argv[1] == "set":
        assert return_large_buffers()
    big, keep = [], []
    for _ in range(2000):  # 200 MB in 100 KB buffers, each followed by a small long-lived one
        big.append(np.ones(100_000 // 8))
        keep.append(np.ones(64))
    peak = rss_mb()
    del big
    if sys.argv[1] == "trim":  # the default threshold, and the server's trimming thread
        stop = threading.Event()
        thread = trim_periodically(stop, 0.05)
        time.sleep(0.3)
        stop.set()
        thread.join(1.0)
        assert not thread.is_alive()
    print(peak - rss_mb())  # MB given back
""")


def _given_back_mb(mode: str) -> float:
    out = subprocess.run([sys.executable, "-c", _SCRIPT, mode], capture_output=True, text=True,
                         timeout=60, check=True)
    return float(out.stdout.strip())


@pytest.mark.skipif(not sys.platform.startswith("linux") or not return_large_buffers(),
                    reason="glibc's mallopt (Linux) is what this setting changes")
def test_freed_large_buffers_return_to_the_system():
    # 100 KB is below glibc's default threshold (128 KB) and above ours: by default the heap keeps
    # the freed buffers (the small ones pin it); with the setting they are unmapped on free.
    assert MMAP_THRESHOLD_BYTES < 100_000 < 128 * 1024
    default, ours = _given_back_mb("default"), _given_back_mb("set")
    assert ours > 150.0, ours
    assert default < 0.5 * ours, (default, ours)


@pytest.mark.skipif(not sys.platform.startswith("linux") or not return_large_buffers(),
                    reason="glibc's malloc_trim (Linux) is what this thread calls")
def test_the_trimming_thread_gives_back_the_heaps_free_pages_and_stops():
    default, trimmed = _given_back_mb("default"), _given_back_mb("trim")
    assert trimmed > 150.0, trimmed
    assert default < 0.5 * trimmed, (default, trimmed)
