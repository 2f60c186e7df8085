"""Table I of the paper on the built-in world: every mission planned on one terrain map,
measured (length, distance to obstacles, exposure, timings) and formatted.

What ``ompl-tactical demo`` prints and writes, as library calls::

    from ompl_tactical.table_i import run_table_i, format_table_i
    table = run_table_i(load_config())
    print("\\n".join(format_table_i(table)))
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .config import TacticalConfig
from .pipeline import (
    TerrainStage,
    mission_summary,
    plan_missions,
    terrain_from_cloud,
    trajectory_summary,
)
from .planning import TABLE_I, TacticalPlanner, compile_astar, mission_config
from .planning.cost import TacticalCost
from .planning.missions import TABLE_I_LENGTHS_M
from .planning.planner import PlanResult
from .pointcloud.cloud import PointCloud
from .terrain.scoring import format_scores, segmentation_scores
from .trajectory import Trajectory
from .world import BuiltinWorld, builtin_cloud
from .world.exposure import ExposureMeter

__all__ = ["TableI", "run_table_i", "format_table_i", "mission_paths"]


@dataclass(eq=False)
class TableI:
    """Everything one Table I run produced (local metres)."""

    config: TacticalConfig
    world: BuiltinWorld
    cloud: PointCloud
    stage: TerrainStage
    scores: dict
    planner: TacticalPlanner
    results: list[tuple[str, TacticalCost, PlanResult]]
    rows: list[dict]
    trajectories: dict[str, Trajectory] = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)

    @property
    def reached_all(self) -> bool:
        """Every mission reached the goal disk."""
        return all(r["reached_goal"] for r in self.rows)

    def summary(self) -> dict:
        """The content of the demo's ``summary.json``."""
        g = self.planner.graph
        s = self.stage.tmap.summary()
        return {
            "world": dict(self.world.summary(), points=len(self.cloud), scans=int(len(self.cloud.scan_poses)),
                          segmentation={"mode": self.config.segmentation.mode,
                                        "seconds": round(self.stage.segmentation_s, 3), "scores": self.scores},
                          terrain=s, graph_nodes=g.n_nodes, graph_edges=g.n_edges,
                          graph_build_s=round(self.planner.graph_time_s, 3),
                          astar_jit_s=round(self.seconds.get("astar_jit", 0.0), 3)),
            "missions": self.rows,
        }


def run_table_i(config: TacticalConfig, seed: int = 0, progress: bool = False, say=None) -> TableI:
    """Build the world, segment it, build the terrain map and plan missions 1-5 (Table I).

    ``say`` (a callable taking one line) reports each stage as it finishes.
    """
    say = say or (lambda _line: None)
    t0 = time.perf_counter()
    world, cloud = builtin_cloud(config.world, progress=progress)
    seconds = {"world": time.perf_counter() - t0}
    say(f"built-in world seed {config.world.seed}: {len(cloud):,} points from {len(cloud.scan_poses)} scans "
        f"({seconds['world']:.1f} s)")
    stage = terrain_from_cloud(cloud, config, seed)
    scores = segmentation_scores(stage.labels, cloud.labels)
    say(format_scores(f"segmentation ({config.segmentation.mode}, {stage.segmentation_s:.2f} s)", scores))
    s = stage.tmap.summary()
    say(f"terrain map: {s['terrain_cells']:,} terrain / {s['occupied_cells']:,} occupied / "
        f"{s['unexplored_cells']:,} unexplored cells, {s['mesh_triangles']:,} triangles ({stage.terrain_s:.2f} s)")
    seconds["astar_jit"] = compile_astar()
    planner = TacticalPlanner(stage.tmap, config.vehicle, config.planner)
    say(f"search graph: {planner.graph.n_nodes:,} nodes, {planner.graph.n_edges:,} directed edges "
        f"({planner.graph_time_s:.2f} s); A* JIT load {seconds['astar_jit']:.2f} s")
    missions = {name: mission_config(name, config) for name in TABLE_I}
    w = world.config
    results = plan_missions(planner, missions, w.start_xy_m, w.goal_xy_m, w.goal_radius_m)
    exposure = ExposureMeter(world, config.exposure)
    rows, trajectories = [], {}
    for name, cost, res in results:
        row = mission_summary(name, cost, res)
        if res:
            row.update(exposure(res.waypoints).as_dict())
            trajectories[name], tsum = trajectory_summary(res, stage.tmap, missions[name], planner.layer)
            row.update(tsum)
        rows.append(row)
    return TableI(config, world, cloud, stage, scores, planner, results, rows, trajectories, seconds)


def format_table_i(table: TableI) -> list[str]:
    """The printed table: one line per mission, with the paper's length beside ours."""
    e = table.config.exposure
    lines = [f"exposure: {e.observers} observers (seed {e.seed}) within {e.range_m:g} m; 'seen' = share of the "
             "path seen by one or more, 'obs' = mean number",
             f"{'mission':9s} {'mu1':>5s} {'mu2':>5s} {'mu3':>5s} {'length':>8s} {'paper':>6s} {'mean d2':>8s} "
             f"{'<3 m':>6s} {'seen':>6s} {'obs':>5s} {'time':>7s} {'expanded':>9s} {'duration':>9s} {'toppra':>8s}"]
    for r in table.rows:
        if not r["reached_goal"]:
            lines.append(f"{r['name']:9s} did not reach the goal")
            continue
        lines.append(
            f"{r['name']:9s} {r['mu1']:5.2f} {r['mu2']:5.2f} {r['mu3']:5.2f} {r['path_length_m']:7.1f}m "
            f"{TABLE_I_LENGTHS_M[r['name']]:5.0f}m {r['mean_obstacle_distance_m']:7.2f}m "
            f"{100 * r['share_within_3m']:5.1f}% {100 * r['exposure_share']:5.1f}% "
            f"{r['exposure_mean_observers']:5.2f} {r['planning_time_s']:6.3f}s {r['expanded_nodes']:9,d} "
            f"{r['timings']['paper']['duration_s']:8.1f}s {r['timings']['toppra']['duration_s']:7.1f}s")
    return lines


def mission_paths(table: TableI) -> list[tuple[str, np.ndarray]]:
    """(label, waypoints) of every solved mission, for the figures."""
    return [(f"{name} ($\\mu$ = {cost.mu1:g}, {cost.mu2:g}, {cost.mu3:g})", res.waypoints)
            for name, cost, res in table.results if res]
