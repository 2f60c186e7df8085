"""Adapters to external ground filters, behind the :class:`~.segmentation.Segmenter` interface.

``csf``
    The cloth simulation filter (W. Zhang et al., "An easy-to-use airborne LiDAR data
    filtering method based on cloth simulation", Remote Sensing 8(6), 2016), from the
    ``cloth-simulation-filter`` package (extra ``csf``): a cloth dropped on the
    inverted cloud; points near the settled cloth are ground. Made for airborne tiles.
``smrf``
    The simple morphological filter (T. Pingel et al., "An improved simple morphological
    filter for the terrain classification of airborne LIDAR data", ISPRS J. 77, 2013), from
    ``pysmrf`` (extra ``smrf``) with PDAL's defaults: a minimum surface opened by windows
    growing to 18 m, cells rising faster than the slope are objects, the surface inpainted
    and points within threshold + scalar x slope of it are ground. The standard
    morphological baseline for airborne tiles.
``patchwork++``
    Patchwork++ (S. Lee et al., IROS 2022), from ``pypatchworkpp`` (extra
    ``patchwork``): concentric-zone ground fitting for one vehicle-mounted LiDAR scan,
    so it runs per scan in the sensor frame J, like ``per-scan``.

The packages are optional: asking for their mode without them installed is a
:class:`~ompl_tactical.errors.SegmentationError` that says what to install. Their
console output is silenced.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .._quiet import silence_fds
from ..config import SegmentationConfig
from ..errors import SegmentationError
from ..pointcloud.cloud import OBSTACLE, TERRAIN, PointCloud
from ..pointcloud.scans import scans_in_sensor_frames

__all__ = ["CSFSegmenter", "PatchworkSegmenter", "SMRFSegmenter"]


def _require(module: str, package: str, extra: str, mode: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise SegmentationError(
            f"segmentation mode {mode!r} needs the optional package {package}: "
            f"pip install 'ompl_tactical[{extra}]'"
        ) from None


@dataclass(frozen=True)
class CSFSegmenter:
    """Cloth simulation filter on the whole cloud (``config.csf``)."""

    config: SegmentationConfig
    name: str = "csf"

    def segment(self, cloud: PointCloud, rng: np.random.Generator) -> np.ndarray:
        csf_module = _require("CSF", "cloth-simulation-filter", "csf", self.name)
        p = self.config.csf
        f = csf_module.CSF()
        f.params.cloth_resolution = p.cloth_resolution_m
        f.params.rigidness = p.rigidness
        f.params.class_threshold = p.class_threshold_m
        f.params.time_step = p.time_step
        f.params.interations = p.iterations  # (sic) the package's spelling
        f.params.bSloopSmooth = p.slope_smooth
        ground, other = csf_module.VecInt(), csf_module.VecInt()
        with silence_fds(1, 2):
            f.setPointCloud(np.ascontiguousarray(cloud.points, dtype=np.float64))
            f.do_filtering(ground, other, False)
        labels = np.full(len(cloud), OBSTACLE, np.int8)
        labels[np.asarray(ground, dtype=np.int64)] = TERRAIN
        return labels


@dataclass(frozen=True)
class SMRFSegmenter:
    """SMRF on the whole cloud (``config.smrf``, PDAL's defaults)."""

    config: SegmentationConfig
    name: str = "smrf"

    def segment(self, cloud: PointCloud, rng: np.random.Generator) -> np.ndarray:
        pysmrf = _require("pysmrf", "pysmrf", "smrf", self.name)
        p = self.config.smrf
        x, y, z = (np.ascontiguousarray(cloud.points[:, i], dtype=np.float64) for i in range(3))
        radius = max(1, int(round(p.window_m / p.cell_m)))  # PDAL's window is metres, pysmrf's cells
        with silence_fds(1, 2), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the package's dependencies (affine) warn about their own API
            result = pysmrf.classify(x, y, z, cellsize=p.cell_m, windows=radius, slope_threshold=p.slope,
                                     elevation_threshold=p.threshold_m, elevation_scaler=p.scalar, workers=1)
        labels = np.full(len(cloud), OBSTACLE, np.int8)
        labels[np.asarray(result.is_ground, bool)] = TERRAIN
        return labels


@dataclass(frozen=True)
class PatchworkSegmenter:
    """Patchwork++ on every scan in its sensor frame J (``config.patchwork``)."""

    config: SegmentationConfig
    name: str = "patchwork++"

    def segment(self, cloud: PointCloud, rng: np.random.Generator) -> np.ndarray:
        pw = _require("pypatchworkpp", "pypatchworkpp", "patchwork", self.name)
        p = self.config.patchwork
        params = pw.Parameters()
        params.verbose = False
        params.sensor_height = p.sensor_height_m
        params.min_range = p.min_range_m
        params.max_range = p.max_range_m
        with silence_fds(1, 2):
            estimator = pw.patchworkpp(params)
        labels = np.full(len(cloud), OBSTACLE, np.int8)
        for idx, local in scans_in_sensor_frames(cloud, self.name):
            with silence_fds(1, 2):
                estimator.estimateGround(np.column_stack([local, np.zeros(len(local))]))
                ground = np.asarray(estimator.getGroundIndices(), dtype=np.int64)
            labels[idx[ground]] = TERRAIN
        return labels
