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

    python benchmarks/ground_filters.py [--modes whole-map,smrf,csf,single-plane] [--keep 0.5 [--draw 2]]
                                        [--stripes 4] [--turn 45] [--part halves] [--low-clusters 8]
                                        [--gaps 8] [--seeds 0,1,2,3,7] [--plot DIR]

``--keep F`` keeps a seeded random share ``F`` of each sample's returns (the same returns for
every filter; ``--draw D`` seeds that draw, default 1) before filtering: how each filter holds
on a sparser survey of the same terrain, as the benchmark's samples not in ``shared/`` are
(sites 5 and 7: 1-3.5 m spacing). ``--turn DEG`` turns each sample about its centroid by DEG
degrees about Z first: the survey's outline then cuts the grid at an angle, as a survey not
aligned with the map's axes does (the scores compare the same returns). ``--stripes P`` keeps
only stripes P/2 m wide every P m, across the axes (x + 0.3 y): a survey whose scan lines lie far
apart, dense along them and empty between. ``--part halves`` or
``--part quarters`` segments each half (west, east, south, north of the median) or quarter of
each sample alone, a row each: a smaller survey whose edge cuts through buildings, quarries and
embankments, as the benchmark's other samples are cut from their sites. ``--low-clusters N``
adds N clusters of 30 low returns, 3-15 m below the ground, 1.5-4 m in radius (seeded by
``--draw``; objects in the scores) to each sample: multipath that comes in patches
(:func:`~ompl_tactical.world.airborne.with_low_clusters`). ``--gaps N`` cuts N data gaps into
each sample, discs of 5-12 m radius with no returns (water, dark roofs; seeded by ``--draw``;
:func:`~ompl_tactical.world.airborne.with_data_gaps`). ``--seeds`` runs the seeded filters (ours and single-plane:
RANSAC) once per seed and prints, after the first seed's table, each seed's means and each
sample's range over the seeds (SMRF and CSF draw nothing: run once). ``--plot DIR`` writes
``DIR/ground_filters.png`` (each filter's total error and kappa per sample and their means, the
issue's 3 % mean and 8 % per-sample bounds dashed) and ``DIR/ground_filter_errors.png`` (per
sample, top down, where the first filter's Type I and Type II errors lie).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ompl_tactical.config import SegmentationConfig
from ompl_tactical.errors import SegmentationError
from ompl_tactical.pointcloud import PointCloud, read_cloud
from ompl_tactical.terrain import filter_test_errors, segment_cloud
from ompl_tactical.world.airborne import with_data_gaps, with_low_clusters

ISPRS = Path(__file__).resolve().parents[2] / "shared" / "data" / "isprs"
MODES = ("whole-map", "whole-map+bridges", "smrf", "csf", "single-plane")
SEEDED = ("whole-map", "whole-map+bridges", "single-plane")  # the filters with RANSAC draws
PARTS = ("whole", "halves", "quarters")


def run(cloud, mode: str, seed: int = 0):
    if mode == "whole-map+bridges":
        return segment_cloud(cloud, SegmentationConfig(bridges="ground"), seed=seed)
    return segment_cloud(cloud, mode=mode, seed=seed)


def _parts(name: str, cloud: PointCloud, part: str) -> list[tuple[str, PointCloud]]:
    """``cloud`` whole, or its halves west, east, south, north of its median x and y, or its
    quarters about them, each named after the sample and the part."""
    if part == "whole":
        return [(name, cloud)]
    x, y = cloud.points[:, 0], cloud.points[:, 1]
    east, north = x >= np.median(x), y >= np.median(y)
    if part == "halves":
        masks = {"W": ~east, "E": east, "S": ~north, "N": north}
    else:
        masks = {"SW": ~east & ~north, "SE": east & ~north, "NW": ~east & north, "NE": east & north}
    return [(f"{name}-{k}", cloud.subset(np.flatnonzero(m))) for k, m in masks.items()]


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"--seeds: expected comma-separated integers, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise SystemExit(f"--seeds: expected comma-separated integers >= 0, got {text!r}")
    return seeds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--keep", type=float, default=1.0,
                    help="share of each sample's returns kept (seeded random thinning; default 1: all)")
    ap.add_argument("--draw", type=int, default=1,
                    help="the seed of --keep's thinning draw, of --low-clusters and --gaps (default 1)")
    ap.add_argument("--stripes", type=float, default=0.0, metavar="P",
                    help="keep only stripes P/2 m wide every P m (at an angle to the axes), as a survey whose "
                         "scan lines lie far apart (default 0: off)")
    ap.add_argument("--part", choices=PARTS, default="whole",
                    help="segment each sample whole (default), or each of its halves (W, E, S, N of the median) "
                         "or quarters alone, a row each")
    ap.add_argument("--low-clusters", type=int, default=0, metavar="N",
                    help="add N clusters of 30 low returns 3-15 m below the ground to each sample, seeded by "
                         "--draw (multipath in patches; default 0)")
    ap.add_argument("--gaps", type=int, default=0, metavar="N",
                    help="cut N data gaps (discs of 5-12 m with no returns) into each sample, seeded by --draw "
                         "(default 0)")
    ap.add_argument("--turn", type=float, default=0.0, metavar="DEG",
                    help="turn each sample about its centroid by DEG degrees about Z first (default 0)")
    ap.add_argument("--seeds", default="0",
                    help="RANSAC seeds of ours and single-plane, comma-separated (default 0); with several, "
                         "each seed's means and each sample's range follow the first seed's table")
    ap.add_argument("--plot", metavar="DIR", type=Path,
                    help="write ground_filters.png (the scores) and ground_filter_errors.png (where the first "
                         "filter errs, per sample) into DIR")
    args = ap.parse_args()
    if args.plot is not None and args.plot.exists() and not args.plot.is_dir():
        raise SystemExit(f"--plot: {args.plot} is a file; expected a directory")
    if not 0.0 < args.keep <= 1.0:
        raise SystemExit(f"--keep must be in (0, 1], got {args.keep}")
    if args.draw < 0:
        raise SystemExit(f"--draw must be >= 0, got {args.draw}")
    if not (np.isfinite(args.stripes) and args.stripes >= 0):
        raise SystemExit(f"--stripes must be a period >= 0 in metres, got {args.stripes}")
    if args.gaps < 0:
        raise SystemExit(f"--gaps must be a count >= 0, got {args.gaps}")
    if args.low_clusters < 0:
        raise SystemExit(f"--low-clusters must be a count >= 0, got {args.low_clusters}")
    if not np.isfinite(args.turn):
        raise SystemExit(f"--turn must be a finite angle in degrees, got {args.turn}")
    seeds = _seeds(args.seeds)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    unknown = [m for m in modes if m not in MODES]
    if unknown or not modes:
        raise SystemExit(f"--modes: {', '.join(unknown) or 'none given'}; expected a comma-separated "
                         f"list of {', '.join(MODES)}")
    files = sorted(ISPRS.glob("*.las"))
    if not files:
        raise SystemExit(f"no ISPRS samples in {ISPRS}")
    rows: dict[str, list[dict]] = {m: [] for m in modes}
    # with several seeds: per seeded filter, per seed, each sample's errors
    by_seed: dict[str, dict[int, dict[str, dict]]] = ({m: {s: {} for s in seeds} for m in modes if m in SEEDED}
                                                      if len(seeds) > 1 else {})
    print(f"{'sample':10s} {'points':>7s} " + " ".join(f"{m:>30s}" for m in modes))
    print(f"{'':10s} {'':7s} " + " ".join(f"{'T1 / T2 / total % kappa s':>30s}" for _ in modes))
    panels = []  # (sample, xy, first filter's labels, truth) for --plot
    for f in files:
        sample = read_cloud(f)
        if args.keep < 1.0:
            kept = np.random.default_rng(args.draw).choice(len(sample), int(round(len(sample) * args.keep)),
                                                           replace=False)
            sample = sample.subset(np.sort(kept))
        if args.stripes:
            along = (sample.points[:, 0] + 0.3 * sample.points[:, 1]) % args.stripes
            sample = sample.subset(np.flatnonzero(along < args.stripes / 2))
        if args.gaps:
            sample = with_data_gaps(sample, args.gaps, seed=args.draw)
        if args.low_clusters:
            sample = with_low_clusters(sample, args.low_clusters, seed=args.draw)
        if args.turn:
            sample = sample.turned(args.turn)
        for name, cloud in _parts(f.stem, sample, args.part):
            cells = []
            for m in modes:
                t0 = time.perf_counter()
                try:
                    labels = run(cloud, m, seeds[0])
                except SegmentationError as exc:
                    cells.append(f"{'skipped: ' + str(exc)[:20]:>30s}")
                    continue
                e = filter_test_errors(labels, cloud.labels)
                e["seconds"] = time.perf_counter() - t0
                e["sample"] = name
                rows[m].append(e)
                if args.plot is not None and m == modes[0]:
                    panels.append((name, cloud.points[:, :2], labels, cloud.labels))
                if m in by_seed:
                    by_seed[m][seeds[0]][name] = e
                    for seed in seeds[1:]:
                        try:
                            by_seed[m][seed][name] = filter_test_errors(run(cloud, m, seed), cloud.labels)
                        except SegmentationError:
                            pass  # that seed's means leave the sample out; its range says so
                cells.append(f"{e['type_i']:5.1f} {e['type_ii']:5.1f} {e['total']:6.2f} {e['kappa']:5.3f} "
                             f"{e['seconds']:5.2f}")
            print(f"{name:10s} {len(cloud):7d} " + " ".join(f"{c:>30s}" for c in cells), flush=True)
    cells = []
    for m in modes:
        r = rows[m]
        if r:
            mean = {k: float(np.mean([x[k] for x in r])) for k in r[0] if k != "sample"}
            cells.append(f"{mean['type_i']:5.1f} {mean['type_ii']:5.1f} {mean['total']:6.2f} {mean['kappa']:5.3f} "
                         f"{mean['seconds']:5.2f}")
        else:
            cells.append(f"{'-':>30s}")
    print(f"{'mean':10s} {'':7s} " + " ".join(f"{c:>30s}" for c in cells))
    print("patchwork++: n/a (needs scans and sensor poses; airborne samples have none)")
    for m, runs in by_seed.items():
        if rows[m]:
            _print_seeds(m, runs)
    if args.plot is not None:
        _plot(args.plot, rows, panels, modes[0], args)


def _plot(out: Path, rows: dict[str, list[dict]], panels: list, first: str, args: argparse.Namespace) -> None:
    """--plot: the scores chart and the first filter's error maps."""
    from ompl_tactical.plots.segmentation_plot import (
        plot_filter_scores,
        plot_segmentations,
    )

    out.mkdir(parents=True, exist_ok=True)
    thinned = "".join([f", {args.keep:g} of the returns kept" if args.keep < 1.0 else "",
                       f", stripes every {args.stripes:g} m" if args.stripes else "",
                       f", {args.low_clusters} low clusters" if args.low_clusters else "",
                       f", {args.gaps} data gaps" if args.gaps else "",
                       f", turned {args.turn:g} deg" if args.turn else "",
                       f", {args.part} alone" if args.part != "whole" else ""])
    scores = {m: {e["sample"]: e for e in r} for m, r in rows.items() if r}
    written = []
    if scores:
        written.append(plot_filter_scores(scores, out / "ground_filters.png",
                                          title=f"ISPRS filter test, each filter's defaults{thinned}",
                                          limits={"8 % (no sample above)": 8.0, "3 % (mean)": 3.0}))
    if panels:
        written.append(plot_segmentations(panels, out / "ground_filter_errors.png",
                                          title=f"Where {first} errs on the ISPRS samples{thinned}"))
    print("wrote " + ", ".join(str(p) for p in written))


def _print_seeds(mode: str, runs: dict[int, dict[str, dict]]) -> None:
    """Each seed's mean total error and kappa, then each sample's total error over the seeds
    (and how many seeds it was scored with, where a seed's filter refused it)."""
    print(f"\n{mode} over RANSAC seeds {', '.join(map(str, runs))}: mean total % / mean kappa")
    means = {s: (float(np.mean([e["total"] for e in r.values()])), float(np.mean([e["kappa"] for e in r.values()])))
             for s, r in runs.items() if r}
    for s, (total, kappa) in means.items():
        print(f"  seed {s:<4d} {total:6.2f} / {kappa:.3f}")
    totals, kappas = zip(*means.values())
    print(f"  range  {min(totals):6.2f}-{max(totals):.2f} / {min(kappas):.3f}-{max(kappas):.3f}")
    for sample in next(iter(runs.values())):
        values = [r[sample]["total"] for r in runs.values() if sample in r]
        scored = "" if len(values) == len(runs) else f" ({len(values)} of {len(runs)} seeds)"
        print(f"  {sample:8s} {min(values):6.2f}-{max(values):.2f} %{scored}")


if __name__ == "__main__":
    main()
