"""Benchmark: can a vehicle follow the trajectory? Table I missions and the autzen plan, with and without kinematics.

For each mission on the built-in world (and missions 1 and 5 on ``autzen_trim.las`` when
``../shared`` is there), three ways to get a trajectory:

- ``graph/paper``: the paper's graph A* (``kinematics: none``) and its constant speed per
  segment (``speed.timing: paper``): the baseline the issue measured;
- ``graph/smooth``: the alternative design not chosen: the same graph path, smoothed by the
  corridor-checked spline refinement with the turning-radius check on (knots added where it
  leaves the corridor, removed where it turns too tight), toppra timing;
- ``kinematic``: the kinematic A* (``kinematics: dubins``, the default) with toppra timing.

Printed per row: path length, its ratio to the graph path, share within 3 m, planning time,
max turn curvature (limit 1/R = 0.25 1/m), share of time with curvature > 0.2 1/m, max
v^2 kappa (limit 2.0), max |dv/dt| (limit 1.5), max steering, min clearance (target >= 1.0 m,
half the vehicle width) and samples outside the corridor (target 0).

    python benchmarks/drivability.py [--no-autzen]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from ompl_tactical.config import load_config
from ompl_tactical.errors import TrajectoryError
from ompl_tactical.pipeline import terrain_from_cloud, trajectory_summary
from ompl_tactical.planning import TABLE_I, TacticalPlanner, mission_config
from ompl_tactical.planning.cost import TacticalCost
from ompl_tactical.trajectory.corridor import fit_trajectory
from ompl_tactical.trajectory.drivability import drivability

AUTZEN = Path(__file__).resolve().parents[2] / "shared" / "data" / "autzen_trim.las"
AUTZEN_START_GOAL_FT = ((636196.3, 849085.8), (637049.3, 848987.3))


def _row(label, name, res, graph_len, plan_s, d, traj) -> str:
    kz = np.abs(traj.turn_curvature)
    share = float((kz > 0.2).mean())
    return (f"{name:9s} {label:13s} {res.metrics.path_length_m:7.1f} {res.metrics.path_length_m / graph_len:6.3f} "
            f"{100 * res.metrics.share_within_3m:6.1f}% {plan_s:6.2f}s {d['max_curvature_per_m']:7.3f} "
            f"{100 * share:5.1f}% {d['max_lateral_accel_mps2']:6.2f} {d['max_long_accel_mps2']:6.2f} "
            f"{d['max_steering_deg']:6.1f} {d['min_clearance_m']:6.2f} {d['samples_outside_corridor']:5d}")


def run(stage, cfg, missions, start, goal, radius, title) -> None:
    planner = TacticalPlanner(stage.tmap, cfg.vehicle, cfg.planner)
    blocked = stage.tmap.voxels.blocked
    print(f"\n{title}")
    print(f"{'mission':9s} {'trajectory':13s} {'length':>7s} {'xgraph':>6s} {'<3m':>7s} {'plan':>7s} {'kappa':>7s} "
          f"{'>0.2':>6s} {'v2k':>6s} {'dv/dt':>6s} {'steer':>6s} {'clear':>6s} {'out':>5s}")
    for name in missions:
        mc = mission_config(name, cfg)
        cost = TacticalCost.from_config(mc.planner)
        planner.plan(start, goal, radius, cost, kinematics="none")  # edge costs of this mission, once
        t0 = time.perf_counter()
        g = planner.plan(start, goal, radius, cost, kinematics="none").raise_for_status()
        tg = time.perf_counter() - t0
        paper = dataclasses.replace(mc, speed=dataclasses.replace(mc.speed, timing="paper"))
        traj, f = trajectory_summary(g, stage.tmap, paper, planner.layer)
        glen = g.metrics.path_length_m
        print(_row("graph/paper", name, g, glen, tg, f["drivability"], traj))
        try:
            fitted = fit_trajectory(g.waypoints, g.reference, planner.layer, stage.tmap.distance, mc.speed,
                                    mc.attitude, min_turn_radius_m=mc.vehicle.min_turn_radius_m, max_rounds=12,
                                    strict=False)
            d = drivability(fitted.trajectory, planner.layer, blocked)
            print(_row("graph/smooth", name, g, glen, tg, d, fitted.trajectory)
                  + f"  ({fitted.failures} samples still failing)")
        except TrajectoryError as exc:
            print(f"{name:9s} graph/smooth  failed: {exc}")
        t0 = time.perf_counter()
        k = planner.plan(start, goal, radius, cost, kinematics="dubins").raise_for_status()
        tk = time.perf_counter() - t0
        traj, f = trajectory_summary(k, stage.tmap, mc, planner.layer)
        print(_row("kinematic", name, k, glen, tk, f["drivability"], traj)
              + f"  (heuristic {k.heuristic_s:.2f} s, {k.expanded_nodes:,} states, refinements {f['trajectory_refinements']})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-autzen", action="store_true")
    args = ap.parse_args()
    from ompl_tactical.world import builtin_cloud

    cfg = load_config()
    world, cloud = builtin_cloud(cfg.world)
    stage = terrain_from_cloud(cloud, cfg, 0)
    w = world.config
    run(stage, cfg, TABLE_I, w.start_xy_m, w.goal_xy_m, w.goal_radius_m, "built-in world, Table I missions")
    if not args.no_autzen and AUTZEN.exists():
        from ompl_tactical.pointcloud import read_cloud

        cloud = read_cloud(AUTZEN)
        stage = terrain_from_cloud(cloud, cfg, 0)
        (s, g) = (cloud.from_native(np.array([p]))[0, :2] for p in AUTZEN_START_GOAL_FT)
        run(stage, cfg, ("mission1", "mission5"), s, g, cfg.planner.goal_radius_m, "autzen_trim.las")


if __name__ == "__main__":
    main()
