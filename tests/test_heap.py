"""The server's fixed mmap threshold (app.lab.heap): set on glibc, and a block above it goes back to the system.

Independent check, from glibc's own statistics (``mallinfo2``): after a 4 MB
block was freed (which raises a dynamic threshold to 4 MB), eight 1 MB blocks
are each their own mapping (``hblkhd``) and the heap (``arena``) does not grow.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import platform

import pytest

from app.lab.heap import MMAP_THRESHOLD_BYTES, fix_mmap_threshold


class _MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                               "fsmblks", "uordblks", "fordblks", "keepcost")]


def _libc():
    name = ctypes.util.find_library("c")
    libc = ctypes.CDLL(name) if name else None
    if libc is None or not hasattr(libc, "mallinfo2"):
        pytest.skip("not glibc >= 2.33")
    libc.mallinfo2.restype = _MallInfo2
    libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, (ctypes.c_size_t,)
    libc.free.argtypes = (ctypes.c_void_p,)
    return libc


@pytest.mark.skipif(platform.system() != "Linux", reason="glibc's allocator")
def test_blocks_above_the_threshold_are_mapped_not_taken_from_the_heap():
    libc = _libc()
    assert fix_mmap_threshold()
    big, block = 4 * 1024 * 1024, 1024 * 1024
    libc.free(libc.malloc(big))  # with a dynamic threshold, this raises it to 4 MB
    before = libc.mallinfo2()
    held = [libc.malloc(block) for _ in range(8)]
    after = libc.mallinfo2()
    for p in held:
        libc.free(p)
    assert after.hblkhd >= before.hblkhd + 8 * block  # each block is its own mapping
    assert after.arena < before.arena + block  # the heap did not take them
