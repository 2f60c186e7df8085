"""Terrain: segmentation (Algorithm 1), voxel map (eq. 1), Delaunay mesh, obstacle distance,
and the traversability layer every planner reads."""

from .footprint import FootprintGrid
from .grid import Grid
from .ground_filters import CSFSegmenter, PatchworkSegmenter, SMRFSegmenter
from .ground_surface import GroundSurface
from .mesh import TerrainMesh, incenters
from .obstacle_distance import ObstacleDistance
from .ransac import Plane, fit_plane_ransac
from .scoring import filter_test_errors, format_scores, segmentation_scores
from .segmentation import (
    PerScanSegmenter,
    Segmenter,
    SinglePlaneSegmenter,
    WholeMapSegmenter,
    make_segmenter,
    segment_cloud,
)
from .terrain_map import (
    NODE_INCENTER,
    NODE_TERRAIN,
    NODE_UNEXPLORED,
    TerrainMap,
    build_terrain_map,
)
from .traversability import TraversabilityMap
from .voxel_map import VoxelMap

__all__ = [
    "Grid",
    "GroundSurface",
    "FootprintGrid",
    "TraversabilityMap",
    "format_scores",
    "Plane",
    "fit_plane_ransac",
    "Segmenter",
    "SinglePlaneSegmenter",
    "PerScanSegmenter",
    "WholeMapSegmenter",
    "CSFSegmenter",
    "SMRFSegmenter",
    "PatchworkSegmenter",
    "make_segmenter",
    "segment_cloud",
    "segmentation_scores",
    "filter_test_errors",
    "VoxelMap",
    "TerrainMesh",
    "incenters",
    "ObstacleDistance",
    "TerrainMap",
    "build_terrain_map",
    "NODE_TERRAIN",
    "NODE_UNEXPLORED",
    "NODE_INCENTER",
]
