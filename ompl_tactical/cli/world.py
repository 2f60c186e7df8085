"""``ompl-tactical world``: generate the built-in world's sensed, labelled point cloud."""

from __future__ import annotations

import sys
import time

from ._common import load, say

__all__ = ["run"]


def run(args) -> int:
    """Carry out ``world``; returns the exit status."""
    from ..pointcloud import check_writable, write_cloud
    from ..world import builtin_cloud

    check_writable(args.out)
    config = load(args)
    wcfg = config.world
    if args.seed != wcfg.seed:
        from dataclasses import replace

        wcfg = replace(wcfg, seed=args.seed)
    t0 = time.perf_counter()
    world, cloud = builtin_cloud(wcfg, use_cache=not args.no_cache, progress=sys.stderr.isatty())
    write_cloud(args.out, cloud)
    n_t = int((cloud.labels == 0).sum())
    say(f"world seed {wcfg.seed}: {len(cloud):,} points ({n_t:,} terrain, {len(cloud) - n_t:,} obstacle) "
         f"from {len(cloud.scan_poses)} scans in {time.perf_counter() - t0:.1f} s -> {args.out}")
    s = world.summary()
    say(f"start {s['start_xyz_m']}, goal disk r = {s['goal_radius_m']} m at {s['goal_xyz_m']}")
    return 0
