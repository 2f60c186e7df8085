"""``ompl-tactical benchmark``: our A* against OMPL's planners with OMPL's benchmark tooling."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import TacticalError
from ._common import (
    BUILTIN,
    endpoints,
    load,
    read,
    read_saved_map,
    saved_map_endpoints,
    say,
    writes_directory,
)

__all__ = ["run"]


def _work(args, out: Path) -> int:
    """Carry out ``benchmark``, writing into ``out``; returns the exit status."""
    from .._quiet import quiet_ompl, silence_exit_leak_report
    from ..planning import mission_config

    if args.runs < 1:
        raise TacticalError(f"`--runs` must be >= 1, got {args.runs}")
    if not (0 < args.time < float("inf")):
        raise TacticalError(f"`--time` must be a finite number of seconds > 0, got {args.time}")
    config = mission_config(args.mission, load(args))
    quiet_ompl(args.verbose)
    if not args.verbose:
        silence_exit_leak_report()
    from ..ompl_plugin.benchmark import (
        benchmark_problem,
        experiment_properties,
        format_runs,
        parse_planners,
        read_runs,
        run_benchmark,
    )
    from ..plots import plot_benchmark

    kinematics = args.kinematics or config.planner.kinematics
    planners = parse_planners(args.planners, kinematics)
    from ompl import util as ou

    ou.RNG.setSeed(int(args.seed) + 1)  # once, before any OMPL object exists (OMPL rejects seed 0)
    where = argparse.Namespace(cloud=args.cloud or BUILTIN, units=args.units, drop_outliers=args.drop_outliers,
                               ground_truth=args.ground_truth)
    saved = read_saved_map(where, config)
    if saved is not None:  # a `terrain --out` directory: the map and graph as built
        start, goal, radius = saved_map_endpoints(args, saved, config)
        if config.planner.mu4 > 0:  # the covert term's prior: from the saved map's cache when there
            from ..pipeline import attach_visibility_prior

            attach_visibility_prior(saved.planner.layer, saved.tmap.surface_points(), config,
                                    cache_dir=saved.directory / "visibility")
        problem = benchmark_problem(saved, config, start, goal, radius, seed=args.seed, kinematics=kinematics)
        source = f"built-in world seed {config.world.seed}" if saved.is_builtin else saved.source
    else:
        cloud, world = read(where, config)
        start, goal, radius = endpoints(args, cloud, world, config)
        problem = benchmark_problem(cloud, config, start, goal, radius, seed=args.seed,
                                    ground_truth=args.ground_truth, kinematics=kinematics)
        source = f"built-in world seed {config.world.seed}" if world is not None else cloud.source
    paths = run_benchmark(problem, planners, args.time, args.runs, out,
                          experiment="_".join(f"{config.name or 'mission'} {kinematics}".split()), progress=True,
                          properties=experiment_properties(problem, source), simplify=args.simplify)
    runs = read_runs(paths["db"])
    plot_benchmark(runs, out / "benchmark.png", title=f"{config.name} ({kinematics}): {args.runs} runs x {args.time:g} s per planner")
    for line in format_runs(runs):
        say(line)
    if "invalid" in paths:
        rows = paths["invalid"].read_text().splitlines()[1:]
        say(f"{len(rows)} claimed solutions failed the check (counted as failures): see {Path(args.out) / 'invalid_solutions.csv'}")
    final = Path(args.out)
    say(f"wrote {final / paths['log'].name}, {final / paths['db'].name}, {final / 'benchmark.png'}")
    del problem
    return 0


run = writes_directory(_work)
