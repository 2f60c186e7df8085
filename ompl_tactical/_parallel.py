"""One chunk of work per core, in threads, for numba kernels that release the GIL."""

from __future__ import annotations

import os

__all__ = ["core_count", "over_cores"]


def core_count() -> int:
    """The cores this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def over_cores(n: int, work) -> list:
    """``work(indices)`` on one chunk of ``range(n)`` per core, in threads (the kernels release
    the GIL); the results in chunk order. A chunk is a ``range`` (indexable, iterable, and an
    index array to numpy), so no index array of ``n`` entries is made: 87 M edges would be 0.7 GB."""
    from concurrent.futures import ThreadPoolExecutor

    parts = max(1, min(core_count(), n))
    size, extra = divmod(n, parts)  # np.array_split's chunks: the first `extra` one longer
    cuts = [k * size + min(k, extra) for k in range(parts + 1)]
    chunks = [range(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]
    if not chunks:
        return []
    if len(chunks) == 1:
        return [work(chunks[0])]
    with ThreadPoolExecutor(max_workers=len(chunks)) as pool:
        return list(pool.map(work, chunks))
