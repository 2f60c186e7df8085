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


def test_outcome_codes_are_the_filter_tests_four_cases():
    from ompl_tactical.plots.segmentation_plot import outcome_codes

    predicted = np.array([0, 1, 1, 0, 0, 1], np.int8)
    truth = np.array([0, 1, 0, 1, -1, -1], np.int8)
    np.testing.assert_array_equal(outcome_codes(predicted, truth), [0, 1, 2, 3, -1, -1])
    np.testing.assert_array_equal(outcome_codes(predicted), [0, 1, 1, 0, 0, 1])


def test_a_large_cloud_is_drawn_as_pixels_that_keep_every_error(tmp_path):
    """Above MAX_SCATTER_POINTS, a pixel shows its most important outcome: a lone Type II return
    among thousands of correct ones still shows."""
    from ompl_tactical.plots import segmentation_plot as sp

    r = np.random.default_rng(0)
    xy = r.uniform(0, 100, (sp.MAX_SCATTER_POINTS + 10, 2))
    code = np.zeros(len(xy), np.int8)
    code[r.random(len(xy)) < 0.3] = 1
    code[7] = 3
    image, extent = sp._raster(xy, code, 200)
    size = (extent[1] - extent[0]) / image.shape[1]
    col, row = (int((xy[7, k] - extent[2 * k]) / size) for k in (0, 1))
    assert image[row, col] == 3 and (image == 3).sum() == 1
    assert set(np.unique(image)) <= {-1, 0, 1, 3}
    truth = np.where(code == 3, 1, code).astype(np.int8)
    predicted = np.where(code == 3, 0, code).astype(np.int8)
    out = sp.plot_segmentation(xy, predicted, tmp_path / "big.png", truth=truth)
    assert out.stat().st_size > 10_000


def test_filter_scores_chart_refuses_nothing_to_plot(tmp_path):
    import pytest

    from ompl_tactical.errors import CloudContentError
    from ompl_tactical.plots.segmentation_plot import plot_filter_scores

    with pytest.raises(CloudContentError, match="no filter has a scored sample"):
        plot_filter_scores({"whole-map": {}}, tmp_path / "s.png")
    e = {"type_i": 1.0, "type_ii": 2.0, "total": 1.5, "kappa": 0.9}
    assert plot_filter_scores({"a": {"s1": e, "s2": e}, "b": {"s1": e}}, tmp_path / "s.png",
                              limits={"3 %": 3.0}).stat().st_size > 10_000
