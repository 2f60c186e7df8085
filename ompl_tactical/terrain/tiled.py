"""Tile-by-tile terrain inputs for surveys larger than memory: ``ompl-tactical terrain --tile-m``.

Streaming (issue 17). The LAS/LAZ file is read once, in chunks (laspy's chunk iterator,
:func:`~ompl_tactical.pointcloud.readers.las_chunks`), and every point is appended, in the file's
order, to the raw file of each square tile whose box grown by the halo holds it (a working
directory the caller chooses, beside the output). Each tile is then read back alone, its core and
halo segmented by the whole-map segmenter (whose rules look up to ``max_building_m`` = 120 m
around a cell: the default halo is 150 m), and only its core's returns are kept: their voxel-map
sums (eq. 1) go into the map's grid (a tile's core is whole cells of that grid, so every cell's
sums are the one-pass ones), its obstacle returns are kept for the occupancy and the
obstacle-distance index, the corners of its convex hull for the survey's footprint. Held at once:
one tile with its halo (the segmenter's working memory, ~50 bytes a point), the obstacle returns
(24 bytes each), the grids; the rest of the map (mesh, layer, graph) is built as from a whole cloud.

What differs from segmenting the whole cloud at once: the rules that follow connected regions
(raised plateaus, landforms, bridge decks) see one tile and its halo, so a raised region wider than
the halo that crosses a seam can be judged otherwise, and the point spacing is each tile's own. A
tile the segmenter refuses (a few stray returns in a corner tile: no ground plane within the cone)
is taken as obstacles, with a note, where the whole cloud would have given it context. With one
tile the map is the whole-cloud one, array for array (a test).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import TacticalConfig
from ..errors import MapSizeError, NoGroundPlaneError, SegmentationError, TerrainError
from ..pointcloud.cloud import OBSTACLE, TERRAIN, PointCloud
from .grid import Grid
from .terrain_map import MapInputs, obstacle_index_of, unseen_rule
from .voxel_map import VoxelMap, check_map_size, hull_corners

__all__ = ["DEFAULT_HALO_M", "TiledRead", "tiled_map_inputs"]

#: Metres of neighbours segmented with each tile: more than the segmenter's widest look
#: (``max_building_m`` = 120 m, the building-wide lowest surface).
DEFAULT_HALO_M = 150.0
#: Tiles a map may be cut into (one open file each while the cloud is read).
MAX_TILES = 1024
#: A tile with its halo holding fewer returns than this, or no ground plane, which the segmenter
#: refuses, is taken as obstacles (a few stray returns alone in a corner tile).
FEW_RETURNS = 100
#: Segmentation modes that need scans and sensor poses, which a survey read by tiles has not.
SCAN_MODES = ("per-scan", "patchwork++")


@dataclass(frozen=True, eq=False)
class TiledRead:
    """What :func:`tiled_map_inputs` read: ``cloud`` has no points, only the frame (offset, unit
    scale, LAS header) and the reading notes; the counts of points, tiles with a core, points
    read again in halos, the largest tile with its halo; seconds of reading and of segmenting."""

    cloud: PointCloud
    points: int
    tiles: int
    halo_points: int
    largest_tile_points: int
    read_s: float
    segmentation_s: float
    unsegmented_points: int = 0  # in tiles the segmenter refused (too few returns): taken as obstacles


def tiled_map_inputs(path: str | Path, config: TacticalConfig, tile_m: float, workdir: str | Path,
                     halo_m: float = DEFAULT_HALO_M, units: str | None = None, seed: int = 0,
                     mode: str | None = None, on_stage=None, on_detail=None) -> tuple[MapInputs, TiledRead]:
    """The :class:`~ompl_tactical.terrain.terrain_map.MapInputs` of the LAS/LAZ file ``path``,
    segmented tile by tile (square tiles of about ``tile_m`` metres, each with ``halo_m`` of
    neighbours) without holding the whole cloud, each by the segmenter ``mode`` (default the
    config's); the tiles' points are kept in ``workdir`` (an empty directory) while it runs.
    ``on_stage(name)`` is called as "segment" and "terrain map" begin (after reading),
    ``on_detail(text)`` as each tile is read and segmented ("tile 3 of 16"). See the module
    docstring."""
    from ..pointcloud.readers import las_chunks, recentring_offset, unit_scale_of
    from .segmentation import segment_cloud

    path, workdir = Path(path), Path(workdir)
    if path.suffix.lower() not in (".las", ".laz"):
        raise TerrainError(f"{path}: tiles (--tile-m) are read from LAS/LAZ files, not {path.suffix or 'this file'}")
    if not (np.isfinite(tile_m) and tile_m > 0):
        raise TerrainError(f"`tile_m` must be > 0 metres, got {tile_m!r}")
    if not (np.isfinite(halo_m) and halo_m >= 0):
        raise TerrainError(f"`halo_m` must be >= 0 metres, got {halo_m!r}")
    if (mode or config.segmentation.mode) in SCAN_MODES:
        raise TerrainError(f"segmentation mode {mode or config.segmentation.mode!r} needs scans and sensor poses, "
                           "which a survey read by tiles has not")
    cell_m = float(config.cell_size_m)
    if tile_m < 4 * cell_m:
        raise TerrainError(f"`tile_m` = {tile_m:g} m is under 4 cells of {cell_m:g} m")
    if tile_m < halo_m:  # each tile reads and segments its square grown by the halo on every side
        raise TerrainError(f"`tile_m` = {tile_m:g} m is under the halo ({halo_m:g} m): each tile would segment "
                           f"{((tile_m + 2 * halo_m) / tile_m) ** 2:.0f} times its own area (autzen in 10 m tiles: "
                           "97 s against 1.6 s whole); a --tile-m of at least the halo, or a smaller --halo-m")
    t0 = time.perf_counter()
    header, chunks = las_chunks(path)
    scale, notes = unit_scale_of(path, header, units)
    # the tiles, in the file's units, from the header's bounds (points beyond them go to the edge tiles)
    h_lo, h_hi = np.asarray(header.mins, np.float64), np.asarray(header.maxs, np.float64)
    side = tile_m / scale
    grow = (halo_m + 2 * cell_m) / scale  # a cell's points may lie half a cell outside its tile: margin
    nbx = max(1, int(np.ceil((h_hi[0] - h_lo[0]) / side)) if np.isfinite(h_hi[0] - h_lo[0]) else 1)
    nby = max(1, int(np.ceil((h_hi[1] - h_lo[1]) / side)) if np.isfinite(h_hi[1] - h_lo[1]) else 1)
    if nbx * nby > MAX_TILES:
        raise TerrainError(f"{path}: tiles of {tile_m:g} m cut this survey (its header's bounds) into {nbx} x {nby} "
                           f"tiles, more than {MAX_TILES}: a larger --tile-m")

    def tile_of(v: np.ndarray, axis: int, n: int) -> np.ndarray:
        return np.clip(np.floor((v - h_lo[axis]) / side), 0, n - 1).astype(np.int64)

    files: dict[int, object] = {}
    counts = np.zeros(nbx * nby, np.int64)
    lo, hi, n_points = np.full(3, np.inf), np.full(3, -np.inf), 0
    try:
        for xyz in chunks:
            n_points += len(xyz)
            np.minimum(lo, xyz.min(axis=0), out=lo)
            np.maximum(hi, xyz.max(axis=0), out=hi)
            x0, x1 = tile_of(xyz[:, 0] - grow, 0, nbx), tile_of(xyz[:, 0] + grow, 0, nbx)
            y0, y1 = tile_of(xyz[:, 1] - grow, 1, nby), tile_of(xyz[:, 1] + grow, 1, nby)
            for ty in range(int(y0.min()), int(y1.max()) + 1):
                in_row = (y0 <= ty) & (ty <= y1)
                for tx in range(int(x0.min()), int(x1.max()) + 1):
                    mine = in_row & (x0 <= tx) & (tx <= x1)
                    k = ty * nbx + tx
                    if mine.any():
                        if k not in files:
                            files[k] = open(workdir / f"tile_{k}.f64", "wb")  # noqa: SIM115 (closed below)
                        xyz[mine].tofile(files[k])
                        counts[k] += int(np.count_nonzero(mine))
    finally:
        for fh in files.values():
            fh.close()
    if n_points < 3:
        raise TerrainError(f"{path}: {n_points} point(s) is too few; at least 3 are needed for a surface")
    beyond = float(np.nan_to_num(np.max(np.concatenate([h_lo[:2] - lo[:2], hi[:2] - h_hi[:2]])), nan=np.inf))
    if beyond > side / 2:  # a stale or wrong header: the tiles were cut from it, the edge ones took the rest
        reach = f"{beyond * scale:.0f} m beyond" if np.isfinite(beyond) else "outside"  # NaN bounds: outside
        notes.append(f"the returns reach {reach} the header's bounds (a stale or wrong header): the edge tiles "
                     "took them, so a tile may hold more than --tile-m's worth of returns")
    offset = recentring_offset(lo, hi)
    if offset.any():
        notes.append("recentred: subtracted offset (%.0f, %.0f, %.0f) in native units" % tuple(offset))
    lo_local, hi_local = (lo - offset) * scale, (hi - offset) * scale  # the points' bounds, as the cloud's would be
    try:
        grid = Grid.covering(np.array([lo_local[:2], hi_local[:2]]), cell_m)
    except MapSizeError as exc:
        raise TerrainError(f"{path}: {exc}") from None
    check_map_size(grid)  # before the map's sums are made
    (ox, oy), (ny, nx) = grid.origin, grid.shape
    # every cell belongs to the tile its centre falls in (in the file's units, as the points were sorted)
    col_tile = tile_of((ox + (np.arange(nx) + 0.5) * cell_m) / scale + offset[0], 0, nbx)
    row_tile = tile_of((oy + (np.arange(ny) + 0.5) * cell_m) / scale + offset[1], 1, nby)
    read_s = time.perf_counter() - t0

    if on_stage is not None:
        on_stage("segment")
    t0 = time.perf_counter()
    from ._grid_kernels import voxel_sums

    sums = [np.zeros(grid.size, np.int64), np.zeros(grid.size, np.int64), np.zeros(grid.size), np.zeros(grid.size),
            np.zeros(grid.size)]
    obstacles, corners = [], []
    tiles, largest, segmented, unsegmented = 0, 0, 0, 0
    todo = np.flatnonzero(counts)
    for i, k in enumerate(todo):
        if on_detail is not None:
            on_detail(f"tile {i + 1} of {len(todo)}")
        ty, tx = divmod(int(k), nbx)
        cols, rows = np.flatnonzero(col_tile == tx), np.flatnonzero(row_tile == ty)
        f = workdir / f"tile_{k}.f64"
        if len(cols) == 0 or len(rows) == 0:  # a halo tile of no cell: its points belong to others
            f.unlink()
            continue
        pts = np.fromfile(f, dtype=np.float64).reshape(-1, 3)
        f.unlink()
        pts -= offset  # prepare_cloud's arithmetic: the same local coordinates
        if scale != 1.0:
            pts *= scale
        core_lo = (ox + cols[0] * cell_m, oy + rows[0] * cell_m)
        core_hi = (ox + (cols[-1] + 1) * cell_m, oy + (rows[-1] + 1) * cell_m)
        near = ((pts[:, 0] >= core_lo[0] - halo_m) & (pts[:, 0] < core_hi[0] + halo_m)
                & (pts[:, 1] >= core_lo[1] - halo_m) & (pts[:, 1] < core_hi[1] + halo_m))
        if not near.all():
            pts = pts[near]
        r, c, _ = grid.index(pts[:, :2])
        core = (col_tile[c] == tx) & (row_tile[r] == ty)
        del r, c, near
        if not core.any():
            continue
        tiles += 1
        largest = max(largest, len(pts))
        segmented += len(pts)
        cloud = PointCloud(points=pts, offset=offset, unit_scale=float(scale), source=f"{path} (tile {tx}, {ty})",
                           las_header=header)
        try:
            labels = segment_cloud(cloud, config.segmentation, seed, mode)
        except SegmentationError as exc:  # too few returns, or no ground plane, in this tile and its halo
            if not (isinstance(exc, NoGroundPlaneError) or len(pts) < FEW_RETURNS):
                raise  # a mode's missing package, a segmenter's own refusal: the run's error
            labels = np.full(len(pts), OBSTACLE, np.int8)  # blocked: the whole cloud would have had context
            n_core = int(np.count_nonzero(core))
            unsegmented += n_core
            notes.append(f"tile ({tx}, {ty}): {n_core} return{'s' if n_core != 1 else ''} taken as obstacles, not "
                         f"segmented ({str(exc).split(': ', 1)[-1]})")
        del cloud
        kept, kept_labels = pts[core], labels[core]
        del pts, labels, core
        for total, part in zip(sums, voxel_sums(kept, kept_labels, TERRAIN, ox, oy, cell_m, ny, nx)):
            total += part  # each cell lies in one tile: its sums are that tile's
        obstacles.append(kept[kept_labels == OBSTACLE])
        corners.append(hull_corners(kept[:, :2]))
        del kept, kept_labels
    segmentation_s = time.perf_counter() - t0

    if on_stage is not None:
        on_stage("terrain map")
    t0 = time.perf_counter()
    frame = PointCloud(points=np.empty((0, 3)), offset=offset, unit_scale=float(scale), source=str(path),
                       notes=tuple(notes), las_header=header)  # the reading's and the tiles' notes
    rule = unseen_rule(frame, config.terrain.unseen)
    obstacle_points = np.concatenate(obstacles) if obstacles else np.empty((0, 3))
    del obstacles
    vox = VoxelMap.from_sums(grid, tuple(sums), obstacle_points, np.concatenate(corners), config.vehicle,
                             unseen=rule, gap_fill_m=config.terrain.gap_fill_m,
                             min_return_share=config.terrain.min_return_share)
    del sums
    t1 = time.perf_counter()
    distance = obstacle_index_of(obstacle_points, config)
    inputs = MapInputs(voxels=vox, distance=distance, offset=offset, unit_scale=float(scale), unseen_rule=rule,
                       timings_s={"voxel_map": t1 - t0, "obstacle_distance": time.perf_counter() - t1})
    return inputs, TiledRead(cloud=frame, points=n_points, tiles=tiles, halo_points=segmented - n_points,
                             largest_tile_points=largest, read_s=read_s, segmentation_s=segmentation_s,
                             unsegmented_points=unsegmented)
