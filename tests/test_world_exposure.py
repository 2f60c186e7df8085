"""Exposure to observers: line of sight by ray casting through the true world."""

import numpy as np
import pytest

from ompl_tactical.config import ExposureConfig, config_from_dict
from ompl_tactical.errors import ConfigError
from ompl_tactical.world.exposure import ExposureMeter, place_observers


@pytest.fixture(scope="module")
def meter(builtin):
    world, _ = builtin
    return ExposureMeter(world, ExposureConfig())


def _building(world):
    return max((o for o in world.obstacles if o.kind == "building"), key=lambda o: min(o.half_extent[:2]))


def test_observers_are_seeded_and_in_the_open(builtin):
    world, _ = builtin
    a = place_observers(world, ExposureConfig(seed=3))
    b = place_observers(world, ExposureConfig(seed=3))
    c = place_observers(world, ExposureConfig(seed=4))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.shape == (50, 3)
    for ob in world.obstacles:
        gap = np.hypot(*(a[:, :2] - ob.center[:2]).T) - ob.footprint_radius()
        assert (gap >= 3.0 - 1e-9).all()
    np.testing.assert_allclose(a[:, 2] - world.relief.height(a[:, 0], a[:, 1]), 1.7)


def test_a_building_hides_what_is_behind_it(builtin, meter):
    world, _ = builtin
    b = _building(world)
    cx, cy, _ = b.center
    hx = min(b.half_extent[:2])
    ground = world.relief.height
    c, s = np.cos(b.yaw), np.sin(b.yaw)
    axis = np.array([c, s])  # the building's local x axis
    eye_xy = np.array([cx, cy]) - axis * (b.half_extent[0] + 6.0)
    behind_xy = np.array([cx, cy]) + axis * (b.half_extent[0] + 3.0)
    beside_xy = eye_xy - axis * 10.0  # farther from the building, in the open
    one = ExposureMeter(world, ExposureConfig(observers=1))
    one.observers = np.array([[*eye_xy, ground(*eye_xy) + 1.7]])
    tgt = np.array([[*behind_xy, ground(*behind_xy) + 1.0], [*beside_xy, ground(*beside_xy) + 1.0]])
    assert hx > 1.0
    np.testing.assert_array_equal(one.seen_by(tgt), [0, 1])


def test_path_exposure_is_a_share_and_a_mean(meter, builtin):
    world, _ = builtin
    x = np.linspace(100, 300, 201)
    path = np.column_stack([x, np.full_like(x, 250.0), world.relief.height(x, np.full_like(x, 250.0))])
    e = meter(path)
    assert 0.0 <= e.share <= 1.0
    assert e.mean_observers >= e.share  # every seen sample counts at least one observer
    far = ExposureMeter(world, ExposureConfig(range_m=1.0))(path)  # nobody within a metre
    assert far.share == 0.0 and far.mean_observers == 0.0
    d = e.as_dict()
    assert set(d) == {"exposure_share", "exposure_mean_observers"}


def test_exposure_config_is_validated():
    with pytest.raises(ConfigError, match=r"`exposure\.observers` must be an integer >= 1"):
        config_from_dict({"exposure": {"observers": 0}})
    with pytest.raises(ConfigError, match=r"`exposure\.range_m` must be > 0"):
        config_from_dict({"exposure": {"range_m": -5}})
