import dataclasses

import numpy as np
import pytest

from ompl_tactical.config import WorldConfig
from ompl_tactical.errors import ConfigError
from ompl_tactical.world import build_world, sense_world, survey_poses
from ompl_tactical.world.airborne import (
    airborne_scene,
    with_data_gaps,
    with_low_clusters,
)


def test_goal_is_offset_as_in_section_v():
    w = build_world()
    np.testing.assert_allclose(w.goal_xyz[:2] - w.start_xyz[:2], [376.0, 184.0])
    assert w.config.goal_radius_m == 5.0


def test_world_is_deterministic_and_seeded():
    a, b, c = build_world(WorldConfig(seed=3)), build_world(WorldConfig(seed=3)), build_world(WorldConfig(seed=4))
    np.testing.assert_array_equal(a.obstacle_vertices, b.obstacle_vertices)
    np.testing.assert_array_equal(a.terrain_vertices, b.terrain_vertices)
    assert a.obstacle_vertices.shape != c.obstacle_vertices.shape or \
        not np.array_equal(a.obstacle_vertices, c.obstacle_vertices)
    poses = survey_poses(a)[:3]
    p1, p2 = sense_world(a, poses), sense_world(b, poses)
    np.testing.assert_array_equal(p1.points, p2.points)
    np.testing.assert_array_equal(p1.labels, p2.labels)


def test_world_mix_and_relief():
    w = build_world()
    kinds = w.summary()["obstacles"]
    for k in ("trunk", "crown", "rock", "building", "wall"):
        assert kinds.get(k, 0) > 0, kinds
    x, y = np.meshgrid(np.linspace(0, 500, 251), np.linspace(0, 500, 251))
    slope = np.rad2deg(np.arccos(w.relief.normal(x, y)[..., 2]))
    assert slope.max() > 30.0  # some steep slopes
    assert np.median(slope) < 10.0  # mostly rolling
    # the start and the goal are clear of obstacles
    centres = np.array([o.center[:2] for o in w.obstacles])
    for p in (w.start_xyz[:2], w.goal_xyz[:2]):
        assert np.linalg.norm(centres - p, axis=1).min() > 10.0


def test_sensed_cloud_density_falls_with_range_and_keeps_labels(builtin):
    world, cloud = builtin
    assert 500_000 < len(cloud) < 5_000_000
    assert set(np.unique(cloud.labels).tolist()) == {0, 1}
    assert cloud.scan_poses.shape[1:] == (4, 4) and cloud.scan_ids.max() == len(cloud.scan_poses) - 1
    # points of scan 0: many more within 20 m of the sensor than in the 40-60 m ring (per area)
    sel = cloud.scan_ids == 0
    r = np.linalg.norm(cloud.points[sel, :2] - cloud.scan_poses[0][:2, 3], axis=1)
    near = (r < 20).sum() / (np.pi * 20 ** 2)
    far = ((r > 40) & (r < 60)).sum() / (np.pi * (60 ** 2 - 40 ** 2))
    assert near > 5 * far
    # ground-truth labels agree with the relief: terrain points lie on it
    t = cloud.labels == 0
    dz = cloud.points[t, 2] - world.relief.height(cloud.points[t, 0], cloud.points[t, 1])
    assert np.percentile(np.abs(dz), 99) < 0.3


def test_low_clusters_are_seeded_low_objects():
    """`with_low_clusters`: count x returns new returns, labelled objects, 3-15 m (the default)
    below the ground near them, within 4 m of a centre each; the same seed, the same returns;
    refused without labelled ground, with scans, or with a negative count."""
    base = airborne_scene("flat", seed=1, size_m=60.0)
    out = with_low_clusters(base, 5, seed=2, returns=20)
    n = len(base)
    assert len(out) == n + 100 and np.array_equal(out.points[:n], base.points)
    assert (out.labels[n:] == 1).all() and np.array_equal(out.labels[:n], base.labels)
    low = out.points[n:].reshape(5, 20, 3)
    assert (np.ptp(low[:, :, :2], axis=1) <= 8.0).all()
    assert (low[:, :, 2] < -2.0).all() and (low[:, :, 2] > -16.5).all()  # flat ground at ~0
    assert np.array_equal(with_low_clusters(base, 5, seed=2, returns=20).points, out.points)
    assert not np.array_equal(with_low_clusters(base, 5, seed=3, returns=20).points, out.points)
    with pytest.raises(ConfigError, match="no labelled ground"):
        with_low_clusters(dataclasses.replace(base, labels=None), 1)
    with pytest.raises(ConfigError, match="has scans"):
        with_low_clusters(dataclasses.replace(base, scan_ids=np.zeros(n, np.int32)), 1)
    with pytest.raises(ConfigError, match="`count` must be >= 0"):
        with_low_clusters(base, -1)


def test_data_gaps_are_seeded_discs_without_returns():
    """`with_data_gaps`: every return within a gap's radius of its centre goes, the others stay
    (labels with them); the same seed, the same gaps; a bad radius or count is refused."""
    base = airborne_scene("city", seed=1, size_m=80.0)
    out = with_data_gaps(base, 3, seed=4, radius_m=(6.0, 6.0))
    gone = len(base) - len(out)
    assert 0 < gone < 0.5 * len(base) and out.labels is not None and len(out.labels) == len(out)
    kept = {tuple(p) for p in out.points.round(6)}
    lost = np.array([p for p in base.points.round(6) if tuple(p) not in kept])
    assert len(lost) == gone
    # the lost returns form at most 3 patches (returns within 2 m joined), each at most a 12 m disc across
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(lost[:, :2]).query_pairs(2.0, output_type="ndarray")
    n, patch = connected_components(coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                                               shape=(len(lost), len(lost))), directed=False)
    assert n <= 3 and all(np.ptp(lost[patch == k, :2], axis=0).max() <= 12.0 for k in range(n))
    assert np.array_equal(with_data_gaps(base, 3, seed=4, radius_m=(6.0, 6.0)).points, out.points)
    with pytest.raises(ConfigError, match="`radius_m` 0 < low <= high"):
        with_data_gaps(base, 1, radius_m=(3.0, 1.0))
    with pytest.raises(ConfigError, match=r"`count` must be >= 0 and `radius_m` 0 < low <= high, got -1"):
        with_data_gaps(base, -1)
