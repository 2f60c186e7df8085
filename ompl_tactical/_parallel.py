"""One chunk of work per core, in threads, for numba kernels that release the GIL."""

from __future__ import annotations

import os

import numpy as np

__all__ = ["over_cores"]


def over_cores(n: int, work) -> list:
    """``work(indices)`` on one chunk of ``range(n)`` per core, in threads (the kernels release
    the GIL); the results in chunk order."""
    from concurrent.futures import ThreadPoolExecutor

    chunks = [c for c in np.array_split(np.arange(n), max(1, min(os.cpu_count() or 1, n))) if len(c)]
    if not chunks:
        return []
    if len(chunks) == 1:
        return [work(chunks[0])]
    with ThreadPoolExecutor(max_workers=len(chunks)) as pool:
        return list(pool.map(work, chunks))
