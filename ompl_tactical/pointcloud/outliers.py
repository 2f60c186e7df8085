"""Outliers in a cloud: points far from the rest (which blow up every grid over it) and
statistical outlier removal, the clean-up users expect from point-cloud tools.
"""

from __future__ import annotations

import numpy as np

from ..errors import CloudContentError, MapSizeError
from .cloud import PointCloud

__all__ = ["far_points", "describe_far_points", "map_size_error", "outlier_mask", "drop_outliers"]


def far_points(points: np.ndarray, factor: float = 10.0, min_distance_m: float = 1000.0) -> np.ndarray:
    """(N,) bool: points whose XY lies outside the box of the central 98 % of the points grown
    by ``factor`` times that box's size on every side (and by at least ``min_distance_m``)."""
    xy = np.asarray(points, dtype=np.float64)[:, :2]
    lo, hi = np.percentile(xy, [1.0, 99.0], axis=0)
    margin = np.maximum(factor * (hi - lo), min_distance_m)
    return ((xy < lo - margin) | (xy > hi + margin)).any(axis=1)


def describe_far_points(cloud: PointCloud) -> str:
    """A sentence for an error message: how many points lie far from the rest, and what to do;
    empty when none do."""
    far = far_points(cloud.points)
    n = int(far.sum())
    if n == 0:
        return ""
    rest = cloud.points[~far, :2]
    ext = rest.max(axis=0) - rest.min(axis=0) if len(rest) else np.zeros(2)
    example = cloud.to_native(cloud.points[np.flatnonzero(far)[0]][None])[0]
    return (f"{n} point{'s' if n > 1 else ''} of {len(cloud):,} {'lie' if n > 1 else 'lies'} far from the rest (the others span "
            f"{ext[0]:,.0f} m x {ext[1]:,.0f} m; e.g. ({example[0]:.6g}, {example[1]:.6g}, {example[2]:.6g}) in "
            f"the file's frame): drop them with --drop-outliers (statistical outlier removal) or crop the cloud")


def map_size_error(cloud: PointCloud, exc: MapSizeError) -> MapSizeError:
    """``exc`` (a grid too large) with the cloud's name and what to do: drop the points far
    from the rest when there are any, else use larger cells or crop."""
    hint = describe_far_points(cloud) or "use larger cells or crop the cloud"
    return MapSizeError(f"{cloud.source}: {exc}; {hint}")


def outlier_mask(cloud: PointCloud, neighbours: int = 20, std_ratio: float = 3.0) -> np.ndarray:
    """(N,) bool: the points far from the rest (:func:`far_points`), and then those Open3D's
    statistical outlier removal finds (a mean distance to the ``neighbours`` nearest more than
    ``std_ratio`` standard deviations above the cloud's mean)."""
    import open3d as o3d

    out = far_points(cloud.points)
    idx = np.flatnonzero(~out)
    if len(idx) > neighbours:
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.points[idx]))
        _, inliers = pc.remove_statistical_outlier(nb_neighbors=neighbours, std_ratio=std_ratio)
        stat = np.ones(len(idx), bool)
        stat[np.asarray(inliers, dtype=np.int64)] = False
        out[idx[stat]] = True
    return out


def drop_outliers(cloud: PointCloud, neighbours: int = 20, std_ratio: float = 3.0) -> PointCloud:
    """The cloud without the points of :func:`outlier_mask`. Labels, scan ids and the reader's
    notes follow the kept points; a note says how many went."""
    out = outlier_mask(cloud, neighbours, std_ratio)
    if (~out).sum() < 3:
        raise CloudContentError(f"{cloud.source}: outlier removal would leave {int((~out).sum())} points")
    n_far = int(far_points(cloud.points).sum())
    n_stat = int(out.sum()) - n_far
    kept = cloud.subset(~out)
    note = (f"dropped {n_far + n_stat} outliers ({n_far} far from the rest, {n_stat} by statistical "
            f"outlier removal: {neighbours} neighbours, {std_ratio:g} std)")
    return PointCloud(points=kept.points, labels=kept.labels, offset=kept.offset, unit_scale=kept.unit_scale,
                      scan_ids=kept.scan_ids, scan_poses=kept.scan_poses, source=kept.source,
                      notes=kept.notes + (note,), las_header=kept.las_header)
