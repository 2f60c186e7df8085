"""numba kernels of the whole-map segmenter (:class:`~ompl_tactical.terrain.segmentation.WholeMapSegmenter`)
for clouds of :data:`~ompl_tactical.terrain.grid.KERNEL_MIN_POINTS` returns or more: the same
answers as the NumPy expressions they replace (the labels are identical, tested), in one pass
each, without their (N,) and (tiles x hypotheses x points) temporaries.

Imported lazily: numba's import takes most of a second.
"""

import math

import numpy as np
from numba import njit

from ._grid_kernels import _cell_of, bilinear


@njit(cache=True, nogil=True)
def order_by_bucket(keys, starts, like):  # pragma: no cover (JIT)
    """``np.argsort(keys, kind="stable")`` for integer keys in [0, len(starts)) whose buckets
    start at ``starts`` (the cumulative counts): a counting sort, O(N); in ``like``'s dtype
    (int32 below 2**31 keys: 4 bytes a point)."""
    pos = starts.copy()
    out = np.empty(keys.shape[0], like.dtype)
    for i in range(keys.shape[0]):
        k = keys[i]
        out[pos[k]] = i
        pos[k] += 1
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def plane_scores(nrm, off, q, eps, below_penalty):  # pragma: no cover (JIT)
    """(T, H) score of hypothesis planes n . p + d = 0 (``nrm`` (T, H, 3), ``off`` (T, H))
    on each tile's sample ``q`` (T, M, 3): the points within ``eps`` of the plane less
    ``below_penalty`` per point more than ``eps`` below it (Algorithm 1 under the
    lowest-surface prior)."""
    t_n, h_n = off.shape
    m_n = q.shape[1]
    out = np.empty((t_n, h_n))
    for t in range(t_n):
        for h in range(h_n):
            a, b, c, d = nrm[t, h, 0], nrm[t, h, 1], nrm[t, h, 2], off[t, h]
            inliers = 0
            below = 0
            for m in range(m_n):
                r = a * q[t, m, 0] + b * q[t, m, 1] + c * q[t, m, 2] + d
                if abs(r) <= eps:
                    inliers += 1
                elif r < -eps:
                    below += 1
            out[t, h] = inliers - below_penalty * below
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def best_tile_planes(pts, order, starts, counts, chunk, u_pick, u_score, min_height, cos_cone, eps,
                     below_penalty, n_best, d_best, s_best):  # pragma: no cover (JIT)
    """Algorithm 1 on each tile of ``chunk`` (tile numbers), in one pass with no (tiles x
    hypotheses) temporaries: hypothesis ``h`` of tile ``t`` is the triangle of the tile's
    returns at ``starts[t] + int(u_pick[i, h, j] * counts[t])`` (``order``: the returns sorted
    by tile), kept if well shaped (smallest height >= ``min_height``) and inside the cone
    (upward normal's z >= ``cos_cone``), scored on the tile's sample picked by ``u_score[i]``
    as :func:`plane_scores` does. Writes the best hypothesis's unit normal, offset and score
    into row ``i`` of ``n_best`` (T, 3), ``d_best``, ``s_best`` (-inf: none admissible) and
    returns the largest normal z of any well-shaped hypothesis (-1 if none). The same numbers,
    operation for operation, as the NumPy expressions of ``WholeMapSegmenter._tile_planes``."""
    h_n, m_n = u_pick.shape[1], u_score.shape[1]
    q = np.empty((m_n, 3))
    tri = np.empty((3, 3))
    flattest = -1.0
    for i in range(chunk.shape[0]):
        t = chunk[i]
        st, ct = starts[t], counts[t]
        for m in range(m_n):
            k = order[st + np.int64(u_score[i, m] * ct)]
            q[m, 0], q[m, 1], q[m, 2] = pts[k, 0], pts[k, 1], pts[k, 2]
        best, bn0, bn1, bn2, bd = -np.inf, 0.0, 0.0, 0.0, 0.0
        found = False
        for h in range(h_n):
            for j in range(3):
                k = order[st + np.int64(u_pick[i, h, j] * ct)]
                tri[j, 0], tri[j, 1], tri[j, 2] = pts[k, 0], pts[k, 1], pts[k, 2]
            ux, uy, uz = tri[1, 0] - tri[0, 0], tri[1, 1] - tri[0, 1], tri[1, 2] - tri[0, 2]
            vx, vy, vz = tri[2, 0] - tri[0, 0], tri[2, 1] - tri[0, 1], tri[2, 2] - tri[0, 2]
            nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
            ln = math.sqrt(nx * nx + ny * ny + nz * nz)
            longest = -np.inf  # of the edges p1 - p0, p2 - p1, p0 - p2
            for a in range(3):
                b = (a + 1) % 3
                ex, ey, ez = tri[b, 0] - tri[a, 0], tri[b, 1] - tri[a, 1], tri[b, 2] - tri[a, 2]
                longest = max(longest, math.sqrt(ex * ex + ey * ey + ez * ez))
            shaped = ln > 1e-12 and ln >= min_height * max(longest, 1e-12)
            div = ln if ln > 1e-12 else 1.0
            nx, ny, nz = nx / div, ny / div, nz / div
            sign = -1.0 if nz < 0 else 1.0
            nx, ny, nz = nx * sign, ny * sign, nz * sign
            if shaped and nz > flattest:
                flattest = nz
            if not (shaped and nz >= cos_cone):
                continue
            d = -(nx * tri[0, 0] + ny * tri[0, 1] + nz * tri[0, 2])
            inliers = 0
            below = 0
            for m in range(m_n):
                r = nx * q[m, 0] + ny * q[m, 1] + nz * q[m, 2] + d
                if abs(r) <= eps:
                    inliers += 1
                elif r < -eps:
                    below += 1
            score = inliers - below_penalty * below
            if not found or score > best:
                best, bn0, bn1, bn2, bd = score, nx, ny, nz, d
                found = True
        n_best[i, 0], n_best[i, 1], n_best[i, 2] = bn0, bn1, bn2
        d_best[i] = bd
        s_best[i] = best
    return flattest


@njit(cache=True, nogil=True, error_model="numpy")
def centred_heights(pts, cell_of_point, tile_of_point, planes, ox, oy, cell, nx):  # pragma: no cover (JIT)
    """(N,) each return's height moved along its tile's ground plane (slopes ``planes[:, 0:2]``,
    NaN read as flat) to the centre of its cell of the (., nx) grid at (ox, oy)."""
    out = np.empty(pts.shape[0])
    for i in range(pts.shape[0]):
        k = cell_of_point[i]
        t = tile_of_point[i]
        a = planes[t, 0]
        b = planes[t, 1]
        if not math.isfinite(a):
            a = 0.0
        if not math.isfinite(b):
            b = 0.0
        cx = ox + ((k % nx) + 0.5) * cell
        cy = oy + ((k // nx) + 0.5) * cell
        out[i] = pts[i, 2] - a * (pts[i, 0] - cx) - b * (pts[i, 1] - cy)
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def band_of_surface(pts, grid, ox, oy, cell, cell_grade, cell_of_point, usable, threshold, scalar, mask, lo,
                    hi):  # pragma: no cover (JIT)
    """``mask[i]`` for ``lo <= i < hi``: whether usable return i lies within ``threshold + scalar
    x`` its cell's grade of the surface (the slope-adaptive band), its height above the surface
    (z - :func:`bilinear`) computed where it is used, not stored (8 bytes a point): the NumPy
    expression's floats."""
    for i in range(lo, hi):
        h = pts[i, 2] - bilinear(grid, ox, oy, cell, pts[i, 0], pts[i, 1])
        mask[i] = usable[i] and abs(h) <= threshold + scalar * cell_grade[cell_of_point[i]]


@njit(cache=True, nogil=True, error_model="numpy")
def masked_height_sums(pts, grid, ox, oy, cell, cell_of_point, mask, count, total, c_lo, c_hi):  # pragma: no cover
    """Add to ``count`` and ``total`` (count, sum of the heights above the surface) per cell
    ``c_lo <= k < c_hi`` over the returns in ``mask`` (``np.bincount`` of the masked returns, in
    their order: each cell's sum in the same order whatever the range, so ranges of cells run on
    several cores give the one-pass floats), the heights computed as :func:`band_of_surface` does."""
    for i in range(cell_of_point.shape[0]):
        if mask[i]:
            k = cell_of_point[i]
            if k >= c_lo and k < c_hi:
                count[k] += 1
                total[k] += pts[i, 2] - bilinear(grid, ox, oy, cell, pts[i, 0], pts[i, 1])


@njit(cache=True, nogil=True, error_model="numpy")
def rising_counts_of_surface(pts, grid, ox, oy, cell, fox, foy, fcell, ny, nx, low, high, counts, c_lo,
                             c_hi):  # pragma: no cover (JIT)
    """:func:`rising_counts` into ``counts``' cells ``c_lo <= k < c_hi`` (ranges of cells on
    several cores write apart), with the heights above the surface computed as
    :func:`band_of_surface` does (``fox, foy, fcell, ny, nx``: the feet's grid)."""
    for i in range(pts.shape[0]):
        r, c, _ = _cell_of(pts[i, 0], pts[i, 1], fox, foy, fcell, ny, nx)
        k = r * nx + c
        if k >= c_lo and k < c_hi:
            h = pts[i, 2] - bilinear(grid, ox, oy, cell, pts[i, 0], pts[i, 1])
            if h > low and h <= high:
                counts[k] += 1


@njit(cache=True, nogil=True)
def _root(parent, i):  # pragma: no cover (JIT)
    while parent[i] != i:
        parent[i] = parent[parent[i]]  # path halving
        i = parent[i]
    return i


@njit(cache=True, nogil=True)
def step_components(cells, z, max_step):  # pragma: no cover (JIT)
    """(ny, nx) int64 labels of the ``cells`` (bool grid) 8-connected through neighbours whose
    ``z`` differ by at most ``max_step`` (0 elsewhere), numbered 1.. by their first cell in
    row-major order: a union-find over the grid, one int64 per cell (no edge lists)."""
    ny, nx = cells.shape
    parent = np.arange(ny * nx)
    for r in range(ny):
        for c in range(nx):
            if not cells[r, c]:
                continue
            i = r * nx + c
            for dr, dc in ((0, 1), (1, -1), (1, 0), (1, 1)):
                r2, c2 = r + dr, c + dc
                if r2 < ny and 0 <= c2 < nx and cells[r2, c2] and abs(z[r, c] - z[r2, c2]) <= max_step:
                    a, b = _root(parent, i), _root(parent, r2 * nx + c2)
                    if a != b:
                        if a < b:
                            parent[b] = a
                        else:
                            parent[a] = b
    out = np.zeros((ny, nx), np.int64)
    label = np.zeros(ny * nx, np.int64)  # a root's label, 0 until its first cell is met
    n = 0
    for r in range(ny):
        for c in range(nx):
            if cells[r, c]:
                root = _root(parent, r * nx + c)
                if label[root] == 0:
                    n += 1
                    label[root] = n
                out[r, c] = label[root]
    return out


@njit(cache=True, nogil=True)
def plateau_steps(z, gx, gy, cell_m, max_gap, max_step, use_gradient):  # pragma: no cover (JIT)
    """The pairs of :meth:`GroundSurface.reject_plateaus` without their edge lists: each known
    cell of ``z`` (finite) with the next known cell along its row, then its column, up to
    ``max_gap`` cells on; a pair within ``max_step`` (after the slope's own rise, with
    ``use_gradient``: the same expression as the NumPy path, so the same floats) joins the two
    cells (union-find). Returns (comp (ny * nx,) int64 labels numbered 0.. by first cell in
    row-major order, in_pairs (ny * nx,) bool, breaks (B, 2) int64 (high cell, low cell) of the
    pairs that are not continuous). Labels of cells in no pair are their own."""
    ny, nx = z.shape
    n = ny * nx
    parent = np.arange(n)
    in_pairs = np.zeros(n, np.bool_)
    cap = 1024
    breaks = np.empty((cap, 2), np.int64)
    nb = 0
    for axis in range(2):
        lines = ny if axis == 0 else nx
        length = nx if axis == 0 else ny
        for line in range(lines):
            prev = -1
            prev_k = -1
            for k in range(length):
                r, c = (line, k) if axis == 0 else (k, line)
                if not math.isfinite(z[r, c]):
                    continue
                i = r * nx + c
                if prev >= 0 and k - prev_k <= max_gap:
                    a, b = prev, i  # a before b along the line, as np.nonzero orders them
                    step = z[a // nx, a % nx] - z[r, c]
                    if use_gradient:
                        dx = ((a % nx) - c) * cell_m
                        dy = ((a // nx) - r) * cell_m
                        step = step - 0.5 * ((gx[a // nx, a % nx] + gx[r, c]) * dx
                                             + (gy[a // nx, a % nx] + gy[r, c]) * dy)
                    in_pairs[a] = True
                    in_pairs[b] = True
                    if abs(step) <= max_step:
                        ra, rb = _root(parent, a), _root(parent, b)
                        if ra != rb:
                            if ra < rb:
                                parent[rb] = ra
                            else:
                                parent[ra] = rb
                    else:
                        if nb == cap:
                            grown = np.empty((2 * cap, 2), np.int64)
                            grown[:cap] = breaks
                            breaks = grown
                            cap *= 2
                        if step > 0:
                            breaks[nb, 0] = a
                            breaks[nb, 1] = b
                        else:
                            breaks[nb, 0] = b
                            breaks[nb, 1] = a
                        nb += 1
                prev = i
                prev_k = k
    comp = np.empty(n, np.int64)
    label = np.full(n, -1, np.int64)
    m = 0
    for i in range(n):
        root = _root(parent, i)
        if label[root] < 0:
            label[root] = m
            m += 1
        comp[i] = label[root]
    return comp, in_pairs, breaks[:nb].copy()


@njit(cache=True, nogil=True, error_model="numpy")
def rising_counts(xy, height, ox, oy, cell, ny, nx, low, high):  # pragma: no cover (JIT)
    """(ny * nx,) int32: per cell of the grid (clipped as :meth:`Grid.flat_index`), the returns
    ``low < height <= high`` above the ground: the first pass of the feet-of-obstacles rule."""
    counts = np.zeros(ny * nx, np.int32)
    for i in range(xy.shape[0]):
        h = height[i]
        if h > low and h <= high:
            r, c, _ = _cell_of(xy[i, 0], xy[i, 1], ox, oy, cell, ny, nx)
            counts[r * nx + c] += 1
    return counts


@njit(cache=True, nogil=True, error_model="numpy")
def in_counted_cells(xy, counts, ox, oy, cell, ny, nx, min_count, out, lo, hi):  # pragma: no cover (JIT)
    """``out[i] = counts[cell of i] >= min_count`` for ``lo <= i < hi``."""
    for i in range(lo, hi):
        r, c, _ = _cell_of(xy[i, 0], xy[i, 1], ox, oy, cell, ny, nx)
        out[i] = counts[r * nx + c] >= min_count


@njit(cache=True, nogil=True, inline="always")
def _cell_span(v, r, o, cell, n):  # pragma: no cover (JIT)
    """The cells (first, last) along one axis that hold every coordinate within ``r`` of ``v``
    (a cell more on each side: a distance that rounds to ``r`` may lie a hair beyond it)."""
    lo = int(math.floor((v - r - o) / cell)) - 1
    hi = int(math.floor((v + r - o) / cell)) + 1
    return min(max(lo, 0), n - 1), min(max(hi, 0), n - 1)


@njit(cache=True, nogil=True, error_model="numpy")
def near_counts(pts, local, squash, order, start, ox, oy, cell, ny, nx, qx, qy, qz, r, stop_at):  # pragma: no cover
    """Per query (x, y, z x ``squash``), how many of the returns ``pts[local]`` lie within ``r`` with
    their z scaled by ``squash`` (squared distances summed x, y, z, as scipy's k-d tree does),
    counting up to ``stop_at`` (the caller asks "fewer than that?"). ``order``/``start``: the
    positions in ``local`` sorted by cell (:func:`order_by_bucket`) and where each cell's start
    (``size + 1`` entries)."""
    r2 = r * r
    out = np.zeros(qx.shape[0], np.int64)
    for j in range(qx.shape[0]):
        x, y, z = qx[j], qy[j], qz[j]
        r0, r1 = _cell_span(y, r, oy, cell, ny)
        c0, c1 = _cell_span(x, r, ox, cell, nx)
        n = 0
        for row in range(r0, r1 + 1):
            for col in range(c0, c1 + 1):
                k = row * nx + col
                for s in range(start[k], start[k + 1]):
                    i = local[order[s]]
                    dx = pts[i, 0] - x
                    dy = pts[i, 1] - y
                    dz = pts[i, 2] * squash - z
                    if dx * dx + dy * dy + dz * dz <= r2:
                        n += 1
                if n >= stop_at:
                    break
            if n >= stop_at:
                break
        out[j] = min(n, stop_at)
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def vouching_shares(pts, local, lone, order, start, ox, oy, cell, ny, nx, qx, qy, qz, r, depth):  # pragma: no cover
    """Per query, the share of the returns ``pts[local]`` within ``r`` (in XY) that are at most
    ``depth`` above it and, if they are lone lows themselves (``lone``, by position in ``local``),
    at most ``depth`` below it (:func:`low_outliers`' test 3)."""
    r2 = r * r
    out = np.empty(qx.shape[0])
    for j in range(qx.shape[0]):
        x, y, zq = qx[j], qy[j], qz[j]
        r0, r1 = _cell_span(y, r, oy, cell, ny)
        c0, c1 = _cell_span(x, r, ox, cell, nx)
        total = 0
        low = 0
        for row in range(r0, r1 + 1):
            for col in range(c0, c1 + 1):
                k = row * nx + col
                for s in range(start[k], start[k + 1]):
                    m = order[s]
                    i = local[m]
                    dx = pts[i, 0] - x
                    dy = pts[i, 1] - y
                    if dx * dx + dy * dy <= r2:
                        total += 1
                        zi = pts[i, 2]
                        if zi <= zq + depth and (not lone[m] or zi >= zq - depth):
                            low += 1
        out[j] = low / total if total else np.nan
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def face_candidates(cand, cell_of_point, z, hi, lo, margin, rise):  # pragma: no cover (JIT)
    """(len(cand),) bool: the returns ``cand`` with terrain above and below them by ``margin``
    (``hi``/``lo``: the highest and lowest terrain around each cell) rising at least ``rise``
    across the window: one round of the face rule, the NumPy expression's floats."""
    out = np.empty(cand.shape[0], np.bool_)
    for j in range(cand.shape[0]):
        i = cand[j]
        k = cell_of_point[i]
        zc = z[i]
        out[j] = (hi[k] > zc + margin) and (lo[k] < zc - margin) and (hi[k] - lo[k] >= rise)
    return out


@njit(cache=True, nogil=True)
def outlier_pass(cell_of_point, z, zmin, lone_cell, in_reach, usable, lo, hi, cand, local, a, b, write):  # pragma: no cover
    """Over returns ``lo``..``hi - 1``: the usable returns that are the lowest (``z <= zmin``) of
    a cell ``lone_cell`` marks, and the usable returns of the cells ``in_reach`` marks
    (:func:`~ompl_tactical.terrain.lowest_surface.low_outliers`' test 1 and tests 2-3's
    neighbours), counted, and with ``write`` written in ascending order into ``cand`` from ``a``
    and ``local`` from ``b``: one pass over a range of the cloud, without the NumPy expression's
    (N,) gathers and masks. Returns the two counts."""
    na = 0
    nb = 0
    for i in range(lo, hi):
        if usable[i]:
            k = cell_of_point[i]
            if lone_cell[k] and z[i] <= zmin[k]:
                if write:
                    cand[a + na] = i
                na += 1
            if in_reach[k]:
                if write:
                    local[b + nb] = i
                nb += 1
    return na, nb


@njit(cache=True, nogil=True, error_model="numpy")
def crest_returns(cand, pts, order, starts, counts, ox, oy, cell, ny, nx, reach, level_m, fall_m, fall_grade,
                  threshold, min_spread2, out, lo, hi):  # pragma: no cover (JIT)
    """Over ``cand[lo:hi]``: ``out[j]`` is whether return ``cand[j]`` is on a crest (the crest
    rule of :func:`~ompl_tactical.terrain.segmentation._add_crests`). The terrain returns
    are ``order`` bucketed by cell (``starts``/``counts`` of the (ny, nx) grid at ``ox, oy``);
    those within ``reach`` (horizontally) count. A crest return has terrain at least
    ``fall_m`` below it, none of which falls from it more steeply than ``fall_grade`` (drop
    over horizontal distance), terrain between that and ``level_m`` below it too (the fall is
    a slope with returns on it, not a wall), and lies within ``threshold`` of the least-squares plane
    through the terrain no more than ``level_m`` below it (at least 3 returns whose minor-axis
    variance is ``min_spread2`` or more: not on a line)."""
    half = int(math.ceil(reach / cell))
    r2 = reach * reach
    for j in range(lo, hi):
        i = cand[j]
        px = pts[i, 0]
        py = pts[i, 1]
        pz = pts[i, 2]
        cx = min(max(int(math.floor((px - ox) / cell)), 0), nx - 1)
        cy = min(max(int(math.floor((py - oy) / cell)), 0), ny - 1)
        n = 0
        sx = 0.0
        sy = 0.0
        sz = 0.0
        sxx = 0.0
        sxy = 0.0
        syy = 0.0
        sxz = 0.0
        syz = 0.0
        fell = False
        between = False
        steepest = 0.0
        for gy in range(max(0, cy - half), min(ny, cy + half + 1)):
            for gx in range(max(0, cx - half), min(nx, cx + half + 1)):
                k = gy * nx + gx
                for t in range(starts[k], starts[k] + counts[k]):
                    q = order[t]
                    dx = pts[q, 0] - px
                    dy = pts[q, 1] - py
                    d2 = dx * dx + dy * dy
                    if d2 > r2:
                        continue
                    dz = pts[q, 2] - pz
                    if dz >= -level_m:
                        n += 1
                        sx += dx
                        sy += dy
                        sz += dz
                        sxx += dx * dx
                        sxy += dx * dy
                        syy += dy * dy
                        sxz += dx * dz
                        syz += dy * dz
                    elif dz <= -fall_m:
                        fell = True
                        steepest = max(steepest, -dz / max(math.sqrt(d2), 0.1))
                    else:
                        between = True
        ok = False
        if fell and between and steepest <= fall_grade and n >= 3:
            mx = sx / n
            my = sy / n
            mz = sz / n
            cxx = sxx / n - mx * mx
            cxy = sxy / n - mx * my
            cyy = syy / n - my * my
            minor = 0.5 * (cxx + cyy) - math.sqrt(0.25 * (cxx - cyy) ** 2 + cxy * cxy)
            det = cxx * cyy - cxy * cxy
            if minor >= min_spread2 and det > 0.0:
                cxz = sxz / n - mx * mz
                cyz = syz / n - my * mz
                a = (cxz * cyy - cyz * cxy) / det
                b = (cyz * cxx - cxz * cxy) / det
                ok = abs(mz - a * mx - b * my) <= threshold  # the plane's height at the return
        out[j] = ok


@njit(cache=True, nogil=True)
def deep_cells(zmin, low, dys, dxs, min_seen, depth):  # pragma: no cover (JIT)
    """:func:`~ompl_tactical.terrain.lowest_surface.low_clusters`' deep cells in one pass, no
    grid temporaries: each known cell of ``zmin`` (finite) whose value lies ``depth`` or more
    below the third lowest of ``low`` read at the offsets (``dys``, ``dxs``; inf outside the
    grid), where at least ``min_seen`` of those are finite."""
    ny, nx = zmin.shape
    out = np.zeros((ny, nx), np.bool_)
    for r in range(ny):
        for c in range(nx):
            z = zmin[r, c]
            if not math.isfinite(z):
                continue
            a = b = t = np.inf  # the three lowest, ascending
            seen = 0
            for k in range(dys.shape[0]):
                rr = r + dys[k]
                cc = c + dxs[k]
                if rr < 0 or rr >= ny or cc < 0 or cc >= nx:
                    continue
                v = low[rr, cc]
                if math.isfinite(v):
                    seen += 1
                if v < a:
                    a, b, t = v, a, b
                elif v < b:
                    b, t = v, b
                elif v < t:
                    t = v
            out[r, c] = seen >= min_seen and z <= t - depth
    return out
