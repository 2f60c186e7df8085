"""One chunk of work per core, in threads, for numba kernels that release the GIL."""

from __future__ import annotations

import os

import numpy as np

__all__ = ["core_count", "over_cores"]


def core_count() -> int:
    """The cores this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def over_cores(n: int, work) -> list:
    """``work(indices)`` on one chunk of ``range(n)`` per core, in threads (the kernels release
    the GIL); the results in chunk order."""
    from concurrent.futures import ThreadPoolExecutor

    chunks = [c for c in np.array_split(np.arange(n), max(1, min(core_count(), n))) if len(c)]
    if not chunks:
        return []
    if len(chunks) == 1:
        return [work(chunks[0])]
    with ThreadPoolExecutor(max_workers=len(chunks)) as pool:
        return list(pool.map(work, chunks))
