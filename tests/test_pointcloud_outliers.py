"""Outliers (``pointcloud/outliers.py``) and the map-size guard they trip: refused with the
numbers before anything is allocated, with the far points named and a way to drop them."""

import numpy as np
import pytest

from ompl_tactical.errors import MapSizeError, TacticalError
from ompl_tactical.pointcloud import prepare_cloud
from ompl_tactical.pointcloud.outliers import (
    describe_far_points,
    drop_outliers,
    far_points,
    outlier_mask,
)
from ompl_tactical.terrain import build_terrain_map, segment_cloud
from ompl_tactical.terrain.grid import MAX_GRID_CELLS, Grid


def _flat_with_outlier(n=20000, far=(1e6, 1e6, 0.0)):
    r = np.random.default_rng(0)
    xy = r.uniform(0, 100, (n, 2))
    pts = np.column_stack([xy, 0.02 * xy[:, 0] + r.normal(0, 0.02, n)])
    return np.vstack([pts, far])


def test_grid_refuses_before_allocating():
    with pytest.raises(MapSizeError, match=r"a grid of 1 m cells over 1,000,000 m x 1,000,000 m would need "
                                           r"1,000,002,000,001 cells \(at most 100,000,000\)"):
        Grid.covering(np.array([[0.0, 0.0], [1e6, 1e6]]), 1.0)
    assert isinstance(MapSizeError("x"), MemoryError) and isinstance(MapSizeError("x"), TacticalError)
    side = int(np.sqrt(MAX_GRID_CELLS)) - 2
    assert Grid.covering(np.array([[0.0, 0.0], [side, side]]), 1.0).size <= MAX_GRID_CELLS


def test_a_far_outlier_is_named_with_the_remedy():
    cloud = prepare_cloud(_flat_with_outlier(), source="flat.npy")
    assert far_points(cloud.points).sum() == 1
    with pytest.raises(MapSizeError, match=r"^flat\.npy: a grid of .* \(at most 100,000,000\); 1 point of 20,001 lies far from the "
                                           r"rest \(the others span 100 m x 100 m; e\.g\. \(1e\+06, 1e\+06, 0\) "
                                           r"in the file's frame\): drop them with --drop-outliers"):
        segment_cloud(cloud)
    with pytest.raises(MapSizeError, match=r"flat\.npy: .* 1 point of 20,001 lies far"):
        build_terrain_map(cloud, np.zeros(len(cloud), np.int8))


def test_without_far_points_the_hint_is_the_cell_size():
    pts = _flat_with_outlier()[:-1]
    cloud = prepare_cloud(pts, source="flat.npy")
    assert describe_far_points(cloud) == ""
    from ompl_tactical.config import TacticalConfig, config_from_dict

    tiny = config_from_dict({"terrain": {"cell_size_m": 0.005}})
    assert isinstance(tiny, TacticalConfig)
    with pytest.raises(MapSizeError, match=r"flat\.npy: a grid of 0\.005 m cells .*; use larger cells or crop"):
        build_terrain_map(cloud, np.zeros(len(cloud), np.int8), tiny)


def test_drop_outliers_keeps_the_rest_and_says_so():
    cloud = prepare_cloud(_flat_with_outlier(), labels=np.zeros(20001, np.int8), source="flat.npy")
    out = outlier_mask(cloud)
    assert out[-1] and out.mean() < 0.02
    kept = drop_outliers(cloud)
    assert len(kept) == len(cloud) - out.sum() and kept.labels is not None and len(kept.labels) == len(kept)
    assert "far from the rest" in kept.notes[-1] and "statistical outlier removal" in kept.notes[-1]
    assert (segment_cloud(kept) == 0).mean() > 0.99


def test_cli_drop_outliers(tmp_path, capsys):
    from ompl_tactical.cli.main import main
    from ompl_tactical.pointcloud import read_cloud

    np.save(tmp_path / "c.npy", _flat_with_outlier())
    assert main(["segment", str(tmp_path / "c.npy"), "--out", str(tmp_path / "s.ply")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--drop-outliers" in err
    assert not (tmp_path / "s.ply").exists()
    assert main(["segment", str(tmp_path / "c.npy"), "--out", str(tmp_path / "s.ply"), "--drop-outliers"]) == 0
    lab = read_cloud(tmp_path / "s.ply").labels
    assert len(lab) == 20001 and lab[-1] == 1  # every input point written, in order; the outlier an obstacle
    assert main(["terrain", str(tmp_path / "c.npy"), "--out", str(tmp_path / "t"), "--drop-outliers"]) == 0
    assert "dropped" in capsys.readouterr().out
