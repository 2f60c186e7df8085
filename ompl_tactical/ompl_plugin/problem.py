"""The terrain as an OMPL problem: space, validity, objective, goal and planners.

State space: a bounded ``RealVectorStateSpace(2)`` over the map's extent. The bindings
do not honour Python ``StateSpace`` subclasses or custom ``StateSampler`` s, so the
terrain enters through look-ups: a state (x, y) takes its height, slope and obstacle
distance from the terrain map; motion lengths and costs are 3-D along the terrain, as
in A*. What each planner samples from: RRT*, Informed RRT*, BIT* and FMT* draw states
uniformly in the 2-D bounds (informed ones inside their ellipse) through OMPL's own
sampler, and goal states from the terrain-map nodes inside the goal disk; A* searches
the terrain-map graph itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import TacticalConfig
from ..errors import ConfigError
from ..planning.cost import GoalDisk, TacticalCost
from ..planning.planner import TacticalPlanner
from ..terrain.terrain_map import TerrainMap
from .lookup import TerrainLookup

__all__ = ["TerrainProblem", "PLANNERS", "DEFAULT_PLANNERS"]

#: Planner names accepted by :meth:`TerrainProblem.make_planner`.
PLANNERS = ("astar", "astar_shortcut", "RRTstar", "InformedRRTstar", "BITstar", "FMT", "RRTConnect", "PRMstar")
#: PRM/PRM* are left out by default: with Python callbacks they deadlock (PRM's second
#: thread holds the graph mutex and waits for the GIL the main thread holds).
DEFAULT_PLANNERS = ("astar", "astar_shortcut", "RRTstar", "InformedRRTstar", "BITstar", "FMT")


@dataclass(eq=False)
class TerrainProblem:
    """Everything OMPL needs, kept alive together (the bindings keep raw pointers)."""

    tmap: TerrainMap
    config: TacticalConfig
    start_xy: tuple[float, float]
    goal: GoalDisk
    seed: int = 0
    verbose: bool = False
    lookup: TerrainLookup = None
    astar: TacticalPlanner = None
    space: Any = None
    si: Any = None
    checker: Any = None
    motion_validator: Any = None
    objective: Any = None
    goal_region: Any = None
    _keep: list = field(default_factory=list)

    def __post_init__(self) -> None:
        from ompl import base as ob

        from .checkers import TerrainMotionValidator, TerrainValidityChecker
        from .goal import TerrainGoal
        from .objective import KappaObjective

        from ._kernels import warm_up
        from .quiet import quiet_ompl

        quiet_ompl(self.verbose)  # OMPL's console stays quiet unless asked for
        warm_up()
        cfg = self.config
        self.astar = TacticalPlanner(self.tmap, cfg.vehicle, cfg.planner)
        self.lookup = TerrainLookup.build(self.tmap, cfg.vehicle, cfg.planner, self.astar.graph.footprint)
        x0, x1, y0, y1 = self.tmap.voxels.extent
        self.space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        bounds.setLow(0, x0)
        bounds.setHigh(0, x1)
        bounds.setLow(1, y0)
        bounds.setHigh(1, y1)
        self.space.setBounds(bounds)
        self.si = ob.SpaceInformation(self.space)
        self.checker = TerrainValidityChecker(self.si, self.lookup)
        self.si.setStateValidityChecker(self.checker)
        self.motion_validator = TerrainMotionValidator(self.si, self.lookup)
        self.si.setMotionValidator(self.motion_validator)
        self.si.setup()
        self.cost = TacticalCost.from_config(cfg.planner)
        self.objective = KappaObjective(self.si, self.lookup, self.cost)
        g = self.astar.graph
        usable = g.node_valid & (np.diff(g.indptr) > 0) & self.goal.contains(g.positions)
        cand = g.positions[usable, :2]
        cand = cand[[self.lookup.is_valid(x, y) for x, y in cand]] if len(cand) else cand
        if len(cand) == 0:
            raise ConfigError(f"goal disk at {self.goal.centre_xy} holds no valid terrain node")
        self.goal_region = TerrainGoal(self.si, self.goal, cand, seed=self.seed)

    def simple_setup(self):
        """A fresh ``og.SimpleSetup`` with start, goal and objective (keep it alive)."""
        from ompl import geometric as og

        ss = og.SimpleSetup(self.si)
        start = self.si.allocState()
        start[0], start[1] = float(self.start_xy[0]), float(self.start_xy[1])
        ss.getProblemDefinition().addStartState(start)
        ss.setGoal(self.goal_region)
        ss.setOptimizationObjective(self.objective)
        self._keep.append((ss, start))
        return ss

    def make_planner(self, name: str):
        from ompl import geometric as og

        from .astar_planner import TacticalAStar

        if name == "astar":
            return TacticalAStar(self.si, self.astar, self.cost, self.goal)
        if name == "astar_shortcut":
            return TacticalAStar(self.si, self.astar, self.cost, self.goal, lookup=self.lookup, shortcut=True)
        if name not in PLANNERS:
            raise ConfigError(f"`planners` must be a comma-separated subset of {', '.join(PLANNERS)}, got {name!r}")
        return getattr(og, name)(self.si)

    def path_xy(self, ss) -> np.ndarray:
        path = ss.getSolutionPath()
        return np.array([[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())])

    def path_length_3d(self, xy: np.ndarray) -> float:
        z = self.lookup.height(xy[:, 0], xy[:, 1])
        p = np.column_stack([xy, z])
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0
