"""``ompl-tactical``: subcommands ``world``, ``segment``, ``terrain``, ``plan`` and ``demo``.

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

from ..config import SEGMENTATION_MODES
from ..ompl_plugin.problem import DEFAULT_PLANNERS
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
    p.add_argument("--mode", choices=SEGMENTATION_MODES,
                   help="segmentation mode (default: the configuration's, whole-map)")
    _common(p)

    p = sub.add_parser("terrain", help="build the terrain map: voxel map, Delaunay mesh, incenters",
                       description="Segment the cloud, register the voxel map (eq. 1), triangulate the "
                                   "terrain and add incenters; write terrain_map.npz, terrain_mesh.ply, "
                                   "terrain.json and terrain.png into DIR.")
    _cloud_args(p)
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--mode", choices=SEGMENTATION_MODES,
                   help="segmentation mode (default: the configuration's)")
    p.add_argument("--ground-truth", action="store_true",
                   help="use the cloud's own labels instead of segmenting")
    _common(p)

    p = sub.add_parser("plan", help="plan a tactical path on a cloud (A*, eqs. 2-5)",
                       description="Segment the cloud, build the terrain map and plan with kappa-weighted A* "
                                   "from START to the goal disk. Coordinates and --goal-radius are in the "
                                   "cloud's own frame and units. Writes DIR/path.csv (x, y, z in the cloud's "
                                   "frame), DIR/trajectory.csv, DIR/summary.json and the figures DIR/path_top.png, "
                                   "DIR/path_3d.png and DIR/attitude.png.")
    _cloud_args(p)
    p.add_argument("--start", nargs=2, type=float, metavar=("X", "Y"),
                   help="start (default for 'builtin': the world's r0)")
    p.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"),
                   help="goal disk centre (default for 'builtin': r0 + [376, 184])")
    p.add_argument("--goal-radius", type=float, help="goal disk radius (default: planner.goal_radius_m, 5 m)")
    p.add_argument("--mission", required=True,
                   help="mission YAML (configs/missions/mission1.yaml ...) or a name: mission1..mission5, "
                        "reckless, tactical")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--mode", choices=SEGMENTATION_MODES,
                   help="segmentation mode (default: the configuration's)")
    p.add_argument("--ground-truth", action="store_true", help="use the cloud's own labels")
    _common(p)

    p = sub.add_parser(
        "benchmark", help="compare A* with OMPL's planners using OMPL's benchmark tooling",
        description="Run our A* and OMPL's sampling planners on the same tactical problem (terrain state "
                    "space, terrain validity, the kappa objective, the goal disk) with ompl.tools.Benchmark; "
                    "write DIR/benchmark.log (OMPL's log format, plus the columns 'solution cost' and 'path "
                    "length 3d'), DIR/benchmark.db (Planner Arena reads it) and DIR/benchmark.png. "
                    "PRM and PRM* are not offered: with Python callbacks they deadlock in OMPL 2.0.1's "
                    "bindings (PRM's second thread waits for the GIL held by the first).")
    p.add_argument("--world", default="builtin", choices=("builtin",), help="the built-in world (default)")
    p.add_argument("--cloud", help="a point-cloud file instead of the built-in world")
    p.add_argument("--units", help="override the cloud's linear unit")
    p.add_argument("--start", nargs=2, type=float, metavar=("X", "Y"), help="start (cloud frame and units)")
    p.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"), help="goal disk centre")
    p.add_argument("--goal-radius", type=float, help="goal disk radius (default 5 m)")
    p.add_argument("--mission", required=True, help="mission YAML or name (mission1..mission5, reckless, tactical)")
    p.add_argument("--planners", default=",".join(DEFAULT_PLANNERS),
                   help="comma-separated: astar, astar_shortcut (A* + a cost-non-increasing shortcut), "
                        "RRTstar, InformedRRTstar, BITstar, FMT, RRTConnect (default: all but RRTConnect)")
    p.add_argument("--time", type=float, default=5.0, help="seconds per run (default 5)")
    p.add_argument("--runs", type=int, default=10, help="runs per planner (default 10)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--config", help="YAML configuration")
    p.add_argument("--ground-truth", action="store_true", help="use the cloud's own labels")
    _common(p)

    p = sub.add_parser("simulate", help="drive online: the map grows as the vehicle scans, the plan follows",
                       description="Drive a mission on the built-in world knowing only what the onboard "
                                   "sensors have seen: each cycle scan, segment in the sensor frame, update the "
                                   "map where the scan landed, replan (unexplored = traversable), re-fit the "
                                   "trajectory and drive one cycle. Writes DIR/simulate.json, DIR/drive.csv "
                                   "(columns as trajectory.csv), DIR/drive.png and DIR/drive.gif. Ctrl-C stops "
                                   "and still writes what was driven. Exit status 0 when the goal was reached, "
                                   "1 when the drive ended otherwise (collision, no path, cycle limit), 130 on "
                                   "Ctrl-C.")
    p.add_argument("--mission", required=True,
                   help="mission YAML or name (mission1..mission5, reckless, tactical)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--config", help="YAML configuration (its `world` and `guidance` sections)")
    p.add_argument("--cycles", type=int, help="at most this many cycles (default: guidance.max_cycles)")
    p.add_argument("--no-gif", action="store_true", help="skip drive.gif (the slowest output)")
    p.add_argument("--no-full-map", action="store_true",
                   help="skip the reference plan with the full map known")
    _common(p)

    p = sub.add_parser("demo", help="Table I on the built-in world (what `make demo` runs)",
                       description="Build the built-in world, segment it, build the terrain map and plan "
                                   "missions 1-5 of Table I; print the table and write summary.json, "
                                   "fig1_paths_3d.png, fig2_paths_top.png, fig3_frames.png, terrain.png and "
                                   "each mission's path.csv and trajectory.csv into DIR.")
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


def _endpoints(args, cloud, world, config):
    """(start, goal, radius) in the local frame: from --start/--goal/--goal-radius, given in the
    cloud's frame and units, or the built-in world's r0 and goal disk."""
    import numpy as np

    if world is not None:
        start = np.array(args.start if args.start else world.config.start_xy_m, float)
        goal = np.array(args.goal if args.goal else world.config.goal_xy_m, float)
    else:
        if args.start is None or args.goal is None:
            raise TacticalError("--start X Y and --goal X Y are required for a cloud file")
        start, goal = cloud.from_native(np.array(args.start)), cloud.from_native(np.array(args.goal))
    if args.goal_radius is None:
        return start, goal, config.planner.goal_radius_m
    if not args.goal_radius > 0:
        raise TacticalError(f"`--goal-radius` must be > 0, got {args.goal_radius}")
    return start, goal, args.goal_radius * cloud.unit_scale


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
    from ..pipeline import terrain_from_cloud
    from ..plots import plot_terrain_map

    config = _load(args)
    t0 = time.perf_counter()
    cloud, world = _read(args, config)
    t_read = time.perf_counter() - t0
    _say_notes(cloud)
    stage = terrain_from_cloud(cloud, config, args.seed, args.mode, args.ground_truth)
    tmap = stage.tmap
    tmap.timings_s = {"read": t_read, "segmentation": stage.segmentation_s, **tmap.timings_s}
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
         f"unexplored; {s['mesh_triangles']:,} triangles; read, segmented and built in "
         f"{sum(tmap.timings_s.values()):.2f} s -> {out}/")
    return 0


def _path_csv(path: Path, native_xyz) -> None:
    from ..atomic_write import atomic_path

    with atomic_path(path) as tmp:
        with tmp.open("w") as fh:
            fh.write("x,y,z\n")
            for x, y, z in native_xyz:
                fh.write(f"{x:.4f},{y:.4f},{z:.4f}\n")


def _write_json(path: Path, data) -> None:
    from ..atomic_write import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2))


def cmd_plan(args) -> int:
    from ..pipeline import mission_summary, terrain_from_cloud, trajectory_summary
    from ..planning import TacticalCost, TacticalPlanner, mission_config
    from ..plots import plot_frames, plot_paths_3d, plot_paths_top

    config = mission_config(args.mission, _load(args))
    cost = TacticalCost.from_config(config.planner)
    cloud, world = _read(args, config)
    _say_notes(cloud)
    start, goal, radius = _endpoints(args, cloud, world, config)
    stage = terrain_from_cloud(cloud, config, args.seed, args.mode, args.ground_truth)
    from ..planning import compile_astar

    compile_astar()
    planner = TacticalPlanner(stage.tmap, config.vehicle, config.planner)
    result = planner.plan(start, goal, radius, cost).raise_for_status()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _path_csv(out / "path.csv", cloud.to_native(result.waypoints))
    traj, tsum = trajectory_summary(result, stage.tmap, config)
    traj.to_csv(out / "trajectory.csv", offset_m=cloud.offset * cloud.unit_scale)
    summary = mission_summary(config.name, cost, result)
    summary.update(tsum)
    summary.update(cloud=cloud.source, units_to_m=cloud.unit_scale, start_snapped_m=round(result.start_snapped_m, 3),
                   goal_snapped_m=round(result.goal_snapped_m, 3), unseen_rule=stage.tmap.unseen_rule,
                   segmentation_s=round(stage.segmentation_s, 3), terrain_build_s=round(stage.terrain_s, 3),
                   graph_build_s=round(planner.graph_time_s, 3))
    _write_json(out / "summary.json", summary)
    goal_xy = result.goal_xy or goal
    plot_paths_top(stage.tmap, [(config.name, result.waypoints)], out / "path_top.png", start, goal_xy, radius,
                   title=f"{config.name} on {cloud.source}")
    plot_paths_3d(stage.tmap, [(config.name, result.waypoints)], out / "path_3d.png",
                  obstacle_points=stage.tmap.distance.points, title=f"{config.name} on {cloud.source}")
    plot_frames(traj, out / "attitude.png", title=f"{config.name}: Frenet-Serret vs rotation-minimizing frame")
    m = result.metrics
    _say(f"{config.name}: reached the goal; {m.path_length_m:.1f} m, mean distance to obstacles "
         f"{m.mean_obstacle_distance_m:.2f} m, {100 * m.share_within_3m:.1f} % within 3 m; "
         f"A* {result.planning_time_s:.3f} s, {result.expanded_nodes:,} nodes expanded; trajectory "
         f"{tsum['duration_s']:.1f} s ({tsum['timing']}) -> {out}/")
    return 0


def cmd_demo(args) -> int:
    from ..pipeline import mission_summary, plan_missions, terrain_from_cloud, trajectory_summary
    from ..planning import TABLE_I, TacticalPlanner, compile_astar, mission_config
    from ..planning.missions import TABLE_I_LENGTHS_M
    from ..plots import plot_frames, plot_paths_3d, plot_paths_top, plot_terrain_map
    from ..terrain import segmentation_scores
    from ..world import builtin_cloud
    from ..world.exposure import ExposureMeter

    config = _load(args)
    out = Path(args.out)
    t0 = time.perf_counter()
    world, cloud = builtin_cloud(config.world, progress=sys.stderr.isatty())
    _say(f"built-in world seed {config.world.seed}: {len(cloud):,} points from {len(cloud.scan_poses)} scans "
         f"({time.perf_counter() - t0:.1f} s)")
    stage = terrain_from_cloud(cloud, config, args.seed)
    scores = segmentation_scores(stage.labels, cloud.labels)
    _say(_scores_line(f"segmentation ({config.segmentation.mode}, {stage.segmentation_s:.2f} s)", scores))
    tmap = stage.tmap
    s = tmap.summary()
    _say(f"terrain map: {s['terrain_cells']:,} terrain / {s['occupied_cells']:,} occupied / "
         f"{s['unexplored_cells']:,} unexplored cells, {s['mesh_triangles']:,} triangles "
         f"({stage.terrain_s:.2f} s)")
    jit_s = compile_astar()
    planner = TacticalPlanner(tmap, config.vehicle, config.planner)
    _say(f"search graph: {planner.graph.n_nodes:,} nodes, {planner.graph.n_edges:,} directed edges "
         f"({planner.graph_time_s:.2f} s); A* JIT load {jit_s:.2f} s")
    missions = {name: mission_config(name, config) for name in TABLE_I}
    start, goal, radius = world.config.start_xy_m, world.config.goal_xy_m, world.config.goal_radius_m
    results = plan_missions(planner, missions, start, goal, radius)
    exposure = ExposureMeter(world, config.exposure)
    rows, trajectories = [], {}
    for name, cost, res in results:
        row = mission_summary(name, cost, res)
        if res:
            row.update(exposure(res.waypoints).as_dict())
            trajectories[name], tsum = trajectory_summary(res, tmap, missions[name])
            row.update(tsum)
        rows.append(row)
    _say("")
    _say(f"exposure: {config.exposure.observers} observers (seed {config.exposure.seed}) within "
         f"{config.exposure.range_m:g} m; 'seen' = share of the path seen by one or more, 'obs' = mean number")
    _say(f"{'mission':9s} {'mu1':>5s} {'mu2':>5s} {'mu3':>5s} {'length':>8s} {'paper':>6s} {'mean d2':>8s} "
         f"{'<3 m':>6s} {'seen':>6s} {'obs':>5s} {'time':>7s} {'expanded':>9s} {'duration':>9s} {'toppra':>8s}")
    for r in rows:
        if r["reached_goal"]:
            _say(f"{r['name']:9s} {r['mu1']:5.2f} {r['mu2']:5.2f} {r['mu3']:5.2f} {r['path_length_m']:7.1f}m "
                 f"{TABLE_I_LENGTHS_M[r['name']]:5.0f}m {r['mean_obstacle_distance_m']:7.2f}m "
                 f"{100 * r['share_within_3m']:5.1f}% {100 * r['exposure_share']:5.1f}% "
                 f"{r['exposure_mean_observers']:5.2f} {r['planning_time_s']:6.3f}s {r['expanded_nodes']:9,d} "
                 f"{r['timings']['paper']['duration_s']:8.1f}s {r['timings']['toppra']['duration_s']:7.1f}s")
        else:
            _say(f"{r['name']:9s} did not reach the goal")
    out.mkdir(parents=True, exist_ok=True)
    paths = [(f"{name} ($\\mu$ = {cost.mu1:g}, {cost.mu2:g}, {cost.mu3:g})", res.waypoints)
             for name, cost, res in results if res]
    plot_paths_top(tmap, paths, out / "fig2_paths_top.png", start, goal, radius,
                   title="Built-in world: Table I missions, top-down (cf. Fig. 2)")
    plot_paths_3d(tmap, paths, out / "fig1_paths_3d.png", cloud.points[stage.labels == 1],
                  title="Built-in world: Table I missions (cf. Fig. 1)")
    plot_terrain_map(tmap, out / "terrain.png", title="Built-in world: terrain map", start_xy=start,
                     goal_xy=goal, goal_radius_m=radius)
    tmap.save(out)
    summary = {
        "world": dict(world.summary(), points=len(cloud), scans=int(len(cloud.scan_poses)),
                      segmentation={"mode": config.segmentation.mode, "seconds": round(stage.segmentation_s, 3),
                                    "scores": scores},
                      terrain=s, graph_nodes=planner.graph.n_nodes, graph_edges=planner.graph.n_edges,
                      graph_build_s=round(planner.graph_time_s, 3), astar_jit_s=round(jit_s, 3)),
        "missions": rows,
    }
    _write_json(out / "summary.json", summary)
    for name, _, res in results:
        if res:
            _path_csv(out / name / "path.csv", res.waypoints)
            trajectories[name].to_csv(out / name / "trajectory.csv")
    if "mission5" in trajectories:
        plot_frames(trajectories["mission5"], out / "fig3_frames.png",
                    title="Mission 5: Frenet-Serret vs rotation-minimizing frame (cf. Fig. 3)")
    _say(f"\nwrote {out}/summary.json, fig1_paths_3d.png, fig2_paths_top.png, fig3_frames.png, terrain.png, "
         f"<mission>/path.csv, <mission>/trajectory.csv")
    if not all(r["reached_goal"] for r in rows):
        raise TacticalError("not every mission reached the goal disk")
    return 0


def cmd_benchmark(args) -> int:
    import numpy as np

    from ..ompl_plugin.benchmark import parse_planners, read_runs, run_benchmark
    from ..ompl_plugin.quiet import quiet_ompl, silence_exit_leak_report
    from ..pipeline import terrain_from_cloud
    from ..planning import GoalDisk, compile_astar, mission_config
    from ..plots import plot_benchmark

    planners = parse_planners(args.planners)
    if args.runs < 1:
        raise TacticalError(f"`--runs` must be >= 1, got {args.runs}")
    if not args.time > 0:
        raise TacticalError(f"`--time` must be > 0, got {args.time}")
    config = mission_config(args.mission, _load(args))
    quiet_ompl(args.verbose)
    if not args.verbose:
        silence_exit_leak_report()
    from ompl import util as ou

    ou.RNG.setSeed(int(args.seed) + 1)  # once, before any OMPL object exists (OMPL rejects seed 0)
    if args.cloud:
        from ..pointcloud import read_cloud

        cloud, world = read_cloud(args.cloud, units=args.units), None
    else:
        from ..world import builtin_cloud

        world, cloud = builtin_cloud(config.world, progress=sys.stderr.isatty())
    start, goal, radius = _endpoints(args, cloud, world, config)
    stage = terrain_from_cloud(cloud, config, args.seed, None, args.ground_truth)
    compile_astar()
    from ..ompl_plugin.problem import TerrainProblem

    problem = TerrainProblem(stage.tmap, config, tuple(start), GoalDisk(tuple(goal), radius), seed=args.seed)
    snapped = problem.astar.snap_start(start)
    if not isinstance(snapped, tuple):
        raise TacticalError(snapped.message)
    out = Path(args.out)
    paths = run_benchmark(problem, planners, args.time, args.runs, out, experiment=f"{config.name or 'mission'}",
                          progress=True)
    runs = read_runs(paths["db"])
    plot_benchmark(runs, out / "benchmark.png",
                   title=f"{config.name}: {args.runs} runs x {args.time:g} s per planner")
    names = list(dict.fromkeys(r.planner for r in runs))
    w = max([len("planner"), *map(len, names)])
    _say(f"{'planner':{w}s} {'success':>8s} {'first sol.':>11s} {'cost med':>9s} {'cost best':>10s} {'length':>8s}")
    for name in names:
        rr = [r for r in runs if r.planner == name]
        ok = [r for r in rr if r.solved]
        if ok:
            _say(f"{name:{w}s} {len(ok) / len(rr):8.0%} {np.median([r.first_solution_s for r in ok]):10.3f}s "
                 f"{np.median([r.cost for r in ok]):9.1f} {min(r.cost for r in ok):10.1f} "
                 f"{np.median([r.length_m for r in ok]):8.1f}")
        else:
            _say(f"{name:{w}s} {0:8.0%} {'-':>11s} {'-':>9s} {'-':>10s} {'-':>8s}")
    _say(f"wrote {paths['log']}, {paths['db']}, {out / 'benchmark.png'}")
    del problem
    return 0


def cmd_simulate(args) -> int:
    import dataclasses

    from ..guidance import GuidanceLoop
    from ..guidance.report import drive_summary, write_drive
    from ..pipeline import progress_bar, terrain_from_cloud
    from ..planning import TacticalPlanner, mission_config
    from ..world import build_world, builtin_cloud
    from ..world.exposure import ExposureMeter

    config = mission_config(args.mission, _load(args))
    if args.cycles is not None:
        if args.cycles < 1:
            raise TacticalError(f"`--cycles` must be >= 1, got {args.cycles}")
        config = dataclasses.replace(config, guidance=dataclasses.replace(config.guidance, max_cycles=args.cycles))
    out = Path(args.out)
    world = build_world(config.world)
    loop = GuidanceLoop(world, config, seed=args.seed)
    loop.warm_up()
    with progress_bar(config.guidance.max_cycles, f"{config.name} online", "cycle") as bar:
        result = loop.run(progress=bar)
    full_path = None
    if not args.no_full_map and result.status != "interrupted":
        _, cloud = builtin_cloud(config.world)
        stage = terrain_from_cloud(cloud, config, args.seed)
        ref = TacticalPlanner(stage.tmap, config.vehicle, config.planner).plan(
            world.config.start_xy_m, world.config.goal_xy_m, world.config.goal_radius_m)
        full_path = ref.waypoints if ref else None
    summary = drive_summary(result, loop, full_path, ExposureMeter(world, config.exposure))
    write_drive(out, result, loop, summary, full_path, gif=not args.no_gif)
    p = summary["stage_seconds"].get("cycle", {})
    full = summary["planned_length_full_map_m"]
    _say(f"{config.name}: {result.message}; driven {summary['driven_length_m']:.1f} m in {summary['cycles']} "
         f"cycles (full-map plan {'-' if full is None else f'{full:.1f} m'}), {summary['collisions']} collisions; "
         f"cycle p50 {p.get('p50', float('nan')):.3f} s, p95 {p.get('p95', float('nan')):.3f} s; exposure "
         f"{100 * (summary['exposure_share'] or 0):.1f} % -> {out}/")
    if result.status == "interrupted":
        return 130
    return 0 if result.reached_goal else 1


COMMANDS = {"world": cmd_world, "benchmark": cmd_benchmark, "segment": cmd_segment, "terrain": cmd_terrain, "plan": cmd_plan,
            "demo": cmd_demo, "simulate": cmd_simulate}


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
