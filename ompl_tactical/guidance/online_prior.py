r"""The visibility prior on the growing online map, for a mission with ``mu4`` > 0 (issue 16).

Offline, the prior (:mod:`ompl_tactical.terrain.visibility`) is swept once over the whole map.
Online the map changes every scan, and a scan changes lines of sight far outside the window it
touched (a new wall hides everything behind it from every observer in front), so the prior is
not patched in a window: it is **swept again over the whole map every ``prior_every`` cycles**, on
a coarse grid (``prior_cell_m``, 2 m: a quarter of the cells and half the steps per ray of the
1 m map) from ``prior_candidates`` hypothetical observers (48), so that one sweep costs about
what a cycle does (0.1-0.2 s on the 500 m world). On a fixed schedule, so the drive is
deterministic. The candidates are drawn once, with the threat model's ``prior_seed``, among all
the coarse cells (unexplored space is open ground under the paper's rule); a candidate whose
block holds no valid cell of the map (a roof, a wall seen since) stands out of that sweep.

The surface is the map's 2.5-D maximum height: the fused ground, raised to the highest obstacle
return of each cell; the coarse surface takes the highest of its block (a wall hides what is behind
it however thin), the coarse ground the mean. The coarse probabilities are read back on the map's
cells (each cell takes its block's), and the cells the vehicle has not seen yet get 0: their
exposure is not known (the map there is flat open ground only by assumption), and counting it as
none, as unexplored space counts as traversable, keeps the vehicle heading for the goal through
the unknown and away from what it has seen to be overlooked. Given the prior there instead, the
vehicle was drawn into the lee of every hedgerow it had seen and drove 839 m for a 440 m plan, more
exposed than mission 1 (README, covert online). The planner never sees the evaluation's observers.
"""

from __future__ import annotations

import numpy as np

from ..config import ExposureConfig, GuidanceConfig

__all__ = ["OnlinePrior"]


class OnlinePrior:
    """The threat model's visibility prior on an online map of ``shape`` cells of ``cell_m``."""

    def __init__(self, shape: tuple[int, int], cell_m: float, exposure: ExposureConfig, guidance: GuidanceConfig):
        self.shape = tuple(shape)
        self.exposure = exposure
        self.every = guidance.prior_every
        from ..terrain.visibility import block_factor

        self.k = block_factor(guidance.prior_cell_m, cell_m)
        self.cell_m = self.k * float(cell_m)
        cy, cx = -(-self.shape[0] // self.k), -(-self.shape[1] // self.k)
        rng = np.random.default_rng([exposure.prior_seed, 0x7157B1])
        n = min(guidance.prior_candidates, cy * cx)
        flat = rng.choice(cy * cx, size=n, replace=False)
        self.rows, self.cols = np.divmod(flat, cx)
        self.sweeps = 0

    def due(self, cycle: int) -> bool:
        """The prior is swept again on this cycle."""
        return cycle % self.every == 0

    def compute(self, ground: np.ndarray, surface: np.ndarray, valid: np.ndarray,
                seen: np.ndarray | None = None) -> np.ndarray:
        """(ny, nx) per map cell, the probability that one observer of the threat model sees the
        vehicle there, over the map as it is now; 0 on the cells not ``seen`` yet (where the
        vehicle has not looked, its exposure is not known: counted as none, as unexplored space
        counts as traversable)."""
        from ..terrain.visibility import (
            cell_blocks,
            coarse_surface,
            fine_from_coarse,
            prior_probability,
        )

        cg, cs = coarse_surface(ground, surface, self.k)
        standing = cell_blocks(valid, self.k, False).any(axis=2)[self.rows, self.cols]
        rows, cols = (self.rows[standing], self.cols[standing]) if standing.any() else (self.rows, self.cols)
        coarse, _ = prior_probability(cs, cg, self.cell_m, rows, cols, self.exposure)
        self.sweeps += 1
        fine = fine_from_coarse(coarse, self.k, self.shape)
        return fine if seen is None else np.where(seen, fine, 0.0)
