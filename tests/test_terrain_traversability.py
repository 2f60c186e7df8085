"""The traversability layer and its readers: one rule for A*, OMPL and the online map."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.config import VehicleConfig
from ompl_tactical.errors import TerrainError
from ompl_tactical.terrain import Grid, TraversabilityMap


def _layer(ground=None, blocked=(), bins=8):
    g = Grid((0.0, 0.0), 1.0, (20, 20))
    layer = TraversabilityMap.open_field(g, np.zeros(g.shape) if ground is None else ground, 30.0, 20.0, bins=bins)
    layer.known[:] = True
    for r, c in blocked:
        layer.set_window(slice(r, r + 1), slice(c, c + 1), ground=layer.ground[r:r + 1, c:c + 1],
                         known=np.ones((1, 1), bool), cell_ok=np.zeros((1, 1), bool),
                         clearance=np.zeros((1, 1)), footprint=np.zeros((1, 1, bins), bool), d2=np.zeros((1, 1)))
    return layer


def test_cells_and_motions():
    layer = _layer(blocked=[(10, c) for c in range(0, 15)])
    assert layer.is_valid(5.5, 5.5) and not layer.is_valid(3.5, 10.5)
    assert not layer.is_valid(-1.0, 5.0) and not layer.is_valid(float("nan"), 5.0)
    assert layer.motion_valid((5.5, 5.5), (5.5, 8.5))
    assert not layer.motion_valid((5.5, 5.5), (5.5, 15.5))  # through the wall
    assert layer.motion_valid((17.5, 5.5), (17.5, 15.5))  # round its end
    a = np.array([[5.5, 5.5], [5.5, 5.5], [17.5, 5.5]])
    b = np.array([[5.5, 8.5], [5.5, 15.5], [17.5, 15.5]])
    assert layer.motions_valid(a, b).tolist() == [True, False, True]


def test_grade_is_checked_where_the_ground_is_known_only():
    x = Grid((0.0, 0.0), 1.0, (20, 20)).centres()[..., 0]
    steep = _layer(ground=np.tan(np.deg2rad(40.0)) * x)
    assert not steep.motion_valid((2.5, 5.5), (8.5, 5.5))  # 40 deg uphill
    assert steep.motion_valid((2.5, 5.5), (2.5, 12.5))  # along the contour
    steep.known[:, :] = False
    assert steep.motion_valid((2.5, 5.5), (8.5, 5.5))  # unseen: horizontal and traversable


def test_heading_bins_decide_a_motion_along_a_narrow_cell():
    layer = _layer()
    layer.footprint[8:12, 8:12, :] = False
    layer.footprint[8:12, 8:12, 0] = True  # the box fits here only heading along x
    layer.set_window(slice(0, 20), slice(0, 20), ground=layer.ground.copy(), known=layer.known.copy(),
                     cell_ok=layer.cell_ok.copy(), clearance=layer.clearance.copy(),
                     footprint=layer.footprint.copy(), d2=layer.d2.copy())
    assert layer.motion_valid((5.5, 10.5), (14.5, 10.5))  # along x: fits
    assert not layer.motion_valid((10.5, 5.5), (10.5, 14.5))  # along y: does not


def test_shapes_are_checked():
    g = Grid((0.0, 0.0), 1.0, (3, 3))
    with pytest.raises(TerrainError, match=r"`d2` must have the grid's shape \(3, 3\), got \(2, 3\)"):
        TraversabilityMap(g, np.zeros((3, 3)), np.ones((3, 3), bool), np.ones((3, 3), bool), np.zeros((3, 3)),
                          np.ones((3, 3, 8), bool), np.zeros((2, 3)), 1.0)


def test_offline_layer_follows_the_terrain_map(wall_field):
    layer = TraversabilityMap.from_terrain_map(wall_field, VehicleConfig())
    v = wall_field.voxels
    assert not (layer.valid & v.blocked).any()
    assert layer.valid.mean() > 0.7
    # d2 `points` is the KD-tree distance at the cell centre on the ground; `cells` the clearance
    c = v.grid.centres()[20, 10]
    assert layer.d2[20, 10] == pytest.approx(float(wall_field.distance(np.array([[*c, layer.ground[20, 10]]]))[0]))
    cells = TraversabilityMap.from_terrain_map(wall_field, VehicleConfig(), obstacle_distance="cells")
    np.testing.assert_allclose(cells.d2, np.minimum(cells.clearance, wall_field.distance.cap_m))
    with pytest.raises(TerrainError, match=r"`obstacle_distance` must be 'points' or 'cells', got 'voxels'"):
        TraversabilityMap.from_terrain_map(wall_field, VehicleConfig(), obstacle_distance="voxels")


@settings(max_examples=50, deadline=None)
@given(x1=st.floats(0.5, 59.5), y1=st.floats(0.5, 39.5), x2=st.floats(0.5, 59.5), y2=st.floats(0.5, 39.5))
def test_a_valid_motion_has_valid_samples_everywhere(wall_field, x1, y1, x2, y2):
    """Whatever the readers accept, every point along it lies on a valid cell (the swept rule)."""
    layer = _offline_layer(wall_field)
    if layer.motion_valid((x1, y1), (x2, y2)):
        t = np.linspace(0, 1, 200)[:, None]
        pts = np.array([x1, y1]) + (np.array([x2, y2]) - np.array([x1, y1])) * t
        r, c, inside = layer.grid.index(pts)
        assert inside.all() and layer.valid[r, c].mean() > 0.97  # samples every half cell; thin corners aside


_LAYERS = {}


def _offline_layer(tmap):
    if "w" not in _LAYERS:
        _LAYERS["w"] = TraversabilityMap.from_terrain_map(tmap, VehicleConfig())
    return _LAYERS["w"]
