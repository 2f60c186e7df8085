"""Viewsheds on a 2.5-D surface grid, and drawing observers by a threat model.

Array-level and map-agnostic (the terrain layer's visibility prior,
:mod:`ompl_tactical.terrain.visibility`, and the true world's observers,
:mod:`ompl_tactical.world.exposure`, both use it). A viewshed is a radial sweep: rays every
third of a cell of arc at the range's end, stepped a quarter cell, each keeping the steepest
elevation angle of the surface seen so far; a cell is visible when a ray sample within 0.35
cell of its centre reaches the target there above that angle. Against dense line-of-sight
sampling of cells as solid squares it agrees on 91-100 % of the cells of rough terrain with 5 %
pillars, and errs only towards "seen" (a sight line grazing a pillar's corner counts as clear).
The numba kernel releases the GIL; the observers are split over one thread per core.
"""

from __future__ import annotations

import numpy as np

from ._parallel import over_cores
from .errors import TacticalError

__all__ = ["THREATS", "viewshed", "viewsheds", "viewshed_stack", "draw_observers", "threat_weights"]

#: Where observers stand: anywhere open alike, or on key terrain (probability ~ viewshed^2).
THREATS = ("uniform", "vantage")


def viewshed(surface: np.ndarray, ground: np.ndarray, cell_m: float, observer_rc: tuple[int, int],
             eye_height_m: float, target_height_m: float, range_m: float) -> np.ndarray:
    """(ny, nx) bool: the cells where a target ``target_height_m`` above ``ground`` is in sight
    of eyes ``eye_height_m`` above the ground at cell ``observer_rc``, over ``surface``."""
    from ._viewshed_kernels import sweep

    out = np.zeros(surface.shape, bool)
    sweep(np.ascontiguousarray(surface, np.float64), np.ascontiguousarray(ground, np.float64), float(cell_m),
          int(observer_rc[0]), int(observer_rc[1]), float(eye_height_m), float(target_height_m), float(range_m), out)
    return out


def viewsheds(surface: np.ndarray, ground: np.ndarray, cell_m: float, rows: np.ndarray, cols: np.ndarray,
              eye_height_m: float, target_height_m: float, range_m: float,
              weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Sum of ``weights[i]`` x viewshed of observer i over the grid, and each viewshed's size
    in cells."""
    from ._viewshed_kernels import accumulate

    rows = np.ascontiguousarray(rows, np.int64)
    cols = np.ascontiguousarray(cols, np.int64)
    w = np.ones(len(rows)) if weights is None else np.ascontiguousarray(weights, np.float64)
    surface = np.ascontiguousarray(surface, np.float64)
    ground = np.ascontiguousarray(ground, np.float64)
    sizes = np.zeros(len(rows), np.int64)
    def run(idx: np.ndarray) -> np.ndarray:
        acc = np.zeros(surface.shape)
        part = np.zeros(len(idx), np.int64)
        accumulate(surface, ground, float(cell_m), rows[idx], cols[idx], float(eye_height_m), float(target_height_m),
                   float(range_m), w[idx], acc, part)
        sizes[idx] = part
        return acc

    acc = sum(over_cores(len(rows), run), np.zeros(surface.shape))
    return acc, sizes


def viewshed_stack(surface: np.ndarray, ground: np.ndarray, cell_m: float, rows: np.ndarray, cols: np.ndarray,
                   eye_height_m: float, target_height_m: float, range_m: float) -> np.ndarray:
    """(n, ny, nx) bool: every observer's viewshed, kept (for weights known only once all are
    swept, as the vantage threat's); one thread per core."""
    from ._viewshed_kernels import stack

    rows = np.ascontiguousarray(rows, np.int64)
    cols = np.ascontiguousarray(cols, np.int64)
    surface = np.ascontiguousarray(surface, np.float64)
    ground = np.ascontiguousarray(ground, np.float64)
    out = np.zeros((len(rows), *surface.shape), bool)
    def run(idx: np.ndarray) -> None:
        part = np.zeros((len(idx), *surface.shape), bool)
        stack(surface, ground, float(cell_m), rows[idx], cols[idx], float(eye_height_m), float(target_height_m),
              float(range_m), part)
        out[idx] = part

    over_cores(len(rows), run)
    return out


def draw_observers(candidates_rc: np.ndarray, sizes: np.ndarray, threat: str, count: int,
                   rng: np.random.Generator) -> np.ndarray:
    """Indices of ``count`` observers among the candidates: uniformly (``uniform``) or with
    probability proportional to the square of their viewshed size (``vantage``)."""
    if threat not in THREATS:
        raise TacticalError(f"`threat` must be one of {THREATS}, got {threat!r}")
    n = len(candidates_rc)
    if threat == "uniform":
        return rng.choice(n, size=count, replace=n < count)
    p = np.asarray(sizes, np.float64) ** 2
    if p.sum() <= 0:
        p = np.ones(n)
    return rng.choice(n, size=count, replace=True, p=p / p.sum())


def threat_weights(sizes: np.ndarray, threat: str) -> np.ndarray:
    """Each candidate's probability of being the observer, under the threat model."""
    if threat not in THREATS:
        raise TacticalError(f"`threat` must be one of {THREATS}, got {threat!r}")
    w = np.ones(len(sizes)) if threat == "uniform" else np.asarray(sizes, np.float64) ** 2
    return w / w.sum() if w.sum() > 0 else np.full(len(sizes), 1.0 / max(len(sizes), 1))


