"""Keep freed memory in the process (glibc): for the command line's own process only.

glibc hands every allocation above 32 MB to ``mmap`` and gives it back to the kernel when it is
freed, and the heap's top above 128 kB is trimmed. On a large map that is thousands of
(N,)-sized temporaries, each faulted in page by page again after the last one was returned; on
virtual machines whose host takes freed memory back (free page reporting, as on Firecracker
micro-VMs) each fault of a returned page costs tens of microseconds, not a fraction of one: the
10 M point ``terrain`` spent 22 s in the kernel with 773 k page faults, 19 s with 399 k once freed
memory was kept. The cost: the process's resident memory stays at its peak until it exits, which
a command that exits after one job does not mind, except on maps whose stages each free
gigabytes that the next cannot reuse in place (blocks of other sizes: the heap grows past them,
and a 100 M point ``terrain`` peaked at 9.7 GB resident while never holding more than ~7 GB):
:func:`release_freed_memory` between stages gives such blocks back. Not done in library calls (a long-lived program
that imports the library decides for itself), nor where ``OMPL_TACTICAL_RETURN_MEMORY=1``.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os

__all__ = ["keep_freed_memory", "release_freed_memory"]

_M_TRIM_THRESHOLD = -1
_M_MMAP_MAX = -4


def keep_freed_memory() -> bool:
    """Ask glibc to serve large blocks from the heap and never trim it; True when it agreed
    (False off glibc, or with ``OMPL_TACTICAL_RETURN_MEMORY=1``)."""
    if os.environ.get("OMPL_TACTICAL_RETURN_MEMORY", "") not in ("", "0"):
        return False
    name = ctypes.util.find_library("c")
    if not name:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl, macOS: no mallopt
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD, 2 ** 31 - 1))


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in (
        "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]


def release_freed_memory(min_bytes: int = 512 * 2 ** 20) -> int:
    """Give the heap's free pages back to the kernel (glibc's ``malloc_trim``) when it holds more
    than ``min_bytes`` free; returns the free bytes it held (0: nothing done, or not glibc).

    For the command line between the stages of a large map: a page given back costs a fault
    when used again (see the module docstring), so small maps, whose stages free a few hundred
    MB, keep theirs."""
    functions = _trim_functions()
    if functions is None:
        return 0
    mallinfo2, malloc_trim = functions
    free = int(mallinfo2().fordblks)
    if free < min_bytes:
        return 0
    malloc_trim(0)
    return free


@functools.lru_cache(maxsize=1)
def _trim_functions():
    """(mallinfo2, malloc_trim) of glibc, typed; None elsewhere (musl, macOS, glibc < 2.33).
    Looked up once: ``find_library`` runs ``ldconfig``."""
    name = ctypes.util.find_library("c")
    if not name:
        return None
    try:
        libc = ctypes.CDLL(name)
        mallinfo2, malloc_trim = libc.mallinfo2, libc.malloc_trim
    except (OSError, AttributeError):
        return None
    mallinfo2.restype = _MallInfo2
    malloc_trim.argtypes = [ctypes.c_size_t]
    malloc_trim.restype = ctypes.c_int
    return mallinfo2, malloc_trim
