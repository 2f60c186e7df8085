r"""The online guidance loop: scan, segment in J, map, replan, re-fit, drive - until the goal.

The vehicle starts knowing only what its sensors see from r0. Each cycle:

1. **scan**: the built-in world's LiDAR and depth camera (``world/sensors.py``) from the
   true pose, by ray casting;
2. **segment** the scan in the sensor frame J (``guidance.segmentation``: the tiled
   Algorithm 1 of ``whole-map``, or one plane per scan);
3. **map**: align the scan into I with the pose estimate (ground truth, or odometry
   with drift) and fold it into the :class:`OnlineMap`, which recomputes only the
   window the scan reached (eq. 1, ground, d2, graph edges);
4. **plan**: A* (eqs. 2-5) from the current cell over the fixed-topology grid graph.
   *Replanning reuses work*: the graph's CSR topology and node positions never change,
   so an update rewrites the eq. (3) edge costs of its window in place (the cost kernel
   offline A* and OMPL use), and the heuristic of eq. (4) depends only on the fixed
   cell positions and the goal, so it is computed once and reused every cycle. We chose this over
   D* Lite/LPA*: tactical kappa lowers costs near every newly seen obstacle (kappa's
   minimum sits next to obstacles), so a scan changes edge costs in a 20 m band around
   everything it saw, in both directions, and an incremental search would repair
   much of the map each cycle anyway, while the A* kernel expands a 250 k-cell map in
   tens of milliseconds (``benchmarks/guidance.py`` compares it with a from-scratch
   replan that rebuilds the graph and heuristic);
5. **trajectory**: the C2 spline and eq. (17) speeds through the path's RDP subsequence,
   with the RMF attitude (Sections III-IV);
6. **drive** along it for ``guidance.cycle_s`` seconds, checking the vehicle against the
   *true* obstacles: three discs of half the vehicle width along its body axis, at
   mid-body height, against the distance to the world's obstacle mesh.

It stops when the vehicle is in the goal disk, on a collision, when no path exists, after
``max_cycles``, or on Ctrl-C (what was driven is kept).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .._polyline import resample_polyline
from ..config import TacticalConfig
from ..errors import SimulationError, TacticalError, interrupt_behind
from ..planning.astar import astar_csr
from ..planning.cost import GoalDisk, TacticalCost
from ..planning.planner import PlanResult
from ..planning.simplify import simplify_path
from ..pointcloud.cloud import PointCloud
from ..status import DriveStatus, PlanStatus
from ..terrain.segmentation import make_segmenter
from ..trajectory import Trajectory, build_trajectory
from ..world.builtin import BuiltinWorld, pose_on_ground
from ..world.sensors import camera_rays, cast, lidar_rays
from .online_map import OnlineMap

__all__ = ["GuidanceLoop", "Cycle", "DriveResult", "STAGES"]

STAGES = ("scan", "segment", "map", "prior", "plan", "trajectory")


@dataclass(frozen=True)
class Cycle:
    """One cycle's record: seconds per stage, what changed, where the vehicle went."""

    index: int
    seconds: dict
    planned: bool
    expanded: int
    plan_length_m: float
    map_window_cells: int
    xy: tuple[float, float]


@dataclass
class DriveResult:
    """Everything a run produced (local metres, the world frame I)."""

    status: DriveStatus
    message: str
    cycles: list[Cycle] = field(default_factory=list)
    driven: list[np.ndarray] = field(default_factory=list)  # trajectory table rows (CSV_COLUMNS)
    plans: list[np.ndarray] = field(default_factory=list)  # each cycle's planned path (K, 3)
    snapshots: list[tuple] = field(default_factory=list)  # (cycle, seen, occupied, plan xy, vehicle xy)
    collisions: int = 0
    interrupt: KeyboardInterrupt | None = None  # what stopped an INTERRUPTED drive (Ctrl-C, SIGTERM)

    @property
    def reached_goal(self) -> bool:
        """The drive ended in the goal disk."""
        return self.status is DriveStatus.REACHED_GOAL

    def driven_table(self) -> np.ndarray:
        """(K, 14) the driven trajectory rows (``trajectory.CSV_COLUMNS``)."""
        return np.vstack(self.driven) if self.driven else np.zeros((0, 14))

    def driven_xyz(self) -> np.ndarray:
        """(K, 3) the driven positions, metres."""
        return self.driven_table()[:, 1:4]


#: Online kinematic replans from a pose the layer rejects leave it unchecked for this far (m).
FREE_START_M = 3.0


class GuidanceLoop:
    """The loop on a built-in world for one mission (``config.planner`` holds its mu)."""

    def __init__(self, world: BuiltinWorld, config: TacticalConfig, seed: int = 0):
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise SimulationError(f"`seed` must be an integer >= 0, got {seed!r}")
        self.cost = TacticalCost.from_config(config.planner)
        self.world = world
        self.config = config
        self.g = config.guidance
        self.rng = np.random.default_rng([seed, 0x601DE])
        self._scene = world.raycasting_scene()
        self._obstacles = world.raycasting_scene(obstacles_only=True)
        self.goal = GoalDisk(tuple(world.config.goal_xy_m), world.config.goal_radius_m)
        start = world.start_xyz
        self.map = OnlineMap(world.config.size_m, config, start_height_m=float(start[2]),
                             distance_cap_m=self.g.distance_cap_m, margin_m=self.g.clearance_margin_m,
                             obstacle_floor_m=self.g.obstacle_floor_m, cost=self.cost)
        # reused every cycle: the heuristic of eq. (4) over the fixed cell positions
        self.heuristic = self.cost.heuristic(self.map.centres.reshape(-1, 2), self.goal)
        self.is_goal_xy = self.goal.contains(self.map.centres.reshape(-1, 2))
        self._ones = np.ones(self.map.grid.size)  # edge costs carry kappa; nodes weigh 1
        self.segmenter = make_segmenter(config.segmentation, self.g.segmentation)
        self.driven_map_xy = np.zeros((0, 2))  # the last cycle's driven positions in the map's frame
        self.prior = None  # the visibility prior, swept again every few cycles (mu4 > 0: a covert mission)
        if self.cost.mu4 > 0:
            from .online_prior import OnlinePrior

            self.prior = OnlinePrior(self.map.shape, self.map.cell_m, config.exposure, self.g)
        self.state = np.array([*world.config.start_xy_m,
                               np.arctan2(*(np.subtract(world.config.goal_xy_m, world.config.start_xy_m)[::-1]))])
        self.estimate = self.state.copy()
        self.speed_mps = 0.0
        self.t = 0.0
        self.kinematic = None  # the kinematic A* on the online layer (planner.kinematics != none)
        self.kinematic_fallbacks = 0  # cycles planned by the grid A* because the arcs found no way
        self.trajectory_failures = 0  # samples of the fitted references still failing the check
        if config.planner.kinematics != "none":
            from ..config import planning_radius
            from ..planning.kinematic import KinematicPlanner

            self.kinematic = KinematicPlanner(self.map.layer, planning_radius(config.vehicle, config.planner),
                                              config.planner)

    def warm_up(self) -> None:
        """Load the numba kernels (A*, RMF, the viewsheds of a covert mission's prior) so the first
        cycle's times are the loop's own."""
        import open3d as o3d

        from ..planning import compile_astar

        compile_astar()
        if self.prior is not None:
            from .._viewshed import viewshed_stack, viewsheds

            z = np.zeros((8, 8))
            rc = np.array([2])
            viewsheds(z, z, 1.0, rc, rc, 1.0, 1.0, 5.0)  # the prior's two sweeps (uniform, vantage)
            viewshed_stack(z, z, 1.0, rc, rc, 1.0, 1.0, 5.0)
        ray = o3d.core.Tensor(np.array([[0, 0, 100, 0, 0, -1]], np.float32))
        self._scene.cast_rays(ray)  # builds the BVHs, lazily built on the first query
        self._obstacles.compute_distance(o3d.core.Tensor(np.zeros((1, 3), np.float32)))
        wp = np.array([[0.0, 0.0, 0.0], [5.0, 1.0, 0.0], [10.0, 0.0, 0.0]])
        build_trajectory(wp, lambda p: np.full(np.asarray(p).shape[:-1], 5.0), self.config.speed,
                         self.config.attitude, terrain_normal=self.map.normal_at)
        if self.kinematic is not None:  # the Hybrid-A* kernels
            from ..errors import PlanningError

            x, y, h = self.estimate
            near = GoalDisk((float(x + 8 * np.cos(h)), float(y + 8 * np.sin(h))), 2.0)
            try:
                self.kinematic.plan((x, y), near, self.cost, start_heading=float(h), kfield=self.map.kfield)
            except PlanningError:
                pass

    # -- stages ----------------------------------------------------------------------
    def scan(self) -> tuple[np.ndarray, np.ndarray]:
        """Points in the true sensor frame J and the true pose."""
        pose = pose_on_ground(self.world.relief, *self.state)
        w = self.world.config
        o, d = lidar_rays(w.lidar, pose)
        lid = cast(self._scene, o, d, w.lidar.min_range_m, w.lidar.max_range_m, w.lidar.range_noise_m, self.rng)
        o, d = camera_rays(w.camera, pose)
        cam = cast(self._scene, o, d, w.camera.min_range_m, w.camera.max_range_m, 0.0, self.rng,
                   noise_quadratic=w.camera.noise_coefficient_per_m)
        pts = np.vstack([lid.points, cam.points])
        local = (pts - pose[:3, 3]) @ pose[:3, :3]
        return local[np.hypot(local[:, 0], local[:, 1]) <= self.g.scan_range_m], pose

    def segment(self, local: np.ndarray) -> np.ndarray:
        if len(local) < 3:
            return np.ones(len(local), np.int8)
        cloud = PointCloud(points=local, source="scan")
        try:
            return self.segmenter.segment(cloud, self.rng)
        except TacticalError:  # a scan of walls only: nothing in it is ground
            return np.ones(len(local), np.int8)

    def align(self, local: np.ndarray) -> np.ndarray:
        pose = pose_on_ground(self.world.relief, *self.estimate)
        return local @ pose[:3, :3].T + pose[:3, 3]

    def plan(self) -> PlanResult:
        """The kinematic A* from the estimated pose and heading on the online layer (with
        ``planner.kinematics``), else, or when the arcs find no way (counted in
        ``kinematic_fallbacks``), A* from the pose's cell over the online grid (eqs. 2-5)."""
        if self.kinematic is not None:
            from ..errors import PlanningError

            # a pose the map has just found too close to an obstacle: drive out of it unchecked
            free = 0.0 if self.map.layer.is_valid(*self.estimate[:2]) else FREE_START_M
            try:
                k = self.kinematic.plan(self.estimate[:2], self.goal, self.cost, start_heading=float(self.estimate[2]),
                                        kfield=self.map.kfield, start_speed_mps=self.speed_mps,
                                        speed=self.config.speed, free_start_m=free)
            except PlanningError:
                pass
            else:
                wp = np.column_stack([k.xy, self.map.layer.height(k.xy)])
                return PlanResult(PlanStatus.EXACT_SOLUTION, "", wp, k.cost, k.expanded, k.seconds,
                                  kinematics=self.config.planner.kinematics, heading=k.heading,
                                  heuristic_s=k.heuristic_s)
        if self.kinematic is not None:
            self.kinematic_fallbacks += 1
        return self._plan_grid()

    def _plan_grid(self) -> PlanResult:
        m = self.map
        start = int(m.cell_of(self.estimate[None, :2])[0])
        if not m.valid.reshape(-1)[start]:
            start = self._snap(start)
            if start < 0:
                return PlanResult(PlanStatus.INVALID_START, "no valid cell within the snap radius of the vehicle")
        is_goal = self.is_goal_xy & m.valid.reshape(-1)
        if not is_goal.any():
            return PlanResult(PlanStatus.INVALID_GOAL, "every cell of the goal disk is blocked on the map seen so far")
        res = astar_csr(m.indptr, m.indices, m.costs.reshape(-1), self._ones, self.heuristic, is_goal, start)
        if res.goal < 0:
            return PlanResult(PlanStatus.INFEASIBLE, "the goal disk is cut off on the map seen so far",
                              expanded_nodes=res.expanded, planning_time_s=res.seconds)
        xy = m.centres.reshape(-1, 2)[res.path]
        return PlanResult(PlanStatus.EXACT_SOLUTION, "", np.column_stack([xy, m.ground.reshape(-1)[res.path]]),
                          res.cost, res.expanded, res.seconds)

    def _snap(self, start: int) -> int:
        """Nearest valid cell within the planner's snap radius, or -1."""
        m = self.map
        n = m.shape[0]
        r = int(np.ceil(self.config.planner.snap_radius_m / m.cell_m))
        iy, ix = divmod(start, n)
        ys, xs = slice(max(0, iy - r), min(n, iy + r + 1)), slice(max(0, ix - r), min(n, ix + r + 1))
        ok = m.valid[ys, xs]
        if not ok.any():
            return -1
        yy, xx = np.nonzero(ok)
        d = (yy + ys.start - iy) ** 2 + (xx + xs.start - ix) ** 2
        k = int(np.argmin(d))
        return int((yy[k] + ys.start) * n + xx[k] + xs.start)

    def trajectory(self, path: np.ndarray, heading: np.ndarray | None = None) -> Trajectory:
        """The reference along a plan: a kinematic plan's (``heading`` given) is fitted and
        checked on the online layer (knots every metre, the radius kept; not strict: the
        loop replans every cycle), a grid plan's goes through its simplified waypoints."""
        if heading is not None and len(path) > 1:
            from ..planning.simplify import KNOT_SPACING_M, knot_indices
            from ..trajectory.corridor import fit_trajectory

            best = None
            for spacing in (KNOT_SPACING_M, 0.5 * KNOT_SPACING_M):  # denser knots follow the arcs more closely
                fitted = fit_trajectory(path, knot_indices(path, spacing), self.map.layer, self.map.distance_at,
                                        self.config.speed, self.config.attitude, terrain_normal=self.map.normal_at,
                                        min_turn_radius_m=self.config.vehicle.min_turn_radius_m,
                                        v_start_mps=self.speed_mps, end_headings=(heading[0], heading[-1]),
                                        strict=False)
                if best is None or fitted.failures < best.failures:
                    best = fitted
                if best.failures == 0:
                    break
            self.trajectory_failures += best.failures
            return best.trajectory
        p = self.config.planner
        here = np.array([*self.estimate[:2], path[0, 2]])
        pts = np.vstack([here, path[1:]]) if len(path) > 1 else np.vstack([here, path])
        keep = simplify_path(pts, p.waypoint_tolerance_m, p.max_waypoint_spacing_m)
        wp = pts[keep]
        if len(wp) < 2:
            wp = np.vstack([here, here + [0.1 * np.cos(self.state[2]), 0.1 * np.sin(self.state[2]), 0]])
        # toppra timing continues from the speed the vehicle has (it does not stop every cycle)
        return build_trajectory(wp, self.map.distance_at, self.config.speed, self.config.attitude,
                                terrain_normal=self.map.normal_at, v_start_mps=self.speed_mps)

    def drive(self, traj: Trajectory) -> tuple[np.ndarray, bool]:
        """Follow ``traj`` for one cycle; return its driven rows and whether it collided."""
        sel = traj.t <= self.g.cycle_s + 1e-9
        sel[0] = True
        rows = traj.table()[sel]
        rows[:, 0] += self.t
        self.driven_map_xy = rows[:, 1:3].copy()  # where the map (the estimate's frame) saw it go
        # The reference is planned from the pose estimate; the vehicle executes its motion,
        # so in the true frame the driven rows are the reference shifted by the estimate's
        # error. Odometry measures that motion, with a random-walk error if asked.
        err = self.state - self.estimate
        rows[:, 1:3] += err[:2]
        end = rows[-1]
        moved = float(np.linalg.norm(np.diff(rows[:, 1:3], axis=0), axis=1).sum())
        heading = float(np.arctan2(end[5], end[4])) if np.hypot(end[4], end[5]) > 1e-6 else self.state[2]
        new_true = np.array([end[1], end[2], heading])
        if self.g.odometry_drift > 0 and moved > 0:
            noise = self.rng.normal(0.0, self.g.odometry_drift * np.sqrt(moved), 3)
            noise[2] *= 0.1
        else:
            noise = np.zeros(3)
        self.estimate = self.estimate + (new_true - self.state) + noise
        self.state = new_true
        self.speed_mps = float(end[7])
        self.t = float(rows[-1, 0])
        return rows, self._collides(rows)

    def _collides(self, rows: np.ndarray) -> bool:
        import open3d as o3d

        v = self.config.vehicle
        yaw = rows[:, 10]
        ax = np.column_stack([np.cos(yaw), np.sin(yaw)])
        off = 0.5 * (v.length_m - v.width_m)
        centres = np.vstack([rows[:, 1:3] + k * off * ax for k in (-1.0, 0.0, 1.0)])
        z = self.world.relief.height(centres[:, 0], centres[:, 1]) + 0.5 * (v.ground_clearance_m + v.height_m)
        q = np.column_stack([centres, z]).astype(np.float32)
        d = self._obstacles.compute_distance(o3d.core.Tensor(q)).numpy()
        return bool((d < 0.5 * v.width_m).any())

    def true_obstacle_distance(self, xyz: np.ndarray, step_m: float = 1.0) -> float:
        """Mean distance (every ``step_m`` of path) from mid-body height to the true obstacles."""
        import open3d as o3d

        xy = resample_polyline(xyz, step_m)[:, :2]
        v = self.config.vehicle
        z = self.world.relief.height(xy[:, 0], xy[:, 1]) + 0.5 * (v.ground_clearance_m + v.height_m)
        q = np.column_stack([xy, z]).astype(np.float32)
        return float(self._obstacles.compute_distance(o3d.core.Tensor(q)).numpy().mean())

    # -- the loop --------------------------------------------------------------------
    def run(self, progress=None) -> DriveResult:
        result = DriveResult(DriveStatus.MAX_CYCLES, f"stopped after {self.g.max_cycles} cycles")
        try:
            for i in range(self.g.max_cycles):
                sec: dict[str, float] = {}
                t0 = time.perf_counter()
                local, _ = self.scan()
                t1 = time.perf_counter()
                labels = self.segment(local)
                t2 = time.perf_counter()
                upd = self.map.add_scan(self.align(local), labels)
                t3 = t3p = time.perf_counter()
                if self.prior is not None and self.prior.due(i):
                    self.map.set_visibility(self.prior.compute(self.map.ground, self.map.surface(), self.map.valid,
                                                               self.map.seen))
                    t3p = time.perf_counter()
                planned = self.plan()
                t4 = time.perf_counter()
                sec.update(scan=t1 - t0, segment=t2 - t1, map=t3 - t2, plan=t4 - t3p)
                if self.prior is not None:  # a covert mission's stage (0 on the cycles that do not sweep)
                    sec["prior"] = t3p - t3
                expanded = planned.expanded_nodes
                if not planned:
                    sec["trajectory"] = 0.0
                    result.cycles.append(Cycle(i, sec, False, expanded, float("nan"), 0, tuple(self.state[:2])))
                    result.status, result.message = DriveStatus.NO_PATH, (
                        f"cycle {i}: no path from ({self.state[0]:.1f}, {self.state[1]:.1f}) to the goal disk: "
                        f"{planned.message} ({expanded:,} nodes expanded)")
                    break
                path = planned.waypoints
                traj = self.trajectory(path, planned.heading)
                t5 = time.perf_counter()
                sec["trajectory"] = t5 - t4
                rows, hit = self.drive(traj)
                if not hit:
                    self.map.mark_driven(self.driven_map_xy)
                length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
                win = (upd.rows.stop - upd.rows.start) * (upd.cols.stop - upd.cols.start)
                result.cycles.append(Cycle(i, sec, True, expanded, length, win, tuple(self.state[:2])))
                result.driven.append(rows if not result.driven else rows[1:])
                result.plans.append(path)
                if i % self.g.snapshot_every == 0:
                    result.snapshots.append(self._snapshot(i, path))
                if progress is not None:
                    progress.update(1)
                if hit:
                    result.collisions += 1
                    result.status, result.message = DriveStatus.COLLISION, (
                        f"cycle {i}: the vehicle's footprint touched a true obstacle near "
                        f"({self.state[0]:.1f}, {self.state[1]:.1f})")
                    break
                if self.goal.contains(self.state[None, :2])[0]:
                    result.status, result.message = DriveStatus.REACHED_GOAL, f"reached the goal disk in {i + 1} cycles"
                    break
        except (KeyboardInterrupt, SystemError) as exc:
            interrupt = interrupt_behind(exc)
            if interrupt is None:
                raise
            result.status, result.message = DriveStatus.INTERRUPTED, "interrupted (Ctrl-C): kept what was driven"
            result.interrupt = interrupt
        if result.snapshots and (not result.plans or result.snapshots[-1][0] != len(result.cycles) - 1):
            result.snapshots.append(self._snapshot(len(result.cycles) - 1,
                                                   result.plans[-1] if result.plans else np.zeros((0, 3))))
        return result

    def _snapshot(self, i: int, path: np.ndarray):
        """A small picture of the map for the animation: (cycle, seen, occupied, plan xy)."""
        k = max(1, self.map.shape[0] // 250)
        return (i, self.map.seen[::k, ::k].copy(), self.map.occupied[::k, ::k].copy(),
                np.asarray(path)[:, :2].copy(), self.state[:2].copy())

