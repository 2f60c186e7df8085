import struct

import numpy as np
import pytest
from conftest import shared_file

from ompl_tactical.errors import (
    CloudContentError,
    CloudFileNotFoundError,
    CloudFormatError,
)
from ompl_tactical.pointcloud import parse_units, prepare_cloud, read_cloud, write_cloud
from ompl_tactical.pointcloud.cloud import PointCloud


def _ground(n=200, seed=0):
    r = np.random.default_rng(seed)
    xyz = np.column_stack([r.uniform(0, 20, n), r.uniform(0, 20, n), r.normal(0, 0.05, n)])
    labels = (r.random(n) < 0.3).astype(np.int8)
    return xyz, labels


@pytest.mark.parametrize("ext", [".ply", ".las", ".laz"])
def test_round_trip_with_labels(tmp_path, ext):
    xyz, labels = _ground()
    cloud = prepare_cloud(xyz, labels)
    path = write_cloud(tmp_path / f"c{ext}", cloud)
    back = read_cloud(path)
    np.testing.assert_allclose(back.points, xyz, atol=1e-3)
    np.testing.assert_array_equal(back.labels, labels)


def test_pcd_xyz_txt_csv_npy(tmp_path):
    xyz, labels = _ground()
    import open3d as o3d

    pc = o3d.t.geometry.PointCloud(o3d.core.Tensor(xyz))
    o3d.t.io.write_point_cloud(str(tmp_path / "c.pcd"), pc)
    np.savetxt(tmp_path / "c.xyz", xyz)
    np.savetxt(tmp_path / "c.txt", np.column_stack([xyz, np.ones(len(xyz))]))  # 4th column ignored
    np.savetxt(tmp_path / "c.csv", np.column_stack([xyz, labels]), delimiter=",", header="x,y,z,label",
               comments="")
    np.save(tmp_path / "c.npy", xyz)
    np.save(tmp_path / "l.npy", np.column_stack([xyz, labels]))
    for name in ("c.pcd", "c.xyz", "c.txt", "c.csv", "c.npy", "l.npy"):
        cloud = read_cloud(tmp_path / name)
        np.testing.assert_allclose(cloud.points, xyz, atol=1e-6, err_msg=name)
    assert read_cloud(tmp_path / "c.txt").labels is None
    np.testing.assert_array_equal(read_cloud(tmp_path / "c.csv").labels, labels)
    np.testing.assert_array_equal(read_cloud(tmp_path / "l.npy").labels, labels)


def test_missing_file(tmp_path):
    with pytest.raises(CloudFileNotFoundError, match=r"nope\.las: no such file"):
        read_cloud(tmp_path / "nope.las")


@pytest.mark.parametrize("name", ["run", "scan.las"])
def test_a_directory_is_not_read_as_a_cloud(tmp_path, name):
    (tmp_path / name).mkdir()  # e.g. a plan's --out given where a cloud or a saved map goes
    with pytest.raises(CloudFormatError, match=rf"{name.replace('.', '[.]')}: a directory, not a point-cloud "
                       r"file .*the --out directory of `terrain`, with a manifest\.json"):
        read_cloud(tmp_path / name)


def test_unknown_extension(tmp_path):
    (tmp_path / "c.obj").write_text("v 0 0 0\n")
    with pytest.raises(CloudFormatError, match=r"unknown point-cloud extension '\.obj'; expected one of"):
        read_cloud(tmp_path / "c.obj")


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("c.las", b"not a las file at all" * 10, r"not a LAS/LAZ file \(no LASF signature and 227-byte header\)"),
        ("c.laz", b"LASF" + b"\x00" * 50, r"not a LAS/LAZ file \(no LASF signature and 227-byte header\)"),
        ("c.ply", b"hello\n", r"not a PLY file"),
        ("c.ply", b"ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
                  b"property float z\nend_header\n1 2 3\n",
         r"truncated PLY: the header declares 5 vertices, the body has 1 rows"),
        ("c.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n",
         r"must have properties x, y, z; missing \[.y., .z.\]"),
        ("c.pcd", b"garbage", r"not a PCD file"),
        ("c.npy", b"\x93NUMPY garbage", r"cannot read as NPY"),
        ("c.xyz", b"1 2 3\n4 five 6\n", r"unreadable row"),
        ("c.csv", b"\x00\xff\xfe\x00binary", r"not a text point cloud|unreadable row"),
    ],
)
def test_corrupt_files(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(CloudFormatError, match=message):
        read_cloud(path)


def test_truncated_las(tmp_path):
    xyz, labels = _ground(500)
    path = write_cloud(tmp_path / "c.las", prepare_cloud(xyz, labels))
    data = path.read_bytes()
    cut = tmp_path / "cut.las"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(CloudFormatError, match=r"cut\.las: truncated LAS: the header declares 500 points of "
                                               r"\d+ bytes \(\d+ bytes\) but \d+ bytes follow the header"):
        read_cloud(cut)


def test_empty_clouds(tmp_path):
    (tmp_path / "e.xyz").write_text("# only a comment\n")
    with pytest.raises(CloudContentError, match=r"the cloud is empty \(0 points\)"):
        read_cloud(tmp_path / "e.xyz")
    np.save(tmp_path / "e.npy", np.zeros((0, 3)))
    with pytest.raises(CloudContentError, match=r"the cloud is empty"):
        read_cloud(tmp_path / "e.npy")


def test_nan_rows_dropped_with_count(tmp_path):
    xyz, _ = _ground(100)
    xyz[[3, 10, 50], 1] = np.nan
    xyz[7, 2] = np.inf
    np.save(tmp_path / "n.npy", xyz)
    cloud = read_cloud(tmp_path / "n.npy")
    assert len(cloud) == 96
    assert any("dropped 4 points with NaN or infinite coordinates" in n for n in cloud.notes)


def test_all_nan_is_an_error():
    with pytest.raises(CloudContentError, match=r"all 5 points have NaN or infinite coordinates"):
        prepare_cloud(np.full((5, 3), np.nan))


@pytest.mark.parametrize(
    "xyz, message",
    [
        (np.array([[1.0, 2.0, 3.0]]), r"1 point\(s\) is too few"),
        (np.array([[1.0, 2.0, 3.0], [2.0, 2.0, 3.0]]), r"2 point\(s\) is too few"),
        (np.ones((10, 3)), r"all 10 points are identical"),
        (np.column_stack([np.arange(10.0), 2 * np.arange(10.0), np.zeros(10)]), r"collinear"),
        (np.column_stack([np.arange(20.0) % 5, np.zeros(20), np.arange(20.0) // 5]), r"vertical plane"),
    ],
)
def test_degenerate_geometry(xyz, message):
    with pytest.raises(CloudContentError, match=message):
        prepare_cloud(xyz)


def test_flat_ground_is_fine():
    xyz = np.column_stack([np.arange(20.0) % 5, np.arange(20.0) // 5, np.zeros(20)])
    assert len(prepare_cloud(xyz)) == 20


def test_recentring_keeps_offset_and_precision(tmp_path):
    xyz, labels = _ground()
    far = xyz + [1.6e6, 1.45e6, 7000.0]
    cloud = prepare_cloud(far, labels, unit_scale=0.3048)
    assert np.abs(cloud.points).max() < 100
    assert any("recentred" in n for n in cloud.notes)
    np.testing.assert_allclose(cloud.to_native(), far, atol=1e-6)
    out = write_cloud(tmp_path / "far.las", cloud)
    back = read_cloud(out, units="ft")
    np.testing.assert_allclose(back.to_native(), far, atol=2e-3)


def test_parse_units():
    assert parse_units("ft") == 0.3048
    assert parse_units("us-ft") == pytest.approx(1200 / 3937)
    assert parse_units("0.5") == 0.5
    with pytest.raises(CloudFormatError, match=r"`units` must be one of"):
        parse_units("furlong")
    with pytest.raises(CloudFormatError, match=r"between 0.001 and 10000 metres per unit \(1 mm .. 10 km\), got '-2'"):
        parse_units("-2")


def test_shared_las_units_and_labels():
    cloud = read_cloud(shared_file("4_6_crop.las"))
    assert cloud.unit_scale == pytest.approx(1200 / 3937)
    assert any("GeoTIFF key 3076 = EPSG 9003" in n for n in cloud.notes)
    assert int((cloud.labels == 0).sum()) == 9003
    extent = cloud.points.max(axis=0) - cloud.points.min(axis=0)
    assert extent[0] == pytest.approx(200 * 1200 / 3937, rel=0.01)
    autzen = read_cloud(shared_file("autzen_trim.las"))
    assert autzen.unit_scale == 0.3048
    assert any('WKT UNIT["foot",0.3048]' in n for n in autzen.notes)
    ext = autzen.points.max(axis=0) - autzen.points.min(axis=0)
    assert ext[0] == pytest.approx(359, abs=2) and ext[1] == pytest.approx(172, abs=2)
    overridden = read_cloud(shared_file("4_6_crop.las"), units="m")
    assert overridden.unit_scale == 1.0 and any("--units" in n for n in overridden.notes)


def test_atomic_write_leaves_nothing_on_failure(tmp_path, monkeypatch):
    from ompl_tactical.pointcloud import writers

    xyz, labels = _ground()
    cloud = prepare_cloud(xyz, labels)

    def boom(path, *a, **k):
        path.write_bytes(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(writers, "_write_las", boom)
    with pytest.raises(OSError, match="disk full"):
        write_cloud(tmp_path / "out.las", cloud)
    assert list(tmp_path.iterdir()) == []


def test_las_write_on_a_full_disk_is_an_output_error(tmp_path, monkeypatch):
    """ENOSPC from laspy's write: the library's OutputError naming the file, nothing left."""
    import errno

    import laspy

    from ompl_tactical.errors import OutputError

    cloud = prepare_cloud(*_ground())
    real = laspy.LasData.write

    def full_disk(self, destination, *a, **k):
        real(self, destination, *a, **k)  # a partial file on disk, then the failure
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(laspy.LasData, "write", full_disk)
    with pytest.raises(OutputError, match=r"out\.las: could not be written \(No space left on device\); "
                                          r"nothing was left behind"):
        write_cloud(tmp_path / "out.las", cloud)
    assert list(tmp_path.iterdir()) == []


def test_ply_write_cut_short_is_caught(tmp_path, monkeypatch):
    """Open3D reports success for a PLY the disk cut short: the size against the header tells."""
    import open3d as o3d

    from ompl_tactical.errors import OutputError

    cloud = prepare_cloud(*_ground())
    real = o3d.t.io.write_point_cloud

    def cut_short(path, pc, *a, **k):
        ok = real(path, pc, *a, **k)
        with open(path, "r+b") as f:
            f.truncate(f.seek(0, 2) // 2)
        return ok

    monkeypatch.setattr(o3d.t.io, "write_point_cloud", cut_short)
    with pytest.raises(OutputError, match=r"out\.ply: written incompletely \(\d+ of \d+ bytes"):
        write_cloud(tmp_path / "out.ply", cloud)
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(o3d.t.io, "write_point_cloud", lambda *a, **k: False)
    with pytest.raises(OutputError, match=r"out\.ply: Open3D could not write the file"):
        write_cloud(tmp_path / "out.ply", cloud)
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(o3d.t.io, "write_point_cloud", real)
    assert read_cloud(write_cloud(tmp_path / "out.ply", cloud)).points.shape == cloud.points.shape


def test_pointcloud_validates_shapes():
    with pytest.raises(CloudContentError, match=r"`points` must have shape \(N, 3\)"):
        PointCloud(points=np.zeros((4, 2)))
    with pytest.raises(CloudContentError, match=r"`labels` must have 4 entries, got 3"):
        PointCloud(points=np.zeros((4, 3)), labels=np.zeros(3))


def test_truncated_binary_ply(tmp_path):
    xyz, labels = _ground(300)
    path = write_cloud(tmp_path / "c.ply", prepare_cloud(xyz, labels))
    data = path.read_bytes()
    cut = tmp_path / "cut.ply"
    cut.write_bytes(data[: len(data) - 100])
    with pytest.raises(CloudFormatError, match=r"cut\.ply: truncated PLY: the header declares 300 vertices"):
        read_cloud(cut)


def _las_with_wkt_unit(tmp_path, name, value):
    import laspy

    pts = np.random.default_rng(0).uniform(0, 50, (500, 3))
    cloud = prepare_cloud(pts, np.zeros(500, np.int8))
    path = write_cloud(tmp_path / f"{name}.las", cloud)
    las = laspy.read(str(path))
    wkt = f'PROJCS["test",GEOGCS["g",UNIT["degree",0.0174532925199433]],UNIT["{name}",{value}]]'
    las.header.vlrs.append(laspy.vlrs.known.WktCoordinateSystemVlr(wkt))
    las.write(str(path))
    return path


def test_odd_declared_units(tmp_path):
    furlong = read_cloud(_las_with_wkt_unit(tmp_path, "furlong", 201.168))  # odd, but a length
    assert furlong.unit_scale == pytest.approx(201.168)
    assert any("furlong" in n for n in furlong.notes)
    bad = _las_with_wkt_unit(tmp_path, "nothing", 0.0)
    with pytest.raises(CloudFormatError, match=r"nothing\.las: the file declares a linear unit of 0 m .* pass --units"):
        read_cloud(bad)
    fixed = read_cloud(bad, units="ft")  # the override wins
    assert fixed.unit_scale == pytest.approx(0.3048)


def test_odd_las_scales(tmp_path):
    pts = np.random.default_rng(0).uniform(0, 50, (500, 3))
    path = write_cloud(tmp_path / "s.las", prepare_cloud(pts, np.zeros(500, np.int8)))
    raw = bytearray(path.read_bytes())
    # LAS 1.2 header: x, y, z scale factors are doubles at byte offsets 131, 139, 147
    coarse = raw.copy()
    for off in (131, 139, 147):
        coarse[off:off + 8] = struct.pack("<d", 0.5)
    (tmp_path / "coarse.las").write_bytes(bytes(coarse))
    cloud = read_cloud(tmp_path / "coarse.las")
    assert any("quantise coordinates to 0.5 m" in n for n in cloud.notes)
    zero = raw.copy()
    zero[131:139] = struct.pack("<d", 0.0)
    (tmp_path / "zero.las").write_bytes(bytes(zero))
    with pytest.raises(CloudFormatError, match=r"zero\.las: the LAS header's scale factors \[0\.0, .* must be finite and > 0"):
        read_cloud(tmp_path / "zero.las")


def test_truncated_laz(tmp_path):
    pts = np.random.default_rng(0).uniform(0, 50, (3000, 3))
    path = write_cloud(tmp_path / "c.laz", prepare_cloud(pts, np.zeros(3000, np.int8)))
    data = path.read_bytes()
    (tmp_path / "cut.laz").write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(CloudFormatError, match=r"cut\.laz: the LAZ chunk table offset \d+ lies outside the "
                                              r"file's compressed points \[341, \d+\] \(truncated or corrupt\)"):
        read_cloud(tmp_path / "cut.laz")
    garbage = bytearray(data)
    garbage[len(data) // 2:] = bytes(len(data) - len(data) // 2)  # zeroed chunks
    (tmp_path / "zeroed.laz").write_bytes(bytes(garbage))
    with pytest.raises(CloudFormatError, match=r"zeroed\.laz: (cannot read as LAS/LAZ|the LAZ chunk table)"):
        read_cloud(tmp_path / "zeroed.laz")
    # regressions found by the fuzz test: a chunk table offset pointing into the points (lazrs
    # aborted on the allocation), a table cut short by 8 bytes (lazrs crashed)
    import struct

    hdr_offset = struct.unpack_from("<I", data, 96)[0]
    table = struct.unpack_from("<q", data, hdr_offset)[0]
    wrong = bytearray(data)
    wrong[hdr_offset:hdr_offset + 8] = struct.pack("<q", hdr_offset + 100)
    (tmp_path / "wrong.laz").write_bytes(bytes(wrong))
    with pytest.raises(CloudFormatError, match=r"wrong\.laz: the LAZ chunk table \(version \d+, \d+ chunks\) does "
                                              r"not fit 3000 points in chunks of 50000 \(corrupt\)"):
        read_cloud(tmp_path / "wrong.laz")
    (tmp_path / "short.laz").write_bytes(data[:-8])
    with pytest.raises(CloudFormatError, match=r"short\.laz: the LAZ chunk table offset"):
        read_cloud(tmp_path / "short.laz")
    assert table > hdr_offset


def test_hostile_las_headers_are_refused_fast(tmp_path):
    """Regression: a VLR count of 0xFFFFFFFF made laspy loop with memory growing, and LASF
    followed by random bytes hung; the header is now checked against the file first."""
    import struct
    import time

    src = shared_file("4_6_crop.las")
    b = bytearray(src.read_bytes())
    b[100:104] = struct.pack("<I", 0xFFFFFFFF)
    (tmp_path / "vlr.las").write_bytes(bytes(b))
    (tmp_path / "rand.las").write_bytes(b"LASF" + np.random.default_rng(0).bytes(400))
    short = bytearray(src.read_bytes())[: len(b) // 2]
    (tmp_path / "half.las").write_bytes(bytes(short))
    cases = {"vlr.las": r"declares 4294967295 VLRs, but only \d+ fit before the point data",
             "rand.las": r"LAS version \d+\.\d+ is not 1\.0-1\.4",
             "half.las": r"truncated LAS: the header declares \d+ points of \d+ bytes"}
    for name, message in cases.items():
        t0 = time.perf_counter()
        with pytest.raises(CloudFormatError, match=message):
            read_cloud(tmp_path / name)
        assert time.perf_counter() - t0 < 2.0



def test_hostile_pcd_headers_are_refused_fast(tmp_path):
    """Regression: 'FIELDS x y z' over 5,000 random bytes made Open3D allocate 24 GB."""
    import open3d as o3d

    (tmp_path / "rand.pcd").write_bytes(b"FIELDS x y z\n" + np.random.default_rng(0).bytes(5000))
    with pytest.raises(CloudFormatError, match=r"rand\.pcd: PCD header line 2 .* does not start with one of"):
        read_cloud(tmp_path / "rand.pcd")
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.random.default_rng(1).uniform(0, 9, (300, 3))))
    o3d.io.write_point_cloud(str(tmp_path / "ok.pcd"), pc)  # binary
    assert len(read_cloud(tmp_path / "ok.pcd")) == 300
    data = (tmp_path / "ok.pcd").read_bytes()
    (tmp_path / "cut.pcd").write_bytes(data[: len(data) - 400])
    with pytest.raises(CloudFormatError, match=r"truncated PCD: the header declares 300 points of 12 bytes"):
        read_cloud(tmp_path / "cut.pcd")
    lie = data.replace(b"POINTS 300", b"POINTS 999999999")
    (tmp_path / "lie.pcd").write_bytes(lie)
    with pytest.raises(CloudFormatError, match=r"PCD POINTS 999999999 is not WIDTH x HEIGHT = 300"):
        read_cloud(tmp_path / "lie.pcd")
    huge = data.replace(b"WIDTH 300", b"WIDTH 2000000000").replace(b"POINTS 300", b"POINTS 2000000000")
    (tmp_path / "huge.pcd").write_bytes(huge)
    with pytest.raises(CloudFormatError, match=r"truncated PCD: the header declares 2000000000 points"):
        read_cloud(tmp_path / "huge.pcd")


def test_units_bounds_and_bad_arguments(tmp_path):
    """--units outside 1 mm .. 10 km per unit is refused up front with the range; read_cloud(None)
    and a negative PLY vertex count give the library's error, naming what was wrong."""
    from ompl_tactical.pointcloud import parse_units

    assert parse_units("ft") == pytest.approx(0.3048) and parse_units("0.5") == 0.5
    for bad in ("1e6", "1e-9", "0", "-1", "nan"):
        with pytest.raises(CloudFormatError, match=r"`units` must be between 0.001 and 10000 metres per unit"):
            parse_units(bad)
    with pytest.raises(CloudFormatError, match=r"`path` must be a file path, got None"):
        read_cloud(None)
    (tmp_path / "neg.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex -5\nproperty float x\n"
                                       b"property float y\nproperty float z\nend_header\n1 2 3\n")
    with pytest.raises(CloudFormatError, match=r"neg\.ply: PLY `element vertex` count must be an integer >= 0, "
                                               r"got '-5'"):
        read_cloud(tmp_path / "neg.ply")


def _las_bytes_with(offset_fmt_values):
    import struct

    b = bytearray(shared_file("4_6_crop.las").read_bytes())
    for offset, fmt, value in offset_fmt_values:
        struct.pack_into(fmt, b, offset, value)
    return bytes(b)


@pytest.mark.parametrize(
    "patch, message",
    [
        ([(24, "<B", 2)], r"LAS version 2\.\d is not 1\.0-1\.4"),
        ([(94, "<H", 100)], r"LAS header size 100 bytes is not valid"),
        ([(96, "<I", 10 ** 9)], r"LAS point data offset 1000000000 lies outside"),
        ([(104, "<B", 17)], r"LAS point data format 17 is not 0-10"),
        ([(105, "<H", 4)], r"LAS point records of 4 bytes are shorter than format \d+'s \d+"),
    ],
)
def test_las_header_fields_are_named(tmp_path, patch, message):
    (tmp_path / "p.las").write_bytes(_las_bytes_with(patch))
    with pytest.raises(CloudFormatError, match=r"p\.las: " + message):
        read_cloud(tmp_path / "p.las")


def test_las_vlr_running_past_the_points_is_named(tmp_path):
    import struct

    b = bytearray(shared_file("4_6_crop.las").read_bytes())
    hsize = struct.unpack_from("<H", b, 94)[0]
    struct.pack_into("<H", b, hsize + 20, 60000)  # the first VLR claims 60 kB of payload
    (tmp_path / "v.las").write_bytes(bytes(b))
    with pytest.raises(CloudFormatError, match=r"v\.las: LAS VLR 0 ends at byte \d+, past the point data at \d+"):
        read_cloud(tmp_path / "v.las")


@pytest.mark.parametrize(
    "old, new, message",
    [
        (b"SIZE 4 4 4", b"SIZE 4 4", r"PCD SIZE must give one of \['1', '2', '4', '8'\] per field \(3\)"),
        (b"TYPE F F F", b"TYPE F F Q", r"PCD TYPE must give one of \['F', 'I', 'U'\] per field \(3\)"),
        (b"COUNT 1 1 1", b"COUNT 1 0 1", r"PCD COUNT must give an integer >= 1 per field \(3\)"),
        (b"WIDTH 300", b"WIDTH many", r"PCD WIDTH must be one integer >= 0, got \['many'\]"),
        (b"FIELDS x y z", b"FIELDS x y w", r"PCD FIELDS must include x, y, z, got \['x', 'y', 'w'\]"),
        (b"DATA binary", b"DATA zipped", r"PCD DATA must be ascii, binary or binary_compressed, got 'zipped'"),
        (b"DATA binary\n", b"", r"PCD header has no DATA line"),
    ],
)
def test_pcd_header_fields_are_named(tmp_path, old, new, message):
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.random.default_rng(1).uniform(0, 9, (300, 3))))
    o3d.io.write_point_cloud(str(tmp_path / "ok.pcd"), pc)
    data = (tmp_path / "ok.pcd").read_bytes()
    assert old in data
    cut = data[: data.index(old)] + new if new == b"" else data.replace(old, new)
    (tmp_path / "p.pcd").write_bytes(cut)
    with pytest.raises(CloudFormatError, match=r"p\.pcd: " + message):
        read_cloud(tmp_path / "p.pcd")


@pytest.mark.slow
def test_las_is_read_in_chunks_within_a_memory_bound(tmp_path):
    """Reading a LAZ file holds the cloud's own arrays (x, y, z float64, the class and the
    label: 26 bytes a point) plus at most 64 MB: laspy decodes one chunk at a time straight
    into them, and the points are recentred and scaled in place (traced allocations)."""
    import tracemalloc

    from ompl_tactical.world.airborne import airborne_scene

    path = write_cloud(tmp_path / "t.laz", airborne_scene("flat", seed=2, size_m=450.0, density_per_m2=10.0))
    tracemalloc.start()
    try:
        cloud = read_cloud(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    n = len(cloud)
    assert n > 2_000_000 and cloud.labels is not None
    assert peak <= 26 * n + 64e6, (peak / 1e6, 26 * n / 1e6)


def test_prepare_cloud_leaves_the_callers_array_unless_in_place():
    rng = np.random.default_rng(1)
    xyz = rng.uniform(0, 100, (1000, 3)) + [5e5, 4e6, 10]
    before = xyz.copy()
    c = prepare_cloud(xyz, unit_scale=0.3048)
    assert np.array_equal(xyz, before) and c.points is not xyz
    own = xyz.copy()
    d = prepare_cloud(own, unit_scale=0.3048, in_place=True)
    assert d.points is own and np.array_equal(d.points, c.points)  # the same numbers, no second array


@pytest.mark.parametrize("offset", [0.0, 5e5])
def test_one_pass_moments_agree_with_numpy(monkeypatch, offset):
    """Large clouds get their bounds and second moments from one numba pass: the bounds exactly
    numpy's, the covariance numpy's to rounding (also 5e5 m from the origin, as UTM puts it),
    the same cloud out of ``prepare_cloud`` either way, non-finite rows dropped alike."""
    from ompl_tactical.pointcloud import readers

    rng = np.random.default_rng(3)
    xyz = rng.uniform(0, 300, (250_000, 3)) * [1, 1, 0.1] + offset
    xyz[rng.choice(len(xyz), 40, replace=False), rng.integers(0, 3, 40)] = np.nan
    xyz[7, 2] = np.inf
    labels = rng.integers(0, 2, len(xyz)).astype(np.int8)
    monkeypatch.setattr(readers, "MOMENTS_KERNEL_POINTS", 200_000)
    kernel = readers.prepare_cloud(xyz, labels)
    monkeypatch.setattr(readers, "MOMENTS_KERNEL_POINTS", 10**9)
    plain = readers.prepare_cloud(xyz, labels)
    np.testing.assert_array_equal(kernel.points, plain.points)
    np.testing.assert_array_equal(kernel.labels, plain.labels)
    assert kernel.notes == plain.notes and any("dropped 41 points" in n for n in kernel.notes)
    finite = xyz[np.isfinite(xyz).all(axis=1)]
    monkeypatch.setattr(readers, "MOMENTS_KERNEL_POINTS", 1)
    bad, lo, hi, total, cross = readers._moments(finite)
    monkeypatch.setattr(readers, "MOMENTS_KERNEL_POINTS", 10**9)
    _, lo2, hi2, total2, cross2 = readers._moments(finite)
    np.testing.assert_array_equal(lo, lo2)
    np.testing.assert_array_equal(hi, hi2)
    cov = cross / len(finite) - np.outer(total, total) / len(finite) ** 2
    cov2 = cross2 / len(finite) - np.outer(total2, total2) / len(finite) ** 2
    np.testing.assert_allclose(cov, cov2, rtol=1e-9)
    np.testing.assert_allclose(cov, np.cov(finite.T, bias=True), rtol=1e-9)


@pytest.mark.parametrize("shape, message", [("line", "collinear"), ("wall", "vertical plane"), ("far", "no position on Earth")])
def test_degenerate_large_clouds_are_refused(monkeypatch, shape, message):
    """The one-pass moments (large clouds) refuse what the numpy path does."""
    from ompl_tactical.pointcloud import readers

    monkeypatch.setattr(readers, "MOMENTS_KERNEL_POINTS", 200_000)
    rng = np.random.default_rng(0)
    t = rng.uniform(0, 100, 300_000)
    xyz = {"line": np.column_stack([t, 2 * t, 0.5 * t]),
           "wall": np.column_stack([t, 3 * t, rng.uniform(0, 10, len(t))]),
           "far": np.column_stack([t, t[::-1], np.where(np.arange(len(t)) == 5, 1e300, 0.0)])}[shape]
    with pytest.raises(CloudContentError, match=message):
        prepare_cloud(xyz + 4e6)


def test_a_turned_cloud_keeps_its_shape_labels_and_centroid():
    """`PointCloud.turned`: a rotation about Z through the centroid (counter-clockwise), the labels
    with their points; 90 deg takes +x to +y."""
    xyz, labels = _ground()
    cloud = PointCloud(points=xyz, labels=labels, source="g")
    turned = cloud.turned(90.0)
    c = xyz[:, :2].mean(axis=0)
    assert np.allclose(turned.points[:, :2].mean(axis=0), c)
    assert np.allclose(turned.points[:, 2], xyz[:, 2]) and np.array_equal(turned.labels, labels)
    assert np.allclose(turned.points[:, 0] - c[0], -(xyz[:, 1] - c[1]))
    assert np.allclose(turned.points[:, 1] - c[1], xyz[:, 0] - c[0])
    d0 = np.linalg.norm(xyz[1:] - xyz[:-1], axis=1)
    assert np.allclose(np.linalg.norm(cloud.turned(37.0).points[1:] - cloud.turned(37.0).points[:-1], axis=1), d0)
    assert turned.source == "g turned 90 deg"
