"""``ompl-tactical plan``: one tactical path on a cloud (A*, eqs. 2-5), its trajectory and figures."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ..errors import TacticalError
from ._common import (
    endpoints,
    load,
    read,
    read_saved_map,
    saved_map_endpoints,
    say,
    say_notes,
    write_json,
    write_path_csv,
    writes_directory,
)

__all__ = ["run"]


def _work(args, out: Path) -> int:
    """Carry out ``plan``, writing into ``out``; returns the exit status."""
    from .._progress import StageBar
    from ..geo import OutputFrame, write_layers_geodata, write_mission_geodata
    from ..pipeline import (
        attach_visibility_prior,
        mission_summary,
        terrain_from_cloud,
        trajectory_summary,
    )
    from ..planning import TacticalCost, TacticalPlanner, mission_config
    from ..plots import plot_frames, plot_paths_3d, plot_paths_top
    from ..view.scene import write_scene

    config = mission_config(args.mission, load(args))
    cost = TacticalCost.from_config(config.planner)
    saved = read_saved_map(args, config)
    from ..planning import compile_astar

    if saved is not None:  # built once by `terrain`: no segmentation, no map, no graph to build
        world, frame, tmap, planner = None, saved.frame, saved.tmap, saved.planner
        source, seg_s, terrain_s = saved.source, 0.0, 0.0
        start, goal, radius = saved_map_endpoints(args, saved, config)
        compile_astar()
        prior_points = tmap.surface_points()
    else:
        with StageBar("plan", ["read", "segment", "terrain map", "layer and graph"]) as bar:
            bar.stage("read")
            cloud, world = read(args, config)
            say_notes(cloud)
            frame, source = OutputFrame.of_cloud(cloud), cloud.source
            start, goal, radius = endpoints(args, cloud, world, config)
            stage = terrain_from_cloud(cloud, config, args.seed, args.mode, args.ground_truth, on_stage=bar.stage)
            bar.stage("layer and graph")
            compile_astar()
            tmap, seg_s, terrain_s = stage.tmap, stage.segmentation_s, stage.terrain_s
            planner = TacticalPlanner(tmap, config.vehicle, config.planner)
        prior_points = cloud.points
    prior = None
    if cost.mu4 > 0:  # the covert term: the visibility prior of the threat model, from the cloud itself
        cache = None if saved is None else saved.directory / "visibility"  # a saved map keeps its priors
        prior = attach_visibility_prior(planner.layer, prior_points, config, cache_dir=cache)
        say(f"visibility prior ({prior.threat}, {prior.candidates} spots, {prior.range_m:g} m): " +
            (f"from the saved map's cache ({cache})" if prior.cached else
             f"{prior.seconds:.2f} s, {prior.rays_per_s:.3g} rays/s"))
    # the obstacle index (0.8 s on a 2 km map; the trajectory and the path's metrics query it) is
    # built in a thread while A* searches: both release the GIL; the block waits for it
    with ThreadPoolExecutor(max_workers=1) as pool:
        pool.submit(tmap.distance.prepare)
        result = planner.plan(start, goal, radius, cost).raise_for_status()
    if len(result.waypoints) < 2:
        d = float(np.hypot(*(np.asarray(start, float)[:2] - np.asarray(result.goal_xy or goal, float)[:2])))
        raise TacticalError(f"the start is already inside the goal disk ({d / frame.unit_scale:g} units from its "
                            f"centre, radius {radius / frame.unit_scale:g}): nothing to plan")
    write_path_csv(out / "path.csv", frame.to_native(result.waypoints))
    traj, tsum = trajectory_summary(result, tmap, config, planner.layer)
    traj.to_csv(out / "trajectory.csv", offset_m=frame.offset * frame.unit_scale)
    summary = mission_summary(config.name, cost, result)
    summary.update(tsum)
    summary.update(cloud=source, units_to_m=frame.unit_scale, start_snapped_m=round(result.start_snapped_m, 3),
                   goal_snapped_m=round(result.goal_snapped_m, 3), unseen_rule=tmap.unseen_rule,
                   segmentation_s=round(seg_s, 3), terrain_build_s=round(terrain_s, 3),
                   graph_build_s=round(0.0 if saved else planner.graph_time_s, 3),
                   saved_map=None if saved is None else str(saved.directory))
    if prior is not None:
        summary.update(visibility_prior={"threat": prior.threat, "candidates": prior.candidates, "seed": prior.seed,
                                         "range_m": prior.range_m, "seconds": round(prior.seconds, 3)})
    write_mission_geodata(out, frame, config.name, result.waypoints, traj,
                          {"mission": config.name, "path_length_m": round(result.metrics.path_length_m, 3)})
    write_layers_geodata(out / "layers", planner.layer, frame, {config.name: cost})
    layer = planner.layer
    write_scene(out, "plan", frame, layer.grid, layer.ground, layer.known, tmap.distance.points,
                [{"name": config.name, "path": "path.csv", "trajectory": "trajectory.csv"}], result.waypoints[0],
                [*(result.goal_xy or goal)[:2], result.waypoints[-1][2]], radius)
    summary.update(crs=frame.crs_name(), crs_epsg=frame.epsg())
    write_json(out / "summary.json", summary)
    goal_xy = result.goal_xy or goal
    plot_paths_top(tmap, [(config.name, result.waypoints)], out / "path_top.png", start, goal_xy, radius,
                   title=f"{config.name} on {source}", trajectories=[traj.position])
    plot_paths_3d(tmap, [(config.name, result.waypoints)], out / "path_3d.png",
                  obstacle_points=tmap.distance.points, title=f"{config.name} on {source}")
    plot_frames(traj, out / "attitude.png", title=f"{config.name}: Frenet-Serret vs rotation-minimizing frame",
                min_turn_radius_m=config.vehicle.min_turn_radius_m, a_lat_max_mps2=config.speed.a_lat_max_mps2)
    m = result.metrics
    say(f"{config.name}: reached the goal; {m.path_length_m:.1f} m, mean distance to obstacles "
         f"{m.mean_obstacle_distance_m:.2f} m, {100 * m.share_within_3m:.1f} % within 3 m; "
         f"A* {result.planning_time_s:.3f} s, {result.expanded_nodes:,} nodes expanded; trajectory "
         f"{tsum['duration_s']:.1f} s ({tsum['timing']}) -> {args.out}/")
    return 0


run = writes_directory(_work)
