"""Our tactical A* as an ``ob.Planner``, so it runs through ``SimpleSetup`` and
``ompl.tools.Benchmark`` beside OMPL's planners.

``solve`` follows the pattern that survives repeated runs in the bindings (see
``../shared/notes/ompl-bindings.md``): the start comes from
``getPlannerInputStates().nextStart()`` (never ``getStartState``, whose wrapper would
free a state the problem owns), the solution is an ``og.PathGeometric`` filled with
``append`` (which copies), handed over with ``addSolutionPath``, and the return value
is an ``ob.PlannerStatus`` instance (a bool or the bare enum raises ``std::bad_cast``).
A* is not anytime: it returns its optimal graph path at once.
"""

from __future__ import annotations

from ompl import base as ob
from ompl import geometric as og

from ..planning.cost import GoalDisk, TacticalCost
from ..planning.planner import TacticalPlanner

__all__ = ["TacticalAStar"]


class TacticalAStar(ob.Planner):
    def __init__(self, si, planner: TacticalPlanner, cost: TacticalCost, goal: GoalDisk):
        super().__init__(si, "TacticalAStar")
        self.planner = planner
        self.cost = cost
        self.goal = goal
        self.last_result = None

    def solve(self, ptc):  # noqa: ARG002 (A* does not need the termination condition)
        si = self.getSpaceInformation()
        start = self.getPlannerInputStates().nextStart()
        if start is None:
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
        sx, sy = float(start[0]), float(start[1])
        result = self.planner.plan((sx, sy), self.goal.centre_xy, self.goal.radius_m, self.cost)
        self.last_result = result
        if not result:
            code = {"Invalid start": ob.PlannerStatus.INVALID_START,
                    "Invalid goal": ob.PlannerStatus.INVALID_GOAL}.get(result.status.value,
                                                                      ob.PlannerStatus.TIMEOUT)
            return ob.PlannerStatus(code)
        path = og.PathGeometric(si)
        st = si.allocState()
        st[0], st[1] = sx, sy
        path.append(st)  # the true start, then the graph path (whose first node is the snapped start)
        for x, y, _ in result.waypoints:
            st[0], st[1] = float(x), float(y)
            path.append(st)
        self.getProblemDefinition().addSolutionPath(path, False, 0.0, self.getName())
        return ob.PlannerStatus(ob.PlannerStatus.EXACT_SOLUTION)

    def clear(self):
        super().clear()  # without this, later runs get no start state
        self.last_result = None
