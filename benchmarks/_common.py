"""Helpers shared by the benchmark scripts (not collected by pytest)."""

from __future__ import annotations

import statistics
import time


def median_time(fn, repeats: int):
    """(median seconds over ``repeats`` calls of ``fn``, the last result)."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out
