"""The pipeline stages strung together, as the CLI and the benchmarks use them.

Cloud -> segmentation (Algorithm 1) -> terrain map (eq. 1, Delaunay, incenters,
d2) -> planner (eqs. 2-5) -> per-mission summaries.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .config import TacticalConfig
from .errors import TacticalError
from .planning import PlanResult, TacticalCost, TacticalPlanner
from .pointcloud.cloud import PointCloud
from .terrain import TerrainMap, build_terrain_map, segment_cloud
from .trajectory import Trajectory, build_trajectory

__all__ = ["plan", "TerrainStage", "terrain_from_cloud", "mission_summary", "plan_missions", "trajectory_for",
           "trajectory_summary", "attach_visibility_prior", "cloud_labels"]


@dataclass(eq=False)
class TerrainStage:
    """The labels of a cloud, its terrain map and the seconds each took."""

    labels: np.ndarray
    tmap: TerrainMap
    segmentation_s: float
    terrain_s: float


def terrain_from_cloud(cloud: PointCloud, config: TacticalConfig, seed: int = 0, mode: str | None = None,
                       ground_truth: bool = False, on_stage=None) -> TerrainStage:
    """Segment ``cloud`` (or take its own labels) and build its terrain map; ``on_stage(name)``,
    when given, is told as each stage begins ("segment", "terrain map")."""
    on_stage = on_stage or (lambda _name: None)
    t0 = time.perf_counter()
    on_stage("segment")
    labels = cloud_labels(cloud, config, seed, mode, ground_truth)
    t1 = time.perf_counter()
    on_stage("terrain map")
    tmap = build_terrain_map(cloud, labels, config)
    return TerrainStage(labels, tmap, t1 - t0, time.perf_counter() - t1)


def cloud_labels(cloud: PointCloud, config: TacticalConfig, seed: int = 0, mode: str | None = None,
                 ground_truth: bool = False) -> np.ndarray:
    """(N,) int8 labels of ``cloud``: segmented (``mode``, else the config's), or with
    ``ground_truth`` its own."""
    if ground_truth:
        if not cloud.has_labels:
            raise TacticalError(f"{cloud.source}: --ground-truth needs a labelled cloud; this one has no labels")
        return cloud.labels
    return segment_cloud(cloud, config.segmentation, seed=seed, mode=mode)


def attach_visibility_prior(layer, points: np.ndarray, config: TacticalConfig, progress: bool = False,
                            cache_dir=None):
    """Compute the visibility prior of ``config.exposure``'s threat model on ``layer`` (its grid,
    ground and valid cells) against the 2.5-D maximum-height surface of ``points`` (the whole
    cloud: terrain, roofs and crowns), attach it (``layer.set_visibility``) and return it
    (:class:`~ompl_tactical.terrain.visibility.VisibilityPrior`: seconds, rays per second).

    ``cache_dir`` (a saved map's ``visibility/``: the map and its points fixed) keeps each
    threat model's prior as ``<key>.npy`` + ``<key>.json``, the key a hash of the model's fields;
    a cached prior is read back (``seconds`` 0, ``cached`` True) instead of swept again. A cache
    that cannot be written is a warning, not an error."""
    import hashlib
    import json
    from pathlib import Path

    from .terrain.visibility import (
        VisibilityPrior,
        layer_ground,
        max_height_surface,
        visibility_prior,
    )

    e = config.exposure
    model = {k: getattr(e, k) for k in ("threat", "observers", "range_m", "eye_height_m", "target_height_m",
                                         "min_clearance_m", "prior_candidates", "prior_seed", "prior_cell_m")}
    path = None
    if cache_dir is not None:
        key = hashlib.sha256(json.dumps(dict(model, grid=list(layer.grid.shape)), sort_keys=True).encode()).hexdigest()
        path = Path(cache_dir) / f"{key[:20]}.npy"
        meta_path = path.with_suffix(".json")
        if path.is_file() and meta_path.is_file():
            try:
                prob = np.load(path, allow_pickle=False)
                meta = json.loads(meta_path.read_text())
                if prob.shape == layer.grid.shape and meta.get("model") == json.loads(json.dumps(model)):
                    prior = VisibilityPrior(prob, **{k: meta["prior"][k] for k in (
                        "threat", "observers", "candidates", "seed", "range_m", "rays_per_s")}, seconds=0.0,
                        cached=True)
                    layer.set_visibility(prior.probability)
                    return prior
            except (OSError, ValueError, KeyError, TypeError):
                pass  # a damaged cache entry: computed again below, and rewritten
    surface = max_height_surface(points, layer.grid, layer_ground(layer))
    prior = visibility_prior(layer, surface, config.exposure)
    layer.set_visibility(prior.probability)
    if path is not None:
        from ._atomic import atomic_path

        try:
            with atomic_path(path) as tmp:
                np.save(tmp, prior.probability, allow_pickle=False)
            with atomic_path(path.with_suffix(".json")) as tmp:
                tmp.write_text(json.dumps({"model": model, "prior": {
                    k: getattr(prior, k) for k in ("threat", "observers", "candidates", "seed", "range_m", "seconds",
                                                   "rays_per_s")}}, indent=1))
        except OSError as exc:
            import warnings

            warnings.warn(f"the visibility prior could not be cached in {cache_dir} ({exc}); it is recomputed next "
                          "time", stacklevel=2)
    return prior


def mission_summary(name: str, cost: TacticalCost, result: PlanResult) -> dict:
    """The per-mission record of ``summary.json``."""
    m = result.metrics
    return {
        "name": name,
        "mu1": cost.mu1,
        "mu2": cost.mu2,
        "mu3": cost.mu3,
        "mu4": cost.mu4,
        "reached_goal": result.reached_goal,
        "path_length_m": None if m is None else round(m.path_length_m, 3),
        "mean_obstacle_distance_m": None if m is None else round(m.mean_obstacle_distance_m, 3),
        "share_within_3m": None if m is None else round(m.share_within_3m, 4),
        "planning_time_s": round(result.planning_time_s, 4),
        "expanded_nodes": result.expanded_nodes,
        "cost": None if not result else round(result.cost, 3),
        "waypoints": int(len(result.waypoints)),
    }


def plan_missions(planner: TacticalPlanner, missions: dict[str, TacticalConfig], start_xy, goal_xy,
                  goal_radius_m: float) -> list[tuple[str, TacticalCost, PlanResult]]:
    """Plan every mission on one planner (one graph, per-mission kappa and heuristic)."""
    out = []
    for name, cfg in missions.items():
        cost = TacticalCost.from_config(cfg.planner)
        out.append((name, cost, planner.plan(start_xy, goal_xy, goal_radius_m, cost)))
    return out


def trajectory_for(result: PlanResult, tmap: TerrainMap, config: TacticalConfig, timing: str | None = None,
                   layer=None) -> Trajectory:
    """The reference trajectory (Sections III-IV) along a plan's waypoints.

    With the planner's traversability ``layer``, the trajectory is checked like the path
    and refined where it fails (:func:`~ompl_tactical.trajectory.corridor.fit_trajectory`;
    a kinematic plan's trajectory also keeps ``vehicle.min_turn_radius_m``), or a
    :class:`~ompl_tactical.errors.TrajectoryError` says where it cannot be.
    """
    if layer is None:
        return build_trajectory(result.reference_waypoints, tmap.distance, config.speed, config.attitude,
                                terrain_normal=tmap.mesh.normal_at, timing=timing)
    return _fitted(result, tmap, config, layer, timing).trajectory


def _fitted(result: PlanResult, tmap: TerrainMap, config: TacticalConfig, layer, timing: str | None = None):
    from .trajectory.corridor import fit_trajectory

    knots = result.reference if len(result.reference) else np.arange(len(result.waypoints))
    kinematic = result.kinematics != "none"
    return fit_trajectory(result.waypoints, knots, layer, tmap.distance, config.speed, config.attitude,
                          terrain_normal=tmap.mesh.normal_at, timing=timing,
                          min_turn_radius_m=config.vehicle.min_turn_radius_m if kinematic else None,
                          end_headings=result.end_headings if kinematic else None,
                          strict=kinematic)


def trajectory_summary(result: PlanResult, tmap: TerrainMap, config: TacticalConfig, layer=None
                       ) -> tuple[Trajectory, dict]:
    """The configured trajectory and the summary fields of both timings, side by side.

    With the planner's traversability ``layer``, the trajectory is checked and refined
    (:func:`trajectory_for`) and the fields add its drivability measures
    (:func:`~ompl_tactical.trajectory.drivability.drivability`: ``min_clearance_m``,
    ``max_curvature_per_m``, ``max_lateral_accel_mps2``, ``max_long_accel_mps2``,
    ``max_steering_deg``, ...), those of the configured timing also at the top level.
    """
    other_name = "toppra" if config.speed.timing == "paper" else "paper"
    if layer is None:
        chosen = trajectory_for(result, tmap, config)
        other = trajectory_for(result, tmap, config, timing=other_name)
    else:
        fitted = _fitted(result, tmap, config, layer)
        chosen = fitted.trajectory
        other = build_trajectory(result.waypoints[fitted.knots], tmap.distance, config.speed, config.attitude,
                                 terrain_normal=tmap.mesh.normal_at, timing=other_name,
                                 end_headings=result.end_headings)
    s = chosen.summary()
    fields = {k: s[k] for k in ("duration_s", "max_speed_mps", "min_speed_mps", "max_accel_mps2")}
    fields["timing"] = s["timing"]
    fields["timings"] = {s["timing"]: s, other_name: other.summary()}
    if layer is not None:
        from .trajectory.drivability import drivability

        d = drivability(chosen, layer, tmap.voxels.blocked)
        fields.update({k: d[k] for k in ("min_clearance_m", "max_curvature_per_m", "max_lateral_accel_mps2",
                                         "max_long_accel_mps2", "max_steering_deg")})
        fields["drivability"] = d
        fields["trajectory_knots"] = int(len(fitted.knots))
        fields["trajectory_refinements"] = fitted.rounds
        fields["timings"][other_name]["drivability"] = drivability(other, layer, tmap.voxels.blocked)
    return chosen, fields


def plan(cloud: PointCloud | str, start_xy, goal_xy, mission: str = "mission1", config: TacticalConfig | None = None,
         goal_radius_m: float | None = None, seed: int = 0) -> PlanResult:
    """One tactical plan from a cloud: segment, build the terrain map, A* (eqs. 2-5).

    ``cloud`` is a :class:`PointCloud`, a file path (read with :func:`read_cloud`) or a saved
    map's directory (``ompl-tactical terrain --out DIR``, :func:`~ompl_tactical.saved_map.load_saved_map`:
    no segmentation or map building); ``start_xy``, ``goal_xy`` and ``goal_radius_m`` are in the
    cloud's local metric frame (``cloud.from_native``, or the saved map's ``frame.to_local``,
    converts from the file's frame and units). ``mission`` is a mission name or YAML file laid
    over ``config``. Returns the :class:`PlanResult` (check ``bool(result)`` or call
    ``result.raise_for_status()``).
    """
    from .planning import mission_config
    from .saved_map import is_saved_map, load_saved_map

    if not isinstance(cloud, PointCloud) and is_saved_map(cloud):
        cfg = mission_config(mission, config)
        saved = load_saved_map(cloud, cfg)
        planner = saved.planner
        if cfg.planner.mu4 > 0:
            attach_visibility_prior(planner.layer, saved.tmap.surface_points(), cfg,
                                    cache_dir=saved.directory / "visibility")
        return planner.plan(start_xy, goal_xy, goal_radius_m, TacticalCost.from_config(cfg.planner))
    if not isinstance(cloud, PointCloud):
        from .pointcloud import read_cloud

        cloud = read_cloud(cloud)
    cfg = mission_config(mission, config)
    stage = terrain_from_cloud(cloud, cfg, seed)
    planner = TacticalPlanner(stage.tmap, cfg.vehicle, cfg.planner)
    if cfg.planner.mu4 > 0:
        attach_visibility_prior(planner.layer, cloud.points, cfg)
    return planner.plan(start_xy, goal_xy, goal_radius_m, TacticalCost.from_config(cfg.planner))
