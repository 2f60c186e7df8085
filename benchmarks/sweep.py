"""Benchmark: a 16-task sweep (2 worlds x 2 missions x 4 planners, 1 s x 5 runs) on a Dask
LocalCluster with 1 and with 2 worker processes, side by side; the throughput ratio (target
>= 1.7x on 2 cores) and the overhead per task (scheduling, transfer, merge; target <= 0.3 s).

The worlds are two synthetic 120 m x 90 m fields with walls (.npy clouds); their maps are built
once per sweep (a task each) and not counted in the throughput. Overhead per task is the wall
time beyond the planners' own run time, spread over the tasks:
(wall - map build - cluster start) x workers / tasks - mean run time of a task (the merge and
the last tasks' imbalance included; the cluster's start, a fixed cost per command, shown apart).

    python benchmarks/sweep.py [--time 1.0] [--runs 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from ompl_tactical.sweep import load_spec
from ompl_tactical.sweep.runner import run_sweep


def _worlds(d: Path) -> None:
    for k in range(2):
        r = np.random.default_rng(20 + k)
        n = 60_000
        g = np.column_stack([r.uniform(0, 120, n), r.uniform(0, 90, n), r.normal(0, 0.03, n), np.zeros(n)])
        walls = []
        for j in range(4):
            x = 25 + 25 * j
            y0, y1 = (0, 60) if (j + k) % 2 == 0 else (30, 90)
            m = 3000
            walls.append(np.column_stack([r.uniform(x - 0.5, x + 0.5, m), r.uniform(y0, y1, m), r.uniform(0.3, 1.6, m),
                                          np.ones(m)]))
        np.save(d / f"field{k}.npy", np.vstack([g, *walls]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time", type=float, default=1.0)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        _worlds(d)
        (d / "sweep.yaml").write_text(
            "worlds:\n  - {name: field0, cloud: field0.npy, start: [5, 45], goal: [115, 45]}\n"
            "  - {name: field1, cloud: field1.npy, start: [5, 45], goal: [115, 45]}\n"
            "missions: [mission1, mission5]\nplanners: [astar, RRTstar, BITstar, FMT]\nkinematics: [none]\n"
            f"time: {args.time}\nruns: {args.runs}\nruns_per_task: {args.runs}\nseed: 0\n")
        spec = load_spec(d / "sweep.yaml")
        rows = {}
        for workers in (1, 2):
            out = d / f"out{workers}"
            t0 = time.perf_counter()
            res = run_sweep(spec, out, workers=workers, progress=False, say=lambda _m: None)
            wall = time.perf_counter() - t0
            maps = [json.loads(p.read_text()) for p in (out / "tasks").glob("*/result.json")]
            run_s = [m["run_s"] for m in maps]
            in_task = [m["seconds"] - m["run_s"] for m in maps]
            rows[workers] = dict(wall=wall, tasks=len(maps), failed=len(res.failed), run_s=statistics.mean(run_s),
                                 in_task=statistics.mean(in_task), start=res.timings["cluster_start_s"],
                                 merge=res.timings["merge_s"])
        # map build time: the sweep of the maps alone (each world's map task), once
        from distributed import Client, LocalCluster

        from ompl_tactical.sweep.tasks import build_map

        with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address="127.0.0.1:0",
                          silence_logs=50) as cluster, Client(cluster) as client:
            t0 = time.perf_counter()
            client.gather([client.submit(build_map, w, spec, str(d / "maps_probe"), pure=False) for w in spec.worlds])
            t_maps2 = time.perf_counter() - t0
        t_maps1 = 2 * t_maps2  # one worker builds both maps one after the other
        print(f"{'workers':>7} {'tasks':>5} {'wall s':>7} {'start s':>7} {'maps s':>7} {'merge s':>7} {'tasks/min':>9} "
              f"{'run s/task':>10} {'in-task s':>9} {'overhead s/task':>15}")
        thr = {}
        for w, r in rows.items():
            t_maps = t_maps1 if w == 1 else t_maps2
            busy = max(r["wall"] - t_maps, 1e-9)
            thr[w] = r["tasks"] / busy * 60
            # beyond the planners' run time: scheduling, transfer, loading, merging (the cluster's
            # start is a fixed cost of the command, shown apart)
            overhead = (busy - r["start"]) * w / r["tasks"] - r["run_s"]
            print(f"{w:>7} {r['tasks']:>5} {r['wall']:7.1f} {r['start']:7.1f} {t_maps:7.1f} {r['merge']:7.2f} "
                  f"{thr[w]:9.1f} {r['run_s']:10.2f} {r['in_task']:9.2f} {overhead:15.2f}")
        print(f"throughput 2 workers / 1 worker: {thr[2] / thr[1]:.2f}x (target >= 1.7x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
