"""Georeferenced outputs: paths and trajectories as GeoJSON and GPX, terrain layers as
Cloud-Optimised GeoTIFFs, all in the input cloud's frame, units and CRS
(:mod:`~ompl_tactical.geo.frame`, :mod:`~ompl_tactical.geo.vector`, :mod:`~ompl_tactical.geo.raster`).

:func:`write_mission_geodata` and :func:`write_layers_geodata` are what ``plan``, ``demo`` and
``simulate`` call. GeoJSON needs nothing beyond the standard library; GPX needs pyproj and a
declared CRS, GeoTIFF needs rasterio (``pip install 'ompl_tactical[geo]'``). What cannot be
written is skipped with a warning that says why, and the rest is still written.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .frame import GEO_EXTRA, OutputFrame, crs_of_las_header, unit_symbol
from .raster import write_layer_rasters, write_raster
from .vector import path_feature_collection, write_geojson, write_gpx

__all__ = ["OutputFrame", "Track", "crs_of_las_header", "unit_symbol", "path_feature_collection", "write_geojson",
           "write_gpx", "write_raster", "write_layer_rasters", "write_mission_geodata", "write_layers_geodata",
           "GEO_EXTRA"]


class Track(NamedTuple):
    """A timed track in local metres: (N, 3) positions, (N,) seconds, (N,) m/s (a
    :class:`~ompl_tactical.trajectory.Trajectory` has the same three attributes)."""

    position: np.ndarray
    t: np.ndarray
    speed: np.ndarray


def _have(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def write_mission_geodata(directory: str | Path, frame: OutputFrame, name: str, waypoints: np.ndarray,
                          trajectory=None, properties: dict | None = None) -> list[Path]:
    """``path.geojson``, ``trajectory.geojson`` (with ``trajectory``: a
    :class:`~ompl_tactical.trajectory.Trajectory` or a :class:`Track`) and ``path.gpx`` (when the
    cloud declares a CRS and pyproj is installed) for one mission; local-metre inputs."""
    directory = Path(directory)
    native = frame.to_native(np.asarray(waypoints, np.float64)[:, :3])
    written = [write_geojson(directory / "path.geojson",
                             path_feature_collection(native, frame, f"{name} path", properties))]
    track = t = speed = None
    if trajectory is not None:
        track = frame.to_native(trajectory.position)
        t, speed = trajectory.t, trajectory.speed
        written.append(write_geojson(directory / "trajectory.geojson", path_feature_collection(
            track, frame, f"{name} trajectory", dict(properties or {}, duration_s=round(float(t[-1]), 3)),
            per_vertex={"time_s": t, "speed_mps": speed})))
    if frame.crs is not None:
        if _have("pyproj"):
            written.append(write_gpx(directory / "path.gpx", frame, name, native, track, t, speed))
        else:
            warnings.warn(f"{directory / 'path.gpx'} not written: GPX (WGS84) needs pyproj: {GEO_EXTRA}",
                          stacklevel=2)
    return written


def write_layers_geodata(directory: str | Path, layer, frame: OutputFrame, costs: dict | None = None) -> list[Path]:
    """The layer rasters (:func:`~ompl_tactical.geo.raster.write_layer_rasters`) into ``directory``,
    or a warning and nothing when rasterio is missing."""
    if not _have("rasterio"):
        warnings.warn(f"{directory}/*.tif not written: GeoTIFF layers need rasterio: {GEO_EXTRA}", stacklevel=2)
        return []
    return list(write_layer_rasters(directory, layer, frame, costs).values())
