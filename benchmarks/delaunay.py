"""Benchmark: the terrain mesh's Delaunay (on the lattice, and in strips on all cores) against one
Qhull (scipy).

Terrain-like nodes (a jittered 1 m grid with voids, as the terrain map's cell nodes: one per
cell), ``--nodes`` of them (1 M by default); all keep the triangles with no edge over 2.5 m (the
mesh's rule). Prints each one's seconds (median of ``--repeat``), the ratios, and whether the
triangle sets are equal to Qhull's.

    python benchmarks/delaunay.py [--nodes 1000000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def terrain_nodes(n: int, seed: int = 0) -> tuple[np.ndarray, tuple[np.ndarray, float]]:
    """(n, 2) nodes and their lattice (origin, cell size): at most one node per 1 m cell."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n / 0.95)))
    gx, gy = np.meshgrid(np.arange(side) + 0.5, np.arange(side) + 0.5)
    xy = np.column_stack([gx.ravel(), gy.ravel()]) + rng.uniform(-0.45, 0.45, (gx.size, 2))
    keep = np.ones(len(xy), bool)
    for _ in range(max(1, side // 20)):  # buildings: voids of 5-30 m
        c = rng.uniform(0, side, 2)
        half = rng.uniform(2.5, 15, 2)
        keep &= ~((np.abs(xy[:, 0] - c[0]) < half[0]) & (np.abs(xy[:, 1] - c[1]) < half[1]))
    xy = xy[keep]
    # recentred, as the readers recentre map coordinates
    return xy[:n] - side / 2, (np.full(2, -side / 2), 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from scipy.spatial import Delaunay

    from ompl_tactical._parallel import core_count
    from ompl_tactical.terrain import delaunay as D

    xy, lattice = terrain_nodes(args.nodes)
    max_edge = 2.5

    def anchor():
        s = Delaunay(xy, qhull_options=D.QHULL_OPTIONS).simplices.astype(np.int64)
        p = xy[s]
        longest = np.stack([np.linalg.norm(p[:, 1] - p[:, 0], axis=1), np.linalg.norm(p[:, 2] - p[:, 1], axis=1),
                            np.linalg.norm(p[:, 0] - p[:, 2], axis=1)], 1).max(axis=1)
        return s[longest <= max_edge]

    def strips():
        return D.delaunay_triangles(xy, max_edge)

    def on_lattice():
        return D.delaunay_triangles(xy, max_edge, lattice)

    times = {}
    results = {}
    for name, fn in (("scipy Qhull, one pass", anchor), (f"strips on {core_count()} cores", strips),
                     (f"lattice on {core_count()} cores", on_lattice)):
        runs = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            results[name] = fn()
            runs.append(time.perf_counter() - t0)
        times[name] = statistics.median(runs)
        print(f"{name:24s} {times[name]:7.2f} s  ({len(results[name]):,} triangles)", flush=True)
    def as_set(t):
        return set(map(tuple, np.sort(t, 1).tolist()))

    reference = as_set(results["scipy Qhull, one pass"])
    t_anchor = times["scipy Qhull, one pass"]
    for name in list(times)[1:]:
        same = len(results[name]) == len(reference) and as_set(results[name]) == reference
        print(f"{len(xy):,} nodes: {name} {times[name]:.2f} s vs Qhull {t_anchor:.2f} s -> "
              f"{t_anchor / times[name]:.2f}x faster; the same triangles: {same}")


if __name__ == "__main__":
    main()
