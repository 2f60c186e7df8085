r"""The provisional lowest surface of the whole-map segmenter: cell minima, hole filling,
progressive morphological opening, low outliers.

A ground filter must find the ground under objects of every size, on slopes and across
breaklines, from dense vehicle scans to sparse airborne surveys. The tools here are the
morphological ones of the ground-filter literature (Zhang et al. 2003's progressive
opening, Pingel et al. 2013's SMRF), on a grid of cell minima:

* :func:`cell_minimum`: the lowest return per cell (heights first moved to the cell's
  centre along the local ground plane, so that a steep cell is not biased low by half
  its slope);
* :func:`fill_push_pull`: empty cells interpolated from the known ones by a pyramid
  (pull: average 2x2 blocks of known cells; push: bilinear back down), exact where data
  is, smooth and fast (linear in the cells) where a sparse survey or a roof left none;
* :func:`progressive_opening`: openings with square windows of growing half-width r; a
  cell is an object when an opening lowers it by more than ``slope * r`` (a slope of
  terrain the window can hold does not exceed that; a roof, a crown or a car does);
* :func:`low_outliers`: isolated returns far below everything around them (multipath,
  which a minimum surface would otherwise take as the ground);
* :func:`low_clusters`: returns that lie together, a small patch of them, far below all the
  cells around and below no ground within 15 m (clusters of multipath under glass or water,
  which vouch for each other in :func:`low_outliers`' tests).
"""

from __future__ import annotations

import numpy as np

from .grid import KERNEL_MIN_POINTS, Grid

#: From this many cells :func:`fill_push_pull` reads its coarse levels back with a numba kernel
#: (``map_coordinates``' values bit for bit; 81 -> 13 ms at 1000 x 1000 cells; smaller grids need no numba)
UPSAMPLE_KERNEL_CELLS = 100_000

__all__ = ["cell_minimum", "fill_push_pull", "progressive_opening", "opening_grade", "low_outliers", "low_clusters",
           "shifted"]

#: :func:`low_clusters`: a patch of at least this many deep cells ...
LOW_CLUSTER_MIN_CELLS = 3
#: ... at most this wide (deep: below the cells this far away in most directions) ...
LOW_CLUSTER_M = 12.0
#: ... by at least this much, as below 90 % of the known cells around it ...
LOW_CLUSTER_DEPTH_M = 2.0
#: ... with fewer than LOW_CLUSTER_VOUCH of the known cells within this reach as low (allowing for
#: the slope) is a cluster of low outliers.
LOW_CLUSTER_REACH_M = 15.0
LOW_CLUSTER_VOUCH = 0.02
#: From this many cells :func:`low_clusters` finds its deep cells with a numba kernel (the same
#: cells; 0.15 s -> ms on a 1 km map's grid), below with 16 shifted grids (no numba import).
CLUSTER_KERNEL_CELLS = 250_000


def cell_minimum(z: np.ndarray, flat: np.ndarray, size: int, mask: np.ndarray | None = None) -> np.ndarray:
    """(size,) the minimum of ``z`` over the points of each cell (``flat`` their cell
    indices), NaN where a cell holds none (or none with ``mask``)."""
    out = np.full(size, np.inf)
    if len(z) >= KERNEL_MIN_POINTS:  # one pass per core, no masked copies
        from .._parallel import over_cores
        from ._grid_kernels import masked_cell_min

        usable = np.ones(len(z), np.bool_) if mask is None else mask

        def minima(r: range) -> np.ndarray:
            part = out if r.start == 0 else np.full(size, np.inf)
            masked_cell_min(part, flat[r.start:r.stop], z[r.start:r.stop], usable[r.start:r.stop])
            return part

        parts = over_cores(len(z), minima)
        for later in parts[1:]:  # one pass's answer: an earlier minimum kept unless a later one is below it
            np.copyto(out, later, where=later < out)
    elif mask is None:
        np.minimum.at(out, flat, z)
    else:
        np.minimum.at(out, flat[mask], z[mask])
    out[~np.isfinite(out)] = np.nan
    return out


def fill_push_pull(z: np.ndarray) -> np.ndarray:
    """``z`` (ny, nx) with its NaN cells interpolated from the finite ones (push-pull).

    Known cells keep their values. Each level averages the known cells of 2x2 blocks,
    the coarsest level is filled recursively, and the filled coarse grid is read back
    bilinearly (at the fine cells' centres) where the fine grid has no data. An
    all-NaN grid gives zeros.
    """
    from scipy import ndimage

    known = np.isfinite(z)
    if known.all():
        return z.copy()
    if not known.any():
        return np.zeros_like(z, dtype=np.float64)
    ny, nx = z.shape
    if ny <= 2 and nx <= 2:
        return np.where(known, z, z[known].mean())
    w = np.pad(known.astype(np.float64), ((0, ny % 2), (0, nx % 2)))
    v = np.pad(np.where(known, z, 0.0), ((0, ny % 2), (0, nx % 2)))
    wc = w.reshape(w.shape[0] // 2, 2, w.shape[1] // 2, 2).sum(axis=(1, 3))
    vc = v.reshape(v.shape[0] // 2, 2, v.shape[1] // 2, 2).sum(axis=(1, 3))
    coarse = fill_push_pull(np.where(wc > 0, vc / np.maximum(wc, 1e-300), np.nan))
    if ny * nx >= UPSAMPLE_KERNEL_CELLS:  # the same values, 6x faster, no coordinate grids
        from ._grid_kernels import upsampled_twice

        up = upsampled_twice(coarse, ny, nx)
    else:
        gy, gx = np.meshgrid((np.arange(ny) + 0.5) / 2 - 0.5, (np.arange(nx) + 0.5) / 2 - 0.5, indexing="ij")
        up = ndimage.map_coordinates(coarse, [gy, gx], order=1, mode="nearest")
    return np.where(known, z, up)


def progressive_opening(z: np.ndarray, cell_m: float, slope: float | np.ndarray,
                        max_window_m: float) -> np.ndarray:
    """(ny, nx) bool: cells an opening of half-width r <= ``max_window_m`` lowers by more
    than ``slope * r`` metres (``slope`` a number or an (ny, nx) grid).

    ``z`` must be filled (no NaN). The openings are applied in turn (r = 1, 2, ... cells),
    each to the previous one's result, on the grid padded by replicating its border, so
    that the map's edge does not look like a peak to the windows that overhang it. The
    same as ``opening_grade(z, cell_m, max_window_m) > slope``, which lets several slopes
    share one sequence of openings.
    """
    return opening_grade(z, cell_m, max_window_m) > np.asarray(slope, np.float64)


def opening_grade(z: np.ndarray, cell_m: float, max_window_m: float) -> np.ndarray:
    """(ny, nx) the largest ``drop_r / (r cell_m)`` over the progressive openings of
    :func:`progressive_opening` (``drop_r``: how much the opening of half-width r cells lowers
    a cell below the previous one's result): a cell is an object at ``slope`` when this
    exceeds it. The openings do not depend on the slope, so the segmenter's two passes (two
    slopes) run them once."""
    from scipy import ndimage

    radius = max(1, int(np.ceil(max_window_m / cell_m)))
    pad = 2 * radius
    surf = np.pad(z, pad, mode="edge")
    steepest = np.zeros(surf.shape)
    for r in range(1, radius + 1):
        size = 2 * r + 1
        opened = square_filter(square_filter(surf, size, ndimage.minimum_filter1d), size, ndimage.maximum_filter1d)
        np.maximum(steepest, (surf - opened) / (r * cell_m), out=steepest)
        surf = opened
    return steepest[pad:-pad, pad:-pad]


def square_filter(z: np.ndarray, size: int, filter1d) -> np.ndarray:
    """``filter1d`` (scipy's ``minimum_filter1d`` or ``maximum_filter1d``) over ``size`` x ``size``
    windows, ``mode="nearest"``: along the rows, then along the columns, each pass cut into one
    band per core (a line lies wholly in one band, so the bands are independent; ndimage releases
    the GIL). The same values as ``ndimage.minimum_filter(z, size)`` / ``grey_opening``'s halves:
    a minimum over a square is the minimum over its columns of the row minima, exactly."""
    from .._parallel import over_cores

    rows = np.empty_like(z)
    out = np.empty_like(z)
    ny, nx = z.shape

    def along_rows(chunk):
        band = slice(chunk.start, chunk.stop)
        filter1d(z[band], size, axis=1, mode="nearest", output=rows[band])

    def along_columns(chunk):
        band = slice(chunk.start, chunk.stop)
        filter1d(rows[:, band], size, axis=0, mode="nearest", output=out[:, band])

    over_cores(ny, along_rows)
    over_cores(nx, along_columns)
    return out


def _outlier_candidates(flat, z, zmin, lone_cell, in_reach, usable) -> tuple[np.ndarray, np.ndarray]:
    """(candidates, local) of :func:`low_outliers` (both ascending) by
    :func:`~ompl_tactical.terrain._segmentation_kernels.outlier_pass` on one range of the cloud
    per core: counted, then each range written from where the ranges before it end."""
    from .._parallel import over_cores
    from ._segmentation_kernels import outlier_pass

    def run(r: range, cand, local, a: int, b: int, write: bool):
        return outlier_pass(flat, z, zmin, lone_cell, in_reach, usable, r.start, r.stop, cand, local, a, b, write)

    none = np.empty(0, np.int64)
    offsets, a, b = {}, 0, 0
    for start, (na, nb) in over_cores(len(z), lambda r: (r.start, run(r, none, none, 0, 0, False))):
        offsets[start] = (a, b)  # the same ranges both times: over_cores cuts len(z) alike
        a, b = a + na, b + nb
    cand, local = np.empty(a, np.int64), np.empty(b, np.int64)
    over_cores(len(z), lambda r: run(r, cand, local, *offsets[r.start], True))
    return cand, local


def shifted(arr: np.ndarray, dy: int, dx: int, fill: float) -> np.ndarray:
    """out[i, j] = arr[i + dy, j + dx], ``fill`` outside the grid."""
    out = np.full(arr.shape, fill, dtype=arr.dtype)
    ny, nx = arr.shape
    if abs(dy) >= ny or abs(dx) >= nx:  # shifted off the grid: all fill
        return out
    out[max(0, -dy):ny - max(0, dy), max(0, -dx):nx - max(0, dx)] = \
        arr[max(0, dy):ny - max(0, -dy), max(0, dx):nx - max(0, -dx)]
    return out


def low_outliers(pts: np.ndarray, z_centred: np.ndarray, flat: np.ndarray, grid: Grid, spacing_m: float,
                 depth_m: float, usable: np.ndarray | None = None, zmin: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: returns far below their surroundings and alone there.

    Three tests, cheapest first, each on what the last kept:

    1. the point is its cell's lowest, and that cell lies ``depth_m`` (plus 1 m per metre
       of distance, for slopes) below all but at most one known cell in the 5 x 5 cells
       around it;
    2. within five point spacings (at least 5 m) there are fewer than two other returns
       near its height (an ellipsoid whose vertical axis is a quarter of its horizontal);
    3. within 15 m, fewer than 2 % of the returns are as low (``depth_m`` above it at
       most), a return that passed tests 1-2 counting only within ``depth_m`` of its height
       (lone returns at all depths do not vouch for each other, so a survey with 4 %
       multipath returns is cleaned like one with 0.3 %): ground seen through a gap in a
       wide roof has ground around the roof.

    Only the ``usable`` returns (all by default) are looked at, so the caller can run it
    again on what one round left: three lows in one 5 x 5 cells hide each other from test 1
    until one of them is gone. ``zmin``: the cells' minima of the ``usable`` returns
    (:func:`cell_minimum`), when the caller has them.
    """
    from scipy import ndimage
    from scipy.spatial import cKDTree

    out = np.zeros(len(pts), bool)
    if zmin is None:
        zmin = cell_minimum(z_centred, flat, grid.size, usable)
    zm = zmin.reshape(grid.shape)
    ground_like = np.where(np.isfinite(zm), zm, np.inf)
    near = np.zeros(zm.shape, np.int16)
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            if dy or dx:
                allowance = depth_m + np.hypot(dx, dy) * grid.cell_m
                near += shifted(ground_like, dy, dx, np.inf) <= zm + allowance
    cells = np.isfinite(zm) & (near <= 1)
    if not cells.any():
        return out
    reach = int(np.ceil(15.0 / grid.cell_m))
    around = ndimage.maximum_filter(cells, size=2 * reach + 1, mode="constant", cval=False)
    if len(pts) >= KERNEL_MIN_POINTS:  # test 1's lowest returns and the local ones: counted, then written
        cand, local_index = _outlier_candidates(flat, z_centred, zmin, cells.reshape(-1), around.reshape(-1),
                                                np.ones(len(pts), np.bool_) if usable is None else usable)
    else:
        cand = cells.reshape(-1)[flat] & (z_centred <= zmin[flat])
        cand = np.flatnonzero(cand if usable is None else cand & usable)
        in_reach = around.reshape(-1)[flat]
        local_index = np.flatnonzero(in_reach if usable is None else in_reach & usable)  # ascending
    squash = 4.0
    radius = 5.0 * max(spacing_m, 1.0)
    kernels = len(local_index) >= KERNEL_MIN_POINTS
    if kernels:
        # the local returns bucketed by cell, each query scanning the cells in reach, reading the
        # returns in place (a city's 1.5 M local returns made two k-d trees per round, 2 s of a 10 M
        # point tile's 9 s, and copies of them: 50 bytes a local return)
        from .._parallel import over_cores
        from ._segmentation_kernels import near_counts, order_by_bucket, vouching_shares

        local_cells = flat[local_index]
        start = np.zeros(grid.size + 1, np.int64)
        np.cumsum(np.bincount(local_cells, minlength=grid.size), out=start[1:])
        order = order_by_bucket(local_cells, start[:-1], np.empty(0, np.int64))
        del local_cells
        (ox, oy), (ny, nx) = grid.origin, grid.shape
        qx, qy, qz = pts[cand, 0], pts[cand, 1], pts[cand, 2] * squash
        count = np.concatenate(over_cores(len(cand), lambda r: near_counts(  # each query on its own: any split
            pts, local_index, squash, order, start, ox, oy, grid.cell_m, ny, nx, qx[r.start:r.stop],
            qy[r.start:r.stop], qz[r.start:r.stop], radius, 3)) or [np.empty(0, np.int64)])
    else:
        local = pts[local_index]
        scaled = np.column_stack([local[:, :2], local[:, 2] * squash])
        query = np.column_stack([pts[cand, :2], pts[cand, 2] * squash])
        count = cKDTree(scaled).query_ball_point(query, r=radius, return_length=True)
    cand = cand[count < 3]
    if len(cand) == 0:
        return out
    # a return that passed tests 1-2 vouches for another only within ``depth_m`` of its height:
    # scattered multipath returns, however many, lie at all depths and make no lower surface
    lone = np.zeros(len(local_index), bool)
    lone[np.searchsorted(local_index, cand)] = True
    if kernels:
        qx, qy, qz = pts[cand, 0], pts[cand, 1], pts[cand, 2]
        share = np.concatenate(over_cores(len(cand), lambda r: vouching_shares(
            pts, local_index, lone, order, start, ox, oy, grid.cell_m, ny, nx, qx[r.start:r.stop], qy[r.start:r.stop],
            qz[r.start:r.stop], 15.0, depth_m)))
    else:
        z = local[:, 2]
        neighbours = cKDTree(local[:, :2]).query_ball_point(pts[cand, :2], r=15.0)

        def vouching(i: int, nb: np.ndarray) -> float:
            low = z[nb] <= pts[i, 2] + depth_m
            return float(np.mean(low & (~lone[nb] | (z[nb] >= pts[i, 2] - depth_m))))

        share = np.array([vouching(i, nb) for i, nb in zip(cand, map(np.asarray, neighbours))])
    out[cand[share < 0.02]] = True
    return out


def low_clusters(zmin: np.ndarray, cell_m: float, spacing_m: float, grade: np.ndarray) -> np.ndarray:
    """(ny, nx) float: per cell, the height (on ``zmin``'s scale) below which its returns are a
    *cluster of low outliers*; -inf where none is.

    Multipath returns under glass roofs or over water often come in clusters (tens of returns a
    few metres across, several metres below the ground), which :func:`low_outliers` keeps: each
    has company near its height. Left in, a cluster is the lowest surface there and takes the
    ground around it down with it (the six ISPRS samples with 20 clusters of 30 returns, 3-15 m
    down: 18.9 % mean total error, 2.20 % without them). A cell is *deep* when its lowest return
    (``zmin``) lies :data:`LOW_CLUSTER_DEPTH_M` below the third lowest of the known cells
    (within a point spacing) :data:`LOW_CLUSTER_M` away in 16 directions: from any cell of a
    patch that narrow those lie outside it, and on a slope the lowest of them are downhill, so
    a slope is never deep. Deep cells joined across gaps of about a point spacing are a
    cluster when there are at least :data:`LOW_CLUSTER_MIN_CELLS` of them (lone lows are
    :func:`low_outliers`'), at most :data:`LOW_CLUSTER_M` across (an area would depend on the
    survey's density, and a cluster is often denser), 90 % of the known cells around them stand
    that depth above their highest, and fewer than :data:`LOW_CLUSTER_VOUCH` of the known cells
    within :data:`LOW_CLUSTER_REACH_M` lie as low, once raised by the local ground's fall to them
    (``grade``, rise over run) and counting another cluster's cells only near this one's height:
    the ground seen through a light well in a roof has a street at its level nearby, as in
    :func:`low_outliers`' third test. A cluster's cells return the height half that depth above
    its highest cell: their returns below it are the cluster.
    """
    from scipy import ndimage

    out = np.full(zmin.shape, -np.inf)
    known = np.isfinite(zmin)
    if known.sum() < 9:
        return out
    half = max(1, int(np.ceil(spacing_m / cell_m)))
    # the lowest known cell about a point spacing around each cell (inf where none), read at
    # LOW_CLUSTER_M in 16 directions (from a cell of a patch that narrow, outside it); the third
    # lowest of them, so that two other clusters in its way do not hide a cluster
    low = ndimage.minimum_filter(np.where(known, zmin, np.inf), size=2 * half + 1, mode="constant", cval=np.inf)
    across_m = LOW_CLUSTER_M + cell_m  # from a deep cell to the cells it is compared with
    angles = np.arange(16) * np.pi / 8
    dys = np.round(across_m * np.sin(angles) / cell_m).astype(np.int64)
    dxs = np.round(across_m * np.cos(angles) / cell_m).astype(np.int64)
    if zmin.size >= CLUSTER_KERNEL_CELLS:  # one numba pass, no 16 shifted grids
        from ._segmentation_kernels import deep_cells

        deep = deep_cells(np.ascontiguousarray(zmin, np.float64), low, dys, dxs, 8, LOW_CLUSTER_DEPTH_M)
    else:
        lows = [np.full(zmin.shape, np.inf) for _ in range(3)]  # the three lowest so far, ascending
        seen = np.zeros(zmin.shape, np.int8)
        for dy, dx in zip(dys, dxs):
            there = shifted(low, int(dy), int(dx), np.inf)
            seen += np.isfinite(there)
            for rank in lows:
                up = np.maximum(rank, there)
                np.minimum(rank, there, out=rank)
                there = up
        deep = known & (seen >= 8) & (zmin <= lows[2] - LOW_CLUSTER_DEPTH_M)
        del lows, seen
    del low
    if not deep.any():
        return out
    square = np.ones((2 * half + 1, 2 * half + 1), bool)
    patches, n = ndimage.label(ndimage.binary_dilation(deep, structure=square), structure=np.ones((3, 3), bool))
    reach = int(np.ceil(LOW_CLUSTER_REACH_M / cell_m))
    max_width = LOW_CLUSTER_M / cell_m  # in cells
    for k, sl in enumerate(ndimage.find_objects(patches), start=1):
        if sl is None:
            continue
        win = tuple(slice(max(s.start - reach, 0), min(s.stop + reach, m)) for s, m in zip(sl, zmin.shape))
        patch = patches[win] == k
        mine = patch & deep[win]
        rows, cols = np.nonzero(mine)
        # lone lows are low_outliers' (its tests look at each return's company); across, whatever the density
        if len(rows) < LOW_CLUSTER_MIN_CELLS or max(np.ptp(rows), np.ptp(cols)) + 1 > max_width:
            continue
        z = zmin[win]
        level = float(z[mine].max())
        ring = ndimage.binary_dilation(patch, structure=square) & ~patch & known[win]
        if not ring.any() or np.mean(z[ring] >= level + LOW_CLUSTER_DEPTH_M) < 0.9:
            continue
        distance = ndimage.distance_transform_edt(~patch) * cell_m
        around = known[win] & ~patch & ~ring & (distance <= LOW_CLUSTER_REACH_M)
        # another patch's cells vouch for this one only near its height (clusters lie at all depths)
        around &= ~deep[win] | (np.abs(z - level) <= LOW_CLUSTER_DEPTH_M)
        rise = float(np.mean(grade[win][mine]))
        # a cell downhill is lower by the slope's fall over the distance, not a lower surface
        if np.mean(z[around] + rise * distance[around] <= level + LOW_CLUSTER_DEPTH_M) >= LOW_CLUSTER_VOUCH:
            continue
        out[win][mine] = level + 0.5 * LOW_CLUSTER_DEPTH_M
    return out
