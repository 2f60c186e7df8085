"""Georeferenced outputs: the output frame and CRS, GeoJSON, GPX and the GeoTIFF layers."""

import json
import warnings
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from conftest import shared_file

from ompl_tactical.errors import OutputError
from ompl_tactical.geo import (
    OutputFrame,
    Track,
    crs_of_las_header,
    path_feature_collection,
    write_layer_rasters,
    write_layers_geodata,
    write_mission_geodata,
)
from ompl_tactical.geo.vector import EXT_NS, GPX_NS
from ompl_tactical.planning import TacticalCost
from ompl_tactical.pointcloud import read_cloud
from ompl_tactical.terrain.grid import Grid
from ompl_tactical.terrain.traversability import TraversabilityMap

FT = 0.3048
#: UTM zone 10N, metres: a CRS PROJ knows by its EPSG code.
UTM10 = "EPSG:32610"


def _layer(shape=(30, 40), cell=2.0, origin=(-10.0, 4.0)):
    g = Grid(origin, cell, shape)
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    ground = 0.1 * xx + 0.05 * yy
    layer = TraversabilityMap.open_field(g, ground, 30.0, 20.0, bins=1)
    layer.known[:, : shape[1] // 2] = True  # the western half seen
    return layer


def test_frame_round_trip_and_units():
    f = OutputFrame([636590.0, 849217.0, 463.0], FT, None, "x.las")
    local = np.array([[-120.0, -40.0, 2.0], [140.0, -70.0, -3.0]])
    assert np.allclose(f.to_local(f.to_native(local)), local)
    assert np.allclose(f.to_native(local)[0, :2], np.array([-120, -40]) / FT + [636590, 849217])
    assert f.unit == "ft" and not f.is_local and OutputFrame().is_local and OutputFrame().unit == "m"


def test_no_crs_gives_geojson_without_crs_and_no_gpx(tmp_path):
    frame = OutputFrame()
    wp = np.array([[0.0, 0.0, 1.0], [10.0, 5.0, 1.5], [20.0, 5.0, 2.0]])
    written = write_mission_geodata(tmp_path, frame, "m1", wp)
    assert [p.name for p in written] == ["path.geojson"]
    gj = json.loads((tmp_path / "path.geojson").read_text())
    assert gj["crs"] is None and gj["features"][0]["geometry"]["coordinates"] == wp.tolist()
    assert gj["features"][0]["properties"]["frame"].startswith("local")


def test_geojson_holds_path_csv_numbers_and_the_epsg_crs(tmp_path):
    from ompl_tactical.cli._common import write_path_csv

    frame = OutputFrame([500000.0, 4.9e6, 100.0], 1.0, UTM10, "utm.las")
    rng = np.random.default_rng(3)
    wp = np.cumsum(rng.normal(0, 3, (50, 3)), axis=0)
    traj = Track(wp, np.linspace(0, 20, 50), np.abs(rng.normal(2, 0.5, 50)))
    write_mission_geodata(tmp_path, frame, "m5", wp, traj, {"mission": "m5"})
    write_path_csv(tmp_path / "path.csv", frame.to_native(wp))
    csv = np.loadtxt(tmp_path / "path.csv", delimiter=",", skiprows=1)
    gj = json.loads((tmp_path / "path.geojson").read_text())
    assert gj["crs"]["properties"]["name"] == "urn:ogc:def:crs:EPSG::32610"
    assert np.array_equal(np.array(gj["features"][0]["geometry"]["coordinates"]), csv)
    tj = json.loads((tmp_path / "trajectory.geojson").read_text())
    cp = tj["features"][0]["properties"]["coordinateProperties"]
    assert len(cp["time_s"]) == len(cp["speed_mps"]) == len(tj["features"][0]["geometry"]["coordinates"]) == 50
    # GPX: WGS84, the route's first point where PROJ puts the path's first vertex
    import pyproj

    lon, lat = pyproj.Transformer.from_crs(UTM10, "EPSG:4326", always_xy=True).transform(*frame.to_native(wp[:1])[0, :2])
    root = ET.parse(tmp_path / "path.gpx").getroot()
    rtept = root.find(f"{{{GPX_NS}}}rte/{{{GPX_NS}}}rtept")
    assert float(rtept.get("lat")) == pytest.approx(lat, abs=1e-7) and float(rtept.get("lon")) == pytest.approx(lon, abs=1e-7)
    trkpts = root.findall(f".//{{{GPX_NS}}}trkpt")
    assert len(trkpts) == 50 and float(trkpts[-1].find(f".//{{{EXT_NS}}}t").text) == pytest.approx(20.0)


def test_geojson_refuses_a_bad_path_and_mismatched_vertex_values():
    frame = OutputFrame()
    with pytest.raises(OutputError, match=r"\(K >= 2, 3\)"):
        path_feature_collection(np.zeros((1, 3)), frame, "p")
    with pytest.raises(OutputError, match="`speed` has 2 values for 3 vertices"):
        path_feature_collection(np.zeros((3, 3)), frame, "p", per_vertex={"speed": [1, 2]})


def test_an_unknown_crs_is_a_clear_error():
    with pytest.raises(OutputError, match="not understood by PROJ"):
        OutputFrame(crs="PROJCS[nonsense", source="odd.las").to_wgs84(np.zeros((1, 2)))
    with pytest.raises(OutputError, match="declares no CRS"):
        OutputFrame(source="b.ply").pyproj_crs()


def test_layer_rasters_georeferenced_north_up(tmp_path):
    import rasterio

    layer = _layer()
    frame = OutputFrame([500000.0, 4.9e6, 100.0], FT, UTM10, "t.las")
    costs = {"mission5": TacticalCost(1.0, 0.9, 0.7)}
    out = write_layer_rasters(tmp_path, layer, frame, costs)
    assert set(out) == {"ground", "traversable", "d2", "kappa_mission5"}
    with rasterio.open(out["ground"]) as ds:
        assert ds.crs.to_epsg() == 32610 and ds.tags(ns="IMAGE_STRUCTURE")["LAYOUT"] == "COG"
        assert ds.tags(ns="IMAGE_STRUCTURE")["PREDICTOR"] == "3"  # floating-point predictor, lossless
        assert ds.res == pytest.approx((2.0 / FT, 2.0 / FT))
        a = ds.read(1)
        # a cell centre, read through the raster's own transform, gives the layer's value there
        r, c = 7, 11
        centre = np.array([layer.grid.origin[0] + (c + 0.5) * 2.0, layer.grid.origin[1] + (r + 0.5) * 2.0])
        x, y = frame.to_native(centre)
        t = ds.transform  # (rasterio's ds.index warns in affine 3.x: computed by hand)
        col, row = int((x - t.c) // t.a), int((y - t.f) // t.e)
        assert a[row, col] == pytest.approx(layer.ground[r, c] / FT + 100.0, rel=1e-6)
    with rasterio.open(out["traversable"]) as ds:
        assert ds.tags(ns="IMAGE_STRUCTURE")["PREDICTOR"] == "2"
        t = ds.read(1)[::-1]
        assert set(np.unique(t[:, :20])) == {1} and set(np.unique(t[:, 20:])) == {2}  # seen / unexplored
    with rasterio.open(out["kappa_mission5"]) as ds:
        assert np.allclose(ds.read(1)[::-1], costs["mission5"].field(layer), rtol=1e-6)


def test_missing_rasterio_is_a_warning_not_a_failure(tmp_path, monkeypatch):
    import ompl_tactical.geo as geo

    monkeypatch.setattr(geo, "_have", lambda name: name != "rasterio")
    with pytest.warns(UserWarning, match=r"GeoTIFF layers need rasterio: pip install 'ompl_tactical\[geo\]'"):
        assert write_layers_geodata(tmp_path, _layer(), OutputFrame()) == []
    monkeypatch.setattr(geo, "_have", lambda name: name != "pyproj")
    with pytest.warns(UserWarning, match="GPX .* needs pyproj"):
        written = write_mission_geodata(tmp_path, OutputFrame(crs=UTM10), "m", np.zeros((2, 3)) + [[0], [1]])
    assert [p.name for p in written] == ["path.geojson"]


def test_autzen_crs_and_wgs84_in_eugene():
    """The issue's check: autzen_trim.las declares Oregon Lambert (feet) in WKT; its start
    636151 849052 ft is about 44.050 N, 123.073 W."""
    cloud = read_cloud(shared_file("autzen_trim.las"))
    crs = crs_of_las_header(cloud.las_header)
    assert crs.startswith('PROJCS["NAD_1983_HARN_Lambert_Conformal_Conic"') and 'UNIT["foot",0.3048' in crs
    frame = OutputFrame.of_cloud(cloud)
    lon, lat = frame.to_wgs84(np.array([[636151.0, 849052.0]]))[0]
    assert lat == pytest.approx(44.050, abs=0.001) and lon == pytest.approx(-123.073, abs=0.001)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert frame.crs_name() == "NAD_1983_HARN_Lambert_Conformal_Conic"
