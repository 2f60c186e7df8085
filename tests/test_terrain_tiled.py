"""`terrain --tile-m`: a LAS/LAZ survey read in chunks and segmented tile by tile with a halo."""
from pathlib import Path

import numpy as np
import pytest

from ompl_tactical.cli.main import main
from ompl_tactical.pointcloud import read_cloud, write_cloud
from ompl_tactical.pointcloud.readers import las_chunks
from ompl_tactical.world.airborne import airborne_scene

AUTZEN = Path(__file__).resolve().parents[2] / "shared" / "data" / "autzen_trim.las"


@pytest.fixture(scope="module")
def city_las(tmp_path_factory):
    return write_cloud(tmp_path_factory.mktemp("tiled") / "city.las", airborne_scene("city", seed=2, size_m=150.0))


@pytest.fixture(scope="module")
def whole_map(tmp_path_factory, city_las):
    """The saved map of the whole cloud, for the tiled ones to be compared with."""
    out = tmp_path_factory.mktemp("whole") / "map"
    assert main(["terrain", str(city_las), "--out", str(out)]) == 0
    return out


def _arrays(directory: Path) -> dict[str, np.ndarray]:
    return {f.stem: np.load(f) for f in sorted((directory / "arrays").glob("*.npy"))}


def test_las_chunks_give_read_clouds_coordinates(city_las):
    """The chunks, put together, are the native coordinates read_cloud starts from, bit for bit."""
    header, chunks = las_chunks(city_las, chunk_points=7_000)
    parts = list(chunks)
    assert len(parts) > 1 and all(len(p) <= 7_000 for p in parts)
    cloud = read_cloud(city_las)
    assert np.array_equal(np.concatenate(parts) - cloud.offset, cloud.points)  # metres here: unit scale 1
    assert int(header.point_count) == len(cloud)


def test_one_tile_is_the_whole_cloud_map_array_for_array(tmp_path, city_las, whole_map):
    assert main(["terrain", str(city_las), "--out", str(tmp_path / "tiled"), "--tile-m", "5000"]) == 0
    whole, tiled = _arrays(whole_map), _arrays(tmp_path / "tiled")
    assert whole.keys() == tiled.keys()
    for key in whole:
        assert np.array_equal(whole[key], tiled[key], equal_nan=whole[key].dtype.kind == "f"), key
    assert not (tmp_path / "tiled" / ".tiles").exists()  # the tiles' points are not left behind


def test_tiles_segment_pieces_and_agree_with_the_whole_cloud(tmp_path, city_las, whole_map, monkeypatch):
    """Four tiles of 100 m with a 30 m halo: no segmentation sees the whole cloud, every point
    lands in exactly one core, and the map differs from the whole cloud's on few cells."""
    from ompl_tactical.terrain import segmentation

    sizes = []
    real = segmentation.WholeMapSegmenter.segment

    def counted(self, cloud, rng):
        sizes.append(len(cloud))
        return real(self, cloud, rng)

    monkeypatch.setattr(segmentation.WholeMapSegmenter, "segment", counted)
    from ompl_tactical.terrain import _grid_kernels

    summed = []
    real_sums = _grid_kernels.voxel_sums

    def summing(points, *args):
        summed.append(len(points))
        return real_sums(points, *args)

    monkeypatch.setattr(_grid_kernels, "voxel_sums", summing)
    n = len(read_cloud(city_las))
    assert main(["terrain", str(city_las), "--out", str(tmp_path / "tiled"), "--tile-m", "100",
                 "--halo-m", "30"]) == 0
    assert len(sizes) == 4 and max(sizes) < n < sum(sizes)
    assert len(summed) == 4 and sum(summed) == n  # each return summed into the map by one tile
    whole, parts = _arrays(whole_map), _arrays(tmp_path / "tiled")
    counts_whole, counts_tiled = whole["voxels.terrain_count"], parts["voxels.terrain_count"]
    assert counts_whole.shape == counts_tiled.shape
    # every return is counted in one core: the same cells hold returns (no return: unexplored or
    # void; which of the two follows the terrain returns, which the seams may move)
    assert np.array_equal(parts["voxels.unexplored"] | parts["voxels.void"],
                          whole["voxels.unexplored"] | whole["voxels.void"])
    assert (parts["voxels.occupied"] != whole["voxels.occupied"]).mean() < 0.01
    assert (counts_tiled != counts_whole).mean() < 0.01


@pytest.mark.parametrize("extra, message", [
    (["--ground-truth"], "--ground-truth needs the whole cloud"),
    (["--drop-outliers"], "--drop-outliers needs the whole cloud"),
    (["--tile-m", "0"], "`tile_m` must be > 0"),
    (["--tile-m", "2"], "under 4 cells"),
    (["--tile-m", "4", "--halo-m", "1"], "more than 1024: a larger --tile-m"),
    (["--tile-m", "10"], "`tile_m` = 10 m is under the halo (150 m): each tile would segment 961 times its own area"),
    (["--mode", "per-scan"], "needs scans and sensor poses"),
    (["--halo-m", "-1"], "`halo_m` must be >= 0 metres, got -1.0"),
])
def test_tiled_options_refused_by_name(tmp_path, city_las, capsys, extra, message):
    args = ["terrain", str(city_las), "--out", str(tmp_path / "out")]
    if "--tile-m" not in extra:
        args += ["--tile-m", "100"]
    assert main(args + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "out").exists()


def test_halo_without_tiles_and_tiles_of_the_builtin_world_refused(tmp_path, capsys):
    assert main(["terrain", "builtin", "--out", str(tmp_path / "a"), "--halo-m", "50"]) == 2
    assert "--halo-m goes with --tile-m" in capsys.readouterr().err
    assert main(["terrain", "builtin", "--out", str(tmp_path / "b"), "--tile-m", "100"]) == 2
    assert "built-in world" in capsys.readouterr().err


@pytest.mark.skipif(not AUTZEN.exists(), reason="../shared/data/autzen_trim.las is not beside the repository")
@pytest.mark.slow
def test_one_tile_of_a_recentred_survey_in_feet_is_the_whole_map(tmp_path):
    """autzen_trim.las: international feet, state-plane coordinates (recentred): the tiles'
    arithmetic is read_cloud's, so one tile gives the whole cloud's map bit for bit."""
    assert main(["terrain", str(AUTZEN), "--out", str(tmp_path / "whole")]) == 0
    assert main(["terrain", str(AUTZEN), "--out", str(tmp_path / "tiled"), "--tile-m", "2000"]) == 0
    whole, tiled = _arrays(tmp_path / "whole"), _arrays(tmp_path / "tiled")
    for key in whole:
        assert np.array_equal(whole[key], tiled[key], equal_nan=whole[key].dtype.kind == "f"), key


def test_a_truncated_survey_is_refused_in_one_line_and_leaves_nothing(tmp_path, city_las, capsys):
    cut = tmp_path / "cut.las"
    data = city_las.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert main(["terrain", str(cut), "--out", str(tmp_path / "out"), "--tile-m", "100", "--halo-m", "30"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(cut) in err[0], err
    assert not (tmp_path / "out").exists()


def test_a_tile_of_a_few_stray_returns_is_taken_as_obstacles_with_a_note(tmp_path, capsys):
    """Three returns alone in a corner tile give the segmenter no ground plane: that tile's
    returns are blocked and said so; the run does not fail for them."""
    from ompl_tactical.pointcloud import prepare_cloud

    city = airborne_scene("city", seed=2, size_m=150.0)
    stray = np.array([[290.0, 290.0, 1.0], [291.0, 290.5, 1.1], [290.5, 291.0, 0.9]])
    cloud = prepare_cloud(np.vstack([city.points, stray]), np.concatenate([city.labels, np.zeros(3, np.int8)]))
    las = write_cloud(tmp_path / "stray.las", cloud)
    assert main(["terrain", str(las), "--out", str(tmp_path / "out"), "--tile-m", "100", "--halo-m", "30"]) == 0
    out = capsys.readouterr().out
    assert "3 returns taken as obstacles, not segmented" in out, out
    counts = np.load(tmp_path / "out" / "arrays" / "voxels.terrain_count.npy")
    unexplored = np.load(tmp_path / "out" / "arrays" / "voxels.unexplored.npy")
    corner = (slice(-2, None), slice(-2, None))  # the stray returns' cells: seen, and no terrain in them
    assert counts[corner].sum() == 0 and not unexplored[corner].all()
    assert counts.sum() > 0.5 * len(city)  # the city's tiles were segmented


def test_a_header_whose_bounds_are_wrong_is_said_and_the_map_stays_right(tmp_path, city_las, whole_map, capsys):
    """The tiles are cut from the header's bounds; a header shrunk to a 10 m box (stale or
    tampered) puts every return in the one edge tile it clips to: said in a note, and the map is
    still the whole cloud's, array for array."""
    import struct

    data = bytearray(city_las.read_bytes())
    max_x, min_x, max_y, min_y = struct.unpack_from("<4d", data, 179)  # LAS 1.2+: max/min x, max/min y
    struct.pack_into("<4d", data, 179, min_x + 10.0, min_x, min_y + 10.0, min_y)
    bad = tmp_path / "shrunk.las"
    bad.write_bytes(bytes(data))
    assert main(["terrain", str(bad), "--out", str(tmp_path / "out"), "--tile-m", "100", "--halo-m", "30"]) == 0
    said = capsys.readouterr().out
    assert "m beyond the header's bounds (a stale or wrong header)" in said, said
    whole, tiled = _arrays(whole_map), _arrays(tmp_path / "out")
    for key in whole:
        assert np.array_equal(whole[key], tiled[key], equal_nan=whole[key].dtype.kind == "f"), key


def test_tiles_of_a_file_that_is_not_las_refused_by_name(tmp_path, capsys):
    xyz = tmp_path / "cloud.xyz"
    xyz.write_text("0 0 0\n1 0 0\n0 1 0\n")
    assert main(["terrain", str(xyz), "--out", str(tmp_path / "out"), "--tile-m", "100"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--tile-m reads LAS/LAZ files by tiles; {xyz} is not one" in err[0], err
    assert not (tmp_path / "out").exists()
