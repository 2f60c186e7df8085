"""What the subcommands share: reading the CLOUD argument, endpoints, printing, small writers."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

from ..errors import TacticalError

__all__ = ["BUILTIN", "load", "read", "read_saved_map", "saved_map_endpoints", "endpoints", "say", "say_notes", "write_path_csv",
           "write_json", "writes_directory"]

BUILTIN = "builtin"


def writes_directory(work: Callable[[argparse.Namespace, Path], int]) -> Callable[[argparse.Namespace], int]:
    """The ``run(args)`` of a command whose ``work(args, out)`` writes the directory ``args.out``.

    The outputs go into a temporary directory that replaces ``args.out`` whole at the end
    (:func:`~ompl_tactical._atomic.atomic_directory`): complete, or not at all.
    """
    from .._atomic import atomic_directory

    def run(args: argparse.Namespace) -> int:
        with atomic_directory(args.out) as out:
            return work(args, out)

    run.__doc__ = f"Carry out the command (:func:`{work.__module__}._work`) into ``args.out`` as one set."
    return run


def load(args):
    """The configuration of ``--config`` (defaults without it)."""
    from ..config import load_config

    return load_config(getattr(args, "config", None))


def read(args, config):
    """(cloud, world or None) for a CLOUD argument."""
    if args.cloud == BUILTIN:
        from ..world import builtin_cloud

        world, cloud = builtin_cloud(config.world, progress=sys.stderr.isatty())
        return cloud, world
    from ..pointcloud import read_cloud

    cloud = read_cloud(args.cloud, units=args.units)
    if getattr(args, "drop_outliers", False):
        from ..pointcloud.outliers import drop_outliers

        cloud = drop_outliers(cloud)
    return cloud, None


def read_saved_map(args, config):
    """The saved map of a CLOUD argument that is a ``terrain --out`` directory, or None. The
    options that shape a map (--units, --drop-outliers, --mode, --ground-truth) are refused
    with one: the map was built with its own, recorded in its manifest."""
    from ..saved_map import is_saved_map, load_saved_map

    if args.cloud == BUILTIN or not is_saved_map(args.cloud):
        return None
    given = [f"--{name.replace('_', '-')}" for name in ("units", "drop_outliers", "mode", "ground_truth")
             if getattr(args, name, None)]
    if given:
        raise TacticalError(f"{args.cloud} is a saved terrain map, built with its own reading and segmentation "
                            f"options (its manifest.json): {', '.join(given)} do not apply")
    saved = load_saved_map(args.cloud, config)
    say(f"{args.cloud}: saved terrain map of {saved.source} ({saved.load_s:.2f} s to load)")
    return saved


def saved_map_endpoints(args, saved, config):
    """:func:`endpoints` on a saved map: in its source cloud's frame and units, with the built-in
    world's r0 and goal disk as the defaults for the built-in world's map."""
    import types

    world = types.SimpleNamespace(config=config.world) if saved.is_builtin else None
    return endpoints(args, saved.frame, world, config)


def endpoints(args, cloud, world, config):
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
    if not (np.isfinite(args.goal_radius) and args.goal_radius > 0):
        raise TacticalError(f"`--goal-radius` must be a finite number > 0, got {args.goal_radius}")
    return start, goal, args.goal_radius * cloud.unit_scale


def say(msg: str) -> None:
    """One line of the command's report, on stdout."""
    print(msg, flush=True)


def say_notes(cloud) -> None:
    """The reader's notes about a cloud (dropped rows, units, ...)."""
    for note in cloud.notes:
        say(note if note.startswith("built-in") else f"{cloud.source}: {note}")


def write_path_csv(path: Path, xyz) -> None:
    """``x,y,z`` rows, atomically."""
    from .._atomic import atomic_path

    with atomic_path(path) as tmp:
        with tmp.open("w") as fh:
            fh.write("x,y,z\n")
            for x, y, z in xyz:
                fh.write(f"{x:.4f},{y:.4f},{z:.4f}\n")


def write_json(path: Path, data) -> None:
    """Indented JSON, atomically."""
    from .._atomic import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2))
