"""``ompl-tactical segment``: label a cloud's points terrain/obstacle (Algorithm 1) and write them."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..errors import TacticalError
from ..terrain.scoring import filter_test_errors, format_scores
from ._common import load, read, say, say_notes

__all__ = ["run"]


def run(args) -> int:
    """Carry out ``segment``; returns the exit status."""
    import numpy as np

    from ..pointcloud import check_writable, write_cloud
    from ..terrain import segment_cloud, segmentation_scores

    check_writable(args.out)
    figure = _figure_path(args)
    config = load(args)
    args_keep = argparse.Namespace(**{**vars(args), "drop_outliers": False})
    cloud, _ = read(args_keep, config)  # every input point is written, outliers as obstacles
    say_notes(cloud)
    mode = args.mode or config.segmentation.mode
    t0 = time.perf_counter()
    if args.drop_outliers:
        from ..pointcloud.outliers import outlier_mask

        out = outlier_mask(cloud)
        say(f"{cloud.source}: {int(out.sum()):,} outliers labelled obstacle, not segmented")
        labels = np.ones(len(cloud), np.int8)
        labels[~out] = segment_cloud(cloud.subset(~out), config.segmentation, seed=args.seed, mode=mode)
    else:
        labels = segment_cloud(cloud, config.segmentation, seed=args.seed, mode=mode)
    dt = time.perf_counter() - t0
    write_cloud(args.out, cloud, labels)
    n_t = int((labels == 0).sum())
    say(f"{mode}: {n_t:,} terrain / {len(labels) - n_t:,} obstacle points in {dt:.2f} s -> {args.out}")
    if cloud.has_labels:
        say(format_scores("against the file's labels", segmentation_scores(labels, cloud.labels)))
        e = filter_test_errors(labels, cloud.labels)
        say(f"ISPRS filter test measures: Type I {e['type_i']:.2f} %, Type II {e['type_ii']:.2f} %, "
            f"total {e['total']:.2f} %, kappa {e['kappa']:.3f}")
    if figure is not None:
        from ..plots.segmentation_plot import plot_segmentation

        plot_segmentation(cloud.points[:, :2], labels, figure, truth=cloud.labels if cloud.has_labels else None,
                          title=f"{mode} segmentation of {cloud.source}", offset=cloud.offset,
                          unit_scale=cloud.unit_scale)
        say(f"figure -> {figure}")
    return 0


def _figure_path(args) -> Path | None:
    """``--figure``'s path, checked before any work: a ``.png`` in an existing directory."""
    if args.figure is None:
        return None
    path = Path(args.figure)
    if path.suffix.lower() != ".png":
        raise TacticalError(f"--figure {path}: expected a .png file, got extension {path.suffix or '(none)'!r}")
    if path.is_dir():
        raise TacticalError(f"--figure {path}: is a directory; expected a .png file")
    if not path.parent.is_dir():
        raise TacticalError(f"--figure {path}: no such directory {path.parent}")
    return path
