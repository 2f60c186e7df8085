"""Our tactical A* as an ``ob.Planner``, so it runs through ``SimpleSetup`` and
``ompl.tools.Benchmark`` beside OMPL's planners.

``solve`` follows the pattern that survives repeated runs in the bindings (see
``../shared/notes/ompl-bindings.md``): the start comes from
``getPlannerInputStates().nextStart()`` (never ``getStartState``, whose wrapper would
free a state the problem owns), the solution is an ``og.PathGeometric`` filled with
``append`` (which copies), handed over with ``addSolutionPath``, and the return value
is an ``ob.PlannerStatus`` instance (a bool or the bare enum raises ``std::bad_cast``).
A* is not anytime: it returns its optimal graph path at once.

In an SE(2) space (``kinematics`` dubins / reeds-shepp) it is the kinematic A*
(:mod:`ompl_tactical.planning.kinematic`) from the start state's own heading; the path's
states, every metre along its arcs, carry their headings, so the space's curves between
them follow the arcs.

``TacticalAStar(..., shortcut=True)`` (planner name ``astar_shortcut``, reported as
``TacticalAStarShortcut``) post-processes that path: a greedy shortcut that replaces a
stretch of graph path by a straight motion whenever the motion is valid (the same
motion validator as every planner) and costs no more (eq. 3, the objective's own
segment cost), so the result is never worse than A*'s and is no longer tied to mesh
edges, like the any-angle paths of the sampling planners.
"""

from __future__ import annotations

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from ..errors import ConfigError
from ..planning.cost import GoalDisk, TacticalCost
from ..planning.planner import TacticalPlanner
from ..status import PlanStatus

__all__ = ["TacticalAStar"]


class TacticalAStar(ob.Planner):
    """Our A* on the terrain graph (``shortcut=True``: then the cost-non-increasing shortcut)."""

    def __init__(self, si, planner: TacticalPlanner, cost: TacticalCost, goal: GoalDisk,
                 shortcut: bool = False, max_skip: int = 80, kinematics: str = "none"):
        name = "TacticalAStarShortcut" if shortcut else "TacticalAStar"
        super().__init__(si, name if kinematics == "none" else "TacticalKinematicAStar")
        self.kinematics = kinematics
        if max_skip < 2:
            raise ConfigError(f"`max_skip` must be >= 2, got {max_skip!r}")
        self.planner = planner
        self.cost = cost
        self.goal = goal
        self.shortcut = shortcut
        self._field = None  # kappa over the layer, made on the first shortcut
        self.max_skip = int(max_skip)
        self.last_result = None

    def _shortcut(self, xy: np.ndarray) -> np.ndarray:
        from ..planning.simplify import shortcut_polyline

        if self._field is None:
            self._field = self.cost.field(self.planner.layer)
        return shortcut_polyline(self.planner.layer, self._field, xy, self.max_skip)

    def solve(self, ptc):  # noqa: ARG002 (A* does not need the termination condition)
        si = self.getSpaceInformation()
        start = self.getPlannerInputStates().nextStart()
        if start is None:
            return PlanStatus.INVALID_START.to_ompl()
        if self.kinematics != "none":
            return self._solve_kinematic(si, start)
        sx, sy = float(start[0]), float(start[1])
        result = self.planner.plan((sx, sy), self.goal.centre_xy, self.goal.radius_m, self.cost, kinematics="none")
        self.last_result = result
        if not result:
            return result.status.to_ompl()
        # the true start, then the graph path (whose first node is the snapped start)
        xy = np.vstack([[sx, sy], result.waypoints[:, :2]])
        if self.shortcut:
            xy = self._shortcut(xy)
        path = og.PathGeometric(si)
        st = si.allocState()
        for x, y in xy:
            st[0], st[1] = float(x), float(y)
            path.append(st)
        self.getProblemDefinition().addSolutionPath(path, False, 0.0, self.getName())
        return PlanStatus.EXACT_SOLUTION.to_ompl()

    def _solve_kinematic(self, si, start):
        sx, sy, yaw = float(start.getX()), float(start.getY()), float(start.getYaw())
        result = self.planner.plan((sx, sy), self.goal.centre_xy, self.goal.radius_m, self.cost,
                                   kinematics=self.kinematics, start_heading=yaw)
        self.last_result = result
        if not result:
            return result.status.to_ompl()
        from ..planning.kinematic import SAMPLES_PER_M

        keep = np.unique(np.r_[np.arange(0, len(result.waypoints), SAMPLES_PER_M), len(result.waypoints) - 1])
        path = og.PathGeometric(si)
        st = si.allocState()
        for (x, y), h in zip(result.waypoints[keep, :2], result.heading[keep]):
            st.setX(float(x))
            st.setY(float(y))
            st.setYaw(float(np.arctan2(np.sin(h), np.cos(h))))
            path.append(st)
        self.getProblemDefinition().addSolutionPath(path, False, 0.0, self.getName())
        return PlanStatus.EXACT_SOLUTION.to_ompl()

    def clear(self):
        super().clear()  # without this, later runs get no start state
        self.last_result = None
