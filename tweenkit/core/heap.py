"""Giving freed memory back to the system (glibc's allocator; elsewhere these do nothing).

A long clip's arrays are large and short-lived: glibc raises its mmap threshold each time a big
array is freed, until arrays of up to 32 MB come from a heap that seldom shrinks, and the many
mid-sized temporaries of a pass (TWTR's windows) leave free pages scattered through that heap.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
LARGE = 4 << 20  # bytes: arrays from this size up are mapped and unmapped whole


@functools.lru_cache(maxsize=1)
def _libc() -> ctypes.CDLL | None:
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    except OSError:
        return None
    return libc if hasattr(libc, "mallopt") and hasattr(libc, "malloc_trim") else None  # glibc's; absent elsewhere


def map_large_arrays() -> None:
    """A fixed mmap threshold, so freed temporaries go back to the system (a long clip's TWTR run
    peaked 8 % lower, about 20 % slower)."""
    libc = _libc()
    if libc is not None:
        libc.mallopt(M_MMAP_THRESHOLD, LARGE)
        libc.mallopt(M_TRIM_THRESHOLD, LARGE)  # the heap's free top goes back past this


def trim() -> None:
    """Give the heap's free pages back, wherever they lie (``malloc_trim``)."""
    libc = _libc()
    if libc is not None:
        libc.malloc_trim(0)
