from pathlib import Path

import pytest

from ompl_tactical.config import TacticalConfig, config_from_dict, load_config
from ompl_tactical.errors import ConfigError, TacticalError

ROOT = Path(__file__).resolve().parents[1]


def test_default_yaml_matches_defaults():
    assert load_config(ROOT / "configs" / "default.yaml") == TacticalConfig()


def test_cell_size_follows_vehicle():
    assert config_from_dict({"vehicle": {"width_m": 3.0}}).cell_size_m == 1.5
    assert config_from_dict({"terrain": {"cell_size_m": 0.5}}).cell_size_m == 0.5


@pytest.mark.parametrize(
    "data, message",
    [
        ({"vehicle": {"widthm": 1}}, r"unknown field `vehicle.widthm`"),
        ({"bogus": {}}, r"unknown field `bogus`"),
        ({"vehicle": {"width_m": -1}}, r"`vehicle.width_m` must be > 0, got -1.0"),
        ({"vehicle": {"width_m": "wide"}}, r"`vehicle.width_m` must be a number, got 'wide'"),
        ({"segmentation": {"mode": "magic"}}, r"`segmentation.mode` must be one of"),
        ({"segmentation": {"cone_angle_deg": 95}}, r"`segmentation.cone_angle_deg` must be in \(0, 90\)"),
        ({"segmentation": {"iterations": 2.5}}, r"`segmentation.iterations` must be an integer"),
        ({"world": {"lidar": {"channels": 0}}}, r"`world.lidar.channels` must be an integer >= 1"),
        ({"world": {"start_xy_m": [1, 2, 3]}}, r"`world.start_xy_m` must be a list of 2 numbers"),
        ({"vehicle": {"ground_clearance_m": 2.0}}, r"`vehicle.ground_clearance_m` must be below height_m"),
        ({"vehicle": 3}, r"`vehicle` must be a mapping"),
    ],
)
def test_bad_fields_are_named(data, message):
    with pytest.raises(ConfigError, match=message):
        config_from_dict(data, "mission.yaml")
    with pytest.raises(TacticalError, match=r"^mission.yaml: "):
        config_from_dict(data, "mission.yaml")


def test_missing_and_invalid_files(tmp_path):
    with pytest.raises(ConfigError, match="configuration file not found"):
        load_config(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)
    top = tmp_path / "list.yaml"
    top.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_config(top)
