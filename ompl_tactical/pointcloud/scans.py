"""A cloud's scans, each in the frame J of the sensor that took it (for per-scan segmenters)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..errors import SegmentationError
from .cloud import PointCloud

__all__ = ["scans_in_sensor_frames"]


def scans_in_sensor_frames(cloud: PointCloud, mode: str) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(indices, points in the scan's sensor frame J) for every scan of 3 or more points.

    Raises
    ------
    SegmentationError
        When the cloud has no scan ids or poses (a merged map file, an airborne tile).
    """
    if cloud.scan_ids is None or cloud.scan_poses is None:
        raise SegmentationError(
            f"{cloud.source}: {mode} segmentation needs scan ids and sensor poses; "
            "this cloud has none (use mode whole-map)"
        )
    order = np.argsort(cloud.scan_ids, kind="stable")
    bounds = np.flatnonzero(np.diff(cloud.scan_ids[order])) + 1
    for idx in np.split(order, bounds):
        if len(idx) < 3:
            continue
        pose = cloud.scan_poses[cloud.scan_ids[idx[0]]]
        yield idx, (cloud.points[idx] - pose[:3, 3]) @ pose[:3, :3]  # into J
