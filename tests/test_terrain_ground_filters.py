"""The optional CSF, SMRF and Patchwork++ adapters behind the segmenter interface, and the
ISPRS filter test's error measures."""

import sys

import numpy as np
import pytest
from conftest import shared_file

from ompl_tactical.config import SegmentationConfig, config_from_dict
from ompl_tactical.errors import ConfigError, SegmentationError
from ompl_tactical.pointcloud import read_cloud
from ompl_tactical.terrain import make_segmenter, segment_cloud, segmentation_scores
from ompl_tactical.world.airborne import airborne_scene


@pytest.mark.parametrize("mode", ["csf", "smrf"])
def test_airborne_filters_on_an_airborne_tile_are_quiet(capfd, mode):
    cloud = airborne_scene("park", seed=3, size_m=80.0)
    labels = segment_cloud(cloud, mode=mode)
    s = segmentation_scores(labels, cloud.labels)
    assert s["terrain"]["f1"] > 0.95 and s["obstacle"]["f1"] > 0.9, s
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # the filter's own console output (and its warnings) are silenced


def test_csf_on_the_real_tile():
    cloud = read_cloud(shared_file("4_6_crop.las"))
    s = segmentation_scores(segment_cloud(cloud, mode="csf"), cloud.labels)
    assert s["terrain"]["f1"] > 0.9, s


def test_csf_parameters_reach_the_filter():
    cloud = airborne_scene("flat", seed=0, size_m=60.0)
    tight = SegmentationConfig(csf=config_from_dict({"segmentation": {"csf": {"class_threshold_m": 0.01}}})
                               .segmentation.csf)
    loose = segment_cloud(cloud, mode="csf")
    strict = segment_cloud(cloud, tight, mode="csf")
    assert (strict == 0).sum() < 0.8 * (loose == 0).sum()  # 1 cm band: noise (3 cm) leaves it


def test_patchwork_runs_per_scan(builtin, capfd):
    _, cloud = builtin
    few = cloud.subset(cloud.scan_ids < 15)
    s = segmentation_scores(segment_cloud(few, mode="patchwork++"), few.labels)
    assert s["terrain"]["precision"] > 0.9, s
    assert s["terrain"]["recall"] > 0.3, s
    out, _ = capfd.readouterr()
    assert out == ""


def test_patchwork_needs_scans():
    cloud = airborne_scene("flat", seed=0, size_m=30.0)
    with pytest.raises(SegmentationError, match=r"patchwork\+\+ segmentation needs scan ids and sensor poses"):
        segment_cloud(cloud, mode="patchwork++")


@pytest.mark.parametrize(("mode", "module", "package", "extra"), [
    ("csf", "CSF", "cloth-simulation-filter", "csf"),
    ("patchwork++", "pypatchworkpp", "pypatchworkpp", "patchwork"),
    ("smrf", "pysmrf", "pysmrf", "smrf"),
])
def test_missing_package_says_what_to_install(monkeypatch, mode, module, package, extra):
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` raise ImportError
    cloud = airborne_scene("flat", seed=0, size_m=30.0)
    with pytest.raises(SegmentationError, match=rf"needs the optional package {package}: "
                                                rf"pip install 'ompl_tactical\[{extra}\]'"):
        make_segmenter(SegmentationConfig(), mode).segment(cloud, np.random.default_rng(0))


def test_smrf_on_an_isprs_sample():
    """samp21 (a bridge, buildings, 1-1.5 m spacing): SMRF with PDAL's defaults, 1.86 % total error here."""
    from ompl_tactical.terrain import filter_test_errors

    cloud = read_cloud(shared_file("isprs/samp21.las"))
    e = filter_test_errors(segment_cloud(cloud, mode="smrf"), cloud.labels)
    assert e["total"] < 2.5 and e["kappa"] > 0.92, e


def test_filter_test_errors_by_hand():
    """Ground 0, object 1: 6 ground (1 rejected), 4 objects (1 accepted); kappa from the 2x2 table."""
    from ompl_tactical.errors import CloudContentError
    from ompl_tactical.terrain import filter_test_errors

    truth = np.array([0, 0, 0, 0, 0, 0, 1, 1, 1, 1, -1])
    pred = np.array([0, 0, 0, 0, 0, 1, 0, 1, 1, 1, 0])
    e = filter_test_errors(pred, truth)
    assert e["type_i"] == pytest.approx(100 / 6) and e["type_ii"] == pytest.approx(25.0)
    assert e["total"] == pytest.approx(20.0)
    po, pe = 0.8, (6 * 6 + 4 * 4) / 100
    assert e["kappa"] == pytest.approx((po - pe) / (1 - pe))
    with pytest.raises(CloudContentError, match="no labelled point to score"):
        filter_test_errors(np.zeros(2), np.full(2, -1))


def test_adapter_config_is_validated():
    with pytest.raises(ConfigError, match=r"`segmentation\.smrf\.window_m` must be >= cell_m \(1.0\)"):
        config_from_dict({"segmentation": {"smrf": {"window_m": 0.5}}})
    with pytest.raises(ConfigError, match=r"`segmentation\.csf\.rigidness` must be 1, 2 or 3"):
        config_from_dict({"segmentation": {"csf": {"rigidness": 5}}})
    with pytest.raises(ConfigError, match=r"unknown field `segmentation\.patchwork\.height`"):
        config_from_dict({"segmentation": {"patchwork": {"height": 1.0}}})


@pytest.mark.parametrize("args, message", [
    (["--seeds", "1,x"], "--seeds: expected comma-separated integers, got '1,x'"),
    (["--seeds", "-1"], "--seeds: expected comma-separated integers >= 0, got '-1'"),
    (["--draw", "-1"], "--draw must be >= 0, got -1"),
    (["--keep", "0"], "--keep must be in (0, 1], got 0.0"),
    (["--modes", "whole-map,nope"], "--modes: nope; expected a comma-separated list of whole-map,"),
    (["--plot", __file__], f"--plot: {__file__} is a file; expected a directory"),
    (["--turn", "nan"], "--turn must be a finite angle in degrees, got nan"),
    (["--stripes", "-1"], "--stripes must be a period >= 0 in metres, got -1.0"),
    (["--low-clusters", "-2"], "--low-clusters must be a count >= 0, got -2"),
    (["--gaps", "-1"], "--gaps must be a count >= 0, got -1"),
])
def test_the_ground_filter_benchmark_refuses_bad_arguments(args, message):
    """`benchmarks/ground_filters.py` names the bad option and value in one line, before it reads
    a sample, with no traceback."""
    import subprocess
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "ground_filters.py"
    proc = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout == ""
