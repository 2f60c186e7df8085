"""Benchmark: the online guidance loop on the default built-in world (1 m cells).

For missions 1 and 5 (Table I), one clean drive gives seconds per stage per cycle
(scan, segment, map update, replan, trajectory) as p50 / p95 / max, and the whole
cycle's (target: p95 <= 200 ms). A second, instrumented drive compares, at every
cycle, three ways to replan on the same map:

* ``reuse``   - what the loop does: A* on the fixed-topology graph whose edges the map
  update rewrote in place, with the eq. (4) heuristic computed once and reused;
* ``scratch`` - a from-scratch replan on the same grid: kappa over the whole layer, the
  eq. (3) cost of every grid edge, the CSR of the valid ones and the heuristic anew, then A*;
* ``offline`` - (every ``--offline-every`` cycles) the offline pipeline on every point
  seen so far: voxel map, Delaunay + incenters, KD-tree distances, search graph with the
  FCL footprint table, then A*.

    python benchmarks/guidance.py [--missions mission1,mission5] [--offline-every 25] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ompl_tactical.guidance import STAGES, GuidanceLoop
from ompl_tactical.guidance.report import stage_percentiles
from ompl_tactical.planning import TacticalPlanner, mission_config
from ompl_tactical.planning.astar import astar_csr
from ompl_tactical.pointcloud.cloud import PointCloud
from ompl_tactical.terrain import build_terrain_map
from ompl_tactical.world import build_world


def scratch_replan(loop: GuidanceLoop) -> float:
    """Seconds for a from-scratch replan on the loop's current grid."""
    from ompl_tactical.guidance.online_map import NEIGHBOURS
    from ompl_tactical.planning._cost_kernels import grid_edge_costs

    m = loop.map
    t0 = time.perf_counter()
    start = int(m.cell_of(loop.estimate[None, :2])[0])
    ny, nx = m.shape
    costs = np.empty((ny, nx, 8))
    grid_edge_costs(*m.layer.kernel_args, loop.cost.field(m.layer), NEIGHBOURS[:, 0].copy(), NEIGHBOURS[:, 1].copy(),
                    0, ny, 0, nx, costs)
    costs = costs.reshape(-1)
    keep = np.isfinite(costs)
    src = np.repeat(np.arange(ny * nx), 8)[keep]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=ny * nx))])
    h = loop.cost.heuristic(m.centres.reshape(-1, 2), loop.goal)
    is_goal = loop.goal.contains(m.centres.reshape(-1, 2)) & m.valid.reshape(-1)
    astar_csr(indptr, m.indices[keep], costs[keep], np.ones(ny * nx), h, is_goal, start)
    return time.perf_counter() - t0


def offline_replan(loop: GuidanceLoop, points: list, labels: list) -> float:
    t0 = time.perf_counter()
    cloud = PointCloud(points=np.vstack(points), labels=np.concatenate(labels))
    tmap = build_terrain_map(cloud, cloud.labels, loop.config)
    TacticalPlanner(tmap, loop.config.vehicle, loop.config.planner).plan(loop.estimate[:2], loop.goal.centre_xy,
                                                                        loop.goal.radius_m)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", default="mission1,mission5")
    ap.add_argument("--offline-every", type=int, default=25)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    world = build_world()
    out = {}
    for name in args.missions.split(","):
        cfg = mission_config(name)
        loop = GuidanceLoop(world, cfg, seed=0)
        loop.warm_up()
        t0 = time.perf_counter()
        res = loop.run()
        wall = time.perf_counter() - t0
        pct = stage_percentiles(res)
        # instrumented drive: the same cycles, with the two other replans timed beside ours
        inst = GuidanceLoop(world, cfg, seed=0)
        inst.warm_up()
        seen_pts, seen_lab, times = [], [], {"reuse": [], "scratch": [], "offline": []}
        real_plan, real_add = inst.plan, inst.map.add_scan

        def add_scan(points, labels):
            seen_pts.append(points)
            seen_lab.append(labels)
            return real_add(points, labels)

        def plan():
            t = time.perf_counter()
            r = real_plan()
            times["reuse"].append(time.perf_counter() - t)
            times["scratch"].append(scratch_replan(inst))
            if (len(times["reuse"]) - 1) % args.offline_every == 0:
                times["offline"].append(offline_replan(inst, seen_pts, seen_lab))
            return r

        inst.map.add_scan, inst.plan = add_scan, plan
        inst.run()
        med = {k: float(np.median(v)) for k, v in times.items() if v}
        xyz = res.driven_xyz()
        out[name] = {"status": res.status.value, "cycles": len(res.cycles), "wall_s": round(wall, 2),
                     "driven_length_m": round(float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum()), 1),
                     "stages": pct, "replan_median_s": med,
                     "replan_samples": {k: len(v) for k, v in times.items()}}
        print(f"\n{name}: {res.message}; {len(res.cycles)} cycles, driven {out[name]['driven_length_m']} m, "
              f"{wall:.1f} s wall")
        print(f"{'stage':12s} {'p50 ms':>8s} {'p95 ms':>8s} {'max ms':>8s}")
        for stage in (*STAGES, "cycle"):
            p = pct[stage]
            print(f"{stage:12s} {1e3 * p['p50']:8.1f} {1e3 * p['p95']:8.1f} {1e3 * p['max']:8.1f}")
        print(f"cycle p95 {1e3 * pct['cycle']['p95']:.1f} ms (target <= 200 ms)")
        print(f"replan, median over cycles: reuse {1e3 * med['reuse']:.1f} ms, from scratch on the grid "
              f"{1e3 * med['scratch']:.1f} ms ({med['scratch'] / med['reuse']:.1f}x), offline pipeline "
              f"{med['offline']:.2f} s ({med['offline'] / med['reuse']:.0f}x, {len(times['offline'])} samples)")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
