"""Keep freed memory in the process (glibc): for the command line's own process only.

glibc hands every allocation above 32 MB to ``mmap`` and gives it back to the kernel when it is
freed, and the heap's top above 128 kB is trimmed. On a large map that is thousands of
(N,)-sized temporaries, each faulted in page by page again after the last one was returned; on
virtual machines whose host takes freed memory back (free page reporting, as on Firecracker
micro-VMs) each fault of a returned page costs tens of microseconds, not a fraction of one: the
10 M point ``terrain`` spent 22 s in the kernel with 773 k page faults, 19 s with 399 k once freed
memory was kept. The cost: the process's resident memory stays at its peak until it exits, which
a command that exits after one job does not mind. Not done in library calls (a long-lived program
that imports the library decides for itself), nor where ``OMPL_TACTICAL_RETURN_MEMORY=1``.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

__all__ = ["keep_freed_memory"]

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
