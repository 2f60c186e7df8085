"""One chunk of work per core, in threads, for kernels that release the GIL (numba's, scipy's
k-d tree queries)."""

from __future__ import annotations

import os

import numpy as np

__all__ = ["core_count", "over_cores", "side_by_side", "tree_query"]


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


def side_by_side(*calls) -> list:
    """Each of the zero-argument ``calls`` (kernels that release the GIL) in its own thread, at
    most one thread per core; their results in order."""
    from concurrent.futures import ThreadPoolExecutor

    if len(calls) <= 1 or core_count() == 1:
        return [call() for call in calls]
    with ThreadPoolExecutor(max_workers=min(core_count(), len(calls))) as pool:
        return [f.result() for f in [pool.submit(call) for call in calls]]


def tree_query(tree, points, parallel_from: int = 20_000, **kwargs):
    """``tree.query(points, **kwargs)`` (scipy's ``cKDTree``), on every core for batches of at
    least ``parallel_from`` points: one chunk per core, each queried with ``workers=1`` in the
    threads of :func:`over_cores`, which are joined before a Ctrl-C leaves the call.

    Why not scipy's own ``workers=-1``: a KeyboardInterrupt landing while it waits for its
    threads leaves them running (scipy 1.17) while the caller unwinds, and the process then
    crashes (SIGSEGV in ``query_single_point``, seen in the CLI's Ctrl-C test; a regression test
    reproduces it). The results are the same: every query is independent of the others."""
    if len(points) < parallel_from:
        return tree.query(points, workers=1, **kwargs)
    parts = over_cores(len(points), lambda r: tree.query(points[r.start:r.stop], workers=1, **kwargs))
    return tuple(np.concatenate(found) for found in zip(*parts))
