"""``ompl-tactical``: subcommands ``world``, ``segment``, ``terrain`` and ``demo``.

A user error (bad file, bad field, bad value) prints one line and exits with status 2;
outputs are written atomically, so a failure leaves no partial file.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

from ..errors import TacticalError

__all__ = ["main", "build_parser"]

BUILTIN = "builtin"


def _common(p: argparse.ArgumentParser, seed: bool = True) -> None:
    p.add_argument("--verbose", action="store_true", help="show library and Open3D log output")
    if seed:
        p.add_argument("--seed", type=int, default=0, help="seed of every random step (default 0)")


def _cloud_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("cloud", help="point cloud (.ply .pcd .xyz .txt .csv .npy .las .laz) or 'builtin' "
                                 "for the built-in world")
    p.add_argument("--config", help="YAML configuration (default: built-in defaults)")
    p.add_argument("--units", help="override the file's linear unit: m, ft, us-ft or metres per unit")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ompl-tactical",
        description="Tactical UGV motion planning over point-cloud terrain (an OMPL plugin library).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("world", help="generate the built-in world's sensed point cloud",
                       description="Generate the built-in 500 m x 500 m world, scan it with the simulated "
                                   "LiDAR and depth camera, and write the labelled cloud (LAS: class 2 "
                                   "terrain, 1 obstacle; PLY: vertex property 'label', 0 terrain, 1 obstacle).")
    p.add_argument("--out", required=True, help="output file, .las, .laz or .ply")
    p.add_argument("--config", help="YAML configuration (its `world` section)")
    p.add_argument("--no-cache", action="store_true", help="regenerate even when a cached cloud exists")
    _common(p)

    p = sub.add_parser("segment", help="label a cloud's points terrain/obstacle (Algorithm 1)",
                       description="Segment terrain from obstacles and write the input points, in the same "
                                   "order and in the input's frame and units, with labels.")
    _cloud_args(p)
    p.add_argument("--out", required=True, help="output file, .las, .laz or .ply")
    p.add_argument("--mode", choices=("whole-map", "per-scan", "single-plane"),
                   help="segmentation mode (default: the configuration's, whole-map)")
    _common(p)

    p = sub.add_parser("terrain", help="build the terrain map: voxel map, Delaunay mesh, incenters",
                       description="Segment the cloud, register the voxel map (eq. 1), triangulate the "
                                   "terrain and add incenters; write terrain_map.npz, terrain_mesh.ply, "
                                   "terrain.json and terrain.png into DIR.")
    _cloud_args(p)
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--mode", choices=("whole-map", "per-scan", "single-plane"),
                   help="segmentation mode (default: the configuration's)")
    p.add_argument("--ground-truth", action="store_true",
                   help="use the cloud's own labels instead of segmenting")
    _common(p)

    p = sub.add_parser("demo", help="the main job on the built-in world (what `make demo` runs)",
                       description="Build the built-in world, segment it, build the terrain map, score the "
                                   "segmentation against the ground truth, and write the terrain picture "
                                   "and summary.json into DIR.")
    p.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    p.add_argument("--config", help="YAML configuration")
    _common(p)
    return parser


def _setup_logging(verbose: bool) -> None:
    if verbose:
        logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s",
                            stream=sys.stderr)
    else:
        logging.basicConfig(level=logging.ERROR, format="%(message)s", stream=sys.stderr)


def _load(args):
    from ..config import load_config

    return load_config(getattr(args, "config", None))


def _read(args, config):
    """(cloud, world or None) for a CLOUD argument."""
    if args.cloud == BUILTIN:
        from ..world import builtin_cloud

        world, cloud = builtin_cloud(config.world, progress=sys.stderr.isatty())
        return cloud, world
    from ..pointcloud import read_cloud

    return read_cloud(args.cloud, units=args.units), None


def _say(msg: str) -> None:
    print(msg, flush=True)


def _say_notes(cloud) -> None:
    for note in cloud.notes:
        _say(note if note.startswith("built-in") else f"{cloud.source}: {note}")


def _scores_line(name: str, s: dict) -> str:
    t, o = s["terrain"], s["obstacle"]
    return (f"{name}: terrain P {t['precision']:.3f} R {t['recall']:.3f} F1 {t['f1']:.3f} | "
            f"obstacle P {o['precision']:.3f} R {o['recall']:.3f} F1 {o['f1']:.3f}")


def cmd_world(args) -> int:
    from ..pointcloud import check_writable, write_cloud
    from ..world import builtin_cloud

    check_writable(args.out)
    config = _load(args)
    wcfg = config.world
    if args.seed != wcfg.seed:
        from dataclasses import replace

        wcfg = replace(wcfg, seed=args.seed)
    t0 = time.perf_counter()
    world, cloud = builtin_cloud(wcfg, use_cache=not args.no_cache, progress=sys.stderr.isatty())
    write_cloud(args.out, cloud)
    n_t = int((cloud.labels == 0).sum())
    _say(f"world seed {wcfg.seed}: {len(cloud):,} points ({n_t:,} terrain, {len(cloud) - n_t:,} obstacle) "
         f"from {len(cloud.scan_poses)} scans in {time.perf_counter() - t0:.1f} s -> {args.out}")
    s = world.summary()
    _say(f"start {s['start_xyz_m']}, goal disk r = {s['goal_radius_m']} m at {s['goal_xyz_m']}")
    return 0


def cmd_segment(args) -> int:
    from ..pointcloud import check_writable, write_cloud
    from ..terrain import segment_cloud, segmentation_scores

    check_writable(args.out)
    config = _load(args)
    cloud, _ = _read(args, config)
    _say_notes(cloud)
    mode = args.mode or config.segmentation.mode
    t0 = time.perf_counter()
    labels = segment_cloud(cloud, config.segmentation, seed=args.seed, mode=mode)
    dt = time.perf_counter() - t0
    write_cloud(args.out, cloud, labels)
    n_t = int((labels == 0).sum())
    _say(f"{mode}: {n_t:,} terrain / {len(labels) - n_t:,} obstacle points in {dt:.2f} s -> {args.out}")
    if cloud.has_labels:
        _say(_scores_line("against the file's labels", segmentation_scores(labels, cloud.labels)))
    return 0


def cmd_terrain(args) -> int:
    from ..plots import plot_terrain_map
    from ..terrain import build_terrain_map, segment_cloud

    config = _load(args)
    cloud, world = _read(args, config)
    _say_notes(cloud)
    if args.ground_truth:
        if not cloud.has_labels:
            raise TacticalError(f"{cloud.source}: --ground-truth needs a labelled cloud; this one has no labels")
        labels = cloud.labels
    else:
        labels = segment_cloud(cloud, config.segmentation, seed=args.seed, mode=args.mode)
    tmap = build_terrain_map(cloud, labels, config)
    out = Path(args.out)
    tmap.save(out)
    kw = {}
    if world is not None:
        kw = dict(start_xy=world.config.start_xy_m, goal_xy=world.config.goal_xy_m,
                  goal_radius_m=world.config.goal_radius_m)
    plot_terrain_map(tmap, out / "terrain.png", title=f"Terrain map of {cloud.source}", **kw)
    s = tmap.summary()
    _say(f"terrain map: {s['grid'][0]} x {s['grid'][1]} cells of {s['cell_size_m']:g} m, "
         f"{s['terrain_cells']:,} terrain, {s['occupied_cells']:,} occupied, {s['unexplored_cells']:,} "
         f"unexplored; {s['mesh_triangles']:,} triangles; built in {sum(tmap.timings_s.values()):.2f} s "
         f"-> {out}/")
    return 0


def cmd_demo(args) -> int:
    from ..plots import plot_terrain_map
    from ..terrain import build_terrain_map, segment_cloud, segmentation_scores
    from ..world import builtin_cloud

    config = _load(args)
    out = Path(args.out)
    t0 = time.perf_counter()
    world, cloud = builtin_cloud(config.world, progress=sys.stderr.isatty())
    t_world = time.perf_counter() - t0
    _say(f"built-in world seed {config.world.seed}: {len(cloud):,} points from {len(cloud.scan_poses)} "
         f"scans ({t_world:.1f} s)")
    t0 = time.perf_counter()
    labels = segment_cloud(cloud, config.segmentation, seed=args.seed)
    t_seg = time.perf_counter() - t0
    scores = segmentation_scores(labels, cloud.labels)
    _say(_scores_line(f"segmentation ({config.segmentation.mode}, {t_seg:.2f} s)", scores))
    tmap = build_terrain_map(cloud, labels, config)
    tmap.save(out)
    plot_terrain_map(tmap, out / "terrain.png", title="Built-in world: terrain map",
                     start_xy=world.config.start_xy_m, goal_xy=world.config.goal_xy_m,
                     goal_radius_m=world.config.goal_radius_m)
    summary = {"world": dict(world.summary(), points=len(cloud), scans=int(len(cloud.scan_poses))),
               "segmentation": {"mode": config.segmentation.mode, "seconds": t_seg, "scores": scores},
               "terrain": tmap.summary()}
    from ..atomic_write import atomic_path

    with atomic_path(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2))
    s = tmap.summary()
    _say(f"terrain map: {s['terrain_cells']:,} terrain / {s['occupied_cells']:,} occupied / "
         f"{s['unexplored_cells']:,} unexplored cells, {s['mesh_triangles']:,} triangles "
         f"({sum(tmap.timings_s.values()):.2f} s)")
    _say(f"wrote {out}/terrain.png, {out}/summary.json, {out}/terrain_map.npz, {out}/terrain_mesh.ply")
    return 0


COMMANDS = {"world": cmd_world, "segment": cmd_segment, "terrain": cmd_terrain, "demo": cmd_demo}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _setup_logging(args.verbose)
    try:
        if args.verbose:
            return COMMANDS[args.command](args)
        from .._quiet import open3d_quiet

        with open3d_quiet():
            return COMMANDS[args.command](args)
    except TacticalError as exc:
        print(f"ompl-tactical {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ompl-tactical {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
