"""The terrain as an OMPL problem: space, validity, objective, goal and planners.

State space: a bounded ``RealVectorStateSpace(2)`` over the map's extent
(``kinematics="none"``), or, with a turning radius, the wheel's ``DubinsStateSpace`` /
``ReedsSheppStateSpace`` (SE(2), radius :func:`~ompl_tactical.config.planning_radius`):
then a state is valid when the vehicle's footprint fits at its own heading, OMPL's
discrete motion validator checks each Dubins / Reeds-Shepp curve every quarter cell,
and the objective integrates kappa along the curve; the start heading is
``start_heading`` (default: towards the goal) for every planner, ours included. The bindings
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

from .._polyline import polyline_length
from .._quiet import quiet_ompl
from ..config import (
    DEFAULT_PLANNERS,
    KINEMATICS,
    PLANNERS,
    TacticalConfig,
    planning_radius,
)
from ..errors import ConfigError, PlanningError, TrajectoryError
from ..planning.cost import GoalDisk, TacticalCost
from ..planning.planner import TacticalPlanner, _finite_xy
from ..status import PlanStatus
from ..terrain.terrain_map import TerrainMap
from ..terrain.traversability import TraversabilityMap
from .planners import batch_samples, check_planner, check_planner_kinematics

__all__ = ["TerrainProblem", "PLANNERS", "DEFAULT_PLANNERS", "check_planner_kinematics"]


@dataclass(eq=False)
class TerrainProblem:
    """Everything OMPL needs, kept alive together (the bindings keep raw pointers).

    ``astar`` is the graph A* (:class:`TacticalPlanner`; built on ``tmap`` unless given) and
    ``layer`` its traversability layer, which the validity checker, motion validator and
    objective read.
    """

    tmap: TerrainMap
    config: TacticalConfig
    start_xy: tuple[float, float]
    goal: GoalDisk
    seed: int = 0
    verbose: bool = False
    kinematics: str | None = None  # none | dubins | reeds-shepp; None: config.planner.kinematics
    start_heading: float | None = None  # radians, SE(2) spaces; None: towards the goal
    start_snapped_m: float = 0.0  # how far a start the layer rejects was moved to the nearest valid node
    layer: TraversabilityMap = None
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

        from .checkers import (
            TerrainMotionValidator,
            TerrainPoseValidityChecker,
            TerrainValidityChecker,
        )
        from .goal import TerrainGoal
        from .objective import KappaCurveObjective, KappaObjective

        quiet_ompl(self.verbose)  # OMPL's console stays quiet unless asked for
        cfg = self.config
        self.start_xy = tuple(_finite_xy(self.start_xy, "start"))
        if not isinstance(self.goal, GoalDisk):
            raise ConfigError(f"`goal` must be a GoalDisk, got {self.goal!r}")
        if self.astar is None:  # else a planner built on this map already (a saved map's)
            self.astar = TacticalPlanner(self.tmap, cfg.vehicle, cfg.planner)
        self.layer = self.astar.layer
        if cfg.planner.mu4 > 0 and self.layer.visibility is None:  # the covert term, from the map's own points
            from ..pipeline import attach_visibility_prior

            attach_visibility_prior(self.layer, self.tmap.surface_points(), cfg)
        node, snapped = self.astar.snap_start(self.start_xy)  # raises PlanningError (INVALID_START) with the reason
        self.start_snapped_m = 0.0
        if not self.layer.is_valid(*self.start_xy):  # OMPL's planners start where A* does: the nearest valid node
            self.start_xy = tuple(float(v) for v in self.astar.graph.positions[node, :2])
            self.start_snapped_m = snapped
        self.kinematics = cfg.planner.kinematics if self.kinematics is None else self.kinematics
        if self.kinematics not in KINEMATICS:
            raise ConfigError(f"`kinematics` must be one of {', '.join(KINEMATICS)}, got {self.kinematics!r}")
        x0, x1, y0, y1 = self.tmap.voxels.grid.extent
        bounds = ob.RealVectorBounds(2)  # the map's extent, in both kinds of space
        bounds.setLow(0, x0)
        bounds.setHigh(0, x1)
        bounds.setLow(1, y0)
        bounds.setHigh(1, y1)
        if self.kinematics == "none":
            self.space = ob.RealVectorStateSpace(2)
        else:
            self.radius_m = planning_radius(cfg.vehicle, cfg.planner)
            space_cls = ob.DubinsStateSpace if self.kinematics == "dubins" else ob.ReedsSheppStateSpace
            self.space = space_cls(self.radius_m)
            if self.start_heading is None:
                gx, gy = self.goal.centre_xy
                self.start_heading = float(np.arctan2(gy - self.start_xy[1], gx - self.start_xy[0]))
            elif not np.isfinite(self.start_heading):
                raise PlanningError(f"`start_heading` must be finite, got {self.start_heading!r}",
                                    PlanStatus.INVALID_START)
        self.space.setBounds(bounds)
        self.si = ob.SpaceInformation(self.space)
        self.cost = TacticalCost.from_config(cfg.planner)
        if self.kinematics == "none":
            self.checker = TerrainValidityChecker(self.si, self.layer)
            self.si.setStateValidityChecker(self.checker)
            self.motion_validator = TerrainMotionValidator(self.si, self.layer)
            self.si.setMotionValidator(self.motion_validator)
            self.si.setup()
            self.objective = KappaObjective(self.si, self.layer, self.cost)
        else:
            self.checker = TerrainPoseValidityChecker(self.si, self.layer)
            self.si.setStateValidityChecker(self.checker)
            # OMPL's discrete validator samples each curve every quarter cell
            self.si.setStateValidityCheckingResolution(0.25 * self.layer.grid.cell_m / self.space.getMaximumExtent())
            self.si.setup()
            self.objective = KappaCurveObjective(self.si, self.layer, self.cost)
        g = self.astar.graph
        usable = g.node_valid & (np.diff(g.indptr) > 0) & self.goal.contains(g.positions)
        cand = g.positions[usable, :2]
        if len(cand) == 0:
            if not self.tmap.voxels.grid.contains(np.asarray(self.goal.centre_xy)[None])[0]:
                x0, x1, y0, y1 = self.tmap.voxels.grid.extent
                why = f"is outside the map [{x0:.1f}, {x1:.1f}] x [{y0:.1f}, {y1:.1f}] m"
            else:
                why = "holds no valid terrain node (obstacles, too steep, or off the terrain)"
            raise PlanningError(f"goal disk (r = {self.goal.radius_m:g} m at {self.goal.centre_xy[0]:.2f}, "
                                f"{self.goal.centre_xy[1]:.2f}) {why}", PlanStatus.INVALID_GOAL)
        heads = None
        if self.kinematics != "none":
            r, c, _ = self.layer.grid.index(cand)
            heads = self.layer.valid_heading[r, c]
        self.goal_region = TerrainGoal(self.si, self.goal, cand, seed=self.seed, headings=heads)

    def simple_setup(self):
        """A fresh ``og.SimpleSetup`` with start, goal and objective (keep it alive)."""
        from ompl import geometric as og

        ss = og.SimpleSetup(self.si)
        start = self.si.allocState()
        if self.kinematics == "none":
            start[0], start[1] = float(self.start_xy[0]), float(self.start_xy[1])
        else:
            start.setX(float(self.start_xy[0]))
            start.setY(float(self.start_xy[1]))
            start.setYaw(float(self.start_heading))
        ss.getProblemDefinition().addStartState(start)
        ss.setGoal(self.goal_region)
        ss.setOptimizationObjective(self.objective)
        self._keep.append((ss, start))
        return ss

    def make_planner(self, name: str, time_s: float | None = None):
        """A planner by name: our A* (``astar``, ``astar_shortcut``) or any geometric planner of
        the installed wheel (:func:`~.planners.offered_planners`); refused ones raise a
        ConfigError with the reason. FMT* and BFMT* get a sample count that fits ``time_s``
        (:func:`~.planners.batch_samples`) when it is given."""
        from ompl import geometric as og

        from .astar_planner import TacticalAStar

        check_planner(name, self.kinematics)
        if name == "astar":
            return TacticalAStar(self.si, self.astar, self.cost, self.goal, kinematics=self.kinematics)
        if name == "astar_shortcut":
            return TacticalAStar(self.si, self.astar, self.cost, self.goal, shortcut=True)
        planner = getattr(og, name)(self.si)
        if name in ("FMT", "BFMT") and time_s is not None:
            planner.setNumSamples(batch_samples(self, time_s))
        return planner

    def path_xy(self, ss) -> np.ndarray:
        """(K, 2) points of the setup's solution path, or a PlanningError when it has none.

        In an SE(2) space the points follow the space's curves between the states (every
        half metre or closer), so costs and lengths measured on them are the curves'.
        """
        if not ss.haveSolutionPath():
            raise PlanningError("the planner found no solution path", PlanStatus.TIMEOUT)
        path = ss.getSolutionPath()
        n = path.getStateCount()
        if self.kinematics == "none":
            return np.array([[path.getState(i)[0], path.getState(i)[1]] for i in range(n)])
        if n < 2:
            s = path.getState(0)
            return np.array([[s.getX(), s.getY()]])
        parts = [self.objective.curve_xy(path.getState(i), path.getState(i + 1)) for i in range(n - 1)]
        return np.vstack([parts[0]] + [p[1:] for p in parts[1:]])

    def shortcut_xy(self, xy: np.ndarray, max_skip: int = 80) -> np.ndarray:
        """The cost-non-increasing shortcut of a (K, 2) polyline (``planning._cost_kernels.shortcut``):
        from each kept point to the farthest later one (at most ``max_skip`` ahead) whose straight
        motion is valid and costs (eq. 3) no more than the stretch it replaces."""
        from ..planning.simplify import shortcut_polyline

        if not (isinstance(max_skip, int) and max_skip >= 2):
            raise ConfigError(f"`max_skip` must be an integer >= 2, got {max_skip!r}")
        return shortcut_polyline(self.layer, self.objective.field, xy, max_skip)

    def simplify(self, path, max_skip: int = 80):
        """A simplified copy of an ``og.PathGeometric`` of this problem whose kappa cost is never
        higher (OMPL's ``PathSimplifier`` shortens by length, which can raise eq. (3): it cuts
        the corners the tactical cost pays to keep). The same start and end; R^2 only: in SE(2)
        a straight shortcut would break the turning radius (a ConfigError says so)."""
        from ompl import geometric as og

        if self.kinematics != "none":
            raise ConfigError(f"simplify() shortcuts with straight motions, which kinematics {self.kinematics!r} "
                              "forbids")
        xy = np.array([[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())])
        out = og.PathGeometric(self.si)
        st = self.si.allocState()
        for x, y in (self.shortcut_xy(xy, max_skip) if len(xy) > 2 else xy):
            st[0], st[1] = float(x), float(y)
            out.append(st)
        return out

    def check_solution(self, ss) -> str | None:
        """Why the setup's solution path is not a solution of this problem, or None when it is.

        Checked independently of the planner's own claim: it exists and is exact, starts at
        the start (1 mm), ends in the goal disk, every state is valid and every motion passes
        the motion validator (OMPL's discrete one along the curves in SE(2)).
        """
        pdef = ss.getProblemDefinition()
        if not ss.haveSolutionPath() or not pdef.hasExactSolution():
            return "no exact solution path"
        path = ss.getSolutionPath()
        n = path.getStateCount()
        if n < 1:
            return "an empty path"
        first, last = path.getState(0), path.getState(n - 1)
        fx, fy = (first[0], first[1]) if self.kinematics == "none" else (first.getX(), first.getY())
        if np.hypot(fx - self.start_xy[0], fy - self.start_xy[1]) > 1e-3:
            return f"it starts at ({fx:.2f}, {fy:.2f}), not at the start ({self.start_xy[0]:.2f}, {self.start_xy[1]:.2f})"
        if self.goal_region.distanceGoal(last) > 1e-6:
            return f"it ends {self.goal_region.distanceGoal(last):.2f} m outside the goal disk"
        for i in range(n):
            if not self.checker.isValid(path.getState(i)):
                return f"state {i} of {n} is not valid"
        for i in range(n - 1):
            if not self.si.checkMotion(path.getState(i), path.getState(i + 1)):
                return f"motion {i} of {n - 1} is not valid"
        return None

    def trajectory(self, ss, timing: str | None = None, strict: bool = False):
        """The reference trajectory and attitude (Sections III-IV) along the setup's solution path,
        whichever planner found it: a :class:`~ompl_tactical.trajectory.reference.Trajectory` in the
        local frame (write it in the cloud's own frame with
        ``traj.to_csv(path, offset_m=cloud.offset * cloud.unit_scale)``).

        The path is checked first (:meth:`check_solution`; an invalid one raises PlanningError
        with the reason), lifted onto the terrain mesh, reduced to the spline's knots as the
        planners' own paths are (the RDP simplification of the graph path; knots every metre
        along SE(2) curves, with the first and last states' headings), and fitted and checked
        like the A*'s (:func:`~ompl_tactical.trajectory.corridor.fit_trajectory`). A sampling
        planner's raw path zig-zags, so the fit may not cure every sample (a spline through
        alternating Dubins arcs overshoots their curvature): with ``strict`` it raises a
        TrajectoryError saying where, else the trajectory is returned and a warning logged
        with the count (simplify the path first, :meth:`simplify`, for a smoother one).
        """
        from ..planning.simplify import KNOT_SPACING_M, knot_indices, simplify_path
        from ..trajectory.corridor import fit_trajectory
        from ..trajectory.spline import WaypointSpline

        why = self.check_solution(ss)
        if why is not None:
            raise PlanningError(f"the setup's solution path is not a solution of this problem: {why}",
                                PlanStatus.INFEASIBLE)
        xy = self.path_xy(ss)
        xyz = np.column_stack([xy, self.tmap.mesh.height_at(xy)])
        xyz = xyz[WaypointSpline.distinct(xyz)]
        if len(xyz) < 2:
            raise TrajectoryError("the solution path has fewer than 2 distinct points (the start is in the goal "
                                  "disk): there is no trajectory to drive")
        cfg = self.config
        kinematic = self.kinematics != "none"
        if kinematic:
            path = ss.getSolutionPath()
            first, last = path.getState(0), path.getState(path.getStateCount() - 1)
            knots, heads = knot_indices(xyz, KNOT_SPACING_M), (first.getYaw(), last.getYaw())
        else:
            knots = simplify_path(xyz, cfg.planner.waypoint_tolerance_m, cfg.planner.max_waypoint_spacing_m)
            heads = None
        fit = fit_trajectory(xyz, knots, self.layer, self.tmap.distance, cfg.speed, cfg.attitude,
                             terrain_normal=self.tmap.mesh.normal_at, timing=timing,
                             min_turn_radius_m=cfg.vehicle.min_turn_radius_m if kinematic else None,
                             end_headings=heads, strict=strict)
        if fit.failures:
            import logging

            logging.getLogger(__name__).warning(
                "%d trajectory samples leave the corridor or turn tighter than the vehicle can", fit.failures)
        return fit.trajectory

    def path_length_3d(self, xy: np.ndarray) -> float:
        """3-D length (m) of a (K, 2) polyline on the layer's ground."""
        xy = np.asarray(xy, float)
        return polyline_length(np.column_stack([xy, self.layer.height(xy)]))
