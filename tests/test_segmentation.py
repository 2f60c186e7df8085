import numpy as np
import pytest

from conftest import shared_file
from ompl_tactical.config import SegmentationConfig
from ompl_tactical.errors import SegmentationError
from ompl_tactical.pointcloud import prepare_cloud, read_cloud
from ompl_tactical.pointcloud.cloud import PointCloud
from ompl_tactical.terrain import segment_cloud, segmentation_scores


def test_builtin_world_whole_map_f1(builtin, builtin_segmented):
    _, cloud = builtin
    s = segmentation_scores(builtin_segmented, cloud.labels)
    assert s["terrain"]["f1"] >= 0.97, s
    assert s["obstacle"]["f1"] >= 0.97, s


def test_whole_map_beats_single_plane_on_the_world(builtin, builtin_segmented):
    _, cloud = builtin
    single = segment_cloud(cloud, mode="single-plane")
    s1 = segmentation_scores(single, cloud.labels)
    s2 = segmentation_scores(builtin_segmented, cloud.labels)
    assert s2["terrain"]["f1"] > s1["terrain"]["f1"] + 0.3


def test_per_scan_mode_runs_in_sensor_frames(builtin):
    _, cloud = builtin
    few = cloud.subset(cloud.scan_ids < 20)
    labels = segment_cloud(few, mode="per-scan")
    s = segmentation_scores(labels, few.labels)
    # one plane per 100 m scan: precise where it keeps a point, but misses hillsides
    assert s["terrain"]["precision"] > 0.95
    assert 0.2 < s["terrain"]["recall"] < 1.0


def test_per_scan_needs_poses():
    cloud = prepare_cloud(np.random.default_rng(0).uniform(0, 10, (100, 3)))
    with pytest.raises(SegmentationError, match=r"per-scan segmentation needs scan ids and sensor poses"):
        segment_cloud(cloud, mode="per-scan")


def test_segmentation_is_deterministic(builtin):
    _, cloud = builtin
    part = cloud.subset(cloud.scan_ids < 10)
    a = segment_cloud(part, seed=3)
    b = segment_cloud(part, seed=3)
    np.testing.assert_array_equal(a, b)


def _synthetic(kind: str, seed: int = 0):
    """Other relief and obstacle mixes than the built-in world's, scanned densely from above."""
    rng = np.random.default_rng(seed)
    n = 60000
    xy = rng.uniform(0, 120, (n, 2))
    if kind == "ridge":
        z = 6 * np.tanh((xy[:, 0] - 60) / 12) + 0.5 * np.sin(xy[:, 1] / 9)
    elif kind == "bowl":
        z = 0.004 * ((xy[:, 0] - 60) ** 2 + (xy[:, 1] - 60) ** 2)
    else:  # flat with noise
        z = rng.normal(0, 0.03, n)
    ground = np.column_stack([xy, z + rng.normal(0, 0.03, n)])

    def h(x, y):
        if kind == "ridge":
            return 6 * np.tanh((x - 60) / 12) + 0.5 * np.sin(y / 9)
        if kind == "bowl":
            return 0.004 * ((x - 60) ** 2 + (y - 60) ** 2)
        return 0.0

    obs = []
    for _ in range(25):  # boxes: buildings and rocks
        cx, cy = rng.uniform(10, 110, 2)
        hx, hy, hz = rng.uniform(0.5, 6, 3)
        m = 1500
        p = rng.uniform([cx - hx, cy - hy, 0.0], [cx + hx, cy + hy, 1.0], (m, 3))
        face = rng.integers(0, 5, m)
        p[face == 0, 0] = cx - hx
        p[face == 1, 0] = cx + hx
        p[face == 2, 1] = cy - hy
        p[face == 3, 1] = cy + hy
        base = h(p[:, 0], p[:, 1])
        p[:, 2] = np.where(face == 4, base + 2 * hz + 0.5, base + 0.35 + p[:, 2] * 2 * hz)
        obs.append(p)
    obs = np.vstack(obs)
    keep = np.ones(len(ground), bool)
    pts = np.vstack([ground[keep], obs])
    labels = np.r_[np.zeros(keep.sum()), np.ones(len(obs))].astype(np.int8)
    return PointCloud(points=pts, labels=labels)


@pytest.mark.parametrize("kind", ["flat", "ridge", "bowl"])
def test_defaults_hold_on_other_reliefs(kind):
    cloud = _synthetic(kind)
    s = segmentation_scores(segment_cloud(cloud), cloud.labels)
    assert s["terrain"]["f1"] >= 0.95, s
    assert s["obstacle"]["f1"] >= 0.95, s


def test_real_tile_scores_are_reported():
    cloud = read_cloud(shared_file("4_6_crop.las"))
    whole = segmentation_scores(segment_cloud(cloud), cloud.labels)
    single = segmentation_scores(segment_cloud(cloud, mode="single-plane"), cloud.labels)
    assert whole["terrain"]["f1"] > single["terrain"]["f1"]
    assert whole["obstacle"]["f1"] > single["obstacle"]["f1"]
    assert whole["terrain"]["f1"] >= 0.9


def test_unknown_mode():
    cloud = prepare_cloud(np.random.default_rng(0).uniform(0, 10, (100, 3)))
    with pytest.raises(SegmentationError, match=r"`mode` must be one of"):
        segment_cloud(cloud, SegmentationConfig(), mode="magic")


def test_scores_ignore_unlabelled():
    s = segmentation_scores(np.array([0, 0, 1, 1]), np.array([0, -1, 1, 0]))
    # known points: (pred 0, true 0), (1, 1), (1, 0)
    assert s["terrain"]["precision"] == 1.0 and s["terrain"]["recall"] == 0.5
    assert s["obstacle"]["precision"] == 0.5 and s["obstacle"]["recall"] == 1.0
    assert s["terrain"]["support"] == 2
