"""Paths and trajectories as GeoJSON and GPX, for GIS and mission tools.

GeoJSON (``path.geojson``, ``trajectory.geojson``): one LineString feature per file, x, y, z in
the input cloud's frame and units, the same numbers as ``path.csv``. The CRS is recorded in the
2008 GeoJSON ``crs`` member that GDAL (so QGIS) reads: ``urn:ogc:def:crs:EPSG::<code>`` when
PROJ identifies an EPSG code, else the cloud's own WKT. RFC 7946 readers that ignore ``crs``
assume WGS84; for them, and for GPS tools, the GPX file is in WGS84 (needs pyproj). A cloud
that declares no CRS (the built-in world, a PLY file) gives GeoJSON in its local frame with
``crs`` null, and no GPX. The trajectory's per-vertex time and speed are in the feature's
``coordinateProperties`` (one value per vertex, the geojson.io convention).
"""

from __future__ import annotations

import json
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from .._atomic import atomic_path
from .._version import __version__
from ..errors import OutputError
from .frame import OutputFrame

__all__ = ["path_feature_collection", "write_geojson", "write_gpx", "GPX_NS", "EXT_NS"]

GPX_NS = "http://www.topografix.com/GPX/1/1"
#: The namespace of this library's GPX extensions (elapsed time, speed).
EXT_NS = "https://ompl-tactical.readthedocs.io/gpx/1"

#: Decimals of the coordinates: those of path.csv, so both hold the same numbers.
DECIMALS = 4


def _crs_member(frame: OutputFrame) -> dict | None:
    if frame.crs is None:
        return None
    code = frame.epsg()
    name = f"urn:ogc:def:crs:EPSG::{code}" if code is not None else frame.crs
    return {"type": "name", "properties": {"name": name}}


def _coords(native: np.ndarray) -> list[list[float]]:
    return [[round(float(v), DECIMALS) for v in row] for row in np.asarray(native, np.float64)]


def path_feature_collection(native_xyz: np.ndarray, frame: OutputFrame, name: str, properties: dict | None = None,
                            per_vertex: dict[str, np.ndarray] | None = None) -> dict:
    """A GeoJSON FeatureCollection of one LineString through ``native_xyz`` ((K, 3), input frame).

    ``per_vertex`` arrays (K values each, e.g. time and speed) go into the feature's
    ``coordinateProperties``; ``properties`` into its ``properties``.
    """
    native_xyz = np.asarray(native_xyz, np.float64)
    if native_xyz.ndim != 2 or native_xyz.shape[1] != 3 or len(native_xyz) < 2:
        raise OutputError(f"a path for {name!r} must be (K >= 2, 3) points, got shape {native_xyz.shape}")
    props = {"name": name, "units": frame.unit, "crs_name": frame.crs_name(),
             "frame": "the input cloud's" if frame.crs else "local (the input declares no CRS)"}
    props.update(properties or {})
    if per_vertex:
        cp = {}
        for key, values in per_vertex.items():
            values = np.asarray(values, np.float64).reshape(-1)
            if len(values) != len(native_xyz):
                raise OutputError(f"`{key}` has {len(values)} values for {len(native_xyz)} vertices")
            cp[key] = [round(float(v), 4) for v in values]
        props["coordinateProperties"] = cp
    return {"type": "FeatureCollection", "name": name, "crs": _crs_member(frame),
            "features": [{"type": "Feature", "properties": props,
                          "geometry": {"type": "LineString", "coordinates": _coords(native_xyz)}}]}


def write_geojson(path: str | Path, collection: dict) -> Path:
    """Write a FeatureCollection atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(collection, separators=(",", ":")))
    return path


def write_gpx(path: str | Path, frame: OutputFrame, name: str, route_native: np.ndarray,
              track_native: np.ndarray | None = None, track_time_s: np.ndarray | None = None,
              track_speed_mps: np.ndarray | None = None) -> Path:
    """GPX 1.1 in WGS84: the planned path as a route (``rte``) and the trajectory as a track
    (``trk``) whose points carry elapsed seconds and speed (m/s) as extensions.

    Elevations are metres in the cloud's vertical datum (GPX asks for metres). Needs the
    cloud's CRS and pyproj (:class:`OutputError` otherwise).
    """
    ET.register_namespace("", GPX_NS)
    ET.register_namespace("ot", EXT_NS)
    q = lambda tag: f"{{{GPX_NS}}}{tag}"  # noqa: E731
    root = ET.Element(q("gpx"), {"version": "1.1", "creator": f"ompl_tactical {__version__}"})
    meta = ET.SubElement(root, q("metadata"))
    ET.SubElement(meta, q("name")).text = name
    ET.SubElement(meta, q("desc")).text = (f"from {frame.source} ({frame.crs_name()}), transformed to WGS84 by PROJ; "
                                          "elevation in metres, the source's vertical datum")

    def points(parent, tag, native, time_s=None, speed=None):
        lonlat = frame.to_wgs84(native)
        for i, (lon, lat) in enumerate(lonlat):
            pt = ET.SubElement(parent, q(tag), {"lat": f"{lat:.8f}", "lon": f"{lon:.8f}"})
            ET.SubElement(pt, q("ele")).text = f"{native[i, 2] * frame.unit_scale:.3f}"
            if time_s is not None:
                ext = ET.SubElement(pt, q("extensions"))
                ET.SubElement(ext, f"{{{EXT_NS}}}t").text = f"{time_s[i]:.3f}"
                ET.SubElement(ext, f"{{{EXT_NS}}}speed").text = f"{speed[i]:.4f}"

    rte = ET.SubElement(root, q("rte"))
    ET.SubElement(rte, q("name")).text = f"{name}: planned path"
    points(rte, "rtept", np.asarray(route_native, np.float64))
    if track_native is not None:
        trk = ET.SubElement(root, q("trk"))
        ET.SubElement(trk, q("name")).text = f"{name}: trajectory"
        seg = ET.SubElement(trk, q("trkseg"))
        points(seg, "trkpt", np.asarray(track_native, np.float64), np.asarray(track_time_s, np.float64),
               np.asarray(track_speed_mps, np.float64))
    path = Path(path)
    with atomic_path(path) as tmp:
        ET.ElementTree(root).write(tmp, encoding="UTF-8", xml_declaration=True)
    return path
