"""Keep freed heap memory in the process instead of handing it back to the system at once.

An evaluation's batches of observations and feature maps are tens of MB each and are made
anew at every move (the ``+ sym`` rows batch eight copies of every state). glibc's allocator
serves blocks above its mmap threshold (at most 32 MB by default) with fresh ``mmap`` calls
and returns them on ``free``, so each batch is page-faulted in again: on the general policy's
``+ sym`` rollouts about 3.5 million page faults and a quarter of the CPU time in the kernel.
:func:`retain_freed_memory` raises the mmap and trim thresholds once, so freed blocks are
reused: the same results with less CPU time (``bench/bench_memory.py``). Evaluations and the
dynamic env (whose every move allocates its link arrays anew) call it. Elsewhere than glibc it
does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

#: ``mallopt`` parameters of glibc's ``malloc.h``
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: bytes below which blocks come from the heap and freed memory is kept (1 GiB)
RETAINED_BYTES = 1 << 30

_done = False


def set_malloc_thresholds(threshold_bytes: int) -> bool:
    """Set glibc's mmap and trim thresholds (``mallopt``; fixed from then on, glibc stops
    adapting them).

    :param threshold_bytes: blocks up to this size come from the heap, and up to this much
        freed memory at the top of the heap stays mapped (glibc's initial value: 128 KiB)
    :return: whether both were set (``False`` off glibc)
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, int(threshold_bytes))) and bool(
        mallopt(_M_TRIM_THRESHOLD, int(threshold_bytes)))


def retain_freed_memory() -> bool:
    """Keep freed blocks up to :data:`RETAINED_BYTES` for reuse (once per process; evaluations
    call it).

    :return: whether the thresholds are set (``False`` off glibc)
    """
    global _done
    if not _done:
        _done = set_malloc_thresholds(RETAINED_BYTES)
    return _done
