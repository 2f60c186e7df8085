"""The one point-cloud type every reader returns and every stage consumes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import CloudContentError

__all__ = ["PointCloud", "TERRAIN", "OBSTACLE", "UNLABELLED"]

#: Per-point label values used throughout the library.
TERRAIN = 0
OBSTACLE = 1
UNLABELLED = -1


@dataclass(frozen=True, eq=False)
class PointCloud:
    """Points in a local metric frame, with what is needed to go back to the input's frame.

    Attributes
    ----------
    points : (N, 3) float64, metres
        Coordinates in the local frame: ``(native - offset) * unit_scale``.
    labels : (N,) int8 or None
        Ground truth or segmentation labels: 0 terrain, 1 obstacle, -1 unlabelled.
    offset : (3,) float64, native units
        Subtracted from the input coordinates before scaling (recentring of UTM or
        state-plane coordinates); zeros when the input was near the origin.
    unit_scale : float
        Metres per native unit (0.3048 for international feet).
    scan_ids : (N,) int32 or None
        Index of the scan each point came from (sensor-frame segmentation needs it).
    scan_poses : (S, 4, 4) float64 or None
        Pose of each scan's sensor frame J in the local frame I (metres).
    source : str
        Where the points came from (a path or ``"builtin world seed N"``).
    notes : tuple of str
        What was done while reading (recentred, units converted, rows dropped).
    las_header : object or None
        The laspy header of a LAS/LAZ input, so outputs keep its CRS and scales.
    """

    points: np.ndarray
    labels: np.ndarray | None = None
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    unit_scale: float = 1.0
    scan_ids: np.ndarray | None = None
    scan_poses: np.ndarray | None = None
    source: str = "<memory>"
    notes: tuple[str, ...] = ()
    las_header: Any = None

    def __post_init__(self) -> None:
        pts = np.ascontiguousarray(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise CloudContentError(f"`points` must have shape (N, 3), got {pts.shape}")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "offset", np.asarray(self.offset, dtype=np.float64).reshape(3))
        for name, dtype in (("labels", np.int8), ("scan_ids", np.int32)):
            arr = getattr(self, name)
            if arr is not None:
                arr = np.asarray(arr, dtype=dtype).reshape(-1)
                if arr.shape[0] != pts.shape[0]:
                    raise CloudContentError(f"`{name}` must have {pts.shape[0]} entries, got {arr.shape[0]}")
                object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def has_labels(self) -> bool:
        return self.labels is not None and bool(np.any(self.labels >= 0))

    def to_native(self, points: np.ndarray | None = None) -> np.ndarray:
        """Coordinates back in the input's frame and units, (N, 3) float64."""
        pts = self.points if points is None else np.asarray(points, dtype=np.float64)
        return pts / self.unit_scale + self.offset

    def from_native(self, native: np.ndarray) -> np.ndarray:
        """Input-frame coordinates (any leading shape, last axis 2 or 3) to the local frame."""
        native = np.asarray(native, dtype=np.float64)
        k = native.shape[-1]
        return (native - self.offset[:k]) * self.unit_scale

    def with_labels(self, labels: np.ndarray) -> PointCloud:
        """The same points with other labels (e.g. a segmentation result)."""
        return PointCloud(
            points=self.points, labels=labels, offset=self.offset, unit_scale=self.unit_scale,
            scan_ids=self.scan_ids, scan_poses=self.scan_poses, source=self.source,
            notes=self.notes, las_header=self.las_header,
        )

    def turned(self, degrees: float) -> PointCloud:
        """The points and labels turned about their centroid by ``degrees`` about Z (counter-
        clockwise): the same survey at an angle to the grid's axes. A new frame: the file's
        offset, units, header and scan poses are not carried over."""
        t = np.radians(degrees)
        p = self.points.copy()
        c = p[:, :2].mean(axis=0)
        d = p[:, :2] - c
        p[:, 0] = c[0] + np.cos(t) * d[:, 0] - np.sin(t) * d[:, 1]
        p[:, 1] = c[1] + np.sin(t) * d[:, 0] + np.cos(t) * d[:, 1]
        return PointCloud(points=p, labels=self.labels, source=f"{self.source} turned {degrees:g} deg")

    def subset(self, mask: np.ndarray) -> PointCloud:
        """The points selected by a boolean mask or index array, same frame."""
        return PointCloud(
            points=self.points[mask],
            labels=None if self.labels is None else self.labels[mask],
            offset=self.offset, unit_scale=self.unit_scale,
            scan_ids=None if self.scan_ids is None else self.scan_ids[mask],
            scan_poses=self.scan_poses, source=self.source, notes=self.notes,
            las_header=self.las_header,
        )
