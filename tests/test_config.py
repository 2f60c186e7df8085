from pathlib import Path

import pytest

from ompl_tactical.config import TacticalConfig, config_from_dict, load_config
from ompl_tactical.errors import ConfigError, TacticalError

ROOT = Path(__file__).resolve().parents[1]


def test_default_yaml_matches_defaults():
    assert load_config(ROOT / "configs" / "default.yaml") == TacticalConfig()  # the repository link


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
        ({"segmentation": {"iterations": 100000000}}, r"`segmentation.iterations` must be an integer in \[1, 10000\]"),
        ({"world": {"size_m": 1.0e7}}, r"`world.size_m` must be in \[100, 2000\] \(the world is sensed scan by scan"),
        ({"segmentation": {"max_window_m": 0.5}}, r"`segmentation.max_window_m` must be >= cell_m \(1\), got 0.5"),
        ({"segmentation": {"bridges": "drivable"}}, r"`segmentation.bridges` must be one of \('object', 'ground'\)"),
        ({"segmentation": {"slope_gain": -0.1}}, r"`segmentation.slope_gain` must be >= 0, got -0.1"),
        ({"segmentation": {"opening_slope": 0}}, r"`segmentation.opening_slope` must be > 0"),
        ({"segmentation": {"refine_threshold_m": 0.3}}, r"unknown field `segmentation.refine_threshold_m`: renamed `segmentation.threshold_m`"),
        ({"segmentation": {"cell_step_m": 0.5}}, r"`segmentation.cell_step_m`: retired"),
        ({"world": {"lidar": {"channels": 0}}}, r"`world.lidar.channels` must be an integer >= 1"),
        ({"world": {"start_xy_m": [1, 2, 3]}}, r"`world.start_xy_m` must be a list of 2 numbers"),
        ({"vehicle": {"ground_clearance_m": 2.0}}, r"`vehicle.ground_clearance_m` must be below height_m"),
        ({"vehicle": 3}, r"`vehicle` must be a mapping"),
        ({"guidance": {"prior_every": 0}}, r"`guidance.prior_every` must be an integer >= 1, got 0"),
        ({"guidance": {"prior_candidates": 2.5}}, r"`guidance.prior_candidates` must be an integer"),
        ({"guidance": {"prior_cell_m": -2}}, r"`guidance.prior_cell_m` must be > 0"),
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


def test_mission_file_keeps_the_base_configuration(tmp_path):
    """The --mission + --config bug: a mission YAML laid over a configuration keeps the
    configuration's other fields (it used to drop them and take the defaults)."""
    from ompl_tactical.config import MISSIONS_DIR
    from ompl_tactical.planning import mission_config

    cfg = tmp_path / "wide.yaml"
    cfg.write_text("vehicle:\n  width_m: 3.0\nplanner:\n  goal_radius_m: 7.0\n")
    base = load_config(cfg)
    m = mission_config(MISSIONS_DIR / "mission1.yaml", base)
    assert m.vehicle.width_m == 3.0 and m.planner.goal_radius_m == 7.0
    assert (m.planner.mu1, m.planner.mu2, m.planner.mu3) == (2.0, 0.0, 2.0) and m.name == "mission1"
    assert mission_config("mission1", base).vehicle.width_m == 3.0  # names did already
    assert load_config(cfg, base=TacticalConfig()) == base


@pytest.mark.slow
def test_cli_mission_file_with_config(tmp_path, capsys):
    """End to end: with --config setting max_slope_deg 1 on a 5 deg incline, planning with a
    mission *file* must refuse (every node too steep); with the bug it planned on 30 deg."""
    import numpy as np

    from ompl_tactical.cli.main import main
    from ompl_tactical.config import MISSIONS_DIR

    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 40, (20000, 2))
    np.save(tmp_path / "incline.npy", np.column_stack([xy, np.tan(np.deg2rad(5.0)) * xy[:, 0]]))
    cfg = tmp_path / "flat_only.yaml"
    cfg.write_text("vehicle:\n  max_slope_deg: 1.0\n")
    argv = ["plan", str(tmp_path / "incline.npy"), "--start", "5", "5", "--goal", "35", "35",
            "--mission", str(MISSIONS_DIR / "mission1.yaml"), "--out", str(tmp_path / "p")]
    assert main(argv + ["--config", str(cfg)]) == 2
    assert "too close to obstacles or too steep" in capsys.readouterr().err
    assert main(argv) == 0


def test_yaml_numbers_without_a_dot_and_binary_files(tmp_path):
    f = tmp_path / "sci.yaml"
    f.write_text("terrain:\n  obstacle_distance_cap_m: 5e1\n")
    assert load_config(f).terrain.obstacle_distance_cap_m == 50.0
    b = tmp_path / "bin.yaml"
    b.write_bytes(b"\xff\xfe\x00vehicle")
    with pytest.raises(ConfigError, match=r"bin\.yaml: not a text \(UTF-8\) YAML file"):
        load_config(b)
    with pytest.raises(ConfigError, match=r"`path` must be a file path, got 3"):
        load_config(3)


def test_obstacle_distance_choice_is_validated():
    assert config_from_dict({"terrain": {"obstacle_distance": "cells"}}).terrain.obstacle_distance == "cells"
    with pytest.raises(ConfigError, match=r"`terrain.obstacle_distance` must be one of \('points', 'cells'\)"):
        config_from_dict({"terrain": {"obstacle_distance": "voxels"}})


def test_a_key_given_twice_is_refused_with_both_lines(tmp_path):
    """YAML lets a repeated key silently override the first (the packaged default file held
    ``face_grade`` twice); configurations, mission files and sweep specs refuse it, naming the
    key and both lines. Nested mappings and the same key in different sections are fine."""
    from ompl_tactical.planning.missions import mission_config
    from ompl_tactical.sweep import load_spec

    cfg = tmp_path / "twice.yaml"
    cfg.write_text("segmentation:\n  face_grade: 2.0\n  cell_m: 1.0\n  face_grade: 3.0\n")
    with pytest.raises(ConfigError, match=r"twice\.yaml: .*key 'face_grade' given twice, lines 2 and 4"):
        load_config(cfg)
    mission = tmp_path / "m.yaml"
    mission.write_text("planner:\n  mu1: 2.0\n  mu2: 0.5\n  mu3: 2.0\n  mu2: 0.9\n")
    with pytest.raises(ConfigError, match="key 'mu2' given twice, lines 3 and 5"):
        mission_config(mission)
    spec = tmp_path / "spec.yaml"
    spec.write_text("worlds: [builtin]\nmissions: [mission1]\nplanners: [astar]\nruns: 2\nruns: 3\n")
    with pytest.raises(ConfigError, match="key 'runs' given twice, lines 4 and 5"):
        load_spec(spec)
    fine = tmp_path / "fine.yaml"
    fine.write_text("vehicle:\n  length_m: 3.0\nplanner:\n  goal_radius_m: 5.0\n")
    assert load_config(fine).vehicle.length_m == 3.0
