"""The figures' helpers: a large map drawn in blocks of cells keeps every obstacle."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.plots.terrain_plot import MAX_PIXELS, _block_any


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.integers(1, 7), st.integers(0, 2 ** 31))
def test_blocks_keep_every_set_cell(ny, nx, step, seed):
    mask = np.random.default_rng(seed).random((ny, nx)) < 0.05
    out = _block_any(mask, step)
    assert out.shape == (-(-ny // step), -(-nx // step))
    for r, c in zip(*np.nonzero(mask)):
        assert out[r // step, c // step]
    for R, C in zip(*np.nonzero(out)):
        assert mask[R * step:(R + 1) * step, C * step:(C + 1) * step].any()


def test_maps_up_to_max_pixels_are_drawn_cell_by_cell():
    mask = np.eye(MAX_PIXELS, dtype=bool)
    assert _block_any(mask, 1) is mask
