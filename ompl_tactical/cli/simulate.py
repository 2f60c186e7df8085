"""``ompl-tactical simulate``: the online drive, the map growing as the vehicle scans."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._atomic import atomic_path
from ..errors import TacticalError
from ._common import load, say, writes_directory

if TYPE_CHECKING:
    from ..guidance import DriveResult, GuidanceLoop

__all__ = ["run"]


def _work(args, out: Path) -> int:
    """Carry out ``simulate``, writing into ``out``; returns the exit status."""
    import dataclasses

    from .._progress import progress_bar
    from ..guidance import GuidanceLoop
    from ..guidance.report import drive_summary
    from ..pipeline import terrain_from_cloud
    from ..planning import TacticalPlanner, mission_config
    from ..status import DriveStatus
    from ..world import build_world, builtin_cloud
    from ..world.exposure import ExposureMeter

    config = mission_config(args.mission, load(args))
    if args.cycles is not None:
        if args.cycles < 1:
            raise TacticalError(f"`--cycles` must be >= 1, got {args.cycles}")
        config = dataclasses.replace(config, guidance=dataclasses.replace(config.guidance, max_cycles=args.cycles))
    world = build_world(config.world)
    loop = GuidanceLoop(world, config, seed=args.seed)
    loop.warm_up()
    with progress_bar(config.guidance.max_cycles, f"{config.name} online", "cycle") as bar:
        result = loop.run(progress=bar)
    full_path = None
    if not args.no_full_map and result.status is not DriveStatus.INTERRUPTED:
        _, cloud = builtin_cloud(config.world)
        stage = terrain_from_cloud(cloud, config, args.seed)
        reference = TacticalPlanner(stage.tmap, config.vehicle, config.planner)
        if config.planner.mu4 > 0:  # a covert mission: the full-map plan with the offline prior, as `plan`
            from ..pipeline import attach_visibility_prior

            attach_visibility_prior(reference.layer, cloud.points, config)
        ref = reference.plan(
            world.config.start_xy_m, world.config.goal_xy_m, world.config.goal_radius_m)
        full_path = ref.waypoints if ref else None
    summary = drive_summary(result, loop, full_path, ExposureMeter(world, config.exposure))
    _write_drive(out, result, loop, summary, full_path, gif=not args.no_gif)
    p = summary["stage_seconds"].get("cycle", {})
    full = summary["planned_length_full_map_m"]
    say(f"{config.name}: {result.message}; driven {summary['driven_length_m']:.1f} m in {summary['cycles']} "
         f"cycles (full-map plan {'-' if full is None else f'{full:.1f} m'}), {summary['collisions']} collisions; "
         f"cycle p50 {p.get('p50', float('nan')):.3f} s, p95 {p.get('p95', float('nan')):.3f} s; exposure "
         f"{100 * (summary['exposure_share'] or 0):.1f} % -> {args.out}/")
    if result.status is DriveStatus.INTERRUPTED:
        from ..errors import Terminated

        return 143 if isinstance(result.interrupt, Terminated) else 130
    return 0 if result.reached_goal else 1


def _write_drive(out: Path, result: DriveResult, loop: GuidanceLoop, summary: dict,
                full_map_path: np.ndarray | None, gif: bool = True) -> list[Path]:
    """Write simulate.json, drive.csv, drive.png and (unless ``gif`` is False) drive.gif."""
    from ..plots.drive_plot import animate_drive, plot_drive
    from ..trajectory.reference import CSV_COLUMNS

    out = Path(out)
    w = loop.world.config
    written = []
    with atomic_path(out / "drive.csv") as tmp:
        np.savetxt(tmp, result.driven_table(), delimiter=",", header=",".join(CSV_COLUMNS), comments="",
                   fmt="%.6f")
    written.append(out / "drive.csv")
    title = f"{loop.config.name or 'mission'}: online drive ({str(result.status).replace('_', ' ')})"
    written.append(plot_drive(loop.map.seen, loop.map.occupied, w.size_m, result.driven_xyz()[:, :2],
                              full_map_path, w.start_xy_m, w.goal_xy_m, w.goal_radius_m, out / "drive.png",
                              title=title))
    if gif and result.snapshots:
        written.append(animate_drive(result.snapshots, w.size_m, w.goal_xy_m, w.goal_radius_m, out / "drive.gif",
                                     title=loop.config.name or "online drive"))
    written.extend(_write_geodata(out, result, loop, full_map_path))
    with atomic_path(out / "simulate.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2))
    written.append(out / "simulate.json")
    return written


def _write_geodata(out: Path, result: DriveResult, loop: GuidanceLoop, full_map_path: np.ndarray | None) -> list[Path]:
    """The drive as GeoJSON (driven track, full-map plan), the final online map's layers as
    GeoTIFFs, and scene.npz for ``ompl-tactical view`` (the map growing, snapshot by snapshot)."""
    from ..geo import OutputFrame, Track, write_layers_geodata, write_mission_geodata
    from ..view.scene import sample_mesh_surface, write_scene
    from ._common import write_path_csv

    name = loop.config.name or "mission"
    frame = OutputFrame(source=f"builtin world seed {loop.world.config.seed} (online drive)")
    driven = result.driven_table()
    written = []
    missions = []
    if full_map_path is not None and len(full_map_path) >= 2:
        write_path_csv(out / "full_map_path.csv", full_map_path)
        written.append(out / "full_map_path.csv")
        missions.append({"name": "full-map plan", "path": "full_map_path.csv", "trajectory": None})
    if len(driven) >= 2:
        track = Track(driven[:, 1:4], driven[:, 0], driven[:, 7])
        written += write_mission_geodata(out, frame, name, driven[:, 1:4], track,
                                         {"mission": name, "status": str(result.status)})
        missions.append({"name": f"{name}: driven", "path": None, "trajectory": "drive.csv"})
    written += write_layers_geodata(out / "layers", loop.map.layer, frame, {name: loop.cost})
    w = loop.world
    centres = loop.map.grid.centres()
    ground = w.relief.height(centres[..., 0], centres[..., 1])
    obstacles = sample_mesh_surface(w.obstacle_vertices, w.obstacle_triangles, 200_000, seed=0)
    snaps = result.snapshots or None
    snap_cell = None
    if snaps:
        snap_cell = loop.map.cell_m * max(1, round(loop.map.shape[0] / snaps[0][1].shape[0]))
    written.append(write_scene(out, "simulate", frame, loop.map.grid, ground, None, obstacles, missions,
                               w.start_xyz, w.goal_xyz, w.config.goal_radius_m, snaps, snap_cell))
    return written


run = writes_directory(_work)
