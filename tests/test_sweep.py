"""Benchmark sweeps on Dask: the spec, merging logs, a LocalCluster sweep that resumes, survives
a killed worker and gives the database separate `benchmark` calls would."""

import json
import os
import sqlite3
import threading
import time

import numpy as np
import pytest

from ompl_tactical.cli.main import main
from ompl_tactical.errors import ConfigError
from ompl_tactical.sweep import load_spec, merge_logs, parse_log

pytest.importorskip("distributed", reason="sweeps need dask[distributed] (pip install 'ompl_tactical[sweep]')")


def _clouds(d):
    """Two small flat worlds with a wall, as .npy clouds (x, y, z, label)."""
    paths = []
    for k in range(2):
        r = np.random.default_rng(10 + k)
        g = np.column_stack([r.uniform(0, 40, 9000), r.uniform(0, 30, 9000), r.normal(0, 0.02, 9000), np.zeros(9000)])
        wall = np.column_stack([r.uniform(19.5, 20.5, 900), r.uniform(0, 18 + 4 * k, 900), r.uniform(0.3, 1.5, 900),
                                np.ones(900)])
        np.save(d / f"w{k}.npy", np.vstack([g, wall]))
        paths.append(d / f"w{k}.npy")
    return paths


def _spec(d, runs=2, per=1, time_s=0.2, planners=("astar", "RRTConnect")):
    _clouds(d)
    text = (f"worlds:\n  - {{name: w0, cloud: w0.npy, start: [4, 26], goal: [36, 26]}}\n"
            f"  - {{name: w1, cloud: w1.npy, start: [4, 27], goal: [36, 27]}}\n"
            f"missions: [mission1, mission5]\nplanners: [{', '.join(planners)}]\nkinematics: [none]\n"
            f"time: {time_s}\nruns: {runs}\nruns_per_task: {per}\nseed: 3\n")
    (d / "sweep.yaml").write_text(text)
    return d / "sweep.yaml"


def test_spec_tasks_and_validation(tmp_path):
    spec = load_spec(_spec(tmp_path, runs=5, per=2))
    tasks = spec.tasks()
    assert len(tasks) == 2 * 2 * 2 * 3 and [t.runs for t in tasks[:3]] == [2, 2, 1]
    assert len({t.key for t in tasks}) == len(tasks) and len({t.seed for t in tasks[:3]}) == 3
    bad = {"worlds: []\nmissions: [m]\nplanners: [astar]\n": "`worlds` must be a non-empty list",
           "worlds: [{name: a, cloud: nope.las, start: [0, 0], goal: [1, 1]}]\nmissions: [m]\nplanners: [astar]\n":
               "nope.las does not exist",
           "worlds: [{name: a, builtin: {}}]\nmissions: [m]\nplanners: [astar]\nruns: 0\n": "`runs` must be an integer > 0",
           "worlds: [{name: a, builtin: {}}]\nmissions: [m]\nplanners: [astar]\nkinematics: [car]\n":
               "'car' is not one of none, dubins, reeds-shepp",
           "worlds: [{name: a, builtin: {}}]\nplanners: [astar]\n": "`missions` is required",
           "worlds: [{name: a, builtin: {}}]\nmissions: [m]\nplanners: [astar]\nrun: 3\n": "unknown field 'run'",
           "worlds: [{name: a, cloud: w0.npy}]\nmissions: [m]\nplanners: [astar]\n": "a cloud needs `start: [x, y]`"}
    for text, msg in bad.items():
        (tmp_path / "bad.yaml").write_text(text)
        with pytest.raises(ConfigError, match=msg.replace("[", r"\[").replace("]", r"\]").replace("(", r"\(")):
            load_spec(tmp_path / "bad.yaml")


LOG = """OMPL version 2.0.1
Experiment p
1 experiment properties
mission VARCHAR(256) = m
{seed} is the random seed
0.2 seconds per run
4096 MB per run
{n} runs per planner
{secs} seconds spent to collect the data
1 enum type
status|a|b
1 planners
geometric_{planner}
1 common properties
range = 1
2 properties for each run
time REAL
solved BOOLEAN
{n} runs
{rows}
1 progress properties for each run
time REAL
{n} runs
{prows}
.
"""


def _log(planner, rows, secs=1.0):
    return LOG.format(seed=1, n=len(rows), secs=secs, planner=planner, rows="\n".join(f"{r}; 1; " for r in rows),
                      prows="\n".join(f"{r},;" for r in rows))


def test_merge_logs_concatenates_chunks_per_planner():
    text = merge_logs([_log("A", [0.1, 0.2], 1.5), _log("B", [0.3]), _log("A", [0.4], 0.5), _log("B", [0.5, 0.6])])
    log = parse_log(text)
    assert [b.name for b in log.planners] == ["geometric_A", "geometric_B"]
    assert [len(b.rows) for b in log.planners] == [3, 3] and [len(b.progress_rows) for b in log.planners] == [3, 3]
    assert log.planners[0].rows[2].startswith("0.4;")
    assert "3 runs per planner" in log.header and "4 seconds spent to collect the data" in log.header
    from ompl_tactical.sweep.logs import LogFormatError

    with pytest.raises(LogFormatError, match="ends inside a planner block|does not end with"):
        parse_log(_log("A", [0.1])[:-40])
    with pytest.raises(LogFormatError, match="logs of different experiments"):
        merge_logs([_log("A", [0.1]), _log("A", [0.2]).replace("Experiment p", "Experiment q")])


def _db_counts(db):
    con = sqlite3.connect(str(db))
    try:
        exp = con.execute("SELECT name, runcount FROM experiments ORDER BY name").fetchall()
        runs = con.execute("SELECT e.name, p.name, COUNT(*) FROM runs r JOIN experiments e ON r.experimentid = e.id "
                           "JOIN plannerConfigs p ON r.plannerid = p.id GROUP BY 1, 2 ORDER BY 1, 2").fetchall()
        cols = {t: [c[1] for c in con.execute(f"PRAGMA table_info({t})")] for t in ("experiments", "runs")}
    finally:
        con.close()
    return exp, runs, cols


@pytest.mark.slow
def test_local_sweep_merges_resumes_and_equals_separate_benchmarks(tmp_path, capsys):
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2"]) == 0
    said = capsys.readouterr().out
    assert "dashboard http://127.0.0.1:" in said and "16 of 16 tasks ok" in said
    exp, runs, cols = _db_counts(out / "sweep.db")
    assert [e[0] for e in exp] == ["w0__mission1__none", "w0__mission5__none", "w1__mission1__none",
                                   "w1__mission5__none"] and {e[1] for e in exp} == {2}
    assert len(runs) == 8 and {r[2] for r in runs} == {2}  # every run once
    rows = (out / "runs.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 16
    assert (out / "cost_ratio.png").stat().st_size > 5000 and (out / "planners.png").stat().st_size > 5000
    # a rerun of the same command resumes: nothing to do, the same database
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2"]) == 0
    assert "16 of 16 tasks ok (16 from before)" in capsys.readouterr().out
    assert _db_counts(out / "sweep.db")[1] == runs
    # the same problem through `benchmark`: the same planners, runs per planner and columns
    assert main(["benchmark", "--cloud", str(tmp_path / "w0.npy"), "--start", "4", "26", "--goal", "36", "26",
                 "--mission", "mission5", "--planners", "astar,RRTConnect", "--kinematics", "none", "--time", "0.2",
                 "--runs", "2", "--seed", "3", "--out", str(tmp_path / "b")]) == 0
    capsys.readouterr()
    bexp, bruns, bcols = _db_counts(tmp_path / "b" / "benchmark.db")
    assert bcols == cols
    assert [(p, n) for _, p, n in bruns] == [(p, n) for e, p, n in runs if e == "w0__mission5__none"]


@pytest.mark.slow
def test_a_killed_worker_loses_nothing_and_counts_nothing_twice(tmp_path):
    """SIGKILL one worker process while the sweep runs: its task is rerun elsewhere (Dask's
    retries), the sweep completes, the database holds every run exactly once."""
    import psutil

    from ompl_tactical.sweep.runner import run_sweep

    # RRT* plans for its whole time budget (RRT-Connect stops at its first solution, ~0.03 s a
    # task): the sixteen tasks take ~4 s on two workers, not ~0.5 s, a window the killer's
    # polling cannot miss (it missed the short one in a clean-clone CI run)
    spec = load_spec(_spec(tmp_path, runs=4, per=2, time_s=0.5, planners=("astar", "RRTstar")))
    out = tmp_path / "out"
    killed = []

    def killer():
        deadline = time.time() + 120
        while time.time() < deadline and not killed:
            if any((out / "tasks").glob("*/result.json")):  # the map is built and tasks are running
                try:
                    # a leaf Python process that is not multiprocessing's resource tracker: killing
                    # that one instead (it is a leaf too) made this test fail on the tracker's warnings
                    workers = [p for p in psutil.Process(os.getpid()).children(recursive=True)
                               if p.children() == [] and "python" in p.name().lower()
                               and not any("resource_tracker" in part for part in p.cmdline())]
                    if workers:
                        workers[-1].kill()
                        killed.append(workers[-1].pid)
                except psutil.Error:  # a process ended while it was being listed: look again
                    pass
            time.sleep(0.1)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    result = run_sweep(spec, out, workers=2, progress=False, say=lambda _m: None)
    th.join(5)
    assert killed, "no worker was killed"
    assert not result.failed and sum(r["status"] == "ok" for r in result.records) == len(spec.tasks())
    _, runs, _ = _db_counts(out / "sweep.db")
    assert len(runs) == 8 and {r[2] for r in runs} == {4}
    assert not list((out / "tasks").glob(".*.tmp*"))
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["ok"] == len(spec.tasks()) and summary["failed"] == []


@pytest.mark.slow
def test_ctrl_c_keeps_what_finished(tmp_path):
    """SIGINT mid-sweep: exit 130, the finished tasks merged into the database, no traceback;
    the same command then resumes the rest."""
    import signal
    import subprocess
    import sys

    spec = _spec(tmp_path, runs=6, per=1, time_s=0.5, planners=("astar", "RRTstar"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "ompl_tactical.cli.main", "sweep", str(spec), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "tasks").glob("*RRTstar*/result.json")):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    so, se = proc.communicate(timeout=120)
    assert proc.returncode == 130, so + se
    assert "interrupted; stopping the workers" in so and "Traceback" not in se
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["interrupted"] and 0 < summary["ok"] < summary["tasks"]
    _, runs, _ = _db_counts(out / "sweep.db")
    done = len(list((out / "tasks").glob("*/result.json")))
    assert sum(n for *_, n in runs) == done  # one run per task here: every finished task, once
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    _, runs, _ = _db_counts(out / "sweep.db")
    assert len(runs) == 8 and {n for *_, n in runs} == {6}
