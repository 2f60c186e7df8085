"""numba kernels of the viewshed sweep (:mod:`ompl_tactical._viewshed`). Imported lazily."""

import math

import numpy as np
from numba import njit

#: Rays per cell of arc at the range's end (3: a ray every third of a cell).
RAYS_PER_CELL = 3.0


@njit(cache=True, nogil=True, error_model="numpy")
def sweep(surface, ground, cell, r0, c0, eye_h, target_h, range_m, out):  # pragma: no cover (JIT)
    """Mark in ``out`` the cells a target ``target_h`` above ``ground`` is seen from eyes ``eye_h``
    above the ground at cell (r0, c0), within ``range_m``, over ``surface`` (grid-local metres):
    rays every ~2/3 cell of arc at the range's end, stepped half a cell, each keeping the steepest
    elevation angle of the surface so far."""
    ny, nx = surface.shape
    z_eye = ground[r0, c0] + eye_h
    x0 = (c0 + 0.5) * cell
    y0 = (r0 + 0.5) * cell
    n_rays = max(8, int(math.ceil(RAYS_PER_CELL * 2.0 * math.pi * range_m / cell)))
    step = 0.25 * cell
    tol2 = (0.35 * cell) ** 2
    n_steps = int(range_m / step)
    out[r0, c0] = True
    for k in range(n_rays):
        a = 2.0 * math.pi * k / n_rays
        dx = math.cos(a) * step
        dy = math.sin(a) * step
        steepest = -np.inf
        for s in range(1, n_steps + 1):
            c = int(math.floor((x0 + dx * s) / cell))
            r = int(math.floor((y0 + dy * s) / cell))
            if r < 0 or r >= ny or c < 0 or c >= nx:
                break
            d = step * s
            # the target is at the cell's centre: only samples near it judge it
            near = (x0 + dx * s - (c + 0.5) * cell) ** 2 + (y0 + dy * s - (r + 0.5) * cell) ** 2 <= tol2
            if near and (ground[r, c] + target_h - z_eye) / d >= steepest:
                out[r, c] = True
            e = (surface[r, c] - z_eye) / d
            if e > steepest:
                steepest = e


@njit(cache=True, nogil=True, error_model="numpy")
def accumulate(surface, ground, cell, rows, cols, eye_h, target_h, range_m, weights, acc, sizes):  # pragma: no cover
    """``acc += weights[i] x viewshed(i)`` over observers i, and ``sizes[i]`` = the cells observer i
    sees. Releases the GIL: callers split the observers over threads, one ``acc`` each."""
    ny, nx = surface.shape
    vis = np.zeros((ny, nx), np.bool_)
    for i in range(rows.shape[0]):
        vis[:, :] = False
        sweep(surface, ground, cell, rows[i], cols[i], eye_h, target_h, range_m, vis)
        cnt = 0
        for r in range(ny):
            for c in range(nx):
                if vis[r, c]:
                    cnt += 1
                    acc[r, c] += weights[i]
        sizes[i] = cnt


@njit(cache=True, nogil=True, error_model="numpy")
def stack(surface, ground, cell, rows, cols, eye_h, target_h, range_m, out):  # pragma: no cover (JIT)
    """``out[i]`` = the viewshed of observer i (out: (n, ny, nx) bool, zeroed by the caller)."""
    for i in range(rows.shape[0]):
        sweep(surface, ground, cell, rows[i], cols[i], eye_h, target_h, range_m, out[i])
