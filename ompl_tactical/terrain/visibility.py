r"""Who could see the vehicle where: viewsheds on a 2.5-D surface and the visibility prior.

The paper's premise is that the opponents' positions are unknown; a planner can still
expect where they would stand. A *threat model* (:class:`~ompl_tactical.config.ExposureConfig`)
says how hypothetical observers are drawn:

``uniform``
    any open cell alike (known ground ``min_clearance_m`` or more from every obstacle, the
    evaluation's own rule for where an observer may stand);
``vantage``
    observation posts on key terrain: a candidate spot is chosen with probability
    proportional to the square of its viewshed (the area it sees within ``range_m``).

The **visibility prior** of a cell is the probability that one observer drawn from the
threat model sees a target ``target_height_m`` above the ground there, from eyes
``eye_height_m`` above its own ground, within ``range_m``, by line of sight over a
*surface*: the highest return of every cell (terrain, roofs and crowns alike; a 2.5-D
maximum-height grid, :func:`max_height_surface`), so it needs no more than the map. The
expected number of the model's ``observers`` that see the cell is that probability times
``observers``. Over the candidates drawn with the planner's seed the expectation is exact
(each candidate's viewshed weighted by its probability), not sampled again.

Viewsheds are radial sweeps (:mod:`ompl_tactical._viewshed`); the vantage weights need every
candidate's viewshed size, so the viewsheds are kept (one sweep) while that fits in memory.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._viewshed import (
    THREATS,
    draw_observers,
    threat_weights,
    viewshed,
    viewshed_stack,
    viewsheds,
)
from ..config import ExposureConfig
from ..errors import TerrainError
from .grid import Grid

#: Keep every candidate's viewshed (one sweep) while candidates x cells stays below this.
STACK_CELLS = 200_000_000

__all__ = ["layer_ground", "max_height_surface", "block_factor", "cell_blocks", "coarse_surface", "fine_from_coarse",
           "observer_cells", "viewshed", "viewsheds", "VisibilityPrior", "visibility_prior", "prior_probability",
           "draw_observers", "THREATS"]


def layer_ground(layer) -> np.ndarray:
    """(ny, nx) the layer's ground where known, its mean elsewhere (nothing there to block a line of
    sight, nor a height to stand on that is better known)."""
    ground = np.where(layer.known, layer.ground, np.nan)
    fill = float(np.nanmean(ground)) if np.isfinite(ground).any() else 0.0
    return np.where(np.isfinite(ground), ground, fill)


def max_height_surface(points: np.ndarray, grid: Grid, ground: np.ndarray) -> np.ndarray:
    """(ny, nx) the highest return of each cell (all of ``points``: terrain and obstacles),
    ``ground`` where a cell has none (nothing there to block a line of sight)."""
    pts = np.asarray(points, np.float64)
    top = np.full(grid.size, -np.inf)
    inside = grid.contains(pts[:, :2])
    idx = grid.flat_index(pts[inside, :2])
    np.maximum.at(top, idx, pts[inside, 2])
    top = top.reshape(grid.shape)
    return np.where(np.isfinite(top), np.maximum(top, ground), ground)


def block_factor(coarse_cell_m: float, cell_m: float) -> int:
    """How many of a grid's ``cell_m`` cells a side of a coarse cell of about ``coarse_cell_m``
    spans (at least 1)."""
    return max(1, int(round(coarse_cell_m / cell_m)))


def cell_blocks(a: np.ndarray, k: int, fill: float) -> np.ndarray:
    """(ceil(ny / k), ceil(nx / k), k * k) blocks of an (ny, nx) grid, padded with ``fill``."""
    ny, nx = a.shape
    p = np.pad(a, ((0, -ny % k), (0, -nx % k)), constant_values=fill)
    return p.reshape(p.shape[0] // k, k, p.shape[1] // k, k).transpose(0, 2, 1, 3).reshape(
        p.shape[0] // k, p.shape[1] // k, k * k)


def coarse_surface(ground: np.ndarray, surface: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(coarse ground, coarse surface) on blocks of k x k cells: the ground is the block's mean
    (NaN cells left out; NaN for a block with none), the surface its highest cell (a wall hides
    what is behind it however thin), never below that ground. ``k`` = 1: the grids themselves."""
    if k == 1:
        return ground, np.maximum(surface, ground)
    g = cell_blocks(ground, k, np.nan)
    finite = np.isfinite(g)
    count = finite.sum(axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):  # a block with no ground: NaN, quietly
        cg = np.where(count > 0, np.where(finite, g, 0.0).sum(axis=2) / count, np.nan)
    return cg, np.maximum(cell_blocks(surface, k, -np.inf).max(axis=2), cg)


def fine_from_coarse(coarse: np.ndarray, k: int, shape: tuple[int, int]) -> np.ndarray:
    """(ny, nx) = ``shape``: each cell takes the value of its k x k block of ``coarse``."""
    if k == 1:
        return np.ascontiguousarray(coarse)
    return np.ascontiguousarray(np.repeat(np.repeat(coarse, k, axis=0), k, axis=1)[:shape[0], :shape[1]])


def observer_cells(layer, min_clearance_m: float) -> np.ndarray:
    """(n, 2) the cells of ``layer`` an observer may stand on: known ground at least
    ``min_clearance_m`` from every obstacle (d2), as the evaluation's open spots are; the valid
    cells where no cell is that open (a map crowded with obstacles)."""
    rc = np.argwhere(layer.known & (layer.d2 >= min_clearance_m))
    return rc if len(rc) else np.argwhere(layer.valid)


@dataclass(frozen=True)
class VisibilityPrior:
    """Per cell of the layer's grid, the probability that one observer of the threat model
    sees the vehicle there (:func:`visibility_prior`), with what it was computed from."""

    probability: np.ndarray
    threat: str
    observers: int
    candidates: int
    seed: int
    range_m: float
    seconds: float
    rays_per_s: float
    cached: bool = False  # read back from a cache (pipeline.attach_visibility_prior), not swept now

    def expected_observers(self) -> np.ndarray:
        """(ny, nx) expected number of the model's ``observers`` that see each cell."""
        return self.probability * self.observers


def visibility_prior(layer, surface: np.ndarray, config: ExposureConfig, seed: int | None = None
                     ) -> VisibilityPrior:
    """The visibility prior on ``layer`` (its grid, ground and open cells) over ``surface``.

    ``config.prior_candidates`` hypothetical observer spots are drawn uniformly among the
    layer's open cells (:func:`observer_cells`: where the threat model's observers may stand)
    with ``seed`` (default ``config.prior_seed``), each one's viewshed swept on cells of
    ``config.prior_cell_m`` (blocks of the layer's cells, :func:`coarse_surface`; each layer
    cell takes its block's probability), and the viewsheds averaged with the threat model's
    weights (``config.threat``).
    """
    t0 = time.perf_counter()
    seed = config.prior_seed if seed is None else int(seed)
    rng = np.random.default_rng([seed, 0x7157B1])
    open_rc = observer_cells(layer, config.min_clearance_m)
    if len(open_rc) == 0:
        raise TerrainError("the visibility prior needs open or valid cells to stand observers on; the layer has none")
    pick = open_rc[rng.choice(len(open_rc), size=config.prior_candidates,
                              replace=len(open_rc) < config.prior_candidates)]
    k = block_factor(config.prior_cell_m, layer.grid.cell_m)
    cell = k * layer.grid.cell_m
    ground, top = coarse_surface(layer_ground(layer), surface, k)
    coarse, passes = prior_probability(top, ground, cell, pick[:, 0] // k, pick[:, 1] // k, config)
    prob = fine_from_coarse(coarse, k, layer.grid.shape)
    seconds = time.perf_counter() - t0
    from .._viewshed_kernels import RAYS_PER_CELL

    n_rays = max(8, int(math.ceil(RAYS_PER_CELL * 2.0 * math.pi * config.range_m / cell)))
    return VisibilityPrior(prob, config.threat, config.observers, len(pick), seed,
                           config.range_m, seconds, passes * n_rays * len(pick) / max(seconds, 1e-9))


def prior_probability(surface: np.ndarray, ground: np.ndarray, cell_m: float, rows: np.ndarray, cols: np.ndarray,
                      config: ExposureConfig) -> tuple[np.ndarray, int]:
    """(per cell, the probability that one observer of ``config``'s threat model, standing at one
    of the candidate cells (``rows``, ``cols``) with the model's weights, sees a target there;
    the number of sweeps it took): the core of :func:`visibility_prior`, on any grid."""
    args = (config.eye_height_m, config.target_height_m, config.range_m)
    n = len(rows)
    if config.threat == "uniform":
        acc, _ = viewsheds(surface, ground, cell_m, rows, cols, *args)
        prob, passes = acc / n, 1
    elif n * surface.size <= STACK_CELLS:  # keep every viewshed: one sweep, then the weights
        vs = viewshed_stack(surface, ground, cell_m, rows, cols, *args)
        w = threat_weights(vs.reshape(n, -1).sum(axis=1), config.threat)
        prob, passes = np.tensordot(w, vs, axes=1), 1
    else:  # too many to keep: sizes first, then the weighted sum on a second sweep
        _, sizes = viewsheds(surface, ground, cell_m, rows, cols, *args)
        prob, _ = viewsheds(surface, ground, cell_m, rows, cols, *args, threat_weights(sizes, config.threat))
        passes = 2
    return np.clip(prob, 0.0, 1.0), passes
