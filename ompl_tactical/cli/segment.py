"""``ompl-tactical segment``: label a cloud's points terrain/obstacle (Algorithm 1) and write them."""

from __future__ import annotations

import time

from ..terrain.scoring import format_scores
from ._common import load, read, say, say_notes

__all__ = ["run"]


def run(args) -> int:
    """Carry out ``segment``; returns the exit status."""
    from ..pointcloud import check_writable, write_cloud
    from ..terrain import segment_cloud, segmentation_scores

    check_writable(args.out)
    config = load(args)
    cloud, _ = read(args, config)
    say_notes(cloud)
    mode = args.mode or config.segmentation.mode
    t0 = time.perf_counter()
    labels = segment_cloud(cloud, config.segmentation, seed=args.seed, mode=mode)
    dt = time.perf_counter() - t0
    write_cloud(args.out, cloud, labels)
    n_t = int((labels == 0).sum())
    say(f"{mode}: {n_t:,} terrain / {len(labels) - n_t:,} obstacle points in {dt:.2f} s -> {args.out}")
    if cloud.has_labels:
        say(format_scores("against the file's labels", segmentation_scores(labels, cloud.labels)))
    return 0
