"""The tactical planner: snapping, goal set, A*, and the result object.

A planning outcome is a :class:`PlanResult` whose ``status`` mirrors OMPL's
``PlannerStatus``; :meth:`PlanResult.raise_for_status` turns a failure into a
:class:`PlanningError` with a message saying what went wrong (start outside the map or
in an obstacle, goal blocked or cut off, and how far the search got).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from ..config import PlannerConfig, VehicleConfig
from ..errors import ConfigError, PlanningError
from ..status import PlanStatus
from ..terrain.terrain_map import TerrainMap
from ..terrain.traversability import TraversabilityMap
from .astar import astar_csr
from .cost import GoalDisk, TacticalCost
from .graph import SearchGraph, build_search_graph
from .path_metrics import PathMetrics, path_metrics
from .simplify import KNOT_SPACING_M, knot_indices, simplify_path

__all__ = ["TacticalPlanner", "PlanResult", "PlanStatus"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlanResult:
    """One plan: waypoints on the terrain (local metres) and what it cost.

    ``cost`` is eq. (3) along ``waypoints`` (float64, the kernel the OMPL objective uses);
    ``bool(result)`` is True for an exact solution.
    """

    status: PlanStatus
    message: str = ""
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cost: float = float("inf")
    expanded_nodes: int = 0
    planning_time_s: float = 0.0
    metrics: PathMetrics | None = None
    start_snapped_m: float = 0.0
    reference: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    goal_snapped_m: float = 0.0
    goal_xy: tuple[float, float] | None = None  # the goal disk's centre, after snapping
    kinematics: str = "none"  # planner.kinematics of the plan
    heading: np.ndarray | None = None  # (K,) rad along ``waypoints``, kinematic plans only
    heuristic_s: float = 0.0  # kinematic plans: the seconds of the cost-to-go grid, within planning_time_s

    @property
    def reference_waypoints(self) -> np.ndarray:
        """The subsequence of ``waypoints`` the trajectory interpolates (see ``simplify.py``)."""
        return self.waypoints[self.reference] if len(self.reference) else self.waypoints

    @property
    def end_headings(self) -> tuple[float, float] | None:
        """(first, last) heading of a kinematic plan (radians), for the spline's clamped ends; else None."""
        return None if self.heading is None or len(self.heading) == 0 else (self.heading[0], self.heading[-1])

    def __bool__(self) -> bool:
        return self.status is PlanStatus.EXACT_SOLUTION

    @property
    def reached_goal(self) -> bool:
        """The plan ends in the goal disk (an exact solution)."""
        return bool(self)

    def raise_for_status(self) -> PlanResult:
        """``self`` when solved; else raise :class:`PlanningError` with the reason and status."""
        if not self:
            raise PlanningError(self.message, self.status)
        return self


class TacticalPlanner:
    """Kappa-weighted A* (eqs. 2-5) on a terrain map's search graph.

    The traversability layer and the graph are built once per terrain map and vehicle;
    each :meth:`plan` call computes the edge costs for its kappa parameters (once per
    parameter set, then kept) and the heuristic for its goal, and searches.

    With ``planner.kinematics`` other than ``none``, :meth:`plan` searches with the
    kinematic A* (:mod:`~ompl_tactical.planning.kinematic`) on the same layer and cost
    instead: the path keeps the vehicle's turning radius. The graph still gives the start
    and goal snapping.
    """

    def __init__(self, tmap: TerrainMap, vehicle: VehicleConfig, planner: PlannerConfig | None = None,
                 graph: SearchGraph | None = None, layer: TraversabilityMap | None = None) -> None:
        self.tmap = tmap
        self.vehicle = vehicle
        self.planner_config = planner or PlannerConfig()
        t0 = time.perf_counter()
        if graph is None:
            if layer is None:
                layer = TraversabilityMap.from_terrain_map(tmap, vehicle, self.planner_config.footprint_margin_m)
            graph = build_search_graph(tmap, vehicle, self.planner_config, layer)
        self.graph = graph
        self.layer = graph.layer
        self.graph_time_s = time.perf_counter() - t0
        self._usable = self.graph.node_valid & (np.diff(self.graph.indptr) > 0)
        self._ones = None  # the A*'s node weights (all 1: the costs are the edges'), made when first searched
        self._kinematic = None

    @property
    def kinematic(self):
        """The :class:`~ompl_tactical.planning.kinematic.KinematicPlanner` on this layer (made once)."""
        if self._kinematic is None:
            from ..config import planning_radius
            from .kinematic import KinematicPlanner

            self._kinematic = KinematicPlanner(self.layer, planning_radius(self.vehicle, self.planner_config),
                                               self.planner_config)
        return self._kinematic

    def _nearest_usable(self, xy) -> tuple[float, int]:
        """(distance, node) of the usable node (valid, with edges) nearest to ``xy`` in XY; (inf, -1)
        when there is none. Exact: the nodes inside a square window are compared, the window
        doubled until the nearest lies within its inscribed circle. Two queries a plan make no
        case for a KD-tree over millions of nodes (4 s to build on a 2 km map)."""
        pos = self.graph.positions
        x, y = pos[:, 0], pos[:, 1]
        qx, qy = float(xy[0]), float(xy[1])
        x0, x1, y0, y1 = self.tmap.voxels.grid.extent
        reach = float(np.hypot(max(abs(qx - x0), abs(qx - x1)), max(abs(qy - y0), abs(qy - y1)))) + 1.0
        r = max(self.planner_config.snap_radius_m, self.tmap.voxels.cell_m, 1.0)
        while True:
            near = np.flatnonzero((np.abs(x - qx) <= r) & (np.abs(y - qy) <= r) & self._usable)
            if len(near):
                d = np.hypot(x[near] - qx, y[near] - qy)
                k = int(np.argmin(d))
                if d[k] <= r or r >= reach:
                    return float(d[k]), int(near[k])
            elif r >= reach:
                return float("inf"), -1
            r *= 2.0

    def _inside(self, xy) -> bool:
        return bool(self.tmap.voxels.grid.contains(np.asarray(xy, float)[None, :2])[0])

    def snap_start(self, start_xy) -> tuple[int, float]:
        """(node, distance in metres): the usable node nearest to ``start_xy`` within ``snap_radius_m``.

        Raises
        ------
        PlanningError
            With status ``INVALID_START`` and why: outside the map, in an obstacle, ...
        """
        start_xy = _finite_xy(start_xy, "start")
        if not self._inside(start_xy):
            x0, x1, y0, y1 = self.tmap.voxels.grid.extent
            raise PlanningError(f"start ({start_xy[0]:.2f}, {start_xy[1]:.2f}) m is outside the map "
                                f"[{x0:.1f}, {x1:.1f}] x [{y0:.1f}, {y1:.1f}] m", PlanStatus.INVALID_START)
        d, node = self._nearest_usable(start_xy)
        radius = self.planner_config.snap_radius_m
        if not np.isfinite(d) or d > max(radius, 0.75 * self.tmap.voxels.cell_m):
            r, c, _ = self.tmap.voxels.grid.index(start_xy[None])
            v = self.tmap.voxels
            why = ("in an obstacle" if v.occupied[r[0], c[0]] else
                   "in a seen area without returns (water, a roof)" if v.void[r[0], c[0]] else
                   "too close to obstacles or too steep")
            raise PlanningError(f"start ({start_xy[0]:.2f}, {start_xy[1]:.2f}) m is {why}, and no valid node "
                                f"lies within snap_radius_m = {radius:g} m (nearest: {d:.1f} m)",
                                PlanStatus.INVALID_START)
        return node, float(d)

    def plan(self, start_xy, goal_xy, goal_radius_m: float | None = None,
             cost: TacticalCost | None = None, kinematics: str | None = None,
             start_heading: float | None = None) -> PlanResult:
        """Plan from ``start_xy`` to the goal disk around ``goal_xy`` (local metres).

        ``kinematics`` overrides ``planner.kinematics`` for this call; ``start_heading``
        (radians, kinematic plans) fixes the vehicle's initial heading (default: any).
        """
        kinematics = self.planner_config.kinematics if kinematics is None else kinematics
        if kinematics not in ("none", "dubins", "reeds-shepp"):
            raise ConfigError(f"`kinematics` must be none, dubins or reeds-shepp, got {kinematics!r}")
        cost = cost or TacticalCost.from_config(self.planner_config)
        goal = GoalDisk(tuple(_finite_xy(goal_xy, "goal")),
                        goal_radius_m if goal_radius_m is not None else self.planner_config.goal_radius_m)
        try:
            start, snap_d = self.snap_start(start_xy)
        except PlanningError as exc:
            return PlanResult(exc.status, str(exc))
        if not self._inside(goal.centre_xy):
            x0, x1, y0, y1 = self.tmap.voxels.grid.extent
            return PlanResult(PlanStatus.INVALID_GOAL,
                              f"goal ({goal.centre_xy[0]:.2f}, {goal.centre_xy[1]:.2f}) m is outside the map "
                              f"[{x0:.1f}, {x1:.1f}] x [{y0:.1f}, {y1:.1f}] m")
        g = self.graph
        in_disk = goal.contains(g.positions)
        is_goal = in_disk & g.node_valid & (np.diff(g.indptr) > 0)
        goal_snap = 0.0
        if not is_goal.any():  # a goal on a roof or in a tree: recentre on the nearest usable node
            d, node = self._nearest_usable(goal.centre_xy)
            if np.isfinite(d) and d <= goal.radius_m + self.planner_config.snap_radius_m:
                goal = GoalDisk(tuple(float(v) for v in g.positions[node, :2]), goal.radius_m)
                goal_snap = float(d)
                is_goal = goal.contains(g.positions) & g.node_valid & (np.diff(g.indptr) > 0)
                log.info("goal recentred by %.2f m onto the nearest valid node", d)
        if not is_goal.any():
            n = int(in_disk.sum())
            v = self.tmap.voxels
            n_occ = int((v.occupied & goal.contains(v.grid.centres().reshape(-1, 2)).reshape(v.shape)).sum())
            if n:
                detail = f"all {n} terrain nodes in it are too close to obstacles or too steep"
            elif n_occ:
                detail = f"it lies in an obstacle ({n_occ} occupied cells, no terrain node)"
            else:
                detail = "it holds no terrain node"
            return PlanResult(PlanStatus.INVALID_GOAL,
                              f"goal disk (r = {goal.radius_m:g} m at {goal.centre_xy[0]:.2f}, "
                              f"{goal.centre_xy[1]:.2f}) is blocked: {detail}, and no valid node lies within "
                              f"snap_radius_m = {self.planner_config.snap_radius_m:g} m of it")
        if kinematics != "none":  # from the start itself where the vehicle fits there, else the snapped node
            sxy = np.asarray(start_xy, float)[:2]
            if self.layer.is_valid(*sxy):
                snap_d = 0.0
            else:
                sxy = g.positions[start, :2]
            return self._plan_kinematic(sxy, goal, cost, kinematics, start_heading, snap_d, goal_snap)
        h = cost.heuristic(g.positions, goal)
        # eq. (3) edge costs as the weights; every node weighs 1 (the kernel's node factor)
        if self._ones is None:
            self._ones = np.ones(g.n_nodes)  # 8 bytes a node: not held by a map that is only built and saved
        res = astar_csr(g.indptr, g.indices, g.edge_costs(cost), self._ones, h, is_goal, start)
        if res.goal < 0:
            reached = res.reached
            closest = float(goal.distance(g.positions[reached]).min())
            return PlanResult(PlanStatus.INFEASIBLE,
                              f"goal disk is cut off from the start: the search expanded all {res.expanded:,} "
                              f"reachable nodes and got within {closest:.1f} m of the goal disk",
                              expanded_nodes=res.expanded, planning_time_s=res.seconds)
        waypoints = g.positions[res.path]
        ref = simplify_path(waypoints, self.planner_config.waypoint_tolerance_m,
                            self.planner_config.max_waypoint_spacing_m)
        # the search sums float32 costs rounded up; report eq. (3) in float64 along the path
        return PlanResult(PlanStatus.EXACT_SOLUTION, "", waypoints,
                          cost.path_cost(self.layer, waypoints, g.kappa_field(cost)),
                          res.expanded, res.seconds, path_metrics(waypoints, self.tmap.distance), snap_d, ref,
                          goal_snapped_m=goal_snap, goal_xy=goal.centre_xy)


    def _plan_kinematic(self, start_xy, goal: GoalDisk, cost: TacticalCost, kinematics: str,
                        start_heading: float | None, snap_d: float, goal_snap: float) -> PlanResult:
        if start_heading is not None and not np.isfinite(start_heading):
            return PlanResult(PlanStatus.INVALID_START, f"`start_heading` must be finite, got {start_heading!r}")
        if goal.contains(np.asarray(start_xy, float)[None])[0]:  # as the graph A*: a one-point path
            wp = np.column_stack([np.asarray(start_xy, float)[None], self.layer.height(np.asarray(start_xy)[None])])
            return PlanResult(PlanStatus.EXACT_SOLUTION, "", wp, 0.0, 0, 0.0, path_metrics(wp, self.tmap.distance),
                              snap_d, np.arange(1), goal_snapped_m=goal_snap, goal_xy=goal.centre_xy,
                              kinematics=kinematics, heading=np.zeros(1))
        try:
            k = self.kinematic.plan(start_xy, goal, cost, start_heading, self.graph.kappa_field(cost))
        except PlanningError as exc:
            graph = self.plan(start_xy, goal.centre_xy, goal.radius_m, cost, kinematics="none")
            if not graph:  # cut off whatever the radius: the graph search says how far it got
                return graph
            return PlanResult(exc.status, f"{exc} (the graph A*, which turns on the spot, reaches it: "
                              f"planner.kinematics: none)", kinematics=kinematics)
        waypoints = np.column_stack([k.xy, self.layer.height(k.xy)])
        ref = knot_indices(waypoints, KNOT_SPACING_M)
        return PlanResult(PlanStatus.EXACT_SOLUTION, "", waypoints, k.cost, k.expanded, k.seconds,
                          path_metrics(waypoints, self.tmap.distance), snap_d, ref, goal_snapped_m=goal_snap,
                          goal_xy=goal.centre_xy, kinematics=kinematics, heading=k.heading,
                          heuristic_s=k.heuristic_s)


def _finite_xy(xy, name: str) -> np.ndarray:
    """(2,) float64 from the first two entries of ``xy``, or a PlanningError naming ``name``."""
    try:
        a = np.asarray(xy, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        a = np.zeros(0)
    if a.size < 2 or not np.isfinite(a[:2]).all():
        status = PlanStatus.INVALID_START if name == "start" else PlanStatus.INVALID_GOAL
        shown = tuple(float(v) for v in a) if 0 < a.size <= 4 else xy
        raise PlanningError(f"`{name}` must be two finite numbers (x, y) in metres, got {shown!r}", status)
    return a[:2]
