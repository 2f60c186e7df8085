"""``ompl-tactical demo``: Table I on the built-in world (what ``make demo`` runs)."""

from __future__ import annotations

import sys
from pathlib import Path

from .._atomic import atomic_directory
from ..errors import TacticalError
from ._common import load, say, write_json, write_path_csv

__all__ = ["run"]


def run(args) -> int:
    """Carry out ``demo``; returns the exit status. Its outputs are written as one set
    (:func:`~ompl_tactical._atomic.atomic_directory`): complete, or not at all."""
    with atomic_directory(args.out) as out:
        table = _work(args, out)
    if not table.reached_all:
        raise TacticalError("not every mission reached the goal disk")
    return 0


def _work(args, out: Path):
    from ..geo import OutputFrame, write_layers_geodata, write_mission_geodata
    from ..planning import mission_config
    from ..plots import plot_frames, plot_paths_3d, plot_paths_top, plot_terrain_map
    from ..table_i import format_table_i, mission_paths, run_table_i
    from ..view.scene import write_scene

    config = load(args)
    table = run_table_i(config, args.seed, progress=sys.stderr.isatty(), say=say)
    say("")
    for line in format_table_i(table):
        say(line)
    tmap, w = table.stage.tmap, table.world.config
    start, goal, radius = w.start_xy_m, w.goal_xy_m, w.goal_radius_m
    paths = mission_paths(table)
    trajs = [table.trajectories[name].position if name in table.trajectories else None
             for name, _, res in table.results if res]
    plot_paths_top(tmap, paths, out / "fig2_paths_top.png", start, goal, radius,
                   title="Built-in world: Table I missions, top-down (cf. Fig. 2)", trajectories=trajs)
    plot_paths_3d(tmap, paths, out / "fig1_paths_3d.png", table.cloud.points[table.stage.labels == 1],
                  title="Built-in world: Table I missions (cf. Fig. 1)")
    plot_terrain_map(tmap, out / "terrain.png", title="Built-in world: terrain map", start_xy=start,
                     goal_xy=goal, goal_radius_m=radius)
    tmap.save(out)
    write_json(out / "summary.json", table.summary())
    frame = OutputFrame.of_cloud(table.cloud)
    for name, _, res in table.results:
        if res:
            write_path_csv(out / name / "path.csv", res.waypoints)
            table.trajectories[name].to_csv(out / name / "trajectory.csv")
            write_mission_geodata(out / name, frame, name, res.waypoints, table.trajectories[name],
                                  {"mission": name, "path_length_m": round(res.metrics.path_length_m, 3)})
    layer = table.planner.layer
    write_layers_geodata(out / "layers", layer, frame, {name: cost for name, cost, _ in table.results})
    write_scene(out, "demo", frame, layer.grid, layer.ground, layer.known, table.cloud.points[table.stage.labels == 1],
                [{"name": name, "path": f"{name}/path.csv", "trajectory": f"{name}/trajectory.csv"}
                 for name, _, res in table.results if res], table.world.start_xyz, table.world.goal_xyz, radius)
    if "mission5" in table.trajectories:
        m5 = mission_config("mission5", config)
        plot_frames(table.trajectories["mission5"], out / "fig3_frames.png",
                    title="Mission 5: Frenet-Serret vs rotation-minimizing frame (cf. Fig. 3)",
                    min_turn_radius_m=m5.vehicle.min_turn_radius_m, a_lat_max_mps2=m5.speed.a_lat_max_mps2)
    say(f"\nwrote {args.out}/summary.json, fig1_paths_3d.png, fig2_paths_top.png, fig3_frames.png, terrain.png, "
        f"<mission>/path.csv, <mission>/trajectory.csv, <mission>/*.geojson, layers/*.tif, scene.npz (ompl-tactical view)")
    return table
