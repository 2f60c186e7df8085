r"""A* over a CSR graph, compiled with numba (no per-node Python).

The search expands nodes by :math:`f = g + h` (eq. 2), relaxes edges with the cost
``node_kappa[v] * lengths[e]`` — the tactical planner passes eq. (3)'s cost of each edge's
motion as ``lengths`` and 1 for every node; grid benchmarks pass cell weights — and stops
when it pops a goal node. With a consistent heuristic a closed node is never
reopened, so the result is optimal on the graph. The open list is an indexed 4-ary
heap with decrease-key (``_astar_kernel.py``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import PlanningError

__all__ = ["astar_csr", "AStarResult", "compile_astar", "csr_lengths", "csr_indptr"]


def _kernel():
    from ._astar_kernel import astar_kernel

    return astar_kernel


def csr_lengths(lengths: np.ndarray) -> np.ndarray:
    """Edge lengths as the kernel reads them: float32, rounded *up*.

    Half the memory traffic of float64 in the search's inner loop (it is bound by
    memory, not arithmetic); rounding up keeps every stored length >= the true one, so
    a heuristic that is consistent for the true lengths stays consistent (costs are
    overestimated by at most 6e-8 relative). ``inf`` stays ``inf`` (a blocked edge).
    """
    x = np.asarray(lengths)
    if x.dtype == np.float32:
        return np.ascontiguousarray(x)
    x = np.asarray(x, dtype=np.float64)
    y = x.astype(np.float32)
    low = y.astype(np.float64) < x
    y[low] = np.nextafter(y[low], np.float32(np.inf))
    return y


def csr_indptr(indptr: np.ndarray) -> np.ndarray:
    """Row pointers as the kernel reads them: int32 (graphs stay below 2**31 edges)."""
    p = np.asarray(indptr)
    if p.dtype == np.int32:
        return np.ascontiguousarray(p)
    if len(p) and int(p[-1]) >= 2 ** 31:
        raise PlanningError(f"A* takes graphs below 2**31 edges, got {int(p[-1])}")
    return p.astype(np.int32)


def compile_astar() -> float:
    """Compile (or load from numba's cache) the kernel; return the seconds it took."""
    t0 = time.perf_counter()
    k = _kernel()
    indptr = np.array([0, 1, 1], np.int32)
    k(indptr, np.array([1], np.int32), np.array([1.0], np.float32), np.ones(2), np.zeros(2),
      np.array([False, True]), 0)
    return time.perf_counter() - t0


@dataclass(frozen=True)
class AStarResult:
    """Outcome of one search: ``goal`` is -1 when no goal node is reachable."""

    goal: int
    cost: float
    path: np.ndarray  # (K,) node indices, start first; empty when goal == -1
    expanded: int
    seconds: float
    _reached: np.ndarray = field(repr=False, default=None)

    @property
    def reached(self) -> np.ndarray:
        """(N,) bool: nodes the search reached (opened or closed)."""
        return self._reached


def astar_csr(indptr: np.ndarray, indices: np.ndarray, lengths: np.ndarray, node_kappa: np.ndarray,
              heuristic: np.ndarray, is_goal: np.ndarray, start: int) -> AStarResult:
    """A* from ``start`` to the nearest (in cost) node with ``is_goal``.

    Parameters
    ----------
    indptr, indices, lengths : CSR arrays; ``lengths`` (E,) metres (inf: the edge is blocked).
        The kernel reads int32 row pointers and float32 lengths rounded up
        (:func:`csr_indptr`, :func:`csr_lengths`); pass them so to avoid a copy per call.
    node_kappa : (N,) float64 — a weight of entering each node, multiplying the edge's entry
        (the tactical planner: ones, its edge entries already hold eq. (3) costs)
    heuristic : (N,) float64 — h of eq. (4); must be consistent for optimality
    is_goal : (N,) bool
    start : int
    """
    k = _kernel()
    t0 = time.perf_counter()
    goal, g, parent, pos, expanded = k(csr_indptr(indptr), np.ascontiguousarray(indices, np.int32),
                                  csr_lengths(lengths),
                                  np.ascontiguousarray(node_kappa, np.float64),
                                  np.ascontiguousarray(heuristic, np.float64),
                                  np.ascontiguousarray(is_goal, np.bool_), int(start))
    seconds = time.perf_counter() - t0
    reached = pos != -1
    if goal < 0:
        return AStarResult(-1, float("inf"), np.zeros(0, np.int64), int(expanded), seconds, reached)
    path = [int(goal)]
    while path[-1] != start:
        path.append(int(parent[path[-1]]))
    return AStarResult(int(goal), float(g[goal]), np.array(path[::-1], np.int64), int(expanded), seconds, reached)
