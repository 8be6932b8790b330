"""A process-wide allocator setting that makes CPU updates a third faster."""

import ctypes
import sys

_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4
_freed_memory_kept = False


def keep_freed_memory():
    """Let glibc's malloc keep freed memory for reuse instead of handing it back to the kernel.

    glibc serves every block above 32 MB with a fresh ``mmap`` and unmaps it on free. On the CPU one
    update at batch 256 allocates ~1.6 GB of such blocks (conv activations, their gradients, the float
    batch), so each update page-faults ~400k pages the kernel must zero: a third of the update's time.
    With mmap off and no trimming, freed blocks are recycled from the heap. Process-wide and numerically
    irrelevant; the resident size then stays at its peak. No-op elsewhere than glibc, and done once.
    """
    global _freed_memory_kept
    if _freed_memory_kept or not sys.platform.startswith("linux"):
        return
    _freed_memory_kept = True
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and other libcs without mallopt
        return
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    mallopt(_M_MMAP_MAX, 0)
    mallopt(_M_TRIM_THRESHOLD, 2 ** 31 - 1)
