"""Benchmark: terrain/obstacle segmentation, ours against single-plane RANSAC, CSF and Patchwork++.

Every contender runs on the same clouds in one run, with the same scoring rule:

* truth *ground* is ASPRS class 2 in a LAS file (label 0 of the built-in and synthetic
  clouds); every other labelled point is *obstacle* (ASPRS 1 unclassified, trees,
  buildings, bridge decks...); unlabelled points are not scored;
* a point a segmenter calls terrain is predicted ground, anything else obstacle;
* per class: precision, recall, F1; and the seconds of the ``segment`` call (median
  of ``--repeats``).

Clouds: ``../shared/data/4_6_crop.las`` (when present; the issue's targets: terrain F1
>= 0.95, obstacle F1 >= 0.97), the built-in world (ground-vehicle scans, 2 M points;
per-scan and Patchwork++ run there too, as they need scan poses), and the synthetic
airborne tiles of :mod:`ompl_tactical.world.airborne` (8 relief/obstacle mixes, none
used to tune the defaults).

The large-cloud case (``--big N``, default 10 M points, ``--big 0`` skips it) writes
an airborne tile of N points to a LAS file, then runs ``ompl-tactical terrain`` on it
in a child process and reports its wall time per stage and its peak resident memory
(target: under 4 GB).

    python benchmarks/segmentation.py [--repeats 1] [--big 10000000] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import median_time  # benchmarks/ is on sys.path when run as a script

from ompl_tactical.config import SegmentationConfig
from ompl_tactical.pointcloud import read_cloud
from ompl_tactical.pointcloud.writers import write_cloud
from ompl_tactical.terrain import segment_cloud, segmentation_scores
from ompl_tactical.world import builtin_cloud
from ompl_tactical.world.airborne import AIRBORNE_KINDS, airborne_scene

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
AIRBORNE_MODES = ("single-plane", "csf", "whole-map")
SCAN_MODES = ("single-plane", "csf", "per-scan", "patchwork++", "whole-map")


def clouds(quick: bool):
    tile = SHARED / "4_6_crop.las"
    if tile.is_file():
        yield "4_6_crop.las (real)", read_cloud(tile), AIRBORNE_MODES
    else:
        print(f"(skipping 4_6_crop.las: {tile} not found)")
    if not quick:
        _, world = builtin_cloud()
        yield "built-in world", world, SCAN_MODES
    for kind in AIRBORNE_KINDS:
        yield f"airborne:{kind}", airborne_scene(kind, seed=7), AIRBORNE_MODES


def big_case(n_points: int, workdir: Path) -> dict:
    """Write an N-point airborne LAS, then time and measure `ompl-tactical terrain` on it."""
    density = 10.0
    size = (n_points / density) ** 0.5
    t0 = time.perf_counter()
    cloud = airborne_scene("park", seed=11, size_m=size, density_per_m2=density)
    path = write_cloud(workdir / "big.las", cloud)
    made = time.perf_counter() - t0
    del cloud
    exe = Path(sys.executable).with_name("ompl-tactical")
    t0 = time.perf_counter()
    proc = subprocess.run([str(exe), "terrain", str(path), "--out", str(workdir / "terrain")],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if proc.returncode != 0:
        raise SystemExit(f"ompl-tactical terrain failed on {path}: {proc.stderr.strip()}")
    summary = json.loads((workdir / "terrain" / "terrain.json").read_text())
    return {"points": n_points, "tile_m": round(size, 1), "made_in_s": round(made, 1),
            "terrain_command_s": round(wall, 2), "peak_rss_gb": round(peak_kb / 1e6, 3),
            "stages_s": summary["timings_s"], "nodes": summary["nodes"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--big", type=int, default=10_000_000, help="points of the large case (0: skip)")
    ap.add_argument("--quick", action="store_true", help="skip the built-in world")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = ap.parse_args()
    config = SegmentationConfig()
    rows = []
    print(f"{'cloud':24s} {'segmenter':13s} {'ground F1':>9s} {'P':>6s} {'R':>6s} "
          f"{'obst F1':>8s} {'P':>6s} {'R':>6s} {'seconds':>8s}")
    for name, cloud, modes in clouds(args.quick):
        for mode in modes:
            t, labels = median_time(lambda: segment_cloud(cloud, config, seed=0, mode=mode), args.repeats)
            s = segmentation_scores(labels, cloud.labels)
            g, o = s["terrain"], s["obstacle"]
            rows.append({"cloud": name, "points": len(cloud), "segmenter": mode, "seconds": t,
                         "ground": g, "obstacle": o})
            print(f"{name:24s} {mode:13s} {g['f1']:9.3f} {g['precision']:6.3f} {g['recall']:6.3f} "
                  f"{o['f1']:8.3f} {o['precision']:6.3f} {o['recall']:6.3f} {t:8.2f}", flush=True)
    out = {"rows": rows}
    if args.big:
        with tempfile.TemporaryDirectory() as tmp:
            big = big_case(args.big, Path(tmp))
        out["big"] = big
        print(f"\n{big['points']:,} points ({big['tile_m']:g} m tile, airborne park): "
              f"`ompl-tactical terrain` {big['terrain_command_s']:.1f} s, peak memory "
              f"{big['peak_rss_gb']:.2f} GB (target < 4 GB); stages {big['stages_s']}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    main()
