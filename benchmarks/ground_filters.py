"""Benchmark: ground filters on the ISPRS filter test samples (Sithole & Vosselman 2004).

For every sample in ``../shared/data/isprs/`` (LAS files whose classification 2 is ground,
everything else an object, bridges included): ours (``whole-map``, the default, and
``whole-map+bridges``: the same with ``bridges: ground``, decks a vehicle can drive onto
taken as ground, which the benchmark's labels count as errors), SMRF
(``smrf``: pysmrf with PDAL's defaults), CSF (``csf``, the package's defaults but 1 m cloth),
and single-plane RANSAC (``single-plane``, Algorithm 1 as written, one plane for the tile),
each with its default parameters: Type I, Type II and total error (%), Cohen's kappa and
seconds, then the means. Patchwork++ needs scans and sensor poses, which these airborne
samples have not: it is listed as n/a. Filters whose package is missing are skipped.

    python benchmarks/ground_filters.py [--modes whole-map,smrf,csf,single-plane] [--keep 0.5]

``--keep F`` keeps a seeded random share ``F`` of each sample's returns (the same returns for
every filter) before filtering: how each filter holds on a sparser survey of the same terrain,
as the benchmark's samples not in ``shared/`` are (sites 5 and 7: 1-3.5 m spacing).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ompl_tactical.config import SegmentationConfig
from ompl_tactical.errors import SegmentationError
from ompl_tactical.pointcloud import read_cloud
from ompl_tactical.terrain import filter_test_errors, segment_cloud

ISPRS = Path(__file__).resolve().parents[2] / "shared" / "data" / "isprs"
MODES = ("whole-map", "whole-map+bridges", "smrf", "csf", "single-plane")


def run(cloud, mode: str):
    if mode == "whole-map+bridges":
        return segment_cloud(cloud, SegmentationConfig(bridges="ground"), seed=0)
    return segment_cloud(cloud, mode=mode, seed=0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--keep", type=float, default=1.0,
                    help="share of each sample's returns kept (seeded random thinning; default 1: all)")
    args = ap.parse_args()
    if not 0.0 < args.keep <= 1.0:
        raise SystemExit(f"--keep must be in (0, 1], got {args.keep}")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    unknown = [m for m in modes if m not in MODES]
    if unknown or not modes:
        raise SystemExit(f"--modes: {', '.join(unknown) or 'none given'}; expected a comma-separated "
                         f"list of {', '.join(MODES)}")
    files = sorted(ISPRS.glob("*.las"))
    if not files:
        raise SystemExit(f"no ISPRS samples in {ISPRS}")
    rows: dict[str, list[dict]] = {m: [] for m in modes}
    print(f"{'sample':8s} {'points':>7s} " + " ".join(f"{m:>30s}" for m in modes))
    print(f"{'':8s} {'':7s} " + " ".join(f"{'T1 / T2 / total % kappa s':>30s}" for _ in modes))
    for f in files:
        cloud = read_cloud(f)
        if args.keep < 1.0:
            kept = np.random.default_rng(1).choice(len(cloud), int(round(len(cloud) * args.keep)), replace=False)
            cloud = cloud.subset(np.sort(kept))
        cells = []
        for m in modes:
            t0 = time.perf_counter()
            try:
                labels = run(cloud, m)
            except SegmentationError as exc:
                cells.append(f"{'skipped: ' + str(exc)[:20]:>30s}")
                continue
            e = filter_test_errors(labels, cloud.labels)
            e["seconds"] = time.perf_counter() - t0
            rows[m].append(e)
            cells.append(f"{e['type_i']:5.1f} {e['type_ii']:5.1f} {e['total']:6.2f} {e['kappa']:5.3f} "
                         f"{e['seconds']:5.2f}")
        print(f"{f.stem:8s} {len(cloud):7d} " + " ".join(f"{c:>30s}" for c in cells), flush=True)
    cells = []
    for m in modes:
        r = rows[m]
        if r:
            mean = {k: float(np.mean([x[k] for x in r])) for k in r[0]}
            cells.append(f"{mean['type_i']:5.1f} {mean['type_ii']:5.1f} {mean['total']:6.2f} {mean['kappa']:5.3f} "
                         f"{mean['seconds']:5.2f}")
        else:
            cells.append(f"{'-':>30s}")
    print(f"{'mean':8s} {'':7s} " + " ".join(f"{c:>30s}" for c in cells))
    print("patchwork++: n/a (needs scans and sensor poses; airborne samples have none)")


if __name__ == "__main__":
    main()
