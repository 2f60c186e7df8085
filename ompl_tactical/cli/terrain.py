"""``ompl-tactical terrain``: build the terrain map once (voxel map, Delaunay mesh, incenters, the
traversability layer and the search graph) and save it for ``plan`` and ``benchmark``."""

from __future__ import annotations

import importlib
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ..errors import TacticalError
from ._common import BUILTIN, load, read, say, say_notes, writes_directory

__all__ = ["run"]


def _work(args, out: Path) -> int:
    """Carry out ``terrain``, writing into ``out``; returns the exit status."""
    from .._memory import release_freed_memory
    from .._progress import StageBar
    from ..geo import OutputFrame
    from ..pipeline import cloud_labels
    from ..planning import TacticalPlanner
    from ..plots import plot_terrain_map
    from ..saved_map import save_map, save_map_early, source_record
    from ..terrain.terrain_map import MESH_FILE, map_inputs, terrain_map_from_inputs
    from ..terrain.traversability import TraversabilityMap

    config = load(args)
    tiled = getattr(args, "tile_m", None) is not None
    if tiled:
        check_tiled_args(args)
    elif getattr(args, "halo_m", None) is not None:
        raise TacticalError("--halo-m goes with --tile-m")
    stop_hashing = threading.Event()
    # One worker thread: the source file's hash while it is read, then (in the save stage)
    # Open3D's import and the figure. Leaving the block, by an error or a Ctrl-C too, stops the
    # hash and waits for the rest.
    with ThreadPoolExecutor(max_workers=1) as pool, StageBar(
            "terrain", ["read", "segment", "terrain map", "layer and graph", "save"]) as bar:
        def stage(name: str) -> None:  # the next stage begins: what the last one freed is given back
            release_freed_memory()
            bar.stage(name)

        try:
            source_info = None if args.cloud == BUILTIN else pool.submit(source_record, args.cloud, stop_hashing)
            bar.stage("read")
            t0 = time.perf_counter()
            if tiled:  # read, segmented and summed tile by tile: the cloud is never held whole
                inputs, tiles = tiled_inputs(args, config, out, stage, bar.detail)
                cloud, world, t_read, segmentation_s = tiles.cloud, None, tiles.read_s, tiles.segmentation_s
                say_notes(cloud)
            else:
                cloud, world = read(args, config)
                t_read = time.perf_counter() - t0
                say_notes(cloud)
                stage("segment")
                t0 = time.perf_counter()
                labels = cloud_labels(cloud, config, args.seed, args.mode, args.ground_truth)
                segmentation_s = time.perf_counter() - t0
                stage("terrain map")
                inputs = map_inputs(cloud, labels, config)
                del labels
            frame, cloud_source = OutputFrame.of_cloud(cloud), cloud.source
            # this function holds the only references: the points and labels are freed before the
            # mesh (2.6 GB for 100 M points)
            del cloud
            tmap = terrain_map_from_inputs(inputs, config)
            del inputs
            stage("layer and graph")
            t0 = time.perf_counter()
            layer = TraversabilityMap.from_terrain_map(tmap, config.vehicle, config.planner.footprint_margin_m)
            # what the graph does not read is saved now and mapped back from the files: not held
            # while the graph is built (the voxel map and the normals, 0.9 GB of 100 M points)
            t1 = time.perf_counter()
            written = save_map_early(out, tmap)
            t_early = time.perf_counter() - t1
            planner = TacticalPlanner(tmap, config.vehicle, config.planner, layer=layer)
            del layer
            tmap.timings_s = {"read": t_read, "segmentation": segmentation_s, **tmap.timings_s,
                              "layer_and_graph": time.perf_counter() - t0 - t_early}
            stage("save")
            t1 = time.perf_counter()
            source = args.cloud if world is None else f"builtin world seed {config.world.seed}"
            # Open3D is imported in the thread while the arrays are written; once the graph is
            # freed, the figure is drawn there while this thread writes the mesh file (Open3D's
            # writer releases the GIL; its buffers, 1.2 GB for 100 M points, come from the memory
            # the graph freed in this thread's heap).
            pool.submit(importlib.import_module, "open3d")
            save_map(out, tmap, planner, config, frame, source,
                     {"units": args.units, "drop_outliers": bool(args.drop_outliers), "mode": args.mode or
                      config.segmentation.mode, "ground_truth": bool(args.ground_truth), "seed": args.seed,
                      **({"tile_m": args.tile_m, "halo_m": halo_of(args)} if tiled else {})},
                     source_info=None if source_info is None else source_info.result(), written=written)
            t_save = time.perf_counter() - t1 + t_early  # the arrays written before the graph included
            tmap.timings_s["save_map"] = t_save  # in terrain.json with the other stages' seconds
            graph_size = planner.graph.n_nodes, planner.graph.n_edges
            del planner  # saved: free the graph before the mesh file and the figure
            release_freed_memory()  # (a large map's graph: given back, the figure's thread cannot reuse it)
            kw = {}
            if world is not None:
                kw = dict(start_xy=world.config.start_xy_m, goal_xy=world.config.goal_xy_m,
                          goal_radius_m=world.config.goal_radius_m)
            figure = pool.submit(plot_terrain_map, tmap, out / "terrain.png",
                                 title=f"Terrain map of {cloud_source}", **kw)
            tmap.save_mesh(out / MESH_FILE)
            figure.result()
        finally:
            stop_hashing.set()
    tmap.peak_rss_gb = dict(bar.peak_rss_gb)  # and the peak memory by the end of each stage
    tmap.save(out, npz=False, mesh=False)
    s = tmap.summary()
    say(f"terrain map: {s['grid'][0]} x {s['grid'][1]} cells of {s['cell_size_m']:g} m, "
         f"{s['terrain_cells']:,} terrain, {s['occupied_cells']:,} occupied, {s['unexplored_cells']:,} "
         f"unexplored; {s['mesh_triangles']:,} triangles; search graph {graph_size[0]:,} nodes, "
         f"{graph_size[1]:,} edges; read, segmented and built in "
         f"{sum(v for k, v in tmap.timings_s.items() if k != 'save_map'):.2f} s, saved in {t_save:.2f} s -> {args.out}/ (plan and benchmark take it as CLOUD)")
    return 0


def halo_of(args) -> float:
    """The halo of ``--tile-m`` tiles: ``--halo-m`` or the default."""
    from ..terrain.tiled import DEFAULT_HALO_M

    return DEFAULT_HALO_M if args.halo_m is None else float(args.halo_m)


def check_tiled_args(args) -> None:
    """``--tile-m`` reads a LAS/LAZ file by tiles and segments it: the options that need the whole
    cloud at once are refused, each by name."""
    if args.cloud == BUILTIN:
        raise TacticalError("--tile-m reads a LAS/LAZ survey by tiles; the built-in world is made whole (drop --tile-m)")
    if Path(args.cloud).suffix.lower() not in (".las", ".laz"):
        raise TacticalError(f"--tile-m reads LAS/LAZ files by tiles; {args.cloud} is not one")
    for flag, name in (("--ground-truth", "ground_truth"), ("--drop-outliers", "drop_outliers")):
        if getattr(args, name, False):
            raise TacticalError(f"{flag} needs the whole cloud at once; it does not go with --tile-m")


def tiled_inputs(args, config, out: Path, stage, detail):
    """(MapInputs, TiledRead) of ``--tile-m``: the tiles' points kept in ``out/.tiles`` while they
    are segmented (inside the output's temporary directory: removed with it on any failure)."""
    import shutil

    from ..terrain.tiled import tiled_map_inputs

    work = out / ".tiles"
    work.mkdir(parents=True, exist_ok=True)
    try:
        return tiled_map_inputs(args.cloud, config, float(args.tile_m), work, halo_m=halo_of(args),
                                units=args.units, seed=args.seed, mode=args.mode, on_stage=stage,
                                on_detail=detail)
    finally:
        shutil.rmtree(work, ignore_errors=True)


run = writes_directory(_work)
