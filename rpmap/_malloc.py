"""glibc's allocator, where its defaults cost a map run memory or time (nothing elsewhere).

numpy takes every array from ``malloc``. glibc serves a block above its mmap threshold (128 kB at
first, raised up to 32 MiB as such blocks are freed) with a fresh ``mmap``, and hands the top of
its heap back to the system once more than the trim threshold is free there; either way the next
large array is new memory, whose every page faults when first written. Two jobs meet the two
sides of that:

- the area map's finalize frees a slab's arrays before the next slab's are made, and glibc would
  keep them (:func:`release_freed_memory` hands them back);
- a capacity map's tasks make and free the same few MiB of temporaries per chunk, and glibc gave
  them back and faulted them in again: 830 000 page faults, 2.2 s of system time in a 24 s run
  (:func:`keep_freed_memory` keeps them).
"""

from __future__ import annotations

import functools
import sys
from typing import Any

# mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: Blocks up to this size come from the heap (glibc's largest mmap threshold on 64-bit).
HEAP_BLOCK_BYTES = 32 << 20
#: Free memory at the top of the heap kept for the next arrays (not handed back).
KEEP_FREE_BYTES = (1 << 31) - 1


@functools.cache
def _libc() -> Any:
    """glibc, or None (another platform or C library)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.malloc_trim, libc.mallopt  # noqa: B018 -- both exist, or this is not glibc
        return libc
    except (OSError, AttributeError):
        return None


def release_freed_memory() -> None:
    """Hand the memory freed so far back to the system (``malloc_trim``). Called after each
    finalize slab of an area map: glibc keeps freed blocks below its adaptive mmap threshold (up
    to 32 MiB, a slab's arrays) on its heap, and over the slabs of a large grid they added up to
    ≈ 40 MB of peak memory (360 MB at 4·10⁶ octapod poses, 320 with it); one call costs well
    under a millisecond."""
    libc = _libc()
    if libc is not None:
        libc.malloc_trim(0)


@functools.cache
def keep_freed_memory() -> None:
    """From now on, in this process (and those forked from it), serve blocks up to
    :data:`HEAP_BLOCK_BYTES` from the heap and keep freed memory for reuse: the memory a
    process holds stays at its working set, and reusing it costs no page faults. For processes
    that compute with many short-lived arrays of a few MiB (the capacity map's tasks); not for
    the area map's finalize, whose slabs should be handed back. Once per process."""
    libc = _libc()
    if libc is not None:
        libc.mallopt(_M_MMAP_THRESHOLD, HEAP_BLOCK_BYTES)
        libc.mallopt(_M_TRIM_THRESHOLD, KEEP_FREE_BYTES)
