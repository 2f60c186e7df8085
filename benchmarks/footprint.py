"""Benchmark: the FCL footprint table with the voxel bounds against FCL asked about every pose.

A terrain map of a synthetic airborne tile (``--kind``, ``--size`` metres at ``--density``
points/m^2; "hills" 316 m at 10 points/m^2, 1 M returns, by default) or of the built-in world
(``--world``); the table (8 heading bins per cell of the ring around every obstacle) built both ways
in the same process: the bounds in numba over all cores, then FCL on the poses they leave
undecided (``FootprintGrid.build``), and FCL on every pose (``bounds=False``, the anchor). Prints
each one's seconds (median of ``--repeat``), the FCL checks, the ratio, and whether the tables
are equal.

    python benchmarks/footprint.py [--kind hills] [--size 316] [--density 10] [--world] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", default="hills")
    ap.add_argument("--size", type=float, default=316.0)
    ap.add_argument("--density", type=float, default=10.0)
    ap.add_argument("--world", action="store_true", help="the built-in world instead of an airborne tile")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from ompl_tactical.config import TacticalConfig
    from ompl_tactical.terrain import build_terrain_map, segment_cloud
    from ompl_tactical.terrain.footprint import FootprintGrid

    cfg = TacticalConfig()
    if args.world:
        from ompl_tactical.world import builtin_cloud

        _, cloud = builtin_cloud()
        name = "built-in world"
    else:
        from ompl_tactical.world.airborne import airborne_scene

        cloud = airborne_scene(args.kind, seed=1, size_m=args.size, density_per_m2=args.density)
        name = f"airborne {args.kind} {args.size:g} m"
    tmap = build_terrain_map(cloud, segment_cloud(cloud, cfg.segmentation, seed=0), cfg)
    FootprintGrid.build(tmap, cfg.vehicle)  # numba's kernels loaded (or compiled) once, not timed
    times, tables = {}, {}
    for label, bounds in (("FCL on every pose", False), ("bounds, then FCL", True)):
        runs = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            fg = FootprintGrid.build(tmap, cfg.vehicle, bounds=bounds)
            runs.append(time.perf_counter() - t0)
        times[label], tables[label] = statistics.median(runs), fg
        print(f"{label:18s} {times[label]:7.3f} s  ({fg.fcl_checks:,} FCL checks, {fg.bound_decided:,} poses decided "
              f"by the bounds)", flush=True)
    (t_anchor, t_ours), (a, b) = times.values(), tables.values()
    print(f"{name}: {b.band_cells:,} ring cells x {a.valid.shape[2]} headings; ours {t_ours:.3f} s vs FCL {t_anchor:.3f} s "
          f"-> {t_anchor / t_ours:.1f}x faster; the same table: {bool(np.array_equal(a.valid, b.valid))}")


if __name__ == "__main__":
    main()
