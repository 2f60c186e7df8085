"""``ompl-tactical terrain``: build and save the terrain map (voxel map, Delaunay mesh, incenters)."""

from __future__ import annotations

import time
from pathlib import Path

from ._common import load, read, say, say_notes, writes_directory

__all__ = ["run"]


def _work(args, out: Path) -> int:
    """Carry out ``terrain``, writing into ``out``; returns the exit status."""
    from ..pipeline import terrain_from_cloud
    from ..plots import plot_terrain_map

    config = load(args)
    t0 = time.perf_counter()
    cloud, world = read(args, config)
    t_read = time.perf_counter() - t0
    say_notes(cloud)
    stage = terrain_from_cloud(cloud, config, args.seed, args.mode, args.ground_truth)
    tmap = stage.tmap
    tmap.timings_s = {"read": t_read, "segmentation": stage.segmentation_s, **tmap.timings_s}
    tmap.save(out)
    kw = {}
    if world is not None:
        kw = dict(start_xy=world.config.start_xy_m, goal_xy=world.config.goal_xy_m,
                  goal_radius_m=world.config.goal_radius_m)
    plot_terrain_map(tmap, out / "terrain.png", title=f"Terrain map of {cloud.source}", **kw)
    s = tmap.summary()
    say(f"terrain map: {s['grid'][0]} x {s['grid'][1]} cells of {s['cell_size_m']:g} m, "
         f"{s['terrain_cells']:,} terrain, {s['occupied_cells']:,} occupied, {s['unexplored_cells']:,} "
         f"unexplored; {s['mesh_triangles']:,} triangles; read, segmented and built in "
         f"{sum(tmap.timings_s.values()):.2f} s -> {args.out}/")
    return 0


run = writes_directory(_work)
