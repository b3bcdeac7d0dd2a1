"""Keep freed memory in the process heap (glibc), for CPU training.

PyTorch's CPU allocator has no cache: every tensor is a ``malloc`` and a ``free``. glibc hands
blocks of more than its mmap threshold (at most 32 MiB, adjusted at run time) straight to the
kernel and trims the heap top once more than its trim threshold is free, so the megabyte-sized
temporaries of a training step are page-faulted in anew on every op. On this project's 2-core
machine that made a packed 10 k-sample compositing pass 2.5× slower than the same pass with
the memory kept (15 ms against 6 ms in ``/tmp`` timings of docs/quality.md's third pass).
:func:`keep_freed_memory` raises both thresholds (``mallopt``), so freed blocks are reused. It
costs resident memory the size of a step's peak, which the step needs anyway.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

__all__ = ["keep_freed_memory"]

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD_MAX = 32 << 20  # glibc's ceiling for the mmap threshold on 64-bit
_TRIM_THRESHOLD = 1 << 30

_done: bool | None = None


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds for this process (once); True where it took
    effect, False on another C library or where glibc refused (nothing changes then)."""
    global _done
    if _done is not None:
        return _done
    _done = False
    if not sys.platform.startswith("linux"):
        return _done
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return _done
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    _done = bool(mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX)) and bool(
        mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD)
    )
    return _done
