"""numba readers of per-cell grids (see :class:`ompl_tactical.terrain.grid.Grid`).

Imported lazily: numba's import takes most of a second.
"""

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def cell_at(ox, oy, cell, ny, nx, x, y):  # pragma: no cover (JIT)
    """Flat row-major index of the cell holding (x, y), or -1 off the grid (NaN included)."""
    if not (x >= ox and y >= oy):  # also false for NaN
        return -1
    c = int((x - ox) / cell)
    r = int((y - oy) / cell)
    if r >= ny or c >= nx:
        return -1
    return r * nx + c


@njit(cache=True, nogil=True, error_model="numpy")
def bilinear(grid, ox, oy, cell, x, y):  # pragma: no cover (JIT)
    """Bilinear value of ``grid`` (ny, nx) at (x, y): between cell centres, clamped beyond."""
    ny, nx = grid.shape
    fx = (x - ox) / cell - 0.5
    fy = (y - oy) / cell - 0.5
    fx = min(max(fx, 0.0), nx - 1.0)
    fy = min(max(fy, 0.0), ny - 1.0)
    x0 = min(int(fx), max(nx - 2, 0))
    y0 = min(int(fy), max(ny - 2, 0))
    tx = fx - x0
    ty = fy - y0
    x1 = min(x0 + 1, nx - 1)
    y1 = min(y0 + 1, ny - 1)
    return ((grid[y0, x0] * (1 - tx) + grid[y0, x1] * tx) * (1 - ty)
            + (grid[y1, x0] * (1 - tx) + grid[y1, x1] * tx) * ty)


@njit(cache=True, nogil=True, error_model="numpy")
def bilinear_range(grid, ox, oy, cell, xs, ys, out, lo, hi):  # pragma: no cover (JIT)
    """``out[i]`` = :func:`bilinear` at point i, for ``lo <= i < hi``."""
    for i in range(lo, hi):
        out[i] = bilinear(grid, ox, oy, cell, xs[i], ys[i])


def bilinear_many(grid, ox, oy, cell, xs, ys):
    """:func:`bilinear` at (N,) points, one chunk of them per core (10 M points: ~0.17 -> 0.09 s)."""
    from .._parallel import over_cores

    out = np.empty(xs.shape[0])
    over_cores(xs.shape[0], lambda chunk: bilinear_range(grid, float(ox), float(oy), float(cell), xs, ys, out,
                                                         chunk.start, chunk.stop))
    return out


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _cell_of(x, y, ox, oy, cell, ny, nx):  # pragma: no cover (JIT)
    """(row, col, inside) of (x, y): floor((p - origin) / cell) per axis, non-finite or
    beyond-int64 values outside (as numpy's cast to INT64_MIN makes them), row and column
    clipped to the grid."""
    big = 9.2e18
    fx = math.floor((x - ox) / cell)
    fy = math.floor((y - oy) / cell)
    ok = True
    if not (-big < fx < big):  # NaN too
        c = -(2 ** 63)
        ok = False
    else:
        c = int(fx)
    if not (-big < fy < big):
        r = -(2 ** 63)
        ok = False
    else:
        r = int(fy)
    inside = ok and 0 <= c < nx and 0 <= r < ny
    return min(max(r, 0), ny - 1), min(max(c, 0), nx - 1), inside


@njit(cache=True, nogil=True, error_model="numpy")
def cell_indices(xy, ox, oy, cell, ny, nx, row, col, inside, lo, hi):  # pragma: no cover (JIT)
    """:meth:`Grid.index` in one pass (:func:`_cell_of` per point), points ``lo <= i < hi``."""
    for i in range(lo, hi):
        row[i], col[i], inside[i] = _cell_of(xy[i, 0], xy[i, 1], ox, oy, cell, ny, nx)


@njit(cache=True, nogil=True, error_model="numpy")
def flat_cell_indices(xy, ox, oy, cell, ny, nx, flat, lo, hi):  # pragma: no cover (JIT)
    """:meth:`Grid.flat_index` in one pass: row * nx + col of :func:`_cell_of`, with no row and
    column arrays, points ``lo <= i < hi``."""
    for i in range(lo, hi):
        r, c, _ = _cell_of(xy[i, 0], xy[i, 1], ox, oy, cell, ny, nx)
        flat[i] = r * nx + c


@njit(cache=True, nogil=True)
def masked_cell_min(out, flat, values, mask):  # pragma: no cover (JIT)
    """``np.minimum.at(out, flat[mask], values[mask])`` for finite values, in one pass."""
    for i in range(flat.shape[0]):
        if mask[i] and values[i] < out[flat[i]]:
            out[flat[i]] = values[i]


@njit(cache=True, nogil=True)
def masked_cell_max(out, flat, values, mask):  # pragma: no cover (JIT)
    """``np.maximum.at(out, flat[mask], values[mask])`` for finite values, in one pass."""
    for i in range(flat.shape[0]):
        if mask[i] and values[i] > out[flat[i]]:
            out[flat[i]] = values[i]


@njit(cache=True, nogil=True, error_model="numpy")
def voxel_sums(points, labels, terrain, ox, oy, cell, ny, nx):  # pragma: no cover (JIT)
    """Per cell of the (ny, nx) grid: returns of any label, terrain returns (``labels == terrain``)
    and the sums of their z, x and y, over the points on the grid (:func:`_cell_of`): the
    ``np.bincount`` sums of the voxel map (eq. 1), in the points' order."""
    size = ny * nx
    any_count = np.zeros(size, np.int64)
    t_count = np.zeros(size, np.int64)
    sz = np.zeros(size)
    sx = np.zeros(size)
    sy = np.zeros(size)
    for i in range(points.shape[0]):
        r, c, inside = _cell_of(points[i, 0], points[i, 1], ox, oy, cell, ny, nx)
        if not inside:
            continue
        k = r * nx + c
        any_count[k] += 1
        if labels[i] == terrain:
            t_count[k] += 1
            sz[k] += points[i, 2]
            sx[k] += points[i, 0]
            sy[k] += points[i, 1]
    return any_count, t_count, sz, sx, sy


@njit(cache=True, nogil=True, error_model="numpy")
def voxel_occupancy(points, labels, obstacle, ground, t_count, ox, oy, cell, ny, nx, clearance_m,
                    height_m):  # pragma: no cover (JIT)
    """(ny * nx) bool: a cell holds an obstacle return (``labels == obstacle``) more than
    ``clearance_m`` above its ground and at most ``height_m`` above it, or anywhere above an
    unseen ground (no terrain return in the cell)."""
    occupied = np.zeros(ny * nx, np.bool_)
    for i in range(points.shape[0]):
        if labels[i] != obstacle:
            continue
        r, c, inside = _cell_of(points[i, 0], points[i, 1], ox, oy, cell, ny, nx)
        if not inside:
            continue
        k = r * nx + c
        h = points[i, 2] - ground[k]
        if h > clearance_m and (h <= height_m or t_count[k] == 0):
            occupied[k] = True
    return occupied


@njit(cache=True, nogil=True, error_model="numpy")
def not_strictly_inside(xy, poly, out, lo, hi):  # pragma: no cover (JIT)
    """``out[lo:hi]``: the points not strictly inside the convex polygon ``poly`` (K, 2),
    counter-clockwise (the points a convex hull of ``xy`` can have as vertices when ``poly``'s
    corners are points of ``xy``: the Akl-Toussaint filter)."""
    k = poly.shape[0]
    for i in range(lo, hi):
        x, y = xy[i, 0], xy[i, 1]
        inside = True
        for j in range(k):
            ax, ay = poly[j, 0], poly[j, 1]
            bx, by = poly[(j + 1) % k, 0], poly[(j + 1) % k, 1]
            if (bx - ax) * (y - ay) - (by - ay) * (x - ax) <= 0.0:
                inside = False
                break
        out[i] = not inside


@njit(cache=True, nogil=True, error_model="numpy")
def extreme_rows(xy):  # pragma: no cover (JIT)
    """(8,) int64: the rows of (N, 2) ``xy`` where x, y, x + y and x - y take their minimum and
    maximum (each the first such row, as ``np.argmin`` / ``np.argmax``), in one pass."""
    out = np.zeros(8, np.int64)
    best = np.empty(8)
    x, y = xy[0, 0], xy[0, 1]
    for m in range(4):
        v = x if m == 0 else (y if m == 1 else (x + y if m == 2 else x - y))
        best[2 * m] = v
        best[2 * m + 1] = v
    for i in range(1, xy.shape[0]):
        x, y = xy[i, 0], xy[i, 1]
        for m in range(4):
            v = x if m == 0 else (y if m == 1 else (x + y if m == 2 else x - y))
            if v < best[2 * m]:
                best[2 * m] = v
                out[2 * m] = i
            if v > best[2 * m + 1]:
                best[2 * m + 1] = v
                out[2 * m + 1] = i
    return out


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _orient(xy, a, b, px, py):  # pragma: no cover (JIT)
    """Twice the signed area of (xy[a], xy[b], p): > 0 when p lies left of a -> b."""
    return (xy[b, 0] - xy[a, 0]) * (py - xy[a, 1]) - (xy[b, 1] - xy[a, 1]) * (px - xy[a, 0])


@njit(cache=True, nogil=True, error_model="numpy")
def triangles_at_centres(xy, triangles, ox, oy, cell, ny, nx, t_lo, t_hi, out):  # pragma: no cover (JIT)
    """Into ``out`` ((ny * nx,) int64, -1 where not yet found): the triangle (row of ``triangles``,
    indices into the (V, 2) ``xy``) among rows ``t_lo``..``t_hi - 1`` holding each cell centre;
    a centre on an edge or vertex shared by several goes to the lowest-numbered of them (so
    two ranges, the lower one's answer taken where it has one, give the answer of both).

    Each triangle scans the centres in its bounding box. Every edge's side test is evaluated
    with its vertices in index order and its sign flipped per triangle, so the two triangles
    sharing an edge see exactly opposite values: no centre falls between them.
    """
    for t in range(t_lo, t_hi):
        v0, v1, v2 = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        area = _orient(xy, v0, v1, xy[v2, 0], xy[v2, 1])
        if area == 0.0:
            continue
        turn = 1.0 if area > 0.0 else -1.0
        x_lo = min(xy[v0, 0], xy[v1, 0], xy[v2, 0])
        x_hi = max(xy[v0, 0], xy[v1, 0], xy[v2, 0])
        y_lo = min(xy[v0, 1], xy[v1, 1], xy[v2, 1])
        y_hi = max(xy[v0, 1], xy[v1, 1], xy[v2, 1])
        c0 = max(int(math.floor((x_lo - ox) / cell - 0.5)), 0)  # one cell of slack either side:
        c1 = min(int(math.ceil((x_hi - ox) / cell - 0.5)), nx - 1)  # the side tests decide
        r0 = max(int(math.floor((y_lo - oy) / cell - 0.5)), 0)
        r1 = min(int(math.ceil((y_hi - oy) / cell - 0.5)), ny - 1)
        for r in range(r0, r1 + 1):
            py = oy + (r + 0.5) * cell
            for c in range(c0, c1 + 1):
                k = r * nx + c
                if out[k] >= 0:
                    continue
                px = ox + (c + 0.5) * cell
                inside = True
                for e in range(3):
                    a = triangles[t, e]
                    b = triangles[t, (e + 1) % 3]
                    if a < b:
                        s = _orient(xy, a, b, px, py)
                    else:
                        s = -_orient(xy, b, a, px, py)
                    if turn * s < 0.0:
                        inside = False
                        break
                if inside:
                    out[k] = t


@njit(cache=True, nogil=True, inline="always")
def _half_cell_source(i, n):  # pragma: no cover (JIT)
    """Where fine cell ``i`` reads a coarse grid of ``n`` cells along one axis: the two coarse
    cells (clamped to the grid) and the weight of the second, at coordinate (i + 0.5) / 2 - 0.5."""
    u = (i + 0.5) / 2 - 0.5
    fu = math.floor(u)
    return min(max(int(fu), 0), n - 1), min(max(int(fu) + 1, 0), n - 1), u - fu


@njit(cache=True, nogil=True)
def upsampled_twice(coarse, ny, nx):  # pragma: no cover (JIT)
    """(ny, nx): ``coarse`` (ceil(ny / 2), ceil(nx / 2)) read back bilinearly at the centres of
    cells half its size (fine cell i at coarse coordinate (i + 0.5) / 2 - 0.5), the border cells
    clamped: ``ndimage.map_coordinates(coarse, ..., order=1, mode="nearest")`` bit for bit (its
    four terms value x y-weight x x-weight, summed in the same order; tested), without the two
    (ny, nx) coordinate grids it is given."""
    cy, cx = coarse.shape
    out = np.empty((ny, nx))
    for r in range(ny):
        y0, y1, ty = _half_cell_source(r, cy)
        wy0 = 1.0 - ty
        for c in range(nx):
            x0, x1, tx = _half_cell_source(c, cx)
            acc = 0.0
            acc += coarse[y0, x0] * wy0 * (1.0 - tx)
            acc += coarse[y0, x1] * wy0 * tx
            acc += coarse[y1, x0] * ty * (1.0 - tx)
            acc += coarse[y1, x1] * ty * tx
            out[r, c] = acc
    return out
