"""Benchmark: how `ompl-tactical terrain` scales, stage by stage, with the size of the map.

Synthetic airborne tiles ("hills" relief with buildings and trees, world/airborne.py) of growing
area at a fixed density (10 points/m^2), written as LAZ (``--format las``: uncompressed LAS, the
form the issue's 10 M point target names), for each size in ``--sizes`` (millions
of points; 1, 3 and 10 by default, 30 and 100 where the machine has the memory and the time), and
the built-in world at ``--world-sizes`` metres (250 and 500 by default; 1000 takes minutes to
sense). Each `terrain` runs in its own process, so its peak resident memory is its own. Printed
per size: the seconds of every stage (from terrain.json: read, segmentation, voxel map, Delaunay
and incenters, obstacle distances, layer and graph, saving the map), the whole command, its peak
memory (and, on the next line, the peak by the end of each of the command's stages), and the floor: laspy alone reading the same file into float64 coordinates; then the
log-log slope of each stage's time against the number of points (1 is linear; n log n over this
range is about 1.05-1.1). ``--repeat N`` runs each `terrain` (and the floor) N times back to back and
keeps the fastest (the machine's speed drifts 10-50 % within an hour; the fastest of a few runs is
the steadiest figure, as ``timeit`` takes), the peak memory the largest of them.

    python benchmarks/scaling.py [--sizes 1,3,10] [--world-sizes 250,500] [--kind hills] [--format laz|las] [--repeat 1]
                                 [--tile-m M]   # the airborne tiles by terrain --tile-m M
                                 [--plot scaling.png]

``--plot PNG`` draws the airborne tiles' seconds per stage and in all, and the floor, against the
number of points on log-log axes with a line of slope 1 (linear) through the total, beside the
peak memory.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

STAGES = ("read", "segmentation", "voxel_map", "delaunay_incenters", "obstacle_distance", "layer_and_graph",
          "save_map")


def _floor(path: Path) -> float:
    import laspy

    t0 = time.perf_counter()
    las = laspy.read(str(path))
    xyz = np.empty((len(las.points), 3))
    xyz[:, 0], xyz[:, 1], xyz[:, 2] = las.x, las.y, las.z
    return time.perf_counter() - t0


def _terrain(cloud: str, out: Path, config: Path | None = None, tile_m: float | None = None) -> dict:
    cmd = ["/usr/bin/time", "-f", "%M %e", sys.executable, "-m", "ompl_tactical.cli.main", "terrain", cloud,
           "--out", str(out)]
    if config:
        cmd += ["--config", str(config)]
    if tile_m:
        cmd += ["--tile-m", f"{tile_m:g}"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"terrain {cloud} failed: {p.stderr.strip().splitlines()[-2:]}")
    peak_kb, wall = p.stderr.strip().splitlines()[-1].split()
    meta = json.loads((out / "terrain.json").read_text())
    return {"timings": meta["timings_s"], "peak_gb": int(peak_kb) / 1e6, "wall": float(wall),
            "nodes": meta["nodes"], "stage_peaks": meta.get("peak_rss_gb", {})}


def _fastest(runs: list[dict]) -> dict:
    """The run with the shortest wall time, with the largest peak memory of all of them."""
    best = dict(min(runs, key=lambda r: r["wall"]))
    best["peak_gb"] = max(r["peak_gb"] for r in runs)
    return best


def _peaks(r: dict) -> str:
    return "    peak GB by the end of: " + ", ".join(f"{k} {g:.2f}" for k, g in r["stage_peaks"].items())


def _row(label: str, n: int, r: dict, floor: float | None) -> str:
    t = r["timings"]
    cells = " ".join(f"{t.get(s, float('nan')):7.2f}" for s in STAGES)
    fl = "-" if floor is None else f"{floor:.2f}"
    ratio = "-" if floor is None else f"{r['wall'] / floor:.1f}x"
    return f"{label:<18} {n / 1e6:7.2f} {cells} {r['wall']:7.1f} {r['peak_gb']:6.2f} {fl:>6} {ratio:>7}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,3,10", help="millions of points of the airborne tiles")
    ap.add_argument("--world-sizes", default="250,500", help="sides of the built-in world, metres")
    ap.add_argument("--kind", default="hills", help="airborne relief (world/airborne.py AIRBORNE_KINDS)")
    ap.add_argument("--density", type=float, default=10.0, help="points per m^2")
    ap.add_argument("--format", choices=("laz", "las"), default="laz", help="the tiles' file format")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each command; the fastest is kept")
    ap.add_argument("--tile-m", type=float, default=None,
                    help="the airborne tiles segmented tile by tile (terrain --tile-m M; default: whole)")
    ap.add_argument("--plot", metavar="PNG", type=Path,
                    help="draw time per stage and peak memory against points (log-log) into this PNG")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat must be >= 1, got {args.repeat}")
    if args.plot is not None and (args.plot.suffix.lower() != ".png" or not args.plot.parent.is_dir()):
        ap.error(f"--plot: expected a .png file in an existing directory, got {args.plot}")
    from ompl_tactical.pointcloud import write_cloud
    from ompl_tactical.world.airborne import airborne_scene

    head = " ".join(f"{s[:7]:>7}" for s in STAGES)
    print(f"{'map':<18} {'M pts':>7} {head} {'total':>7} {'GB':>6} {'floor':>6} {'x floor':>7}")
    sizes, times = [], {s: [] for s in (*STAGES, "total")}
    floors, peaks = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for m in [float(v) for v in args.sizes.split(",") if v]:
            side = math.sqrt(m * 1e6 / args.density)
            cloud = airborne_scene(args.kind, seed=1, size_m=side, density_per_m2=args.density)
            n = len(cloud)
            path = write_cloud(tmp / f"tile{m:g}.{args.format}", cloud)
            del cloud
            floor = min(_floor(path) for _ in range(args.repeat))
            r = _fastest([_terrain(str(path), tmp / f"t{m:g}", tile_m=args.tile_m) for _ in range(args.repeat)])
            label = f"{args.kind} {side:.0f} m {args.format}" + (f" /{args.tile_m:g}" if args.tile_m else "")
            print(_row(label, n, r, floor), flush=True)
            print(_peaks(r), flush=True)
            sizes.append(n)
            for s in STAGES:
                times[s].append(r["timings"].get(s, float("nan")))
            times["total"].append(r["wall"])
            floors.append(floor)
            peaks.append(r["peak_gb"])
            path.unlink()
        for side in [float(v) for v in args.world_sizes.split(",") if v]:
            cfg = tmp / f"world{side:g}.yaml"
            k = side / 500.0  # r0 and the goal offset scaled with the world (they must lie inside it)
            cfg.write_text(f"world:\n  size_m: {side}\n  start_xy_m: [{60 * k:g}, {150 * k:g}]\n"
                           f"  goal_offset_m: [{376 * k:g}, {184 * k:g}]\n")
            r = _fastest([_terrain("builtin", tmp / f"w{side:g}", cfg) for _ in range(args.repeat)])
            print(_row(f"builtin {side:.0f} m", r["nodes"], r, None) + "   (nodes, not points)", flush=True)
            print(_peaks(r), flush=True)
    if len(sizes) >= 2:
        x = np.log(sizes)
        slopes = {s: np.polyfit(x, np.log(np.maximum(v, 1e-3)), 1)[0] for s, v in times.items()}
        print("log-log slope of time against points (airborne tiles): " +
              ", ".join(f"{s} {k:.2f}" for s, k in slopes.items()))
    if args.plot is not None:
        if not sizes:
            print("--plot: no airborne tile was measured (--sizes is empty): no figure")
        else:
            _plot(args.plot, sizes, times, floors, peaks, f"{args.kind} tiles, {args.density:g} points/m^2, "
                                                          f"{args.format.upper()}")
            print(f"wrote {args.plot}")
    return 0


def _plot(path: Path, sizes: list[int], times: dict[str, list[float]], floors: list[float], peaks: list[float],
          label: str) -> None:
    """--plot: seconds per stage, in all and the floor against points (log-log), and the peak memory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = np.asarray(sizes, float)
    fig, (ax, mem) = plt.subplots(1, 2, figsize=(13, 5.5), dpi=110, gridspec_kw={"width_ratios": [3, 2]})
    for s, v in times.items():
        ax.loglog(n, v, "o-" if s == "total" else ".-", lw=2.5 if s == "total" else 1.2, label=s)
    ax.loglog(n, floors, "k--", lw=1.2, label="floor: laspy read")
    total = np.asarray(times["total"], float)
    ax.loglog(n, total[0] * n / n[0], ":", color="#888888", label="slope 1 (linear)")
    ax.set_xlabel("points")
    ax.set_ylabel("seconds")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(f"terrain, stage by stage: {label}", fontsize=9)
    mem.loglog(n, peaks, "o-")
    mem.set_xlabel("points")
    mem.set_ylabel("peak resident memory [GB]")
    mem.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
