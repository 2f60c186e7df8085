"""Benchmark: the two d2 definitions on Table I (offline `points` vs the online map's `cells`).

Offline, kappa's d2 is the 3-D distance from the ground at each cell centre to the nearest
obstacle point; the online map keeps no points and measures to the nearest occupied
cell. This plans missions 1-5 on the built-in world with both (`terrain.obstacle_distance`)
and prints, per mission, the path length, the share within 3 m and the mean distance to
obstacles (both measured the same way, with the KD-tree over obstacle points), the eq. (3)
cost each planner minimised, and the cost of the *other* definition's path under it. The
planner is the paper's graph A* (``kinematics: none``): optimal, so neither definition's path
can beat the other's under its own cost.

    python benchmarks/obstacle_distance.py
"""

from __future__ import annotations

import argparse

from ompl_tactical.config import TacticalConfig
from ompl_tactical.pipeline import terrain_from_cloud
from ompl_tactical.planning import (
    TABLE_I,
    TacticalCost,
    TacticalPlanner,
    compile_astar,
    mission_config,
)
from ompl_tactical.terrain import TraversabilityMap
from ompl_tactical.world import builtin_cloud


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    compile_astar()
    world, cloud = builtin_cloud()
    base = TacticalConfig()
    stage = terrain_from_cloud(cloud, base, 0)
    tmap = stage.tmap
    planners = {}
    footprint = None
    for mode in ("points", "cells"):
        layer = TraversabilityMap.from_terrain_map(tmap, base.vehicle, base.planner.footprint_margin_m,
                                                   footprint=footprint, obstacle_distance=mode)
        footprint = footprint or _footprint_of(layer)
        planners[mode] = TacticalPlanner(tmap, base.vehicle, base.planner, layer=layer)
    w = world.config
    print(f"{'mission':9s} {'d2':>6s} {'length':>8s} {'<3 m':>6s} {'mean d2':>8s} {'own cost':>9s} "
          f"{'other path, this cost':>22s}")
    for name in TABLE_I:
        cfg = mission_config(name, base)
        cost = TacticalCost.from_config(cfg.planner)
        res = {m: p.plan(w.start_xy_m, w.goal_xy_m, w.goal_radius_m, cost, kinematics="none").raise_for_status()
               for m, p in planners.items()}
        for m, other in (("points", "cells"), ("cells", "points")):
            r = res[m]
            cross = cost.path_cost(planners[m].layer, res[other].waypoints)
            print(f"{name:9s} {m:>6s} {r.metrics.path_length_m:7.1f}m {100 * r.metrics.share_within_3m:5.1f}% "
                  f"{r.metrics.mean_obstacle_distance_m:7.2f}m {r.cost:9.1f} {cross:14.1f} "
                  f"({100 * (cross / r.cost - 1):+.1f} %)")


def _footprint_of(layer):
    """The FCL table the first layer was built with, so the second reuses it (same validity)."""
    from ompl_tactical.terrain.footprint import FootprintGrid

    return FootprintGrid(layer.footprint, 0, 0, layer.clearance)


if __name__ == "__main__":
    main()
