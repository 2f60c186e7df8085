"""The traversability layer's grids as Cloud-Optimised GeoTIFFs (rasterio, GDAL's COG driver).

One single-band file per layer, all on the layer's grid, so a GIS stacks them with no setting:

============== ======= ===================================================================
file           type    value
============== ======= ===================================================================
ground.tif     float32 ground height, the cloud's vertical units (NaN where no ground seen)
traversable.tif uint8  0 blocked (occupied, void, too steep, footprint collides),
                       1 traversable and seen, 2 traversable because unexplored
d2.tif         float32 distance to the nearest obstacle, metres (eq. 5's alpha, capped)
kappa_<m>.tif  float32 what the eq. (3) cost integrates per metre for mission <m>:
                       kappa(d2) (eq. 5) plus mu4 x the visibility prior
visibility.tif float32 the visibility prior (probability an observer of the threat model
                       sees the vehicle there), where the run computed one
============== ======= ===================================================================

Rows run north to south (GeoTIFF's order; the layer's row 0 is its southern edge). Cells are
``cell_m / unit_scale`` native units wide. Needs rasterio (``pip install 'ompl_tactical[geo]'``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..errors import OutputError
from .frame import GEO_EXTRA, OutputFrame

__all__ = ["write_layer_rasters", "write_raster", "TRAVERSABLE_UNEXPLORED"]

TRAVERSABLE_BLOCKED, TRAVERSABLE_SEEN, TRAVERSABLE_UNEXPLORED = 0, 1, 2


def _rasterio():
    try:
        import rasterio
    except ImportError:
        raise OutputError(f"GeoTIFF layers need rasterio: {GEO_EXTRA}") from None
    return rasterio


def write_raster(path: str | Path, grid, frame: OutputFrame, values: np.ndarray, description: str, units: str,
                 nodata=None) -> Path:
    """One (ny, nx) array on ``grid`` (row 0 south) as a single-band COG, atomically."""
    rasterio = _rasterio()
    from rasterio.transform import Affine

    values = np.asarray(values)
    if values.shape != tuple(grid.shape):
        raise OutputError(f"{path}: a layer must have the grid's shape {grid.shape}, got {values.shape}")
    ny, nx = grid.shape
    x0, y_top = frame.to_native(np.array([grid.origin[0], grid.origin[1] + ny * grid.cell_m]))
    step = grid.cell_m / frame.unit_scale
    crs = None
    if frame.crs is not None:
        try:
            crs = rasterio.crs.CRS.from_user_input(frame.crs)
        except rasterio.errors.CRSError as exc:
            raise OutputError(f"{path}: GDAL does not understand the CRS of {frame.source} ({exc})") from None
    path = Path(path)
    # deflate with GDAL's predictor (3: floating point, 2: integers; smaller files) on every core:
    # a 2001 x 2001 float32 layer 0.45 -> 0.23 s
    predictor = 3 if np.issubdtype(values.dtype, np.floating) else 2
    profile = dict(driver="COG", width=nx, height=ny, count=1, dtype=values.dtype.name, crs=crs,
                   transform=Affine(step, 0.0, x0, 0.0, -step, y_top), compress="deflate", predictor=predictor,
                   num_threads="ALL_CPUS", nodata=nodata)
    with atomic_path(path) as tmp:
        with rasterio.Env(GTIFF_SRS_SOURCE="WKT"), rasterio.open(tmp, "w", **profile) as ds:
            ds.write(values[::-1], 1)
            ds.set_band_description(1, description)
            ds.update_tags(1, units=units)
            ds.update_tags(source=frame.source, generator="ompl_tactical")
    return path


def write_layer_rasters(directory: str | Path, layer, frame: OutputFrame, costs: dict | None = None) -> dict[str, Path]:
    """Write the layers of a :class:`~ompl_tactical.terrain.traversability.TraversabilityMap`
    into ``directory``: ground, traversable, d2, one ``kappa_<mission>.tif`` per entry of
    ``costs`` (mission name -> :class:`~ompl_tactical.planning.TacticalCost`) and the visibility
    prior when the layer has one. Returns name -> path."""
    directory = Path(directory)
    g = layer.grid
    ground = np.where(layer.known, layer.ground / frame.unit_scale + frame.offset[2], np.nan).astype(np.float32)
    trav = np.full(g.shape, TRAVERSABLE_BLOCKED, np.uint8)
    trav[layer.valid & layer.known] = TRAVERSABLE_SEEN
    trav[layer.valid & ~layer.known] = TRAVERSABLE_UNEXPLORED
    out = {
        "ground": write_raster(directory / "ground.tif", g, frame, ground, "ground height", frame.unit,
                               nodata=float("nan")),
        "traversable": write_raster(directory / "traversable.tif", g, frame, trav,
                                    "0 blocked, 1 traversable (seen), 2 traversable (unexplored)", "class"),
        "d2": write_raster(directory / "d2.tif", g, frame, layer.d2.astype(np.float32),
                           "distance to the nearest obstacle (eq. 5 alpha)", "m"),
    }
    for name, cost in (costs or {}).items():
        field = np.asarray(cost.field(layer), np.float32)
        what = "kappa(d2) (eq. 5)" + (f" + {cost.mu4:g} x visibility prior" if cost.mu4 > 0 else "")
        out[f"kappa_{name}"] = write_raster(directory / f"kappa_{name}.tif", g, frame, field,
                                            f"{name}: cost per metre, {what}", "1/m")
    if getattr(layer, "visibility", None) is not None:
        out["visibility"] = write_raster(directory / "visibility.tif", g, frame, layer.visibility.astype(np.float32),
                                         "visibility prior: probability an observer sees the vehicle", "probability")
    return out
