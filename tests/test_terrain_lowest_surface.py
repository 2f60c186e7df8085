"""The lowest-surface tools of the whole-map ground filter, against known answers."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.terrain.grid import Grid
from ompl_tactical.terrain.lowest_surface import (
    cell_minimum,
    fill_push_pull,
    low_clusters,
    low_outliers,
    progressive_opening,
    shifted,
)


def test_cell_minimum():
    z = np.array([3.0, 1.0, 2.0, 5.0])
    flat = np.array([0, 0, 2, 2])
    out = cell_minimum(z, flat, 4)
    assert out[0] == 1.0 and out[2] == 2.0 and np.isnan(out[1]) and np.isnan(out[3])
    masked = cell_minimum(z, flat, 4, mask=np.array([True, False, False, True]))
    assert masked[0] == 3.0 and masked[2] == 5.0


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 3000), st.integers(1, 60), st.booleans(), st.integers(0, 2**31 - 1))
def test_cell_minimum_per_core_is_the_one_pass_answer(n, cells, masked, seed):
    """The kernel route (one range of points per core, merged) is one kernel pass over all the
    points bit for bit (ties between +0.0 and -0.0 included: the earlier point's kept) and
    numpy's minimum.at in value (which keeps the later of two equal ones)."""
    from ompl_tactical.terrain import lowest_surface
    from ompl_tactical.terrain._grid_kernels import masked_cell_min

    rng = np.random.default_rng(seed)
    z = rng.choice(np.array([-0.0, 0.0, 1.5, -2.25, 3.0]), n) + np.where(rng.random(n) < 0.3, rng.normal(size=n), 0.0)
    flat = rng.integers(0, cells, n)
    mask = rng.random(n) < 0.7 if masked else None
    numpy_route = cell_minimum(z, flat, cells, mask)
    default = lowest_surface.KERNEL_MIN_POINTS
    try:
        lowest_surface.KERNEL_MIN_POINTS = 1
        kernel_route = cell_minimum(z, flat, cells, mask)
    finally:
        lowest_surface.KERNEL_MIN_POINTS = default
    one_pass = np.full(cells, np.inf)
    masked_cell_min(one_pass, flat, z, np.ones(n, bool) if mask is None else mask)
    one_pass[~np.isfinite(one_pass)] = np.nan
    assert np.array_equal(kernel_route.view(np.int64), one_pass.view(np.int64))
    assert np.array_equal(kernel_route, numpy_route, equal_nan=True)


@given(st.integers(3, 40), st.integers(3, 40), st.floats(0.05, 0.95), st.integers(0, 2**31 - 1))
def test_push_pull_keeps_data_and_stays_within_it(ny, nx, keep, seed):
    """Known cells keep their values; filled ones are convex blends of known ones (a
    maximum principle: never above the highest or below the lowest known cell)."""
    rng = np.random.default_rng(seed)
    z = rng.normal(0, 5, (ny, nx))
    known = rng.random((ny, nx)) < keep
    known.flat[rng.integers(ny * nx)] = True
    out = fill_push_pull(np.where(known, z, np.nan))
    assert np.isfinite(out).all()
    np.testing.assert_array_equal(out[known], z[known])
    assert out.min() >= z[known].min() - 1e-9 and out.max() <= z[known].max() + 1e-9


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 70), st.integers(1, 70), st.floats(-6, 6), st.integers(0, 2**31 - 1))
def test_upsampling_kernel_is_map_coordinates_bit_for_bit(ny, nx, scale, seed):
    """The push-pull's read-back of a coarse level, numba kernel (large grids) against scipy's
    ``map_coordinates`` (order 1, mode nearest): the same bits, odd and even sizes, borders."""
    from scipy import ndimage

    from ompl_tactical.terrain._grid_kernels import upsampled_twice

    coarse = np.random.default_rng(seed).normal(size=((ny + 1) // 2, (nx + 1) // 2)) * 10.0 ** scale
    gy, gx = np.meshgrid((np.arange(ny) + 0.5) / 2 - 0.5, (np.arange(nx) + 0.5) / 2 - 0.5, indexing="ij")
    ref = ndimage.map_coordinates(coarse, [gy, gx], order=1, mode="nearest")
    assert np.array_equal(upsampled_twice(coarse, ny, nx), ref)


def test_push_pull_fills_the_same_with_either_read_back(monkeypatch):
    from ompl_tactical.terrain import lowest_surface

    rng = np.random.default_rng(4)
    z = np.where(rng.random((301, 257)) < 0.6, np.nan, rng.normal(0, 3, (301, 257)))
    monkeypatch.setattr(lowest_surface, "UPSAMPLE_KERNEL_CELLS", 10 ** 12)
    scipy_route = fill_push_pull(z)
    monkeypatch.setattr(lowest_surface, "UPSAMPLE_KERNEL_CELLS", 1)
    assert np.array_equal(fill_push_pull(z), scipy_route)


def test_push_pull_follows_a_plane_away_from_the_edge():
    """Not exact (a block's mean is not at its centre when part of it is empty), but close:
    on a 25 deg plane with 70 % of the cells empty, 0.08 m mean and 0.54 m worst error."""
    yy, xx = np.mgrid[0:64, 0:64].astype(float)
    plane = 0.4 * xx - 0.25 * yy + 3.0
    holes = np.random.default_rng(0).random(plane.shape) < 0.7
    err = np.abs(fill_push_pull(np.where(holes, np.nan, plane)) - plane)[8:-8, 8:-8]
    assert err.mean() < 0.1 and err.max() < 0.6


def test_push_pull_edge_cases():
    assert (fill_push_pull(np.full((4, 5), np.nan)) == 0).all()
    one = np.full((3, 3), np.nan)
    one[1, 1] = 2.5
    assert (fill_push_pull(one) == 2.5).all()


@pytest.mark.parametrize("slope", [0.0, 0.3, 1.0])
def test_opening_leaves_any_plane_alone(slope):
    yy, xx = np.mgrid[0:60, 0:60].astype(float)
    plane = slope * (0.8 * xx + 0.6 * yy)
    assert not progressive_opening(plane, 1.0, 0.15, 18.0).any()


def test_opening_leaves_a_bowl_alone_to_its_corners():
    """A convex-up surface is its own opening: the map's edge must not look like a peak
    (the border is padded by replication, so no window overhangs into nothing)."""
    yy, xx = np.mgrid[0:161, 0:161].astype(float)
    bowl = 0.004 * ((xx - 80) ** 2 + (yy - 80) ** 2)  # 42 deg at the corners
    assert not progressive_opening(bowl, 1.0, 0.15, 18.0).any()


def test_opening_flags_objects_narrower_than_the_window():
    z = np.zeros((80, 80))
    z[10:14, 10:14] = 1.5      # a car, 4 m
    z[30:60, 30:58] = 8.0      # a building, 30 m x 28 m
    z[5:70, 70:72] = 0.1       # a kerb, lower than the slope allows
    flags = progressive_opening(z, 1.0, 0.15, 18.0)
    assert flags[10:14, 10:14].all() and flags[30:60, 30:58].all()
    assert not flags[5:70, 70:72].any()
    assert flags.sum() == 16 + 30 * 28
    # a building wider than twice the window is not flagged (stage 3 finds those)
    wide = np.zeros((120, 120))
    wide[20:100, 20:100] = 8.0
    assert not progressive_opening(wide, 1.0, 0.15, 18.0)[40:80, 40:80].any()


def test_shifted():
    a = np.arange(9.0).reshape(3, 3)
    s = shifted(a, 1, -1, -1.0)
    assert s[0, 1] == a[1, 0] and s[2, 0] == -1.0 and s[0, 0] == -1.0
    # shifted by the grid's size or more (a small map, the cluster rule's 13 m reach): all fill
    assert (shifted(a, 3, 0, -1.0) == -1.0).all() and (shifted(a, 0, -14, -1.0) == -1.0).all()


def _flat_scene(rng, n=40000, size=100.0):
    xy = rng.uniform(0, size, (n, 2))
    z = 0.05 * xy[:, 0] + rng.normal(0, 0.03, n)
    return np.column_stack([xy, z])


def _outliers(pts, spacing=0.5):
    lo = pts[:, :2].min(axis=0)
    grid = Grid.covering(pts[:, :2], 1.0, origin=lo)
    return low_outliers(pts, pts[:, 2], grid.flat_index(pts[:, :2]), grid, spacing, 1.0)


@pytest.fixture(params=["kd-trees", "kernels"])
def outlier_route(request, monkeypatch):
    """low_outliers' tests 2 and 3 by k-d trees (small clouds) or by the cell-bucket kernels."""
    from ompl_tactical.terrain import lowest_surface

    monkeypatch.setattr(lowest_surface, "KERNEL_MIN_POINTS", 10 ** 12 if request.param == "kd-trees" else 1)
    return request.param


def test_low_outliers_are_found_and_nothing_else(outlier_route):
    rng = np.random.default_rng(3)
    ground = _flat_scene(rng)
    low = np.column_stack([rng.uniform(10, 90, (12, 2)), np.zeros(12)])
    low[:, 2] = 0.05 * low[:, 0] - rng.uniform(4, 20, 12)  # deeper than 1 m + 1 m per m of distance
    pts = np.vstack([ground, low])
    found = _outliers(pts)
    assert found[len(ground):].all()
    assert not found[:len(ground)].any()


def test_ground_seen_through_a_roof_is_not_an_outlier(outlier_route):
    """A line of ground returns under a 40 m x 40 m roof (a station's): below everything
    near them, but the ground around the roof is as low."""
    rng = np.random.default_rng(4)
    pts = _flat_scene(rng)
    under = (np.abs(pts[:, 0] - 50) < 20) & (np.abs(pts[:, 1] - 50) < 20)
    pts[under, 2] += 7.0
    line = np.column_stack([np.full(8, 50.0), np.linspace(35, 65, 8), np.full(8, 2.5)])
    found = _outliers(np.vstack([pts, line]))
    assert not found.any()


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 60), st.integers(1, 60), st.integers(0, 12), st.integers(0, 2 ** 31))
def test_square_filter_in_bands_is_scipys_opening(ny, nx, r, seed):
    """The opening by row and column passes cut into one band per core gives ndimage's
    ``grey_opening`` exactly (thin grids, windows wider than the grid, ties included)."""
    from scipy import ndimage

    from ompl_tactical.terrain.lowest_surface import square_filter

    z = np.round(np.random.default_rng(seed).normal(size=(ny, nx)), 1)  # rounded: many ties
    size = 2 * r + 1
    opened = square_filter(square_filter(z, size, ndimage.minimum_filter1d), size, ndimage.maximum_filter1d)
    assert np.array_equal(opened, ndimage.grey_opening(z, size=(size, size), mode="nearest"))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), n_low=st.integers(1, 40), clump=st.floats(0.05, 3.0),
       depth=st.floats(1.5, 30.0), spacing=st.sampled_from([0.3, 0.5, 1.0, 2.5]))
def test_low_outliers_kernel_is_the_kd_tree_rule(seed, n_low, clump, depth, spacing):
    """From KERNEL_MIN_POINTS local returns on, tests 2 and 3 scan the returns bucketed by cell
    instead of querying k-d trees: the same outliers, lone lows, clumps of lows (which vouch
    for each other in test 2 when close enough), lows at several depths (test 3) and lows near
    the tile's edge included."""
    from ompl_tactical.terrain import lowest_surface

    rng = np.random.default_rng(seed)
    ground = _flat_scene(rng, n=20000)
    centres = rng.uniform(0, 100, (max(1, n_low // 3), 2))
    xy = centres[rng.integers(0, len(centres), n_low)] + rng.normal(0, clump, (n_low, 2))
    z = 0.05 * xy[:, 0] - depth * rng.choice([1.0, 1.0, 0.5, 2.0], n_low) + rng.normal(0, 0.2, n_low)
    pts = np.vstack([ground, np.column_stack([xy, z])])
    default = lowest_surface.KERNEL_MIN_POINTS
    try:
        lowest_surface.KERNEL_MIN_POINTS = 10 ** 12
        trees = _outliers(pts, spacing)
        lowest_surface.KERNEL_MIN_POINTS = 1
        kernel = _outliers(pts, spacing)
    finally:
        lowest_surface.KERNEL_MIN_POINTS = default
    assert np.array_equal(trees, kernel)


def _cluster_grid(depth: float, width: int, ring: float = 0.0, street: bool = True) -> np.ndarray:
    """A flat 80 m grid of 1 m cells (height 0) with a ``width`` x ``width`` patch at -``depth``
    in its middle; ``ring`` > 0 puts a 24 m roof that high around the patch (a light well; the
    street around the roof 9 m from the well, or no street: ``street`` False, roofs everywhere)."""
    z = np.zeros((80, 80))
    if ring:
        z[28:52, 28:52] = ring
        if not street:
            z[:] = ring
    c = 40 - width // 2
    z[c:c + width, c:c + width] = -depth if not ring else 0.0
    return z


def test_low_clusters_finds_a_patch_of_lows_and_spares_wells_and_hollows():
    """A 6 m patch 5 m down in open ground is a cluster (its cells' limit lies between it and the
    ground); a 1.5 m deep one and a 20 m wide one are terrain (a dip, a hollow); the ground
    seen through a 6 m light well in a roof, a street at its level within 15 m, is not; the same
    well with roofs all round is (the rule cannot tell it from multipath)."""
    flat = np.zeros((80, 80))
    limit = low_clusters(_cluster_grid(5.0, 6), 1.0, 1.0, flat)
    patch = np.zeros((80, 80), bool)
    patch[37:43, 37:43] = True
    assert np.all(limit[patch] == -5.0 + 1.0) and np.all(np.isneginf(limit[~patch]))
    assert np.isneginf(low_clusters(_cluster_grid(1.5, 6), 1.0, 1.0, flat)).all()
    assert np.isneginf(low_clusters(_cluster_grid(5.0, 20), 1.0, 1.0, flat)).all()
    assert np.isneginf(low_clusters(_cluster_grid(0.0, 6, ring=8.0), 1.0, 1.0, flat)).all()
    assert np.isfinite(low_clusters(_cluster_grid(0.0, 6, ring=8.0, street=False), 1.0, 1.0, flat)).any()


def test_low_clusters_on_a_slope_and_in_a_sparse_grid():
    """On a 20 % slope (the local grade given) a 6 m deep patch is still found (the slope's own
    rise over the 13 m the rule looks across, 2.6 m, is allowed for) and the slope is not; with a third of the cells known (a sparse survey: NaN elsewhere) the patch is found
    from the cells it has."""
    rows, cols = np.mgrid[0:80, 0:80]
    slope = 0.2 * cols.astype(float)
    z = slope.copy()
    z[37:43, 37:43] -= 6.0
    grade = np.full(z.shape, 0.2)
    assert np.isfinite(low_clusters(z, 1.0, 1.0, grade)[37:43, 37:43]).all()
    assert np.isneginf(low_clusters(slope, 1.0, 1.0, grade)).all()
    sparse = np.where(np.random.default_rng(0).random(z.shape) < 1 / 3, _cluster_grid(5.0, 6), np.nan)
    limit = low_clusters(sparse, 1.0, 1.8, np.zeros(z.shape))
    inside = np.isfinite(sparse[37:43, 37:43])
    assert np.isfinite(limit[37:43, 37:43][inside]).all() and np.isfinite(limit).sum() == inside.sum()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), ny=st.integers(3, 60), nx=st.integers(3, 60), empty=st.floats(0.0, 0.7),
       spacing=st.sampled_from([0.5, 1.0, 2.5]), clusters=st.integers(0, 4))
def test_low_clusters_kernel_equals_the_shifted_grids(seed, ny, nx, empty, spacing, clusters):
    """Large grids find their deep cells in one numba pass (CLUSTER_KERNEL_CELLS); the limits are
    those of the 16 shifted grids, on rough, sloped, gappy grids with pits 1-8 m deep."""
    import ompl_tactical.terrain.lowest_surface as L

    rng = np.random.default_rng(seed)
    z = rng.normal(0, 0.2, (ny, nx)) + rng.uniform(-0.3, 0.3) * np.arange(nx)[None, :]
    for _ in range(clusters):
        r, c, w = rng.integers(0, ny), rng.integers(0, nx), rng.integers(1, 8)
        z[r:r + w, c:c + w] -= rng.uniform(1.0, 8.0)
    z[rng.random((ny, nx)) < empty] = np.nan
    grade = np.abs(rng.normal(0.1, 0.1, (ny, nx)))
    default = L.CLUSTER_KERNEL_CELLS
    try:
        got = []
        for k in (10**12, 1):
            L.CLUSTER_KERNEL_CELLS = k
            got.append(low_clusters(z, 1.0, spacing, grade))
    finally:
        L.CLUSTER_KERNEL_CELLS = default
    assert np.array_equal(got[0], got[1])
