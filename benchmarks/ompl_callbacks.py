"""Benchmark: calls per second of our OMPL callbacks, called from C++ planners.

On the built-in world (mission 5), for ``--seconds`` each:
- the state validity checker, called by OMPL's own discrete motion validator inside
  RRT* (no custom motion validator, so C++ checks every state along every motion);
- the motion validator and the kappa objective's ``motionCost``, called by RRT* with
  our motion validator installed.
Target (issue 5): >= 100 k validity checks per second. The anchor is the same planner
with a C++-only validity check (OMPL's ``AllValidStateValidityChecker``), whose motion
checks per second bound what any Python callback can reach.

    python benchmarks/ompl_callbacks.py [--seconds 3]
"""

from __future__ import annotations

import argparse
import time

from ompl import base as ob
from ompl import geometric as og

from ompl_tactical.ompl_plugin.checkers import TerrainValidityChecker
from ompl_tactical.ompl_plugin.problem import TerrainProblem
from ompl_tactical.planning import GoalDisk, compile_astar, mission_config
from ompl_tactical.terrain import build_terrain_map
from ompl_tactical.world import builtin_cloud


def _rrtstar(si, world):
    """A SimpleSetup with RRT* from r0 to the goal (5 m) on ``si``; (setup, planner)."""
    si.setStateValidityCheckingResolution(0.002)  # ~1 m steps in a 500 m space
    si.setup()
    ss = og.SimpleSetup(si)
    s, g = si.allocState(), si.allocState()
    s[0], s[1] = world.config.start_xy_m
    g[0], g[1] = world.config.goal_xy_m
    ss.setStartAndGoalStates(s, g, 5.0)
    planner = og.RRTstar(si)
    ss.setPlanner(planner)
    return ss, planner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    compile_astar()
    world, cloud = builtin_cloud()
    cfg = mission_config("mission5")
    tmap = build_terrain_map(cloud, cloud.labels, cfg)
    prob = TerrainProblem(tmap, cfg, world.config.start_xy_m, GoalDisk(world.config.goal_xy_m, 5.0))

    # 1. isValid from C++: OMPL's discrete motion validator calls it along every motion
    si = ob.SpaceInformation(prob.space)
    checker = TerrainValidityChecker(si, prob.layer)
    si.setStateValidityChecker(checker)
    ss, _ = _rrtstar(si, world)
    t0 = time.perf_counter()
    ss.solve(args.seconds)
    dt = time.perf_counter() - t0
    print(f"validity checker (isValid from RRT*'s discrete motion validator): {checker.calls / dt:12,.0f} calls/s "
          f"(target >= 100,000)")

    # anchor: the same with a C++ validity checker
    si2 = ob.SpaceInformation(prob.space)
    si2.setStateValidityChecker(ob.AllValidStateValidityChecker(si2))
    ss2, p2 = _rrtstar(si2, world)
    t0 = time.perf_counter()
    ss2.solve(args.seconds)
    print(f"anchor: RRT* with a C++ all-valid checker ran {p2.numIterations() if hasattr(p2, 'numIterations') else '?'}"
          f" iterations in {time.perf_counter() - t0:.1f} s")

    # 2. motion validator and objective from RRT* on the full problem
    ss3 = prob.simple_setup()
    ss3.setPlanner(prob.make_planner("RRTstar"))
    mv0, ob0 = prob.motion_validator.calls, prob.objective.calls
    t0 = time.perf_counter()
    ss3.solve(args.seconds)
    dt = time.perf_counter() - t0
    print(f"motion validator (checkMotion from RRT*):                     {(prob.motion_validator.calls - mv0) / dt:12,.0f}"
          f" calls/s")
    print(f"kappa objective (motionCost from RRT*):                       {(prob.objective.calls - ob0) / dt:12,.0f}"
          f" calls/s")


if __name__ == "__main__":
    main()
