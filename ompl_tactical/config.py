"""Configuration: frozen dataclasses with units in the field names, one YAML loader.

Every section validates its own fields in ``__post_init__``; :func:`load_config` adds
the file name and the dotted field path to any error, and rejects unknown fields.
Later pipeline stages add their own sections here.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._viewshed import THREATS
from .errors import ConfigError

__all__ = [
    "VehicleConfig",
    "SegmentationConfig",
    "CSFConfig",
    "PatchworkConfig",
    "SMRFConfig",
    "TerrainConfig",
    "LidarConfig",
    "DepthCameraConfig",
    "WorldConfig",
    "PlannerConfig",
    "SpeedConfig",
    "AttitudeConfig",
    "ExposureConfig",
    "GuidanceConfig",
    "TacticalConfig",
    "load_config",
    "planning_radius",
    "config_from_dict",
    "DEFAULT_CONFIG_PATH",
    "MISSIONS_DIR",
    "SEGMENTATION_MODES",
    "UNSEEN_RULES",
    "OBSTACLE_DISTANCES",
    "KINEMATICS",
    "TIMINGS",
    "PLANNERS",
    "DEFAULT_PLANNERS",
    "REFUSED_PLANNERS",
]

UNSEEN_RULES = ("auto", "traversable", "airborne")
SEGMENTATION_MODES = ("whole-map", "per-scan", "single-plane", "csf", "patchwork++", "smrf")
BRIDGE_RULES = ("object", "ground")  # what the whole-map segmenter makes of a bridge deck
OBSTACLE_DISTANCES = ("points", "cells")
#: ``planner.kinematics``: the paper's graph A* (``none``) or the kinematic A* whose path
#: keeps the vehicle's turning radius (forward arcs; ``dubins`` and ``reeds-shepp`` name the
#: OMPL state space the sampling planners then use, :mod:`ompl_tactical.ompl_plugin.problem`).
KINEMATICS = ("none", "dubins", "reeds-shepp")
#: ``speed.timing``: toppra under the acceleration limits (default) or the paper's constant speed per segment.
TIMINGS = ("toppra", "paper")
#: Planner names the OMPL plugin accepts (``TerrainProblem.make_planner``): our A*
#: (``astar``, ``astar_shortcut``) and OMPL's geometric planners by class name.
PLANNERS = ("astar", "astar_shortcut", "RRTstar", "InformedRRTstar", "BITstar", "FMT", "RRTConnect")
#: Planners refused everywhere, with the reason (a library call would hang, not fail).
REFUSED_PLANNERS = {name: ("PRM and PRM* deadlock with Python callbacks in OMPL 2.0.1's bindings (PRM's second "
                           "thread holds its graph mutex and waits for the GIL the planning thread holds)")
                    for name in ("PRM", "PRMstar", "LazyPRM", "LazyPRMstar")}
REFUSED_PLANNERS["AORRTC"] = ("inside ompl.tools.Benchmark it calls the goal region's distanceGoal with a "
                              "SpaceInformation in place of a state (OMPL 2.0.1's bindings): a TypeError on a "
                              "small field, a segmentation fault on the built-in world")
#: The benchmark's default planners. PRM/PRM* are left out: with Python callbacks they
#: deadlock (PRM's second thread holds the graph mutex and waits for the GIL).
DEFAULT_PLANNERS = ("astar", "astar_shortcut", "RRTstar", "InformedRRTstar", "BITstar", "FMT")


def _require(cond: bool, name: str, expected: str, value: Any) -> None:
    if not cond:
        raise ConfigError(f"`{name}` must be {expected}, got {value!r}")


def _positive(obj: Any, *names: str) -> None:
    for n in names:
        v = getattr(obj, n)
        _require(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, n, "> 0", v)


@dataclass(frozen=True)
class VehicleConfig:
    """The UGV's box and limits; the voxel map's resolution follows from it (eq. 1).

    ``min_turn_radius_m`` is the tightest turn the vehicle drives (centre line);
    ``max_steering_deg`` (optional) its front-wheel steering limit: with the wheelbase
    ``attitude.wheelbase_m`` (L), a bicycle model turns no tighter than L / tan(max
    steering), so the two must agree (:class:`TacticalConfig` checks it).
    """

    length_m: float = 3.0
    width_m: float = 2.0
    height_m: float = 1.8
    max_slope_deg: float = 30.0
    ground_clearance_m: float = 0.25
    min_turn_radius_m: float = 4.0
    max_steering_deg: float | None = None

    def __post_init__(self) -> None:
        _positive(self, "length_m", "width_m", "height_m", "ground_clearance_m", "min_turn_radius_m")
        if self.max_steering_deg is not None:
            _require(isinstance(self.max_steering_deg, (int, float)) and 0 < self.max_steering_deg < 90,
                     "max_steering_deg", "in (0, 90) degrees (or null: from the turning radius)",
                     self.max_steering_deg)
        _require(0 < self.max_slope_deg < 90, "max_slope_deg", "in (0, 90)", self.max_slope_deg)
        _require(
            self.ground_clearance_m < self.height_m,
            "ground_clearance_m",
            f"below height_m ({self.height_m})",
            self.ground_clearance_m,
        )


@dataclass(frozen=True)
class CSFConfig:
    """The cloth simulation filter (Zhang et al. 2016), mode ``csf``; needs the ``csf`` extra.

    Lengths in metres (the cloud is in metres when it reaches the filter); the
    defaults are the ``cloth-simulation-filter`` package's, but for the cloth
    resolution, set to 1 m.
    """

    cloth_resolution_m: float = 1.0
    rigidness: int = 3
    class_threshold_m: float = 0.5
    time_step: float = 0.65
    iterations: int = 500
    slope_smooth: bool = False

    def __post_init__(self) -> None:
        _positive(self, "cloth_resolution_m", "class_threshold_m", "time_step")
        _require(self.rigidness in (1, 2, 3), "rigidness", "1, 2 or 3 (3 for flat terrain)", self.rigidness)
        _require(isinstance(self.iterations, int) and self.iterations >= 1, "iterations", "an integer >= 1",
                 self.iterations)


@dataclass(frozen=True)
class SMRFConfig:
    """The simple morphological filter (Pingel et al. 2013), mode ``smrf``; needs the ``smrf``
    extra (pysmrf). The defaults are PDAL's ``filters.smrf``: 1 m cells, a window growing to
    18 m, slope 0.15, elevation threshold 0.5 m and scalar 1.25 (lengths in metres: the cloud
    is in metres when it reaches the filter)."""

    cell_m: float = 1.0
    window_m: float = 18.0
    slope: float = 0.15
    threshold_m: float = 0.5
    scalar: float = 1.25

    def __post_init__(self) -> None:
        _positive(self, "cell_m", "window_m", "slope", "threshold_m")
        _require(isinstance(self.scalar, (int, float)) and self.scalar >= 0, "scalar", ">= 0", self.scalar)
        _require(self.window_m >= self.cell_m, "window_m", f">= cell_m ({self.cell_m})", self.window_m)


@dataclass(frozen=True)
class PatchworkConfig:
    """Patchwork++ (Lee et al. 2022), mode ``patchwork++``; needs the ``patchwork`` extra.

    It segments one vehicle-mounted LiDAR scan at a time, in the sensor frame J, so it
    needs the cloud's scan ids and poses (like ``per-scan``); ``sensor_height_m`` is the
    sensor's height above the ground.
    """

    sensor_height_m: float = 1.9
    min_range_m: float = 0.5
    max_range_m: float = 100.0

    def __post_init__(self) -> None:
        _positive(self, "sensor_height_m", "max_range_m")
        _require(0 <= self.min_range_m < self.max_range_m, "min_range_m",
                 f"in [0, max_range_m ({self.max_range_m}))", self.min_range_m)


@dataclass(frozen=True)
class SegmentationConfig:
    r"""RANSAC terrain/obstacle segmentation (Algorithm 1) and the whole-map ground filter.

    ``distance_threshold_m`` is the paper's :math:`\epsilon`, ``cone_angle_deg`` its
    :math:`\epsilon_\phi`; ``iterations`` is the number of plane hypotheses per tile
    (whole-map) or per scan (per-scan, single-plane). The whole-map fields are explained
    in :mod:`ompl_tactical.terrain.segmentation`.
    """

    mode: str = "whole-map"
    distance_threshold_m: float = 0.3
    cone_angle_deg: float = 40.0
    iterations: int = 64
    tile_size_m: float = 8.0
    min_tile_points: int = 12
    below_penalty: float = 4.0
    cell_m: float = 1.0
    max_window_m: float = 18.0
    opening_slope: float = 0.15
    slope_gain: float = 0.3
    max_step_m: float = 1.5
    max_building_m: float = 120.0
    low_outlier_m: float = 1.0
    bridges: str = "object"
    provisional_threshold_m: float = 0.5
    provisional_slope_scalar: float = 1.25
    threshold_m: float = 0.3
    threshold_slope_scalar: float = 0.5
    foot_cell_m: float = 0.5
    foot_height_m: float = 1.2
    foot_min_points: int = 2
    face_grade: float = 1.4
    crest_grade: float = 1.0
    csf: CSFConfig = field(default_factory=CSFConfig)
    patchwork: PatchworkConfig = field(default_factory=PatchworkConfig)
    smrf: SMRFConfig = field(default_factory=SMRFConfig)

    def __post_init__(self) -> None:
        _require(self.mode in SEGMENTATION_MODES, "mode", f"one of {SEGMENTATION_MODES}", self.mode)
        _positive(self, "distance_threshold_m", "tile_size_m", "cell_m", "max_window_m", "opening_slope",
                  "max_step_m", "max_building_m", "provisional_threshold_m", "threshold_m")
        _require(0 < self.cone_angle_deg < 90, "cone_angle_deg", "in (0, 90)", self.cone_angle_deg)
        _require(isinstance(self.iterations, int) and 1 <= self.iterations <= 10_000, "iterations",
                 "an integer in [1, 10000] (plane hypotheses per tile or scan)", self.iterations)
        _require(isinstance(self.min_tile_points, int) and self.min_tile_points >= 3,
                 "min_tile_points", "an integer >= 3", self.min_tile_points)
        for name in ("below_penalty", "slope_gain", "low_outlier_m", "provisional_slope_scalar",
                     "threshold_slope_scalar", "foot_cell_m", "face_grade", "crest_grade"):
            _require(getattr(self, name) >= 0, name, ">= 0", getattr(self, name))
        _require(self.bridges in BRIDGE_RULES, "bridges", f"one of {BRIDGE_RULES}", self.bridges)
        _require(self.max_window_m >= self.cell_m, "max_window_m", f">= cell_m ({self.cell_m:g})",
                 self.max_window_m)


@dataclass(frozen=True)
class TerrainConfig:
    """Voxel map (eq. 1), Delaunay refinement and the obstacle distance field.

    ``cell_size_m`` of ``None`` means half the vehicle's width, so that the vehicle's
    footprint always spans at least two cells across. ``unseen`` says what a cell
    without returns is (``traversable``: not seen yet, the paper's rule; ``airborne``:
    inside an airborne survey's footprint it was seen and is blocked unless within
    ``gap_fill_m`` of a terrain return, and so is every cell where fewer than
    ``min_return_share`` of the cells around returned anything, as over water;
    ``auto``: airborne for LAS/LAZ input); see
    :mod:`ompl_tactical.terrain.voxel_map`. ``obstacle_distance`` is what kappa's
    :math:`d_2` is on the traversability layer: ``points``, the 3-D distance from the
    ground at each cell centre to the nearest obstacle point (default), or ``cells``,
    the distance to the nearest blocked cell, as the online map measures it (see
    :mod:`ompl_tactical.terrain.traversability`).
    """

    cell_size_m: float | None = None
    obstacle_distance: str = "points"
    obstacle_distance_cap_m: float = 50.0
    obstacle_voxel_m: float = 0.25
    unseen: str = "auto"
    gap_fill_m: float = 2.0
    min_return_share: float = 0.15

    def __post_init__(self) -> None:
        if self.cell_size_m is not None:
            _positive(self, "cell_size_m")
        _positive(self, "obstacle_distance_cap_m", "obstacle_voxel_m")
        _require(self.unseen in UNSEEN_RULES, "unseen", f"one of {UNSEEN_RULES}", self.unseen)
        _require(self.obstacle_distance in OBSTACLE_DISTANCES, "obstacle_distance", f"one of {OBSTACLE_DISTANCES}",
                 self.obstacle_distance)
        _require(isinstance(self.gap_fill_m, (int, float)) and self.gap_fill_m >= 0, "gap_fill_m", ">= 0",
                 self.gap_fill_m)
        _require(isinstance(self.min_return_share, (int, float)) and 0 <= self.min_return_share <= 1,
                 "min_return_share", "in [0, 1]", self.min_return_share)


@dataclass(frozen=True)
class LidarConfig:
    """A spinning multi-beam LiDAR (VLP-16-like by default)."""

    channels: int = 16
    vertical_fov_deg: tuple[float, float] = (-15.0, 15.0)
    horizontal_resolution_deg: float = 0.5
    max_range_m: float = 100.0
    min_range_m: float = 0.5
    range_noise_m: float = 0.02
    mount_height_m: float = 1.9

    def __post_init__(self) -> None:
        _require(isinstance(self.channels, int) and self.channels >= 1, "channels", "an integer >= 1",
                 self.channels)
        lo, hi = self.vertical_fov_deg
        _require(-90 <= lo < hi <= 90, "vertical_fov_deg", "(low, high) within [-90, 90]",
                 self.vertical_fov_deg)
        _positive(self, "horizontal_resolution_deg", "max_range_m", "min_range_m", "mount_height_m")
        _require(self.min_range_m < self.max_range_m, "min_range_m", "below max_range_m",
                 self.min_range_m)
        _require(self.range_noise_m >= 0, "range_noise_m", ">= 0", self.range_noise_m)


@dataclass(frozen=True)
class DepthCameraConfig:
    """A forward-looking stereo depth camera (RealSense-like): noise grows as range squared."""

    width_px: int = 80
    height_px: int = 50
    horizontal_fov_deg: float = 87.0
    vertical_fov_deg: float = 58.0
    max_range_m: float = 8.0
    min_range_m: float = 0.3
    noise_coefficient_per_m: float = 0.0015
    mount_height_m: float = 1.2
    pitch_down_deg: float = 12.0

    def __post_init__(self) -> None:
        _positive(self, "width_px", "height_px", "horizontal_fov_deg", "vertical_fov_deg",
                  "max_range_m", "min_range_m", "mount_height_m")
        _require(self.min_range_m < self.max_range_m, "min_range_m", "below max_range_m",
                 self.min_range_m)
        _require(self.noise_coefficient_per_m >= 0, "noise_coefficient_per_m", ">= 0",
                 self.noise_coefficient_per_m)


@dataclass(frozen=True)
class WorldConfig:
    """The built-in procedural world (Section V's 500 m x 500 m off-road map)."""

    seed: int = 0
    size_m: float = 500.0
    start_xy_m: tuple[float, float] = (60.0, 150.0)
    goal_offset_m: tuple[float, float] = (376.0, 184.0)
    goal_radius_m: float = 5.0
    drive_line_spacing_m: float = 55.0
    scan_spacing_m: float = 20.0
    lidar: LidarConfig = field(default_factory=LidarConfig)
    camera: DepthCameraConfig = field(default_factory=DepthCameraConfig)

    def __post_init__(self) -> None:
        _require(isinstance(self.seed, int) and self.seed >= 0, "seed", "an integer >= 0", self.seed)
        _require(100 <= self.size_m <= 2000, "size_m",
                 "in [100, 2000] (the world is sensed scan by scan: 2 km is ~30 M points)", self.size_m)
        _positive(self, "goal_radius_m", "drive_line_spacing_m", "scan_spacing_m")
        gx = self.start_xy_m[0] + self.goal_offset_m[0]
        gy = self.start_xy_m[1] + self.goal_offset_m[1]
        for name, (x, y) in (("start_xy_m", self.start_xy_m), ("goal_offset_m", (gx, gy))):
            _require(0 <= x <= self.size_m and 0 <= y <= self.size_m, name,
                     f"inside the {self.size_m} m world", (x, y))

    @property
    def goal_xy_m(self) -> tuple[float, float]:
        return (self.start_xy_m[0] + self.goal_offset_m[0], self.start_xy_m[1] + self.goal_offset_m[1])


@dataclass(frozen=True)
class PlannerConfig:
    r"""Tactical A* (Section II-C): kappa's parameters (eq. 5) and the goal set.

    ``mu1 > 0``, ``mu3 > 0``, ``0 <= mu2 <= 1``. With ``mu2 = 1`` kappa's minimum is 0
    and the heuristic (eq. 4) vanishes: allowed, but the search degrades to Dijkstra's
    and a warning is logged.

    ``snap_radius_m``: a start that is no valid node (on a roof, in a tree, too close to
    a wall) moves to the nearest valid node within this distance; a goal disk holding
    no valid node is recentred on the nearest valid node within its radius plus this
    distance. Farther than that, planning fails with a message that says why.
    """

    mu1: float = 2.0
    mu2: float = 0.0
    mu3: float = 2.0
    goal_radius_m: float = 5.0
    snap_radius_m: float = 5.0
    footprint_margin_m: float = 0.0
    waypoint_tolerance_m: float = 0.3
    max_waypoint_spacing_m: float = 8.0
    kinematics: str = "dubins"
    turn_radius_margin: float = 0.15
    primitive_length_m: float = 2.0
    mu4: float = 0.0

    def __post_init__(self) -> None:
        _positive(self, "mu1", "mu3", "goal_radius_m", "waypoint_tolerance_m", "max_waypoint_spacing_m",
                  "primitive_length_m")
        _require(self.kinematics in KINEMATICS, "kinematics", " | ".join(KINEMATICS), self.kinematics)
        _require(isinstance(self.mu4, (int, float)) and math.isfinite(self.mu4) and self.mu4 >= 0, "mu4",
                 "a finite number >= 0 (the weight of the visibility prior; 0 = the paper's cost)", self.mu4)
        _require(isinstance(self.turn_radius_margin, (int, float)) and 0 <= self.turn_radius_margin <= 1,
                 "turn_radius_margin", "in [0, 1]", self.turn_radius_margin)
        _require(isinstance(self.mu2, (int, float)) and 0.0 <= self.mu2 <= 1.0, "mu2", "in [0, 1]",
                 self.mu2)
        _require(self.snap_radius_m >= 0, "snap_radius_m", ">= 0", self.snap_radius_m)
        _require(self.footprint_margin_m >= 0, "footprint_margin_m", ">= 0", self.footprint_margin_m)


@dataclass(frozen=True)
class SpeedConfig:
    """Speed along the trajectory (eq. 17): V = sat(eta * d2, Vmin, Vmax)."""

    eta_per_s: float = 0.5
    v_min_mps: float = 1.0
    v_max_mps: float = 5.0
    timing: str = "toppra"
    a_long_max_mps2: float = 1.5
    a_lat_max_mps2: float = 2.0

    def __post_init__(self) -> None:
        _positive(self, "eta_per_s", "v_min_mps", "v_max_mps", "a_long_max_mps2", "a_lat_max_mps2")
        _require(self.v_max_mps >= self.v_min_mps, "v_max_mps", f">= v_min_mps ({self.v_min_mps})",
                 self.v_max_mps)
        _require(self.timing in TIMINGS, "timing", "'toppra' or 'paper'", self.timing)


@dataclass(frozen=True)
class AttitudeConfig:
    """Attitude along the trajectory (Section IV)."""

    frame: str = "rmf"
    wheelbase_m: float = 2.0
    sample_dt_s: float = 0.05

    def __post_init__(self) -> None:
        _require(self.frame in ("rmf", "frenet", "terrain"), "frame", "'rmf', 'frenet' or 'terrain'",
                 self.frame)
        _positive(self, "wheelbase_m", "sample_dt_s")


@dataclass(frozen=True)
class ExposureConfig:
    """Exposure of a path to observers (a tactical measure beyond length and distance), and
    the threat model the planner's visibility prior assumes.

    ``observers`` observers stand at seeded random open positions of the true world
    (``min_clearance_m`` from any obstacle), eyes ``eye_height_m`` above the ground. A
    path point (``target_height_m`` above the ground, every ``sample_step_m``) is seen by
    an observer within ``range_m`` when the line of sight through the world's mesh is
    clear. ``threat`` says where observers stand: ``uniform`` (any open spot alike) or
    ``vantage`` (among ``candidates`` open spots, with probability proportional to the
    square of each one's viewshed: observation posts on key terrain). The evaluation draws
    with ``seed``; the planner's prior (:mod:`ompl_tactical.terrain.visibility`) draws
    ``prior_candidates`` open spots of its own with ``prior_seed`` and never sees the
    evaluation's, sweeping their viewsheds on cells of ``prior_cell_m`` (blocks of the map's).
    """

    observers: int = 50
    range_m: float = 100.0
    eye_height_m: float = 1.7
    target_height_m: float = 1.0
    sample_step_m: float = 1.0
    min_clearance_m: float = 3.0
    seed: int = 0
    threat: str = "uniform"
    candidates: int = 400
    prior_candidates: int = 800
    prior_seed: int = 1
    prior_cell_m: float = 2.0

    def __post_init__(self) -> None:
        _require(isinstance(self.observers, int) and self.observers >= 1, "observers", "an integer >= 1",
                 self.observers)
        _require(self.threat in THREATS, "threat", " | ".join(THREATS), self.threat)
        for name in ("candidates", "prior_candidates"):
            _require(isinstance(getattr(self, name), int) and 1 <= getattr(self, name) <= 100_000, name,
                     "an integer in [1, 100000]", getattr(self, name))
        _require(isinstance(self.prior_seed, int) and self.prior_seed >= 0, "prior_seed", "an integer >= 0",
                 self.prior_seed)
        _positive(self, "range_m", "eye_height_m", "target_height_m", "sample_step_m", "prior_cell_m")
        _require(self.min_clearance_m >= 0, "min_clearance_m", ">= 0", self.min_clearance_m)
        _require(isinstance(self.seed, int), "seed", "an integer", self.seed)


@dataclass(frozen=True)
class GuidanceConfig:
    """The online loop (``ompl-tactical simulate``): scan, map, replan, drive, per cycle.

    ``cycle_s`` is the simulated time driven per cycle; ``segmentation`` the mode used on
    each scan in its sensor frame J (``single-plane``: one plane per scan, Algorithm 1 as
    written; ``whole-map``: the tiled version); only points within ``scan_range_m`` of
    the sensor are used (farther, one plane no longer follows the relief; the vehicle
    sees every place again as it comes closer); obstacle points occupy a cell when they
    rise ``obstacle_floor_m`` above the fused ground; ``clearance_margin_m`` is added to half
    the vehicle width for a cell to be a valid node (the grid clearance is measured to
    occupied cells, not to the obstacle surface). ``odometry_drift`` > 0 aligns the scans
    with a drifting pose estimate (a random walk of this many metres per metre driven,
    and a tenth of it in radians of heading), instead of the ground-truth pose. With
    ``planner.mu4`` > 0 the visibility prior of ``exposure``'s threat model is swept again over
    the whole map every ``prior_every`` cycles, on ``prior_cell_m`` cells from
    ``prior_candidates`` hypothetical observers (:mod:`ompl_tactical.guidance.online_prior`).
    """

    cycle_s: float = 2.0
    max_cycles: int = 400
    segmentation: str = "single-plane"
    scan_range_m: float = 40.0
    obstacle_floor_m: float = 0.3
    distance_cap_m: float = 20.0
    clearance_margin_m: float = 0.5
    odometry_drift: float = 0.0
    snapshot_every: int = 2
    prior_every: int = 5
    prior_cell_m: float = 2.0
    prior_candidates: int = 48

    def __post_init__(self) -> None:
        _positive(self, "cycle_s", "distance_cap_m", "scan_range_m", "obstacle_floor_m", "prior_cell_m")
        for name in ("prior_every", "prior_candidates"):
            value = getattr(self, name)
            _require(isinstance(value, int) and not isinstance(value, bool) and value >= 1, name, "an integer >= 1",
                     value)
        _require(isinstance(self.max_cycles, int) and self.max_cycles >= 1, "max_cycles", "an integer >= 1",
                 self.max_cycles)
        _require(self.segmentation in ("whole-map", "single-plane"), "segmentation",
                 "'whole-map' or 'single-plane'", self.segmentation)
        _require(self.clearance_margin_m >= 0, "clearance_margin_m", ">= 0", self.clearance_margin_m)
        _require(self.odometry_drift >= 0, "odometry_drift", ">= 0", self.odometry_drift)
        _require(isinstance(self.snapshot_every, int) and self.snapshot_every >= 1, "snapshot_every",
                 "an integer >= 1", self.snapshot_every)


@dataclass(frozen=True)
class TacticalConfig:
    """The whole configuration: one section per pipeline stage."""

    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    segmentation: SegmentationConfig = field(default_factory=SegmentationConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    speed: SpeedConfig = field(default_factory=SpeedConfig)
    attitude: AttitudeConfig = field(default_factory=AttitudeConfig)
    exposure: ExposureConfig = field(default_factory=ExposureConfig)
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    name: str = ""

    def __post_init__(self) -> None:
        v = self.vehicle
        if v.max_steering_deg is not None:
            tightest = self.attitude.wheelbase_m / math.tan(math.radians(v.max_steering_deg))
            if v.min_turn_radius_m < tightest - 1e-9:
                raise ConfigError(
                    f"`vehicle.min_turn_radius_m` ({v.min_turn_radius_m:g} m) is tighter than the steering allows: "
                    f"attitude.wheelbase_m = {self.attitude.wheelbase_m:g} m and vehicle.max_steering_deg = "
                    f"{v.max_steering_deg:g} turn no tighter than {tightest:.3g} m")

    @property
    def max_steering_deg(self) -> float:
        """The steering limit: the configured one, else that of the turning radius (atan(L / R))."""
        if self.vehicle.max_steering_deg is not None:
            return float(self.vehicle.max_steering_deg)
        return math.degrees(math.atan(self.attitude.wheelbase_m / self.vehicle.min_turn_radius_m))

    @property
    def planning_radius_m(self) -> float:
        """:func:`planning_radius` of this configuration."""
        return planning_radius(self.vehicle, self.planner)

    @property
    def cell_size_m(self) -> float:
        """The voxel map's resolution: the configured one, else half the vehicle width."""
        if self.terrain.cell_size_m is not None:
            return float(self.terrain.cell_size_m)
        return self.vehicle.width_m / 2.0


def planning_radius(vehicle: VehicleConfig, planner: PlannerConfig) -> float:
    """The radius the kinematic planners turn at: the vehicle's ``min_turn_radius_m``, enlarged
    by ``planner.turn_radius_margin`` so the C2 spline through the plan keeps the vehicle's."""
    return vehicle.min_turn_radius_m * (1.0 + planner.turn_radius_margin)


def _coerce(value: Any, tp: Any, path: str) -> Any:
    """Convert a YAML value to the annotated type ``tp``, or raise naming ``path``."""
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"`{path}` must be a mapping, got {value!r}")
        return _build(tp, value, path)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(value, inner[0], path)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise ConfigError(f"`{path}` must be a list of {len(args)} numbers, got {value!r}")
        return tuple(_coerce(v, a, f"{path}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if tp is float:
        if isinstance(value, str):  # YAML 1.1 reads 1e9 (no dot) as a string
            try:
                value = float(value)
            except ValueError:
                raise ConfigError(f"`{path}` must be a number, got {value!r}") from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"`{path}` must be a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"`{path}` must be an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"`{path}` must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"`{path}` must be a string, got {value!r}")
        return value
    raise ConfigError(f"`{path}`: unsupported field type {tp!r}")  # pragma: no cover


# fields of earlier versions, and what replaced them
_RETIRED_FIELDS = {
    "segmentation.refine_threshold_m": "renamed `segmentation.threshold_m` (the final terrain band)",
    "segmentation.refine_cell_m": "renamed `segmentation.cell_m` (the lowest-surface grid)",
    "segmentation.cell_step_m": "retired with the tiled-plane segmenter; the progressive opening "
                                "(`opening_slope`, `max_window_m`) finds bumps now",
}


def _build(cls: type, data: dict, prefix: str) -> Any:
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls) if f.init}
    for key in data:
        if key not in known:
            name = f"{prefix}.{key}" if prefix else str(key)
            if name in _RETIRED_FIELDS:
                raise ConfigError(f"unknown field `{name}`: {_RETIRED_FIELDS[name]}")
            raise ConfigError(f"unknown field `{name}` (expected one of: {', '.join(sorted(known))})")
    kwargs = {}
    for key, value in data.items():
        name = f"{prefix}.{key}" if prefix else key
        kwargs[key] = _coerce(value, hints[key], name)
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        msg = str(exc)
        if prefix and msg.startswith("`"):
            msg = f"`{prefix}." + msg[1:]
        raise ConfigError(msg) from None


def config_from_dict(data: dict | None, source: str = "<dict>") -> TacticalConfig:
    """Build a validated :class:`TacticalConfig` from a nested mapping."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of sections, got {type(data).__name__}")
    try:
        return _build(TacticalConfig, data, "")
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


#: The packaged default configuration (every field with its default), also ``configs/default.yaml``.
DEFAULT_CONFIG_PATH = Path(__file__).with_name("configs") / "default.yaml"
#: The packaged mission files (Table I and the presets), also ``configs/missions``.
MISSIONS_DIR = Path(__file__).with_name("configs") / "missions"


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_config(path: str | Path | None = None, base: TacticalConfig | None = None) -> TacticalConfig:
    """Load and validate a YAML configuration; ``None`` gives the defaults (or ``base``).

    The file's fields override ``base`` (default: the built-in defaults), section by
    section, so a mission file can be laid over a configuration. The packaged default
    file is :data:`DEFAULT_CONFIG_PATH` (``load_config(DEFAULT_CONFIG_PATH)`` equals
    ``load_config()``).
    """
    if path is None:
        return base if base is not None else TacticalConfig()
    import yaml

    from ._yaml import load_yaml

    if not isinstance(path, (str, Path)):
        raise ConfigError(f"`path` must be a file path, got {path!r}")
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: configuration file not found")
    try:
        data = load_yaml(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a text (UTF-8) YAML file (byte {exc.start})") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the configuration ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if base is not None and isinstance(data, dict):
        data = _merge(dataclasses.asdict(base), data)
    return config_from_dict(data, str(path))
