"""Viewsheds, threat models and the visibility prior (issue 16)."""

import dataclasses

import numpy as np
import pytest

from ompl_tactical._viewshed import draw_observers, threat_weights, viewshed, viewsheds
from ompl_tactical.config import ExposureConfig
from ompl_tactical.errors import ConfigError, TacticalError, TerrainError
from ompl_tactical.terrain import Grid, TraversabilityMap
from ompl_tactical.terrain.visibility import (
    block_factor,
    coarse_surface,
    fine_from_coarse,
    max_height_surface,
    observer_cells,
    visibility_prior,
)


def _los(surface, ground, r0, c0, r, c, eye, target, cell=1.0, samples=400):
    """Independent reference: the straight segment eye -> target sampled densely, clear when the
    surface under every sample is below it (the target's own cell excluded)."""
    z0 = ground[r0, c0] + eye
    z1 = ground[r, c] + target
    p0 = np.array([c0 + 0.5, r0 + 0.5]) * cell
    p1 = np.array([c + 0.5, r + 0.5]) * cell
    t = (np.arange(1, samples) / samples)[:, None]
    p = p0 + (p1 - p0) * t
    rr = np.floor(p[:, 1] / cell).astype(int)
    cc = np.floor(p[:, 0] / cell).astype(int)
    under = (rr != r) | (cc != c)
    z = z0 + (z1 - z0) * t[:, 0]
    return bool(np.all(surface[rr[under], cc[under]] <= z[under] + 1e-9))


def test_a_wall_hides_what_is_behind_it_and_the_range_ends_the_view():
    ground = np.zeros((60, 60))
    surface = ground.copy()
    surface[:, 30] = 5.0  # a 5 m wall along x = 30
    vis = viewshed(surface, ground, 1.0, (30, 10), 1.7, 1.0, 200.0)
    assert vis[:, :29].mean() > 0.99  # in front of the wall: open ground
    assert not vis[20:41, 33:].any()  # behind it, straight across: hidden
    short = viewshed(ground, ground, 1.0, (30, 30), 1.7, 1.0, 10.0)
    rr, cc = np.nonzero(short)
    assert np.hypot(rr - 30, cc - 30).max() <= 11.0 and short[30, 38]


def test_viewshed_agrees_with_dense_line_of_sight_sampling():
    """The radial sweep against an independent line-of-sight check on rough random terrain."""
    rng = np.random.default_rng(3)
    ground = np.cumsum(np.cumsum(rng.normal(0, 0.15, (50, 50)), 0), 1) * 0.2
    surface = ground + np.where(rng.random((50, 50)) < 0.05, rng.uniform(2, 8, (50, 50)), 0.0)
    for r0, c0 in [(25, 25), (5, 40), (44, 7)]:
        vis = viewshed(surface, ground, 1.0, (r0, c0), 1.7, 1.0, 100.0)
        cells = [(r, c) for r in range(0, 50, 2) for c in range(0, 50, 2) if (r, c) != (r0, c0)]
        ref = np.array([_los(surface, ground, r0, c0, r, c, 1.7, 1.0) for r, c in cells])
        got = np.array([vis[r, c] for r, c in cells])
        assert (got == ref).mean() >= 0.9, (r0, c0, (got == ref).mean())
        assert not (ref & ~got).any() or (ref & ~got).mean() < 0.01  # it errs towards "seen" only


def test_viewsheds_sum_weights_and_report_sizes():
    rng = np.random.default_rng(0)
    ground = rng.normal(0, 0.3, (40, 40))
    surface = ground + (rng.random((40, 40)) < 0.1) * 4.0
    rows, cols = np.array([5, 20, 33]), np.array([7, 20, 30])
    acc, sizes = viewsheds(surface, ground, 1.0, rows, cols, 1.7, 1.0, 60.0, np.array([0.2, 0.3, 0.5]))
    single = [viewshed(surface, ground, 1.0, (r, c), 1.7, 1.0, 60.0) for r, c in zip(rows, cols)]
    assert np.allclose(acc, 0.2 * single[0] + 0.3 * single[1] + 0.5 * single[2])
    assert list(sizes) == [int(s.sum()) for s in single]


def test_threat_models_draw_where_they_say():
    rng = np.random.default_rng(0)
    sizes = np.array([10, 10, 1000, 10])
    picks = draw_observers(np.zeros((4, 2)), sizes, "vantage", 2000, rng)
    assert np.mean(picks == 2) > 0.99  # p ~ size^2: the hilltop
    picks = draw_observers(np.zeros((4, 2)), sizes, "uniform", 2000, rng)
    assert 0.2 < np.mean(picks == 2) < 0.3
    assert np.allclose(threat_weights(sizes, "uniform"), 0.25)
    with pytest.raises(TacticalError, match=r"`threat` must be one of \('uniform', 'vantage'\)"):
        threat_weights(sizes, "everywhere")
    with pytest.raises(ConfigError, match=r"`threat` must be uniform \| vantage"):
        ExposureConfig(threat="everywhere")


def _open_layer(n=60):
    grid = Grid((0.0, 0.0), 1.0, (n, n))
    layer = TraversabilityMap.open_field(grid, np.zeros((n, n)), 30.0, 20.0)
    layer.known[:] = True
    return layer


def test_prior_is_a_probability_deterministic_in_its_seed_and_hides_behind_cover():
    layer = _open_layer()
    pts = np.column_stack([np.random.default_rng(0).uniform(0, 60, (20000, 2)), np.zeros(20000)])
    wall = np.column_stack([np.full(400, 40.5), np.linspace(0, 59.9, 400), np.full(400, 6.0)])
    surface = max_height_surface(np.vstack([pts, wall]), layer.grid, layer.ground)
    assert surface[:, 40].min() == 6.0 and surface[:, 10].max() == 0.0
    layer.d2[:, 38:] = 0.0  # observers stand on the open side only (within 3 m of obstacles there)
    cfg = ExposureConfig(range_m=100.0, prior_candidates=40, prior_seed=3)
    a = visibility_prior(layer, surface, cfg)
    fine = visibility_prior(layer, surface, dataclasses.replace(cfg, prior_cell_m=1.0))
    assert fine.probability[:, :35].mean() > 0.95 and fine.probability[:, 43:].mean() < 0.2
    assert np.abs(fine.probability - a.probability).mean() < 0.05  # 2 m cells: the same field, coarser
    b = visibility_prior(layer, surface, cfg)
    assert np.array_equal(a.probability, b.probability) and a.probability.shape == (60, 60)
    assert 0.0 <= a.probability.min() and a.probability.max() <= 1.0
    assert a.probability[:, :35].mean() > 0.95 and a.probability[:, 43:].mean() < 0.2  # behind the wall
    other = visibility_prior(layer, surface, ExposureConfig(range_m=100.0, prior_candidates=40, prior_seed=4))
    assert not np.array_equal(other.probability, a.probability)
    assert a.expected_observers().max() == pytest.approx(a.probability.max() * cfg.observers)
    vantage = visibility_prior(layer, surface, ExposureConfig(threat="vantage", range_m=100.0, prior_candidates=40))
    assert 0.0 <= vantage.probability.min() and vantage.probability.max() <= 1.0 and vantage.rays_per_s > 0


def test_prior_observers_stand_where_the_threat_models_observers_may():
    """Open cells: known ground `min_clearance_m` from obstacles (the evaluation's rule), steep or
    not; the valid cells only where no cell is that open."""
    layer = _open_layer(20)
    layer.d2[:, :5] = 1.0  # beside a hedge
    layer.valid[10:, :] = False  # too steep to drive, open to stand on
    layer.known[:, 18:] = False
    rc = observer_cells(layer, 3.0)
    assert rc[:, 1].min() == 5 and rc[:, 1].max() == 17 and rc[:, 0].max() == 19
    assert len(rc) == 20 * 13
    layer.d2[:] = 1.0
    assert np.array_equal(observer_cells(layer, 3.0), np.argwhere(layer.valid))
    layer.valid[:] = False
    with pytest.raises(TerrainError, match=r"needs open or valid cells to stand observers on; the layer has none"):
        visibility_prior(layer, layer.ground.copy(), ExposureConfig(prior_candidates=4))


def test_coarse_cells_keep_walls_and_read_back_per_block():
    ground = np.arange(25.0).reshape(5, 5)
    surface = ground.copy()
    surface[1, 3] = 100.0  # a thin wall in block (0, 1)
    ground[4, 3] = np.nan
    cg, cs = coarse_surface(ground, surface, 2)
    assert cg.shape == (3, 3) and cs[0, 1] == 100.0 and cg[0, 0] == np.mean([0, 1, 5, 6])
    assert cg[2, 1] == 22.0 and cg[2, 2] == 24.0 and (cs >= cg).all()  # the NaN cell and the padding left out
    ground[4, 4] = np.nan
    assert np.isnan(coarse_surface(ground, surface, 2)[0][2, 2])  # no ground in the block: NaN
    fine = fine_from_coarse(np.arange(9.0).reshape(3, 3), 2, (5, 5))
    assert fine.shape == (5, 5) and fine[1, 3] == 1.0 and fine[4, 4] == 8.0
    g1, s1 = coarse_surface(ground, surface, 1)
    assert np.array_equal(g1, ground, equal_nan=True)
    assert np.array_equal(s1, np.maximum(surface, ground), equal_nan=True)
    assert np.array_equal(fine_from_coarse(cg, 1, (3, 3)), cg, equal_nan=True)
    assert block_factor(2.0, 1.0) == 2 and block_factor(2.0, 0.5) == 4 and block_factor(0.5, 1.0) == 1


@pytest.mark.slow
def test_vantage_observers_of_the_true_world_are_seeded_and_stand_high(builtin):
    """The evaluation's vantage observers: deterministic in the seed, and their viewsheds larger
    than uniform ones' on average (they stand on key terrain)."""
    from dataclasses import replace

    from ompl_tactical._viewshed import viewsheds as sweeps
    from ompl_tactical.world.exposure import place_observers, true_surface

    world, _ = builtin
    cfg = ExposureConfig(threat="vantage", observers=10, range_m=200.0, candidates=120, seed=7)
    a, b = place_observers(world, cfg), place_observers(world, cfg)
    assert np.array_equal(a, b) and a.shape == (10, 3)
    u = place_observers(world, replace(cfg, threat="uniform", observers=30))
    surface, ground = true_surface(world, 1.0)
    size = lambda xy: sweeps(surface, ground, 1.0, np.floor(xy[:, 1]).astype(int),  # noqa: E731
                             np.floor(xy[:, 0]).astype(int), 1.7, 1.0, 200.0)[1]
    assert size(a[:, :2]).mean() > size(u[:, :2]).mean()
