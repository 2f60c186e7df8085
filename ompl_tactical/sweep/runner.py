"""Running a sweep on Dask: a ``LocalCluster`` of worker processes (one thread each, loopback
only) or any scheduler, one task per (problem, planner, chunk of runs), each world's saved map
built once as a task of its own; then the logs merged per problem and converted with OMPL's
``ompl_benchmark_statistics`` into one database, a CSV of runs and summary figures.

Fault tolerance: a task that fails is recorded with its error (``result.json``) and the sweep
goes on; a worker process that dies mid-task has the task rerun on another worker (Dask's
``retries``), and since a task writes its directory atomically, nothing is lost or counted
twice; a rerun of the same command skips every task already written.
"""

from __future__ import annotations

import csv
import json
import shutil
import sqlite3
import time
from dataclasses import dataclass, field
from pathlib import Path

from .._signals import DeferredSignals
from ..errors import ConfigError, TacticalError
from .logs import merge_logs
from .spec import SweepSpec
from .tasks import RESULT, build_map, run_task, task_dir

__all__ = ["run_sweep", "SweepResult", "merge_sweep"]


@dataclass
class SweepResult:
    """What a sweep did: task records (ok, failed, skipped), outputs and seconds."""

    records: list[dict] = field(default_factory=list)
    outputs: dict[str, Path] = field(default_factory=dict)
    seconds: float = 0.0
    workers: int = 0
    dashboard: str | None = None
    interrupted: bool = False
    timings: dict = field(default_factory=dict)  # cluster_start_s, merge_s

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.records if r.get("status") != "ok"]


def _check_planners(spec: SweepSpec) -> None:
    from ..ompl_plugin.benchmark import parse_planners

    for k in spec.kinematics:
        try:
            parse_planners(",".join(spec.planners), k)
        except TacticalError as exc:
            raise ConfigError(f"{spec.source}: `planners` with kinematics {k!r}: {exc}") from None


def _client(workers: int | None, scheduler: str | None, verbose: bool = False):
    """(client, cluster or None). A LocalCluster listens on 127.0.0.1 only, dashboard included.
    Dask's own logging (scheduler and worker chatter, the tracebacks of connections closed at
    shutdown) is silenced unless ``verbose``."""
    import logging

    if not verbose:
        for name in ("distributed", "bokeh", "tornado"):
            logging.getLogger(name).setLevel(logging.CRITICAL)
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise TacticalError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    import os

    n = workers or os.cpu_count() or 1  # (the CLI refuses --workers < 1)
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address="127.0.0.1:0", silence_logs=logging.INFO if verbose else logging.CRITICAL)
    return Client(cluster), cluster


def run_sweep(spec: SweepSpec, out: str | Path, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, say=print, verbose: bool = False) -> SweepResult:
    """Run ``spec`` into ``out`` (resumable: finished tasks are skipped); returns the result."""
    from distributed import as_completed

    from .._progress import progress_bar

    _check_planners(spec)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tasks = spec.tasks()
    result = SweepResult()
    todo = []
    for t in tasks:
        f = task_dir(out, t) / RESULT
        record = json.loads(f.read_text()) if f.is_file() else {}
        if record.get("status") == "ok":
            result.records.append(dict(record, skipped=True))
        else:
            todo.append(t)
    timings = {"cluster_start_s": 0.0, "merge_s": 0.0}
    if todo:
        t_c = time.perf_counter()
        client, cluster = _client(workers, scheduler, verbose)
        timings["cluster_start_s"] = time.perf_counter() - t_c
        result.workers = len(client.scheduler_info()["workers"])
        result.dashboard = client.dashboard_link
        say(f"sweep: {len(tasks)} tasks ({len(tasks) - len(todo)} done before), {result.workers} workers; "
            f"dashboard {result.dashboard}")
        try:
            maps = {w.name: client.submit(build_map, w, spec, str(out), key=f"map-{w.name}", pure=False, retries=2)
                    for w in spec.worlds if any(t.world == w.name for t in todo)}
            futures = {client.submit(run_task, t, spec, maps[t.world], str(out), key=f"task-{t.key}", pure=False,
                                     retries=3): t for t in todo}
            with progress_bar(len(futures), "sweep", "task", enabled=progress) as bar:
                for fut in as_completed(futures):
                    t = futures[fut]
                    try:
                        record = fut.result()
                    except Exception as exc:  # noqa: BLE001 (the map failed, or the worker died past the retries)
                        record = {"task": t.key, "problem": t.problem, "planner": t.planner, "chunk": t.chunk,
                                  "status": "failed", "error": f"{type(exc).__name__}: {exc}"}
                    result.records.append(record)
                    bar.update(1)
        except KeyboardInterrupt:
            result.interrupted = True
            say("sweep: interrupted; stopping the workers and keeping the tasks that finished")
        finally:
            with DeferredSignals():  # a second Ctrl-C waits until what finished is merged
                client.close()
                if cluster is not None:
                    cluster.close()
    with DeferredSignals():
        for leftover in (out / "tasks").glob(".*.tmp*"):  # temporaries of a worker killed mid-task
            shutil.rmtree(leftover, ignore_errors=True)
        t_m = time.perf_counter()
        result.outputs = merge_sweep(spec, out)
        timings["merge_s"] = time.perf_counter() - t_m
        result.seconds = time.perf_counter() - t0
        result.timings = timings
        summary = {"spec": spec.source, "tasks": len(tasks),
                   "ok": sum(r.get("status") == "ok" for r in result.records),
                   "failed": [{"task": r["task"], "error": r.get("error")} for r in result.failed],
                   "skipped": sum(bool(r.get("skipped")) for r in result.records), "workers": result.workers,
                   "seconds": round(result.seconds, 3), "interrupted": result.interrupted,
                   **{k: round(v, 3) for k, v in timings.items()}}
        (out / "sweep.json").write_text(json.dumps(summary, indent=1))
    result.outputs["summary"] = out / "sweep.json"
    return result


def merge_sweep(spec: SweepSpec, out: str | Path) -> dict[str, Path]:
    """Merge the finished tasks' logs per problem (``problems/<problem>.log``), convert them into
    ``sweep.db`` with OMPL's converter, write ``runs.csv`` and the figures."""
    from .._atomic import atomic_path
    from ..ompl_plugin.benchmark import to_database

    out = Path(out)
    by_problem: dict[str, list[Path]] = {}
    for t in spec.tasks():
        d = task_dir(out, t)
        if (d / RESULT).is_file() and json.loads((d / RESULT).read_text()).get("status") == "ok":
            by_problem.setdefault(t.problem, []).append(d / "benchmark.log")
    logs = []
    for problem, paths in by_problem.items():
        merged = merge_logs([p.read_text() for p in paths], where=problem)  # planners in the spec's order
        path = out / "problems" / f"{problem}.log"
        with atomic_path(path) as tmp:
            tmp.write_text(merged)
        logs.append(path)
    outputs: dict[str, Path] = {}
    if not logs:
        return outputs
    db = out / "sweep.db"
    with atomic_path(db) as tmp:
        to_database(logs, tmp)
    outputs["db"] = db
    outputs["csv"] = _runs_csv(db, out / "runs.csv")
    outputs.update(_figures(db, out))
    return outputs


def _runs_csv(db: Path, path: Path) -> Path:
    """One row per run: the experiment's name and properties, the planner, every run column."""
    from .._atomic import atomic_path

    con = sqlite3.connect(str(db))
    try:
        exp_cols = [c[1] for c in con.execute("PRAGMA table_info(experiments)")]
        run_cols = [c[1] for c in con.execute("PRAGMA table_info(runs)")]
        keep_exp = [c for c in exp_cols if c not in ("id", "setup", "cpuinfo", "hostname", "date", "version")]
        q = (f"SELECT {', '.join('e.' + c for c in keep_exp)}, p.name, {', '.join('r.' + c for c in run_cols)} "
             "FROM runs r JOIN experiments e ON r.experimentid = e.id JOIN plannerConfigs p ON r.plannerid = p.id "
             "ORDER BY r.id")
        rows = con.execute(q).fetchall()
    finally:
        con.close()
    header = [f"experiment_{c}" if c == "name" else c for c in keep_exp] + ["planner"] + [f"run_{c}" if c in (
        "id", "name") else c for c in run_cols]
    with atomic_path(path) as tmp, tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def _figures(db: Path, out: Path) -> dict[str, Path]:
    """``cost_ratio.png`` (per problem, A*'s median cost over the best sampling planner's median)
    and ``planners.png`` (success rate and time to first solution per planner)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..ompl_plugin.benchmark import read_runs_by_experiment
    from ..plots.terrain_plot import save_figure

    by_exp = read_runs_by_experiment(db)
    names, ratios = [], []
    per_planner: dict[str, list] = {}
    for exp, runs in by_exp.items():
        med = {}
        for r in runs:
            per_planner.setdefault(r.planner, []).append(r)
        for p in {r.planner for r in runs}:
            costs = [r.cost for r in runs if r.planner == p and r.solved]
            med[p] = float(np.median(costs)) if costs else float("nan")
        ours = [v for p, v in med.items() if p.startswith("TacticalAStar") or p.startswith("TacticalKinematic")]
        sampling = [v for p, v in med.items() if not (p.startswith("Tactical")) and np.isfinite(v)]
        if ours and sampling and np.isfinite(ours[0]):
            names.append(exp)
            ratios.append(ours[0] / min(sampling))
    paths = {}
    fig, ax = plt.subplots(figsize=(max(5.0, 0.9 * len(names) + 2), 4), dpi=110)
    ax.bar(range(len(names)), ratios, color="#377eb8")
    ax.axhline(1.0, color="black", lw=0.8)
    ax.set_xticks(range(len(names)), [n.replace("__", "\n") for n in names], fontsize=7)
    ax.set_ylabel("A* median cost / best sampling median")
    ax.set_title("Cost of A* relative to the best sampling planner, per problem")
    fig.tight_layout()
    paths["cost_ratio"] = save_figure(fig, out / "cost_ratio.png")
    planners = sorted(per_planner)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4), dpi=110)
    a1.bar(range(len(planners)), [np.mean([r.solved for r in per_planner[p]]) for p in planners], color="#4daf4a")
    a1.set_xticks(range(len(planners)), planners, rotation=30, ha="right", fontsize=8)
    a1.set_ylabel("success rate")
    a1.set_ylim(0, 1.05)
    data = [[r.first_solution_s for r in per_planner[p] if r.solved] or [np.nan] for p in planners]
    a2.boxplot(data, tick_labels=planners)
    a2.set_yscale("log")
    a2.tick_params(axis="x", rotation=30, labelsize=8)
    a2.set_ylabel("time to first solution [s]")
    fig.suptitle("Every problem of the sweep, per planner")
    fig.tight_layout()
    paths["planners"] = save_figure(fig, out / "planners.png")
    return paths
