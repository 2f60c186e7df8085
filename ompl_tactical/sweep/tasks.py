"""What a sweep's Dask workers run: build a world's saved map once, and run one task (a planner
and a chunk of runs on one problem) with OMPL's benchmark tooling, writing its log.

Both are idempotent: a map or a task already written is not redone (what makes a rerun of the
sweep resume), and each writes its directory atomically, so a worker killed mid-task leaves
nothing half-written and the task rerun elsewhere writes it whole. A task that fails (a planner
error, a bad start) returns its error instead of raising: it is recorded and the sweep goes on.
"""

from __future__ import annotations

import dataclasses
import json
import time
import traceback
from pathlib import Path

from .spec import SweepSpec, Task, WorldSpec

__all__ = ["build_map", "run_task", "task_dir", "map_dir", "RESULT"]

RESULT = "result.json"
#: Loaded saved maps of this worker process (map directory -> SavedMap): a problem's map is
#: read once per worker, not once per task. The most recent two are kept.
_LOADED: dict[str, object] = {}
_SEEDED: list[int] = []  # the OMPL seed this worker process set (OMPL takes one, before any RNG)


def task_dir(out: str | Path, task: Task) -> Path:
    """Where ``task`` writes its log and ``result.json``."""
    return Path(out) / "tasks" / task.key


def map_dir(out: str | Path, world: WorldSpec) -> Path:
    """The saved map of ``world``: its own directory (a ``map`` world) or ``out/maps/<name>``."""
    return Path(world.path) if world.kind == "map" else Path(out) / "maps" / world.name


def _config(spec: SweepSpec, world: WorldSpec, mission: str | None = None):
    from ..config import load_config
    from ..planning import mission_config

    config = load_config(spec.config)
    if world.kind == "builtin":
        config = dataclasses.replace(config, world=dataclasses.replace(config.world, seed=world.seed))
    return mission_config(mission, config) if mission else config


def build_map(world: WorldSpec, spec: SweepSpec, out: str) -> str:
    """The saved map of ``world`` (built into ``out/maps/<name>`` unless there and fresh)."""
    from ..errors import TacticalError
    from ..saved_map import is_saved_map, load_saved_map

    config = _config(spec, world)
    target = map_dir(out, world)
    if world.kind == "map" or is_saved_map(target):
        try:
            load_saved_map(target, config)  # checksums and staleness, once, here
            return str(target)
        except TacticalError:
            if world.kind == "map":
                raise
    from .._atomic import atomic_directory
    from ..geo import OutputFrame
    from ..pipeline import terrain_from_cloud
    from ..planning import TacticalPlanner
    from ..saved_map import save_map

    if world.kind == "builtin":
        from ..world import builtin_cloud

        _, cloud = builtin_cloud(config.world)
        source = f"builtin world seed {world.seed}"
    else:
        from ..pointcloud import read_cloud

        cloud = read_cloud(world.path, units=world.units)
        source = world.path
    stage = terrain_from_cloud(cloud, config, spec.seed)
    planner = TacticalPlanner(stage.tmap, config.vehicle, config.planner)
    with atomic_directory(target) as tmp:
        save_map(tmp, stage.tmap, planner, config, OutputFrame.of_cloud(cloud), source,
                 {"units": world.units, "drop_outliers": False, "mode": config.segmentation.mode,
                  "ground_truth": False, "seed": spec.seed})
    return str(target)


def _saved_map(path: str, config):
    from ..saved_map import load_saved_map

    if path not in _LOADED:
        while len(_LOADED) >= 2:
            _LOADED.pop(next(iter(_LOADED)))
        _LOADED[path] = load_saved_map(path, config, check_source=False)
    return _LOADED[path]


def _endpoints(world: WorldSpec, config, frame):
    import numpy as np

    if world.kind == "builtin":
        w = config.world
        start = np.array(world.start if world.start else w.start_xy_m, float)
        goal = np.array(world.goal if world.goal else w.goal_xy_m, float)
        radius = world.goal_radius if world.goal_radius else config.planner.goal_radius_m
        return start, goal, float(radius)
    start, goal = frame.to_local(np.array(world.start)), frame.to_local(np.array(world.goal))
    radius = world.goal_radius * frame.unit_scale if world.goal_radius else config.planner.goal_radius_m
    return start, goal, float(radius)


def run_task(task: Task, spec: SweepSpec, map_path: str, out: str) -> dict:
    """Run ``task`` on the saved map at ``map_path``; write ``out/tasks/<key>/`` (``benchmark.log``,
    ``result.json``) and return the result record (``status`` ok, or failed with ``error``)."""
    done = task_dir(out, task) / RESULT
    if done.is_file():
        record = json.loads(done.read_text())
        if record.get("status") == "ok":
            return dict(record, skipped=True)
    t0 = time.perf_counter()
    record = {"task": task.key, "problem": task.problem, "planner": task.planner, "chunk": task.chunk,
              "runs": task.runs, "seed": task.seed}
    try:
        record.update(_run(task, spec, map_path, out, t0))
    except Exception as exc:  # noqa: BLE001 (a task's failure is recorded, the sweep goes on)
        from .._atomic import atomic_path

        record.update(status="failed", error=f"{type(exc).__name__}: {exc}", seconds=time.perf_counter() - t0,
                      traceback=traceback.format_exc(limit=6))
        with atomic_path(done) as tmp:
            tmp.write_text(json.dumps(record, indent=1))
    return record


def _run(task: Task, spec: SweepSpec, map_path: str, out: str, t0: float) -> dict:
    from .._atomic import atomic_directory
    from .._quiet import quiet_ompl, silence_exit_leak_report
    from ..ompl_plugin.benchmark import (
        benchmark_problem,
        experiment_properties,
        run_benchmark,
    )

    quiet_ompl(False)
    silence_exit_leak_report()
    if not _SEEDED:  # OMPL's seed is per process, set before any OMPL object exists
        from ompl import util as ou

        ou.RNG.setSeed(int(spec.seed) + 1)
        _SEEDED.append(spec.seed + 1)
    world = spec.world(task.world)
    config = _config(spec, world, task.mission)
    saved = _saved_map(map_path, config)
    start, goal, radius = _endpoints(world, config, saved.frame)
    t_setup = time.perf_counter()
    problem = benchmark_problem(saved, config, start, goal, radius, seed=task.seed, kinematics=task.kinematics)
    source = f"built-in world seed {world.seed}" if world.kind == "builtin" else saved.source
    props = experiment_properties(problem, source)  # as `benchmark` writes them: the same database columns
    with atomic_directory(task_dir(out, task)) as tmp:
        t_run = time.perf_counter()
        run_benchmark(problem, [task.planner], spec.time, task.runs, tmp, experiment=task.problem, progress=False,
                      properties=props, database=False)
        t_end = time.perf_counter()
        record = {"status": "ok", "seconds": t_end - t0, "setup_s": t_run - t_setup, "run_s": t_end - t_run,
                  "load_s": t_setup - t0}
        (tmp / RESULT).write_text(json.dumps(dict(record, task=task.key), indent=1))
    del problem
    return record
