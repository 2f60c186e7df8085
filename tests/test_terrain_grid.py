"""The one grid type: indexing, centres, bilinear reads, windows."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.errors import TerrainError
from ompl_tactical.terrain import Grid


def test_index_centres_and_extent():
    g = Grid((10.0, -5.0), 0.5, (4, 6))
    assert g.extent == (10.0, 13.0, -5.0, -3.0) and g.size == 24
    r, c, inside = g.index(np.array([[10.0, -5.0], [12.99, -3.01], [13.5, -4.0], [np.nan, -4.0]]))
    assert inside.tolist() == [True, True, False, False]
    assert (r[:2].tolist(), c[:2].tolist()) == ([0, 3], [0, 5])
    np.testing.assert_allclose(g.centres()[2, 3], [10.0 + 3.5 * 0.5, -5.0 + 2.5 * 0.5])
    assert g.flat_index(np.array([[12.99, -3.01]]))[0] == 3 * 6 + 5
    assert g.contains(np.array([[13.0, -3.0], [13.01, -3.0]])).tolist() == [True, False]
    with pytest.raises(TerrainError, match=r"`cell_m` must be > 0, got 0"):
        Grid((0, 0), 0, (1, 1))


def test_covering_and_windows():
    g = Grid.covering(np.array([[0.2, 0.3], [9.9, 4.1]]), 1.0)
    assert g.origin == (0.0, 0.0) and g.shape == (5, 10)
    rows, cols = g.window(slice(1, 3), slice(8, 10), margin=2)
    assert (rows, cols) == (slice(0, 5), slice(6, 10))
    sub = g.sub(slice(1, 3), slice(2, 5))
    assert sub.origin == (2.0, 1.0) and sub.shape == (2, 3)


@settings(max_examples=60, deadline=None)
@given(a=st.floats(-3, 3), b=st.floats(-3, 3), c=st.floats(-10, 10), seed=st.integers(0, 1000))
def test_bilinear_is_exact_on_planes_and_equals_the_kernel(a, b, c, seed):
    from ompl_tactical.terrain._grid_kernels import bilinear

    g = Grid((1.0, 2.0), 0.7, (9, 13))
    xy = g.centres()
    values = a * xy[..., 0] + b * xy[..., 1] + c
    rng = np.random.default_rng(seed)
    q = rng.uniform([g.extent[0], g.extent[2]], [g.extent[1], g.extent[3]], (50, 2))
    inner = (q >= g.flat_centres().min(0)) & (q <= g.flat_centres().max(0))
    got = g.bilinear(values, q)
    ok = inner.all(1)
    np.testing.assert_allclose(got[ok], a * q[ok, 0] + b * q[ok, 1] + c, atol=1e-9)
    ox, oy = g.origin
    ker = np.array([bilinear(values, ox, oy, g.cell_m, x, y) for x, y in q])
    np.testing.assert_allclose(got, ker, atol=1e-12)
    with pytest.raises(TerrainError, match=r"`values` must have the grid's shape"):
        g.bilinear(values[:-1], q)


def test_index_kernel_equals_the_numpy_rule(monkeypatch):
    """Grid.index's numba pass (large inputs) gives numpy's answer, NaN, inf and huge values
    (outside, clipped to cell 0 or the last) included."""
    from ompl_tactical.terrain import grid as G

    rng = np.random.default_rng(3)
    g = G.Grid((-3.3, 7.1), 0.5, (80, 120))
    xy = rng.uniform(-30, 90, (5000, 2))
    xy[::97] = np.nan
    xy[1::89, 0] = np.inf
    xy[2::83, 1] = -1e30
    xy[3::79, 0] = 1e300
    xy[4::73] = g.origin_xy + np.array(g.shape[::-1]) * g.cell_m  # the far edges exactly
    monkeypatch.setattr(G, "KERNEL_MIN_POINTS", 10 ** 12)
    numpy_rule = g.index(xy)
    numpy_flat = g.flat_index(xy)
    monkeypatch.setattr(G, "KERNEL_MIN_POINTS", 1)
    kernel = g.index(xy)
    for a, b in zip(numpy_rule, kernel):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    kernel_flat = g.flat_index(xy)
    assert kernel_flat.dtype == numpy_flat.dtype and np.array_equal(kernel_flat, numpy_flat)
    # the compact indices (the segmenter's: 4 bytes a point) are the same numbers both ways
    assert g.index_dtype == np.int32
    small_kernel = g.flat_index(xy, np.int32)
    monkeypatch.setattr(G, "KERNEL_MIN_POINTS", 10 ** 12)
    small_numpy = g.flat_index(xy, np.int32)
    for small in (small_kernel, small_numpy):
        assert small.dtype == np.int32 and np.array_equal(small, numpy_flat)
    with pytest.raises(TerrainError, match="int8 cannot index a grid of 9600 cells"):
        g.flat_index(xy, np.int8)


@settings(max_examples=40, deadline=None)
@given(st.floats(-1e6, 1e6), st.floats(-1e7, 1e7), st.floats(0.05, 10.0), st.integers(1, 40), st.integers(1, 40))
def test_centres_are_origin_plus_half_cells_bit_for_bit(ox, oy, cell, ny, nx):
    """The broadcast fill gives origin + (index + 0.5) x cell exactly as the (ny, nx, 2) index
    grid did (the same float operations in the same order), far from the origin too."""
    g = Grid(np.array([ox, oy]), cell, (ny, nx))
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    expected = g.origin_xy + (np.stack([ix, iy], -1) + 0.5) * g.cell_m
    assert np.array_equal(g.centres(), expected)
    assert np.array_equal(g.flat_centres(), expected.reshape(-1, 2))
