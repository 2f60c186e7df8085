"""Write labelled point clouds back in the input's frame and units, atomically.

LAS/LAZ: ASPRS classification 2 = terrain, 1 = obstacle (unlabelled points get 0);
the input's CRS VLRs, scales and offsets are kept when the cloud came from a LAS file.
PLY: vertex property ``label`` (int32: 0 terrain, 1 obstacle, -1 unlabelled).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..errors import CloudFormatError, OutputError
from .cloud import OBSTACLE, TERRAIN, PointCloud
from .readers import _PLY_SIZES

__all__ = ["write_cloud", "check_writable", "WRITABLE_EXTENSIONS"]

WRITABLE_EXTENSIONS = (".las", ".laz", ".ply")


def check_writable(path: str | Path) -> Path:
    """Raise :class:`CloudFormatError` unless ``path`` has a writable point-cloud extension."""
    path = Path(path)
    ext = path.suffix.lower()
    if path.is_dir():
        raise CloudFormatError(f"{path}: is a directory; the output must be a point-cloud file "
                               f"({', '.join(WRITABLE_EXTENSIONS)})")
    if ext not in WRITABLE_EXTENSIONS:
        raise CloudFormatError(
            f"{path}: cannot write extension {ext or '(none)'!r}; expected one of "
            f"{', '.join(WRITABLE_EXTENSIONS)}"
        )
    return path


def write_cloud(path: str | Path, cloud: PointCloud, labels: np.ndarray | None = None) -> Path:
    """Write ``cloud`` (with ``labels``, default its own) to ``path`` in its native frame."""
    path = check_writable(path)
    ext = path.suffix.lower()
    labels = cloud.labels if labels is None else np.asarray(labels, dtype=np.int8)
    native = cloud.to_native()
    with atomic_path(path) as tmp:
        if ext == ".ply":
            _write_ply(tmp, native, labels, path)
        else:
            _write_las(tmp, native, labels, cloud.las_header)
    return path


def _write_ply(path: Path, native: np.ndarray, labels: np.ndarray | None, target: Path) -> None:
    import open3d as o3d

    from .._quiet import silence_stderr_fd

    pc = o3d.t.geometry.PointCloud(o3d.core.Tensor(native))
    if labels is not None:
        pc.point["label"] = o3d.core.Tensor(labels.astype(np.int32).reshape(-1, 1))
    with silence_stderr_fd():  # a failing write prints one RPly line per block
        ok = o3d.t.io.write_point_cloud(str(path), pc)
    if not ok:
        raise OutputError(f"{target}: Open3D could not write the file")
    _check_ply_complete(path, len(native), target)


def _check_ply_complete(path: Path, n_points: int, target: Path) -> None:
    """Raise :class:`OutputError` (naming ``target``) unless the PLY at ``path`` holds all
    ``n_points`` records.

    Open3D reports success for a write the disk cut short (a full disk): the header says
    how long the body must be, so the file's size tells.
    """
    with open(path, "rb") as f:
        head = f.read(4096)
    end = head.find(b"end_header\n")
    if end < 0:
        raise OutputError(f"{target}: written incompletely (no complete PLY header); is the disk full?")
    lines = head[:end].decode("ascii", "replace").splitlines()
    count, record, binary = None, 0, not any(x.startswith("format ascii") for x in lines)
    for line in lines:
        words = line.split()
        if words[:2] == ["element", "vertex"]:
            count = int(words[2])
        elif words[:1] == ["property"] and count is not None and len(words) == 3:
            record += _PLY_SIZES.get(words[1], 0)
    expected = end + len(b"end_header\n") + (count or 0) * record
    size = path.stat().st_size
    if count != n_points or (binary and size < expected):
        raise OutputError(f"{target}: written incompletely ({size} of {expected} bytes, {count} of "
                          f"{n_points} points declared); is the disk full?")


def _write_las(path: Path, native: np.ndarray, labels: np.ndarray | None, source_header) -> None:
    import laspy

    if source_header is not None:
        header = laspy.LasHeader(point_format=source_header.point_format.id,
                                 version=str(source_header.version))
        header.scales = np.array(source_header.scales)
        header.offsets = np.array(source_header.offsets)
        header.vlrs = list(source_header.vlrs)
    else:
        header = laspy.LasHeader(point_format=3, version="1.2")
        header.scales = np.array([0.001, 0.001, 0.001])
        header.offsets = np.floor(native.min(axis=0))
    las = laspy.LasData(header)
    las.x = native[:, 0]
    las.y = native[:, 1]
    las.z = native[:, 2]
    if labels is not None:
        cls = np.zeros(len(labels), dtype=np.uint8)
        cls[labels == TERRAIN] = 2
        cls[labels == OBSTACLE] = 1
        las.classification = cls
    las.write(str(path))
