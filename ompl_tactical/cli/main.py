"""``ompl-tactical``: the parser and the dispatch to one module per subcommand.

A user error (bad file, bad field, bad value) prints one line and exits with status 2;
outputs are written atomically, so a failure leaves no partial file. Building the
parser imports nothing heavy (no OMPL, numba, Open3D): ``--help`` and ``--version`` are
instant; each subcommand's module is imported when it runs.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys

from .._version import __version__
from ..config import DEFAULT_PLANNERS, SEGMENTATION_MODES
from ..errors import TacticalError, Terminated, interrupt_behind

__all__ = ["main", "build_parser", "COMMANDS"]

#: Subcommand -> the module (in this package) whose ``run(args)`` carries it out.
COMMANDS = {"world": "world", "segment": "segment", "terrain": "terrain", "plan": "plan",
            "benchmark": "benchmark", "simulate": "simulate", "demo": "demo", "exposure": "exposure",
            "view": "view", "sweep": "sweep"}


def _common(p: argparse.ArgumentParser, seed: bool = True) -> None:
    p.add_argument("--verbose", action="store_true", help="show library and Open3D log output")
    if seed:
        p.add_argument("--seed", type=int, default=0, help="seed of every random step (default 0)")


def _cloud_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("cloud", help="point cloud (.ply .pcd .xyz .txt .csv .npy .las .laz), 'builtin' for the "
                                 "built-in world, or (plan) a saved terrain map: the --out directory of `terrain`")
    p.add_argument("--config", help="YAML configuration (default: built-in defaults)")
    p.add_argument("--units", help="override the file's linear unit: m, ft, us-ft or metres per unit")
    p.add_argument("--drop-outliers", action="store_true",
                   help="remove outliers first: points far from the rest, then statistical outlier removal "
                        "(20 neighbours, 3 std)")


def build_parser() -> argparse.ArgumentParser:
    """The ``ompl-tactical`` argument parser (cheap: imports nothing heavy)."""
    parser = argparse.ArgumentParser(
        prog="ompl-tactical",
        description="Tactical UGV motion planning over point-cloud terrain (an OMPL plugin library).")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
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
    p.add_argument("--figure", metavar="PNG",
                   help="also draw the labels top down into this PNG; where the cloud has its own ground "
                        "labels (LAS class 2), where they disagree: Type I (ground rejected) and Type II "
                        "(objects accepted), with the ISPRS filter test's measures")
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
    p.add_argument("--tile-m", type=float, metavar="M",
                   help="segment a LAS/LAZ survey tile by tile, tiles of about M metres, without holding "
                        "the whole cloud (for surveys larger than memory; default: the whole cloud at once)")
    p.add_argument("--halo-m", type=float, default=None, metavar="M",
                   help="with --tile-m: metres of neighbours segmented with each tile (default 150)")
    _common(p)

    p = sub.add_parser("plan", help="plan a tactical path on a cloud (A*, eqs. 2-5)",
                       description="Segment the cloud, build the terrain map and plan with kappa-weighted A* "
                                   "from START to the goal disk. Coordinates and --goal-radius are in the "
                                   "cloud's own frame and units. Writes DIR/path.csv (x, y, z in the cloud's "
                                   "frame), DIR/trajectory.csv, DIR/summary.json, the figures DIR/path_top.png, "
                                   "DIR/path_3d.png and DIR/attitude.png (axes in the cloud's frame), "
                                   "DIR/path.geojson and DIR/trajectory.geojson (the cloud's CRS), DIR/path.gpx "
                                   "(WGS84, when the cloud declares a CRS), the layers as Cloud-Optimised GeoTIFFs "
                                   "in DIR/layers/ and DIR/scene.npz for `ompl-tactical view`.")
    _cloud_args(p)
    p.add_argument("--start", nargs=2, type=float, metavar=("X", "Y"),
                   help="start (default for 'builtin': the world's r0)")
    p.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"),
                   help="goal disk centre (default for 'builtin': r0 + [376, 184])")
    p.add_argument("--goal-radius", type=float, help="goal disk radius (default: planner.goal_radius_m, 5 m)")
    p.add_argument("--mission", required=True,
                   help="mission YAML (configs/missions/mission1.yaml ...) or a name: mission1..mission5, "
                        "reckless, tactical, covert")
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
    p.add_argument("--cloud", help="a point-cloud file, or a saved terrain map (the --out of `terrain`), instead of "
                                   "the built-in world")
    p.add_argument("--units", help="override the cloud's linear unit")
    p.add_argument("--drop-outliers", action="store_true", help="remove the cloud's outliers first (see plan)")
    p.add_argument("--start", nargs=2, type=float, metavar=("X", "Y"), help="start (cloud frame and units)")
    p.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"), help="goal disk centre")
    p.add_argument("--goal-radius", type=float, help="goal disk radius (default 5 m)")
    p.add_argument("--mission", required=True,
                   help="mission YAML or name (mission1..mission5, reckless, tactical, covert)")
    p.add_argument("--planners", default=None,
                   help="comma-separated: astar, astar_shortcut (A* + a cost-non-increasing shortcut and relaxation, "
                        "kinematics none only) and any geometric planner of the installed OMPL wheel (AORRTC, "
                        "BFMT, BITstar, BKPIECE1, FMT, InformedRRTstar, KPIECE1, LBKPIECE1, RRT, RRTConnect, "
                        "RRTstar, SORRTstar in 2.0.1; PRM-type ones are refused), or 'all' "
                        f"(default: {','.join(DEFAULT_PLANNERS)}, without astar_shortcut under kinematics)")
    p.add_argument("--kinematics", choices=("none", "dubins", "reeds-shepp"), default=None,
                   help="state space: none (R^2, the paper's graph A*), dubins or reeds-shepp (SE(2) with the "
                        "turning radius; our kinematic A*; default: the config's planner.kinematics)")
    p.add_argument("--time", type=float, default=5.0, help="seconds per run (default 5)")
    p.add_argument("--runs", type=int, default=10, help="runs per planner (default 10)")
    p.add_argument("--simplify", action="store_true",
                   help="also shortcut every valid path without raising its kappa cost and record OMPL's "
                        "'simplified solution' columns (kinematics none)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--config", help="YAML configuration")
    p.add_argument("--ground-truth", action="store_true", help="use the cloud's own labels")
    _common(p)

    p = sub.add_parser("simulate", help="drive online: the map grows as the vehicle scans, the plan follows",
                       description="Drive a mission on the built-in world knowing only what the onboard "
                                   "sensors have seen: each cycle scan, segment in the sensor frame, update the "
                                   "map where the scan landed, replan (unexplored = traversable), re-fit the "
                                   "trajectory and drive one cycle. Writes DIR/simulate.json, DIR/drive.csv "
                                   "(columns as trajectory.csv), DIR/drive.png, DIR/drive.gif, the drive as GeoJSON, "
                                   "the online map's layers in DIR/layers/ and DIR/scene.npz (ompl-tactical view). "
                                   "Ctrl-C stops "
                                   "and still writes what was driven. Exit status 0 when the goal was reached, "
                                   "1 when the drive ended otherwise (collision, no path, cycle limit), 130 on "
                                   "Ctrl-C.")
    p.add_argument("--mission", required=True,
                   help="mission YAML or name (mission1..mission5, reckless, tactical, covert)")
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
                                   "each mission's path.csv, trajectory.csv and GeoJSON, the layers as GeoTIFFs in "
                                   "DIR/layers/ and DIR/scene.npz (ompl-tactical view) into DIR.")
    p.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    p.add_argument("--config", help="YAML configuration")
    _common(p)

    p = sub.add_parser("exposure", help="score a run's paths against observers of a threat model",
                       description="Score the paths of a plan, demo or simulate run directory against observers "
                                   "the planner never saw: on the true world for the built-in world, against the "
                                   "cloud's own surface (1 m highest returns, viewshed sweeps) for a real cloud. "
                                   "Writes RUN_DIR/exposure.json (exposure_share, exposure_mean_observers per path).")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a plan, demo or simulate output directory")
    p.add_argument("--threat", choices=("uniform", "vantage"), help="where observers stand (default: exposure.threat)")
    p.add_argument("--observers", type=int, help="how many (default: exposure.observers)")
    p.add_argument("--observer-seed", type=int, help="their seed (default: exposure.seed)")
    p.add_argument("--range", type=float, help="their range in metres (default: exposure.range_m)")
    p.add_argument("--config", help="YAML configuration (its `exposure` and `world` sections)")
    _common(p, seed=False)

    p = sub.add_parser("sweep", help="a benchmark sweep (worlds x missions x planners x runs) on Dask",
                       description="Run every (problem, planner, chunk of runs) of SPEC.yaml as a Dask task: on a "
                                   "local cluster of --workers processes (one thread each, listening on 127.0.0.1 "
                                   "only) or on the scheduler at --scheduler. Each world's terrain map is built once "
                                   "(a task of its own, saved under DIR/maps/). Writes every task's OMPL log under "
                                   "DIR/tasks/, one log per problem under DIR/problems/, DIR/sweep.db (OMPL's "
                                   "ompl_benchmark_statistics; Planner Arena opens it), DIR/runs.csv, "
                                   "DIR/cost_ratio.png, DIR/planners.png and DIR/sweep.json. A rerun skips finished "
                                   "tasks; a failed task is recorded and the sweep goes on (exit 1 at the end); "
                                   "Ctrl-C keeps what finished (exit 130). A Dask scheduler runs whatever code a "
                                   "client sends: use TLS (see the README) on any network you do not trust.")
    p.add_argument("spec", metavar="SPEC.yaml", help="the sweep: worlds, missions, planners, kinematics, time, runs")
    p.add_argument("--out", required=True, help="output directory (kept between runs: a rerun resumes)")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tls://host:8786")
    _common(p, seed=False)

    p = sub.add_parser("view", help="the interactive 3-D view of a run (a self-contained HTML page)",
                       description="Build the 3-D page of a plan, demo or simulate run directory: terrain surface, "
                                   "obstacle points, every mission's path, its trajectory coloured by speed and "
                                   "its attitude frames; for simulate, a time slider replaying the drive with the "
                                   "map growing. Click a legend entry to hide or show a mission. With --html, "
                                   "write the page; otherwise serve it on 127.0.0.1 and open a browser (Ctrl-C "
                                   "stops). Needs plotly: pip install 'ompl_tactical[view]'.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a plan, demo or simulate output directory")
    p.add_argument("--html", metavar="FILE", help="write the page to FILE instead of serving it")
    p.add_argument("--port", type=int, default=8050, help="port to serve on, on 127.0.0.1 (default 8050; 0: any)")
    p.add_argument("--max-points", type=int, default=None,
                   help="terrain vertices + obstacle points to draw (default 40000, at most 2000000; the default "
                        "loads in seconds even without a GPU)")
    p.add_argument("--no-browser", action="store_true", help="serve without opening a browser")
    _common(p, seed=False)
    return parser


class _OneLineFormatter(logging.Formatter):
    """``ompl-tactical COMMAND: warning: message`` for warnings, the bare message otherwise."""

    def __init__(self, command: str) -> None:
        super().__init__("%(message)s")
        self.command = command

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        if record.levelno >= logging.WARNING:
            text = f"ompl-tactical {self.command}: {record.levelname.lower()}: {text}"
        return text


def _setup_logging(verbose: bool, command: str) -> None:
    """``--verbose``: every library's INFO and up. Quiet (the default): other libraries' errors
    only, and this library's own warnings (mu2 = 1, dropped non-finite points...), one line each
    as ``ompl-tactical COMMAND: warning: ...``."""
    if verbose:
        logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
        return
    if not logging.getLogger().handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_OneLineFormatter(command))
        logging.basicConfig(level=logging.ERROR, handlers=[handler])
    logging.getLogger("ompl_tactical").setLevel(logging.WARNING)


def _terminate(signum, frame) -> None:  # noqa: ARG001 (signal handler signature)
    raise Terminated()


#: Commands whose work runs numba kernels (every one but `world` and `view`).
NUMBA_COMMANDS = frozenset(COMMANDS) - {"world", "view", "sweep"}


def _import_numba_uninterrupted() -> None:
    """Import numba with Ctrl-C and SIGTERM deferred, then deliver them.

    Interrupted while its C extensions initialise (``_dispatcher`` importing ``_devicearray``),
    numba prints the KeyboardInterrupt's traceback itself and raises an ImportError that does
    not chain it: a traceback on stderr for a Ctrl-C. Deferred, the signal lands after the
    import (a fraction of a second later) and unwinds like any interrupt.
    """
    from .._signals import DeferredSignals

    with DeferredSignals() as deferred:
        import numba  # noqa: F401
    deferred.raise_if_any()


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 goal not reached, 2 error,
    130 Ctrl-C, 143 SIGTERM). Outputs are complete or absent after any of them."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _setup_logging(args.verbose, args.command)
    received: list[int] = []  # the signals this run got, whatever the exception they turned into

    from .._signals import inside_native_callback, send_again_soon

    def on_signal(signum, frame) -> None:
        if inside_native_callback(frame):  # raised there, it would corrupt a kernel being loaded
            send_again_soon(signum)
            return
        received.append(signum)
        if signum == signal.SIGTERM:
            _terminate(signum, frame)
        raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    previous_hook = sys.unraisablehook

    def swallowed(unraisable) -> None:
        # A KeyboardInterrupt raised inside a C callback cannot propagate: Python prints
        # "Exception ignored ..." and goes on (llvmlite's, where that also corrupts the kernel
        # being loaded, are recognised by on_signal, which sends the signal again instead).
        # Send the signal again a moment later instead (from a timer thread: raised here, it
        # would land in this hook): it reaches Python outside the callback and unwinds like any
        # interrupt (inside another callback, it comes back here and is sent again).
        if isinstance(unraisable.exc_value, KeyboardInterrupt) and received:
            send_again_soon(received[-1])
            return
        previous_hook(unraisable)

    sys.unraisablehook = swallowed
    try:
        if args.command in NUMBA_COMMANDS:
            _import_numba_uninterrupted()
        command = importlib.import_module(f".{COMMANDS[args.command]}", __package__)
        if args.verbose:
            return command.run(args)
        from .._quiet import open3d_quiet

        with open3d_quiet():
            return command.run(args)
    except TacticalError as exc:
        print(f"ompl-tactical {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an OS error no stage could name better (a path, a device)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"ompl-tactical {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except BaseException as exc:  # a Ctrl-C, also as the SystemError of a numba call or the
        interrupt = interrupt_behind(exc)  # ImportError of a C extension it interrupted
        if interrupt is None and not received:
            raise
        # A C extension interrupted while it initialises (numba's _dispatcher importing
        # _devicearray) can raise its ImportError with the KeyboardInterrupt printed, not chained:
        # an exception while a signal this run received unwinds is that signal.
        if isinstance(interrupt, Terminated) or (interrupt is None and received[-1] == signal.SIGTERM):
            print(f"ompl-tactical {args.command}: terminated", file=sys.stderr)
            return 143
        print(f"ompl-tactical {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        sys.unraisablehook = previous_hook
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def run() -> None:
    """The console entry point (``ompl-tactical``, ``python -m ompl_tactical``): :func:`main`,
    then exit with its status.

    Once the command is done and written, Ctrl-C is ignored: a signal landing while the
    interpreter shuts down would otherwise turn a finished run's status into a kill by
    SIGINT. Then the process leaves at once (``os._exit``, stdio and logging flushed): every
    output is closed by then, and the libraries' teardown that a normal exit runs (numba's code
    generator, Open3D, matplotlib: ~0.5 s) does nothing the files need. After an interrupt (130,
    143) this also keeps an interrupted C extension's initialisation (Open3D's, 0.1-0.4 s into a
    command) from printing a leak report from its static destructors and turning the status
    into 1. A process that imported Dask leaves the normal way: Dask closes its clusters and
    clients in exit handlers.
    """
    import logging
    import os

    from .._memory import keep_freed_memory

    keep_freed_memory()  # this process runs one command and exits: reuse freed memory, fault less
    code = main()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if "distributed" in sys.modules and code not in (130, 143):
        sys.exit(code)
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (`| head`) or stream: nothing more to say there
            pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()
