"""numba bounds for the FCL footprint table (:mod:`ompl_tactical.terrain.footprint`).

For each posed vehicle box and each obstacle voxel (an axis-aligned cube of side ``s``) near it,
two tests that are exact where they answer and answer most pairs:

- **apart**: one of the six face normals (the box's three axes, the cube's three) separates
  them (the separating-axis theorem's face axes; the nine edge-edge axes are left to FCL);
- **touching**: the cube's inscribed ball (radius s/2 about the voxel's centre) meets the box.

A pose that some voxel touches collides; a pose that every voxel is apart from is free; any
other pose is *undecided* and goes to FCL, which stays the narrow phase for those. Both tests
keep a margin of ``eps`` so nothing within rounding of contact is decided here.

Imported lazily: numba's import takes most of a second.
"""

import math

import numpy as np
from numba import njit

FREE, COLLIDES, UNDECIDED = 0, 1, 2


@njit(cache=True, nogil=True, error_model="numpy")
def _bucket_of(x, y, x0, y0, size, nbx, nby):  # pragma: no cover (JIT)
    bx = min(max(int(math.floor((x - x0) / size)), 0), nbx - 1)
    by = min(max(int(math.floor((y - y0) / size)), 0), nby - 1)
    return by * nbx + bx


@njit(cache=True, nogil=True, error_model="numpy")
def voxel_buckets(points, x0, y0, size, nbx, nby):  # pragma: no cover (JIT)
    """The voxels sorted into ``size`` square xy buckets: (order, starts) with bucket k's voxels
    ``order[starts[k]:starts[k + 1]]`` (a counting sort)."""
    n = points.shape[0]
    keys = np.empty(n, np.int64)
    starts = np.zeros(nbx * nby + 1, np.int64)
    for i in range(n):
        k = _bucket_of(points[i, 0], points[i, 1], x0, y0, size, nbx, nby)
        keys[i] = k
        starts[k + 1] += 1
    for k in range(nbx * nby):
        starts[k + 1] += starts[k]
    pos = starts[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        order[pos[keys[i]]] = i
        pos[keys[i]] += 1
    return order, starts


@njit(cache=True, nogil=True, error_model="numpy")
def box_verdicts(cells, rots, centres, half, points, order, starts, x0, y0, size, nbx, nby, side, eps,
                 out):  # pragma: no cover (JIT)
    """``out[k, b]`` (FREE, COLLIDES or UNDECIDED, the module docstring) for the box of half
    extents ``half`` (3,) at ``centres[k]`` (K, 3) with rotation ``rots[k, b]`` (K, B, 3, 3; its
    columns the body axes in the world) against the voxels ``points`` (M, 3) of side ``side``,
    bucketed by :func:`voxel_buckets` with buckets at least the reach wide; for the cells
    ``cells`` (indices into K)."""
    hs = 0.5 * side
    reach = math.sqrt(half[0] ** 2 + half[1] ** 2 + half[2] ** 2) + hs * math.sqrt(3.0) + eps
    near = np.empty(points.shape[0], np.int64)
    for ci in range(cells.shape[0]):
        k = cells[ci]
        cx, cy, cz = centres[k, 0], centres[k, 1], centres[k, 2]
        # the voxels within reach of the box's centre (no farther one can meet it)
        kb = _bucket_of(cx, cy, x0, y0, size, nbx, nby)
        bx, by = kb % nbx, kb // nbx
        m = 0
        for yy in range(max(by - 1, 0), min(by + 2, nby)):
            for xx in range(max(bx - 1, 0), min(bx + 2, nbx)):
                q = yy * nbx + xx
                for t in range(starts[q], starts[q + 1]):
                    j = order[t]
                    dx, dy, dz = points[j, 0] - cx, points[j, 1] - cy, points[j, 2] - cz
                    if dx * dx + dy * dy + dz * dz <= reach * reach:
                        near[m] = j
                        m += 1
        for b in range(rots.shape[1]):
            verdict = FREE
            for t in range(m):
                j = near[t]
                d0, d1, d2 = points[j, 0] - cx, points[j, 1] - cy, points[j, 2] - cz
                apart = False
                out_sq = 0.0
                for a in range(3):  # the box's axes
                    ax, ay, az = rots[k, b, 0, a], rots[k, b, 1, a], rots[k, b, 2, a]
                    p = d0 * ax + d1 * ay + d2 * az
                    if abs(p) > half[a] + hs * (abs(ax) + abs(ay) + abs(az)) + eps:
                        apart = True
                        break
                    over = abs(p) - half[a]
                    if over > 0.0:
                        out_sq += over * over
                if apart:
                    continue
                for w in range(3):  # the cube's axes (the world's)
                    dw = d0 if w == 0 else (d1 if w == 1 else d2)
                    extent = (half[0] * abs(rots[k, b, w, 0]) + half[1] * abs(rots[k, b, w, 1])
                              + half[2] * abs(rots[k, b, w, 2]))
                    if abs(dw) > hs + extent + eps:
                        apart = True
                        break
                if apart:
                    continue
                if math.sqrt(out_sq) < hs - eps:  # the inscribed ball meets the box
                    verdict = COLLIDES
                    break
                verdict = UNDECIDED
            out[k, b] = verdict
