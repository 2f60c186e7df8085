"""numba kernels: a point cloud thinned to one point per voxel, the mean of the points in it.

The same points as Open3D's ``PointCloud.voxel_down_sample`` (the voxel of a point, the sums in
the points' order, one division: bit for bit; only the order of the output differs), in linear
time: a counting sort of the points by square of ``block`` x ``block`` columns of voxels, then
each square's few points sorted in place (a stable merge sort where it holds many). Open3D hashes every point into a map of voxels, ~10x slower (2.3 s of the 2 km tile's
obstacle points). Imported lazily: numba's import takes most of a second.
"""

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def voxel_means(points, x0, y0, z0, voxel, nx, ny, nz, block):  # pragma: no cover (JIT)
    """(M, 3) means of ``points`` (N, 3) per voxel of side ``voxel`` whose corner (0, 0, 0) is
    (x0, y0, z0), the grid holding every point in nx x ny x nz voxels (nx * ny * nz < 2**62).
    Sorted by square of ``block`` x ``block`` columns, then by voxel; within a voxel the points
    are summed in their order."""
    n = points.shape[0]
    nby = (ny + block - 1) // block
    squares = ((nx + block - 1) // block) * nby
    sq = np.empty(n, np.int64)
    key = np.empty(n, np.int64)
    for i in range(n):
        a = np.int64(np.floor((points[i, 0] - x0) / voxel))
        b = np.int64(np.floor((points[i, 1] - y0) / voxel))
        c = np.int64(np.floor((points[i, 2] - z0) / voxel))
        sq[i] = (a // block) * nby + b // block
        key[i] = (a * ny + b) * nz + c
    # counting sort by square (stable: the points of a square keep their order)
    start = np.zeros(squares + 1, np.int64)
    for i in range(n):
        start[sq[i] + 1] += 1
    for j in range(squares):
        start[j + 1] += start[j]
    order = np.empty(n, np.int64)
    fill = start[:-1].copy()
    for i in range(n):
        order[fill[sq[i]]] = i
        fill[sq[i]] += 1
    # within a square, a stable sort by voxel: insertion for a few points, merge sort for many
    for j in range(squares):
        s, e = start[j], start[j + 1]
        if e - s > 32:
            part = order[s:e].copy()
            order[s:e] = part[np.argsort(key[part], kind="mergesort")]
            continue
        for p in range(s + 1, e):
            v = order[p]
            q = p - 1
            while q >= s and key[order[q]] > key[v]:
                order[q + 1] = order[q]
                q -= 1
            order[q + 1] = v
    m = 0
    for p in range(n):
        if p == 0 or key[order[p]] != key[order[p - 1]]:
            m += 1
    out = np.empty((m, 3))
    k = -1
    count = 0
    sx = sy = sz = 0.0
    for p in range(n):
        i = order[p]
        if p == 0 or key[i] != key[order[p - 1]]:
            if k >= 0:
                out[k, 0], out[k, 1], out[k, 2] = sx / count, sy / count, sz / count
            k += 1
            count = 0
            sx = sy = sz = 0.0
        sx += points[i, 0]
        sy += points[i, 1]
        sz += points[i, 2]
        count += 1
    if k >= 0:
        out[k, 0], out[k, 1], out[k, 2] = sx / count, sy / count, sz / count
    return out
