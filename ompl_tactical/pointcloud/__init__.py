"""Point-cloud input and output: one :class:`PointCloud` type, readers and writers."""

from .cloud import OBSTACLE, TERRAIN, UNLABELLED, PointCloud
from .readers import SUPPORTED_EXTENSIONS, prepare_cloud, read_cloud
from .units import parse_units
from .writers import WRITABLE_EXTENSIONS, check_writable, write_cloud

__all__ = [
    "PointCloud",
    "TERRAIN",
    "OBSTACLE",
    "UNLABELLED",
    "read_cloud",
    "prepare_cloud",
    "write_cloud",
    "check_writable",
    "parse_units",
    "SUPPORTED_EXTENSIONS",
    "WRITABLE_EXTENSIONS",
]
