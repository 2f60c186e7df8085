"""Benchmarks with OMPL's own tooling: ``ompl.tools.Benchmark``, its log format and its
SQLite database (``ompl_benchmark_statistics``), which Planner Arena reads.

The Benchmark cannot add per-run columns itself (edits to a run in a post-run event
are made on a copy), so the post-run event computes, for every planner alike, the
kappa objective's cost of the returned path (eq. 3, unscaled) and its 3-D length, and
:func:`merge_run_columns` writes them into the saved log as two more run properties,
``solution cost REAL`` and ``path length 3d REAL``, in OMPL's grammar. The log is then
converted with the bundled ``readBenchmarkLog``; the time to the first solution comes
from the progress table (the first sample with a finite ``best cost``) where the
planner reports one, else it is the run's time.
"""

from __future__ import annotations

import math
import os
import sqlite3
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from .._progress import progress_bar
from .._signals import DeferredSignals
from ..config import DEFAULT_PLANNERS, TacticalConfig
from ..errors import ConfigError
from ..planning.cost import GoalDisk
from .planners import refusal
from .problem import TerrainProblem

__all__ = ["SIMPLIFY_COLUMNS", "benchmark_problem", "run_benchmark", "experiment_properties", "describe_objective",
           "rescale_best_cost", "fill_our_planner_rows", "merge_run_columns", "read_runs", "format_runs", "parse_planners",
           "BenchmarkRun", "EXTRA_COLUMNS", "read_runs_by_experiment", "to_database"]

EXTRA_COLUMNS = ("solution cost REAL", "path length 3d REAL", "solution valid BOOLEAN")
#: With ``simplify``: the cost-non-increasing shortcut of each valid path (R^2), in OMPL's
#: own simplification column names where they exist.
SIMPLIFY_COLUMNS = ("simplified solution cost REAL", "simplified solution length REAL", "simplification time REAL")


@dataclass(frozen=True)
class BenchmarkRun:
    """One run of the database: planner, outcome, seconds, eq. (3) cost and 3-D length (m)."""

    planner: str
    solved: bool
    time_s: float
    first_solution_s: float
    cost: float
    length_m: float


def parse_planners(text: str | None, kinematics: str = "none") -> list[str]:
    """Planner names from a comma-separated list (or ``all``: every planner
    :func:`~.planners.offered_planners` offers), each checked (:func:`~.planners.check_planner`:
    refused ones and unknown names raise with the reason); None gives ``DEFAULT_PLANNERS``
    that the kinematics allow."""
    from .planners import check_planner, offered_planners

    if text is None:
        return [n for n in DEFAULT_PLANNERS if refusal(n, kinematics) is None]
    if text.strip() == "all":
        return list(offered_planners(kinematics))
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise ConfigError("`planners` is empty")
    for n in names:
        check_planner(n, kinematics)
    return names


def merge_run_columns(log_text: str, extra: dict[str, list[tuple]], columns: tuple[str, ...] = EXTRA_COLUMNS) -> str:
    """Insert ``columns`` (default :data:`EXTRA_COLUMNS`) into every planner block of an OMPL
    benchmark log.

    ``extra[planner name]`` holds one tuple of values per run, in run order, matching
    ``columns`` (``REAL`` values as numbers, NaN for none; ``BOOLEAN`` ones as truth values).
    """
    lines = log_text.splitlines()
    out: list[str] = []
    i = 0
    current = None
    missing = tuple(False if c.endswith(" BOOLEAN") else float("nan") for c in columns)
    while i < len(lines):
        line = lines[i]
        out.append(line)
        if line.endswith("common properties") and i > 0:
            current = _planner_name(lines[i - 1])
        if line.endswith("properties for each run") and not line.endswith("progress properties for each run") \
                and current is not None:
            n_props = int(line.split()[0])
            out[-1] = f"{n_props + len(columns)} properties for each run"
            out.extend(lines[i + 1:i + 1 + n_props])
            out.extend(columns)
            i += 1 + n_props
            n_runs = int(lines[i].split()[0])
            out.append(lines[i])
            values = extra.get(current, [])
            for r in range(n_runs):
                row = lines[i + 1 + r]
                vals = values[r] if r < len(values) else missing
                cells = [str(int(bool(v))) if c.endswith(" BOOLEAN") else ("nan" if not np.isfinite(v) else f"{v:.6f}")
                         for c, v in zip(columns, vals)]
                out.append(row + "".join(f"{cell}; " for cell in cells))
            i += 1 + n_runs
            current = None
            continue
        i += 1
    return "\n".join(out) + "\n"


def _planner_name(block_name: str) -> str:
    """The planner's own name from a log block name ("geometric_RRTstar" -> "RRTstar")."""
    return block_name.split("_", 1)[1] if block_name.startswith(("geometric_", "control_")) else block_name


def read_runs(db_path: str | Path) -> list[BenchmarkRun]:
    """Per-run results from a benchmark database (planner, solved, times, cost, length); a run
    counts as solved only when OMPL says so and our check of its solution agrees
    (``solution valid``)."""
    return [r for runs in read_runs_by_experiment(db_path).values() for r in runs]


def read_runs_by_experiment(db_path: str | Path) -> dict[str, list[BenchmarkRun]]:
    """:func:`read_runs` grouped by experiment name (a sweep's database holds one per problem)."""
    con = sqlite3.connect(str(db_path))
    try:
        rows = con.execute(
            "SELECT runs.id, experiments.name, plannerConfigs.name, runs.solved AND runs.solution_valid, runs.time, "
            "runs.solution_cost, runs.path_length_3d FROM runs JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id "
            "JOIN experiments ON runs.experimentid = experiments.id ORDER BY runs.id").fetchall()
        cols = [c[1] for c in con.execute("PRAGMA table_info(progress)").fetchall()]
        first: dict[int, float] = {}
        if "best_cost" in cols:
            for rid, t in con.execute("SELECT runid, MIN(time) FROM progress WHERE best_cost IS NOT NULL AND "
                                      "best_cost < 1e300 GROUP BY runid"):
                first[rid] = float(t)
    finally:
        con.close()
    out: dict[str, list[BenchmarkRun]] = {}
    for rid, exp, name, solved, t, cost, length in rows:
        name = _planner_name(name)
        ok = bool(solved) and cost is not None
        out.setdefault(exp, []).append(BenchmarkRun(name, ok, float(t), min(first.get(rid, float(t)), float(t)),
                                                    float(cost) if cost is not None else float("nan"),
                                                    float(length) if length is not None else float("nan")))
    return out


def benchmark_problem(cloud, config: TacticalConfig, start_xy, goal_xy, goal_radius_m: float,
                      seed: int = 0, ground_truth: bool = False, kinematics: str | None = None) -> TerrainProblem:
    """The OMPL problem of one benchmark: segment ``cloud`` (or take its labels), build its
    terrain map and set up the :class:`TerrainProblem` (local metres; ``kinematics`` as there).
    ``cloud`` may be a :class:`~ompl_tactical.saved_map.SavedMap` instead: its map and search
    graph are used as they are."""
    from ..planning import compile_astar
    from ..saved_map import SavedMap

    goal = GoalDisk(tuple(goal_xy), goal_radius_m)
    if isinstance(cloud, SavedMap):  # built once: nothing to segment or build
        compile_astar()
        return TerrainProblem(cloud.tmap, config, tuple(start_xy), goal, seed=seed, kinematics=kinematics,
                              astar=cloud.planner)
    from .._progress import StageBar
    from ..pipeline import terrain_from_cloud

    with StageBar("benchmark set-up", ["segment", "terrain map", "layer and graph"]) as bar:
        stage = terrain_from_cloud(cloud, config, seed, None, ground_truth, on_stage=bar.stage)
        bar.stage("layer and graph")
        compile_astar()
        return TerrainProblem(stage.tmap, config, tuple(start_xy), goal, seed=seed, kinematics=kinematics)


def format_runs(runs: list[BenchmarkRun]) -> list[str]:
    """The per-planner table: success, median time to first solution, median and best cost, length."""
    names = list(dict.fromkeys(r.planner for r in runs))
    w = max([len("planner"), *map(len, names)])
    lines = [f"{'planner':{w}s} {'success':>8s} {'first sol.':>11s} {'cost med':>9s} {'cost best':>10s} {'length':>8s}"]
    for name in names:
        rr = [r for r in runs if r.planner == name]
        ok = [r for r in rr if r.solved]
        if ok:
            lines.append(f"{name:{w}s} {len(ok) / len(rr):8.0%} {np.median([r.first_solution_s for r in ok]):10.3f}s "
                         f"{np.median([r.cost for r in ok]):9.1f} {min(r.cost for r in ok):10.1f} "
                         f"{np.median([r.length_m for r in ok]):8.1f}")
        else:
            lines.append(f"{name:{w}s} {0:8.0%} {'-':>11s} {'-':>9s} {'-':>10s} {'-':>8s}")
    return lines


def experiment_properties(problem: TerrainProblem, source: str = "<memory>") -> dict[str, float | str]:
    """What tells one benchmark experiment from another in Planner Arena: the mission's mu
    values, the map, the vehicle, the kinematics and the objective, as OMPL experiment
    properties (columns of the database's ``experiments`` table)."""
    cfg, cost = problem.config, problem.cost
    v = cfg.vehicle
    return {
        "mission": cfg.name or "custom", "mu1": float(cost.mu1), "mu2": float(cost.mu2), "mu3": float(cost.mu3),
        "map": str(source), "kinematics": problem.kinematics,
        "vehicle_length_m": float(v.length_m), "vehicle_width_m": float(v.width_m),
        "vehicle_height_m": float(v.height_m), "min_turn_radius_m": float(v.min_turn_radius_m),
        "objective": OBJECTIVE_DESCRIPTION,
        "start_x_m": float(problem.start_xy[0]), "start_y_m": float(problem.start_xy[1]),
        "goal_x_m": float(problem.goal.centre_xy[0]), "goal_y_m": float(problem.goal.centre_xy[1]),
        "goal_radius_m": float(problem.goal.radius_m),
    }


#: How the kappa objective is named in the log (OMPL's own line says "Path Length": the
#: objective derives from PathLengthOptimizationObjective, whose description it cannot set).
OBJECTIVE_DESCRIPTION = "kappa-weighted length, eq. (3), metres; every cost column in these units"


def describe_objective(log_text: str, cost) -> str:
    """Replace the log's "Optimization Objective: Path Length" line with what it optimises."""
    import re

    line = (f"Optimization Objective: kappa-weighted length, eq. (3), mu1 = {cost.mu1:g}, mu2 = {cost.mu2:g}, "
            f"mu3 = {cost.mu3:g}; costs in metres of eq. (3) (the planners' internal x 1/(1 - mu2) undone)")
    return re.sub(r"^Optimization Objective: Path Length.*$", line, log_text, flags=re.M)


def fill_our_planner_rows(log_text: str, ours: dict[str, list[tuple[float, float, int]]], graph_edges: int,
                          time_limit_s: float | None = None, period_s: float = 0.05) -> str:
    """Give our planners' blocks what OMPL's planners report: ``best cost`` (the eq. (3) cost of
    the path, the only one A* finds), ``graph states`` (the nodes it expanded), ``graph motions``
    (the search graph's directed edges) and a progress table, so Planner Arena's progress plots
    show A* too. ``ours[planner name]`` holds (cost, seconds, expanded) per run.

    Progress is sampled as OMPL samples an anytime planner's (every ``period_s``, the request's
    time between updates): from A*'s finish to ``time_limit_s``, its best cost is the cost it
    returned (it does not change after), one sample at the finish when no limit is given or the
    run failed. The samples matter to Planner Arena 1.0.1 as well: its progress plot (a loess
    smoother, span 0.1) crashes the server (segmentation fault in scikit-misc) on a planner with
    fewer than about 10 progress rows and reports an error below about 60. A Python planner
    cannot register progress properties (the bindings do not expose
    ``addPlannerProgressProperty``): the log is completed here instead.
    """
    def samples(cost: float, finish: float) -> str:
        if time_limit_s is None or not math.isfinite(cost) or finish >= time_limit_s:
            return f"{cost:.6f},{finish:.6f},;"
        last = math.floor(time_limit_s / period_s + 1e-9)  # 0.3 / 0.05 is 5.999...
        times = [finish] + [period_s * k for k in range(math.floor(finish / period_s) + 1, last + 1)
                            if period_s * k > finish]
        return "".join(f"{cost:.6f},{t:.6f},;" for t in times)

    lines = log_text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        name = line.removeprefix("geometric_")
        if line.startswith("geometric_") and name in ours:
            stats = ours[name]
            j = i + 1
            while j < len(lines) and not lines[j].endswith("properties for each run"):
                j += 1
            out.extend(lines[i:j])
            n = int(lines[j].split()[0])
            names = lines[j + 1:j + 1 + n]
            runs_line = lines[j + 1 + n]
            k = int(runs_line.split()[0])
            rows = lines[j + 2 + n:j + 2 + n + k]
            states = names.index("graph states INTEGER") if "graph states INTEGER" in names else None
            motions = names.index("graph motions INTEGER") if "graph motions INTEGER" in names else None
            out.append(f"{n + 1} properties for each run")
            out.extend(names + ["best cost DOUBLE"])
            out.append(runs_line)
            for r, row in enumerate(rows):
                vals = row.rstrip().rstrip(";").split("; ")
                cost, _, expanded = stats[r] if r < len(stats) else (float("nan"), 0.0, 0)
                if states is not None:
                    vals[states] = str(expanded)
                if motions is not None:
                    vals[motions] = str(int(graph_edges))
                out.append("; ".join(vals + [f"{cost:.6f}"]) + "; ")
            i = j + 2 + n + k
            rest = []
            while i < len(lines) and lines[i] != ".":
                rest.append(lines[i])
                i += 1
            if not any(x.endswith("progress properties for each run") for x in rest):
                rest = ["2 progress properties for each run", "best cost DOUBLE", "time REAL", f"{k} runs"] + [
                    samples(c, t) for c, t, _ in (stats + [(float("nan"), 0.0, 0)] * k)[:k]]
            out.extend(rest)
            continue
        out.append(line)
        i += 1
    return "\n".join(out) + ("\n" if log_text.endswith("\n") else "")


def rescale_best_cost(log_text: str, factor: float) -> str:
    """Multiply every ``best cost`` of an OMPL benchmark log (the run column and the progress
    samples) by ``factor``: the objective hands OMPL eq. (3) x 1 / (1 - mu2) (so its heuristic
    stays admissible), and ``factor`` = 1 - mu2 turns OMPL's numbers back into eq. (3) metres,
    the unit of ``solution cost``."""
    if factor == 1.0:
        return log_text
    lines = log_text.splitlines()
    out: list[str] = []
    i = 0

    def scaled(v: str) -> str:
        try:
            x = float(v)
        except ValueError:
            return v
        return v if not np.isfinite(x) else f"{x * factor:.6g}"

    while i < len(lines):
        line = lines[i]
        out.append(line)
        i += 1
        words = line.split()
        progress = line.endswith("progress properties for each run")
        if not (line.endswith("properties for each run") and words and words[0].isdigit()):
            continue
        n = int(words[0])
        names = lines[i:i + n]
        out.extend(names)
        i += n
        col = next((k for k, nm in enumerate(names) if nm.startswith("best cost ")), None)
        if i < len(lines) and lines[i].split()[-1:] == ["runs"]:
            runs = int(lines[i].split()[0])
            out.append(lines[i])
            i += 1
            for row in lines[i:i + runs]:
                if col is None:
                    out.append(row)
                elif progress:
                    samples = [smp.split(",") for smp in row.split(";")]
                    out.append(";".join(",".join(scaled(v) if k == col else v for k, v in enumerate(smp))
                                        for smp in samples))
                else:
                    vals = row.split("; ")
                    if col < len(vals):
                        vals[col] = scaled(vals[col])
                    out.append("; ".join(vals))
            i += runs
    return "\n".join(out) + ("\n" if log_text.endswith("\n") else "")


def run_benchmark(problem: TerrainProblem, planners: list[str], time_s: float, runs: int, out_dir: str | Path,
                  experiment: str = "ompl_tactical", progress: bool = True,
                  properties: dict[str, float | str] | None = None, simplify: bool = False,
                  database: bool = True) -> dict[str, Path]:
    """Run ``planners`` ``runs`` times each for ``time_s`` seconds on ``problem``.

    ``simplify`` (R^2 only) also shortcuts every valid path with the cost-non-increasing
    shortcut (:meth:`TerrainProblem.shortcut_xy`; OMPL's own simplifier shortens by length and
    can raise the kappa cost) and records :data:`SIMPLIFY_COLUMNS`.

    Writes ``benchmark.log`` (OMPL's format, with the extra columns) and (unless ``database``
    is False: a sweep converts its merged logs once) ``benchmark.db`` into ``out_dir``; returns
    their paths. ``experiment`` is one word: OMPL's log reader
    (``ompl_benchmark_statistics``) keeps only the last whitespace-separated word of the
    ``Experiment`` line, so a name with spaces reaches the database (and Planner Arena's problem
    menu) cut short and is refused here. Every claimed solution is checked
    (:meth:`TerrainProblem.check_solution`): one that fails counts as unsolved (``solution
    valid`` 0, no cost) and its reason goes to ``invalid_solutions.csv`` (key ``invalid``).
    """
    from ompl import tools as ot

    if not (0 < time_s < float("inf")):
        raise ConfigError(f"`time` must be > 0 seconds, got {time_s!r}")
    if not (isinstance(runs, int) and runs >= 1):
        raise ConfigError(f"`runs` must be an integer >= 1, got {runs!r}")
    if not isinstance(experiment, str) or not experiment or any(c.isspace() for c in experiment):
        raise ConfigError(f"`experiment` must be one non-empty word (OMPL's log reader keeps only the last word "
                          f"of the experiment line), got {experiment!r}; e.g. "
                          f"{'_'.join(str(experiment).split()) or 'ompl_tactical'!r}")
    if simplify and problem.kinematics != "none":
        raise ConfigError(f"`simplify` shortcuts with straight motions, which kinematics {problem.kinematics!r} "
                          "forbids")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ss = problem.simple_setup()
    bm = ot.Benchmark(ss, experiment)
    for key, value in (experiment_properties(problem) if properties is None else properties).items():
        kind = "REAL" if isinstance(value, (int, float)) and not isinstance(value, bool) else "VARCHAR(256)"
        bm.addExperimentParameter(str(key), kind, str(value).replace("\n", " "))
    objs = [problem.make_planner(n, time_s=time_s) for n in planners]
    for p in objs:
        bm.addPlanner(p)
    extra: dict[str, list[tuple[float, float, bool]]] = {}
    ours: dict[str, list[tuple[float, float, int]]] = {}
    invalid: list[tuple[str, int, str]] = []
    bar = progress_bar(total=len(planners) * runs, desc="benchmark runs", unit="run", enabled=progress)
    pdef = ss.getProblemDefinition()

    deferred = _DeferredSignals(time_s)

    def pre_run(planner) -> None:
        deferred.raise_if_any()  # between runs, no OMPL thread is alive: unwinding is safe here
        pdef.clearSolutionPaths()

    def post_run(planner, run) -> None:
        name = planner.getName()
        cost = length = s_cost = s_length = s_time = float("nan")
        valid = False
        if pdef.hasExactSolution():  # the planner's claim, checked (AORRTC-like bad paths count as failures)
            why = problem.check_solution(ss)
            if why is None:
                xy = problem.path_xy(ss)
                valid = True
                if len(xy) >= 2:
                    cost = problem.objective.path_cost(xy)
                    length = problem.path_length_3d(xy)
                    if simplify:
                        t0 = time.perf_counter()
                        short = problem.shortcut_xy(xy)
                        s_time = time.perf_counter() - t0
                        s_cost, s_length = problem.objective.path_cost(short), problem.path_length_3d(short)
            else:
                invalid.append((name, len(extra.get(name, [])), why))
        extra.setdefault(name, []).append((cost, length, valid) + ((s_cost, s_length, s_time) if simplify else ()))
        result = getattr(planner, "last_result", None)  # our A*: its expansions and time
        if result is not None:
            ours.setdefault(name, []).append((cost, float(result.planning_time_s), int(result.expanded_nodes)))
        bar.update(1)

    bm.setPreRunEvent(pre_run)
    bm.setPostRunEvent(post_run)
    req = ot.Request(float(time_s), 4096.0, int(runs), 0.05, False, False, False)
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)  # anything the Benchmark writes beside the log stays out of the user's folder
        try:
            with deferred:
                bm.benchmark(req)
            deferred.raise_if_any()
            raw = Path(tmp) / "raw.log"
            bm.saveResultsToFile(str(raw))
            text = raw.read_text()
        finally:
            os.chdir(cwd)
    bar.close()
    columns = EXTRA_COLUMNS + (SIMPLIFY_COLUMNS if simplify else ())
    merged = rescale_best_cost(merge_run_columns(text, extra, columns), 1.0 / problem.objective.scale)
    merged = describe_objective(fill_our_planner_rows(merged, ours, problem.astar.graph.n_edges, time_s, 0.05), problem.cost)
    paths = {"log": out_dir / "benchmark.log"}
    with atomic_path(paths["log"]) as tmp_log:
        tmp_log.write_text(merged)
    if database:
        paths["db"] = out_dir / "benchmark.db"
        with atomic_path(paths["db"]) as tmp_db:
            to_database([paths["log"]], tmp_db)
    if invalid:  # runs whose claimed solution failed the check: why, one line each
        paths["invalid"] = out_dir / "invalid_solutions.csv"
        with atomic_path(paths["invalid"]) as tmp_csv:
            tmp_csv.write_text("planner,run,reason\n" + "".join(f"{n},{r},\"{why}\"\n" for n, r, why in invalid))
    del bm, objs
    return paths


class _DeferredSignals(DeferredSignals):
    """Ctrl-C (SIGINT) and SIGTERM while OMPL plans are recorded, not raised
    (:class:`~ompl_tactical._signals.DeferredSignals`).

    Raised inside a Python callback (the validity checker, the objective), the exception
    unwinds through OMPL's solve while its termination-condition thread is still joinable,
    and the process aborts ("terminate called without an active exception", exit 134,
    output left behind). Recorded here, the signal is raised by :meth:`raise_if_any` before
    the next run (at most ``time_s`` later), where no OMPL thread is alive, and unwinds like
    any interrupt: the output directory is removed, the exit status is 130 / 143.
    """

    def __init__(self, time_s: float) -> None:
        super().__init__(f"stopping after the current run (at most {time_s:g} s)")
        self.time_s = time_s


def to_database(logs: list[Path], db: Path) -> None:
    """OMPL's own converter (``ompl_benchmark_statistics``, in the ompl wheel): ``logs`` into the
    SQLite database ``db``, one experiment per log, then its views."""
    import contextlib
    import io

    from ompl import tools as ot

    with contextlib.redirect_stdout(io.StringIO()):  # the converter prints its progress
        ot.readBenchmarkLog(str(db), [str(log) for log in logs], False)
    with contextlib.suppress(Exception), contextlib.redirect_stdout(io.StringIO()):
        ot.computeViews(str(db), False)
