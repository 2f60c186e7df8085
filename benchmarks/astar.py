"""Benchmark: our compiled A* against scipy's Dijkstra, networkx's A* and pyastar2d.

Every contender searches the same CSR graph with the same edge costs, in the same process:

- terrain graphs of the built-in world at about 250 k and 1 M nodes (cell sizes chosen
  for that), missions 1 and 5 of Table I, from r0 to the goal disk; edge costs are the
  planner's own (eq. 3 integrated along each edge, ``SearchGraph.edge_costs``, computed
  once per mission and not timed; their time is printed apart);
  contenders: ours, ``scipy.sparse.csgraph.dijkstra`` (full single source, C) and
  ``networkx.astar_path`` (250 k only: a 1 M-node networkx graph does not fit the time);
- a plain 8-connected grid of 1000 x 1000 cells whose cell weights are kappa of the
  distance to a random obstacle field divided by (1 - mu2) (so the smallest is 1, as
  pyastar2d requires); entering a cell costs its weight; contenders: ours on the grid's
  CSR, scipy's Dijkstra and ``pyastar2d.astar_path`` (C++ grid A*), corner to corner.

Prints seconds (median of ``--repeats``) and the ratios; ``--json FILE`` writes the
measurements as ``[{"graph", "nodes", "mission", "contender", "seconds"}, ...]``.
Targets (issue 3): at 1 M nodes ours <= 0.5x scipy's Dijkstra for mission 1 and <= 1.0x
for mission 5; >= 30x faster than networkx; <= 1.5x pyastar2d on the grid.

    python benchmarks/astar.py [--repeats 3] [--json FILE] [--quick]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np
from _common import median_time  # benchmarks/ is on sys.path when run as a script

from ompl_tactical.config import TacticalConfig, TerrainConfig
from ompl_tactical.planning import (
    TABLE_I,
    GoalDisk,
    SearchGraph,
    TacticalCost,
    astar_csr,
    compile_astar,
)
from ompl_tactical.planning.graph import build_search_graph
from ompl_tactical.terrain import build_terrain_map
from ompl_tactical.world import builtin_cloud

MISSIONS = ("mission1", "mission5")


def terrain_graph(cloud, cell_m: float):
    cfg = replace(TacticalConfig(), terrain=TerrainConfig(cell_size_m=cell_m))
    tmap = build_terrain_map(cloud, cloud.labels, cfg)
    return build_search_graph(tmap, cfg.vehicle, cfg.planner)


def grid_graph(n: int, seed: int = 0):
    """8-connected n x n grid: nodes, CSR (unit lengths) and obstacle distance per cell (cells)."""
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    occ = np.zeros((n, n), bool)
    for cy, cx, r in zip(rng.integers(0, n, 300), rng.integers(0, n, 300), rng.integers(2, 12, 300)):
        occ[max(cy - r, 0):cy + r, max(cx - r, 0):cx + r] = True
    dist = ndimage.distance_transform_edt(~occ).astype(np.float64)
    idx = np.arange(n * n).reshape(n, n)
    src, dst = [], []
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx == 0 and dy == 0:
                continue
            a = idx[max(0, -dy):n - max(0, dy), max(0, -dx):n - max(0, dx)]
            b = idx[max(0, dy):n - max(0, -dy) or None, max(0, dx):n - max(0, -dx) or None]
            src.append(a.ravel())
            dst.append(b.ravel())
    src, dst = np.concatenate(src), np.concatenate(dst)
    order = np.argsort(src, kind="stable")
    indptr = np.zeros(n * n + 1, np.int64)
    np.cumsum(np.bincount(src, minlength=n * n), out=indptr[1:])
    return indptr, dst[order].astype(np.int32), dist.ravel()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", help="write the measurements to this JSON file")
    ap.add_argument("--quick", action="store_true", help="250 k nodes only, no networkx")
    args = ap.parse_args()
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    t0 = time.perf_counter()
    jit = compile_astar()
    print(f"A* JIT: {jit:.3f} s (numba cache; a first run on a machine compiles, later runs load)")
    rows: list[dict] = []

    def record(graph, nodes, mission, contender, seconds):
        rows.append({"graph": graph, "nodes": int(nodes), "mission": mission, "contender": contender,
                     "seconds": float(seconds)})

    world, cloud = builtin_cloud()
    start_xy, goal = np.array(world.config.start_xy_m), GoalDisk(world.config.goal_xy_m, 5.0)
    sizes = {"250k": 1.71} if args.quick else {"250k": 1.71, "1M": 0.855}
    print(f"\n{'graph':>14s} {'nodes':>9s} {'mission':>9s} {'ours':>8s} {'scipy':>8s} {'networkx':>9s} "
          f"{'ours/scipy':>10s} {'nx/ours':>8s}  expanded")
    for label, cell in sizes.items():
        g: SearchGraph = terrain_graph(cloud, cell)
        usable = g.node_valid & (np.diff(g.indptr) > 0)
        cand = np.flatnonzero(usable)
        start = int(cand[np.argmin(np.linalg.norm(g.positions[cand, :2] - start_xy, axis=1))])
        is_goal = goal.contains(g.positions) & usable
        nxg = None
        if label == "250k" and not args.quick:
            import networkx as nx

            nxg = nx.DiGraph()
            src = g.edge_sources()
            nxg.add_weighted_edges_from(zip(src.tolist(), g.indices.tolist(), g.edge_lengths().tolist()), weight="len")
        ones = np.ones(g.n_nodes)
        for mission in MISSIONS:
            cost = TacticalCost(*TABLE_I[mission])
            t1 = time.perf_counter()
            w32 = g.edge_costs(cost)
            t_costs = time.perf_counter() - t1
            h = cost.heuristic(g.positions, goal)
            t_ours, res = median_time(lambda: astar_csr(g.indptr, g.indices, w32, ones, h, is_goal, start),
                                      args.repeats)
            w = w32.astype(np.float64)
            mat = csr_matrix((w, g.indices, g.indptr), shape=(g.n_nodes, g.n_nodes))
            t_sp, dist = median_time(lambda: dijkstra(mat, indices=start), args.repeats)
            assert abs(dist[is_goal].min() - res.cost) <= 1e-6 * res.cost, "A* and Dijkstra disagree"
            record("terrain", g.n_nodes, mission, "ompl_tactical", t_ours)
            record("terrain", g.n_nodes, mission, "scipy_dijkstra", t_sp)
            t_nx = float("nan")
            if nxg is not None:
                import networkx as nx

                adj = nxg.adj
                for u, v, c in zip(src.tolist(), g.indices.tolist(), w.tolist()):
                    adj[u][v]["w"] = c
                goal_nodes = np.flatnonzero(is_goal)
                sink = g.n_nodes
                nxg.add_weighted_edges_from(((int(u), sink, 0.0) for u in goal_nodes), weight="w")
                t1 = time.perf_counter()
                p = nx.astar_path(nxg, start, sink, heuristic=lambda u, _t: 0.0 if u == sink else h[u], weight="w")
                t_nx = time.perf_counter() - t1
                nxg.remove_node(sink)
                assert len(p) >= 2
                record("terrain", g.n_nodes, mission, "networkx_astar", t_nx)
            print(f"{'terrain ' + label:>14s} {g.n_nodes:9,d} {mission:>9s} {t_ours:8.3f} {t_sp:8.3f} "
                  f"{t_nx:9.3f} {t_ours / t_sp:10.3f} {t_nx / t_ours:8.1f}  {res.expanded:,} "
                  f"(edge costs {t_costs:.3f} s)")
        del nxg

    n = 1000
    indptr, indices, dist = grid_graph(n)
    ones = np.ones(len(indices), np.float32)  # the kernel's layout (float32 lengths, int32 row pointers)
    indptr = indptr.astype(np.int32)
    h_cells = np.maximum(np.abs(np.arange(n * n) // n - (n - 1)), np.abs(np.arange(n * n) % n - (n - 1)))
    is_goal = np.zeros(n * n, bool)
    is_goal[-1] = True
    import pyastar2d

    print(f"\n{'grid':>14s} {'nodes':>9s} {'mission':>9s} {'ours':>8s} {'scipy':>8s} {'pyastar2d':>9s} "
          f"{'ours/scipy':>10s} {'ours/pya':>8s}")
    for mission in MISSIONS:
        cost = TacticalCost(*TABLE_I[mission])
        weight = cost.kappa(dist) / max(cost.kappa_min, 1e-9)  # >= 1
        h = h_cells.astype(np.float64)  # L-inf distance x min weight 1: admissible, consistent
        t_ours, res = median_time(lambda: astar_csr(indptr, indices, ones, weight, h, is_goal, 0), args.repeats)
        w32 = weight.astype(np.float32).reshape(n, n)
        t_pa, path = median_time(lambda: pyastar2d.astar_path(w32, (0, 0), (n - 1, n - 1), allow_diagonal=True),
                                 args.repeats)
        mat = csr_matrix((weight[indices], indices, indptr), shape=(n * n, n * n))
        t_sp, d = median_time(lambda: dijkstra(mat, indices=0), args.repeats)
        assert abs(d[-1] - res.cost) <= 1e-6 * res.cost
        pa_cost = float(w32.ravel()[np.ravel_multi_index(path[1:].T, (n, n))].sum())
        assert abs(pa_cost - res.cost) <= 1e-3 * res.cost, (pa_cost, res.cost)
        for name, t in (("ompl_tactical", t_ours), ("pyastar2d", t_pa), ("scipy_dijkstra", t_sp)):
            record("grid", n * n, mission, name, t)
        print(f"{'grid 8-conn':>14s} {n * n:9,d} {mission:>9s} {t_ours:8.3f} {t_sp:8.3f} {t_pa:9.3f} "
              f"{t_ours / t_sp:10.3f} {t_ours / t_pa:8.3f}")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
