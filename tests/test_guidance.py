"""The online loop: the growing map, its local updates, replanning, and `simulate`."""

import dataclasses
import json

import numpy as np
import pytest

from ompl_tactical.cli.main import main
from ompl_tactical.config import TacticalConfig, config_from_dict
from ompl_tactical.errors import ConfigError, TerrainError
from ompl_tactical.guidance import GuidanceLoop, OnlineMap
from ompl_tactical.guidance.online_map import NEIGHBOURS
from ompl_tactical.planning import mission_config
from ompl_tactical.world import build_world


@pytest.fixture(scope="module")
def world():
    return build_world()


def _field(rng, x0, x1, y0, y1, n, z=0.0):
    xy = rng.uniform([x0, y0], [x1, y1], (n, 2))
    return np.column_stack([xy, np.full(n, z) + rng.normal(0, 0.02, n)])


def test_wall_occupies_canopy_does_not():
    m = OnlineMap(60.0, TacticalConfig(), distance_cap_m=10.0)
    rng = np.random.default_rng(0)
    ground = _field(rng, 0, 60, 0, 60, 20000)
    wall = np.column_stack([rng.uniform(29.6, 30.4, 800), rng.uniform(10, 20, 800), rng.uniform(0.1, 1.5, 800)])
    crown = np.column_stack([rng.uniform(40, 44, 800), rng.uniform(40, 44, 800), rng.uniform(4, 6, 800)])
    pts = np.vstack([ground, wall, crown])
    labels = np.r_[np.zeros(len(ground)), np.ones(1600)].astype(np.int8)
    upd = m.add_scan(pts, labels)
    assert upd.points == len(pts) and upd.newly_occupied > 0
    assert m.occupied[12:18, 30].all()  # the wall
    assert not m.occupied[40:44, 40:44].any()  # a canopy over seen ground leaves it free
    assert not m.valid[15, 29:32].any()
    # every edge into an invalid cell is blocked (infinite cost)
    n = m.shape[0]
    target = m.indices.reshape(n, n, 8)
    finite = np.isfinite(m.costs)
    assert m.valid.reshape(-1)[target[finite]].all()
    assert m.valid.reshape(-1)[np.repeat(np.arange(n * n).reshape(n, n, 1), 8, 2)[finite]].all()


def test_local_updates_match_a_global_recompute(world):
    """After scans folded in one by one, occupancy, the distance field, the layer and the
    edge costs equal those derived over the whole grid from the same per-cell state."""
    cfg = mission_config("mission5")
    loop = GuidanceLoop(world, cfg, seed=0)
    for heading in (0.3, 1.2, 2.5):
        loop.state[2] = heading
        local, _ = loop.scan()
        loop.map.add_scan(loop.align(local), loop.segment(local))
        loop.state[:2] += [15.0, 6.0]
        loop.estimate = loop.state.copy()
    m = loop.map
    dist, costs, valid, occ = m.distance.copy(), m.costs.copy(), m.valid.copy(), m.occupied.copy()
    assert np.isfinite(costs).sum() > 0.5 * costs.size
    full = slice(0, m.shape[0])
    m._derive(full, full)
    np.testing.assert_array_equal(m.occupied, occ)
    np.testing.assert_allclose(m.distance, dist)
    np.testing.assert_array_equal(m.valid, valid)
    np.testing.assert_array_equal(m.costs, costs)


def _grid_only(cfg):
    import dataclasses

    return dataclasses.replace(cfg, planner=dataclasses.replace(cfg.planner, kinematics="none"))


def test_online_kinematic_plan_keeps_the_heading_and_the_layer(world):
    """With kinematics (the default) the loop plans arcs from the vehicle's own pose and heading;
    every sample lies on a valid cell of the online layer and the last in the goal disk."""
    loop = GuidanceLoop(world, mission_config("mission1"), seed=0)
    local, _ = loop.scan()
    loop.map.add_scan(loop.align(local), loop.segment(local))
    planned = loop.plan()
    assert planned and planned.heading is not None and loop.kinematic_fallbacks == 0
    assert planned.heading[0] == pytest.approx(loop.estimate[2])
    np.testing.assert_allclose(planned.waypoints[0, :2], loop.estimate[:2])
    assert loop.map.valid.reshape(-1)[loop.map.cell_of(planned.waypoints[:, :2])].all()
    assert loop.goal.contains(planned.waypoints[-1:, :2])[0]
    traj = loop.trajectory(planned.waypoints, planned.heading)
    assert np.abs(traj.turn_curvature).max() <= 1.01 / loop.config.vehicle.min_turn_radius_m


def test_online_path_steps_between_valid_neighbours(world):
    loop = GuidanceLoop(world, _grid_only(mission_config("mission1")), seed=0)
    local, _ = loop.scan()
    loop.map.add_scan(loop.align(local), loop.segment(local))
    planned = loop.plan()
    assert planned and planned.expanded_nodes > 0
    path = planned.waypoints
    # the loop's A* cost is eq. (3) along its path on the online layer
    assert planned.cost == pytest.approx(loop.cost.path_cost(loop.map.layer, path), rel=2e-7)
    cells = loop.map.cell_of(path[:, :2])
    n = loop.map.shape[0]
    r, c = np.divmod(cells, n)
    assert (np.maximum(np.abs(np.diff(r)), np.abs(np.diff(c))) == 1).all()
    assert loop.map.valid.reshape(-1)[cells[1:]].all()
    assert loop.goal.contains(path[-1:, :2])[0]
    assert len(NEIGHBOURS) == 8


@pytest.mark.slow
@pytest.mark.parametrize(("mission", "full_map_m"), [("mission1", 427.4), ("mission3", 431.9)])
def test_drives_to_the_goal_without_collision(world, mission, full_map_m):
    """Mission 3 is a regression case: with obstacles counted only from 0.55 m above the
    ground, a 0.4 m rock was invisible online and the vehicle drove onto it."""
    loop = GuidanceLoop(world, mission_config(mission), seed=0)
    loop.warm_up()
    res = loop.run()
    assert res.reached_goal, res.message
    assert res.collisions == 0
    xyz = res.driven_xyz()
    driven = np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum()
    assert 418.0 < driven < 1.3 * full_map_m  # straight line 418.6 m
    assert len(res.cycles) > 20 and all(c.planned for c in res.cycles)
    # the map grew from nothing: it now holds the points of every scan
    assert loop.map.points_total > 100_000
    assert res.snapshots[0][1].sum() < res.snapshots[-1][1].sum()


@pytest.mark.slow
def test_the_loop_is_deterministic(world):
    cfg = mission_config("mission5")
    cfg = dataclasses.replace(cfg, guidance=dataclasses.replace(cfg.guidance, max_cycles=6))
    a = GuidanceLoop(world, cfg, seed=3).run()
    b = GuidanceLoop(world, cfg, seed=3).run()
    np.testing.assert_array_equal(a.driven_table(), b.driven_table())


@pytest.mark.slow
def test_odometry_drift_misaligns_the_estimate(world):
    cfg = mission_config("mission1")
    cfg = dataclasses.replace(cfg, guidance=dataclasses.replace(cfg.guidance, max_cycles=15, odometry_drift=0.05))
    loop = GuidanceLoop(world, cfg, seed=2)
    loop.run()
    assert np.hypot(*(loop.estimate[:2] - loop.state[:2])) > 0.05


@pytest.mark.slow
def test_simulate_writes_its_outputs(tmp_path, capsys):
    code = main(["simulate", "--mission", "mission5", "--cycles", "4", "--no-full-map", "--out", str(tmp_path / "s")])
    assert code == 1  # 4 cycles do not reach the goal
    s = json.loads((tmp_path / "s" / "simulate.json").read_text())
    keys = {"reached_goal", "collisions", "cycles", "replans", "driven_length_m", "planned_length_full_map_m",
            "cycle_time_p50_s", "cycle_time_p95_s", "map_points_final", "mean_obstacle_distance_m",
            "exposure_share", "exposure_mean_observers"}
    assert keys <= set(s)
    assert s["cycles"] == 4 and s["replans"] == 4 and not s["reached_goal"] and s["status"] == "max_cycles"
    assert s["driven_length_m"] > 5 and s["map_points_final"] > 10_000
    assert set(s["stage_seconds"]) == {"scan", "segment", "map", "plan", "trajectory", "cycle"}
    head = (tmp_path / "s" / "drive.csv").read_text().splitlines()[0]
    assert head == "t,x,y,z,vx,vy,vz,speed,roll,pitch,yaw,steering,curvature,frame_roll_rate"
    for name in ("drive.png", "drive.gif"):
        assert (tmp_path / "s" / name).stat().st_size > 1000
    assert "mission5: stopped after 4 cycles" in capsys.readouterr().out


@pytest.mark.slow
def test_ctrl_c_keeps_what_was_driven(tmp_path, monkeypatch, capsys):
    calls = {"n": 0}
    real = GuidanceLoop.plan

    def plan(self):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(GuidanceLoop, "plan", plan)
    code = main(["simulate", "--mission", "mission1", "--no-gif", "--out", str(tmp_path / "c")])
    assert code == 130
    s = json.loads((tmp_path / "c" / "simulate.json").read_text())
    assert s["status"] == "interrupted" and s["cycles"] == 3
    rows = np.loadtxt(tmp_path / "c" / "drive.csv", delimiter=",", skiprows=1)
    assert len(rows) > 10 and rows[-1, 0] > rows[0, 0]


def test_guidance_config_is_validated():
    with pytest.raises(ConfigError, match=r"`guidance\.segmentation` must be 'whole-map' or 'single-plane'"):
        config_from_dict({"guidance": {"segmentation": "csf"}})
    with pytest.raises(ConfigError, match=r"`guidance\.cycle_s` must be > 0"):
        config_from_dict({"guidance": {"cycle_s": 0}})


def test_simulate_argument_errors(capsys):
    assert main(["simulate", "--mission", "mission1", "--cycles", "0", "--out", "/tmp/never"]) == 2
    assert "`--cycles` must be >= 1" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_an_interrupt_inside_a_numba_call_keeps_the_drive(tmp_path, capsys, monkeypatch, signal_name):
    """Regression (issue 14, item 7): a Ctrl-C landing while a numba kernel returns reaches Python
    as SystemError("CPUDispatcher ... returned a result with an exception set") caused by the
    KeyboardInterrupt; the drive so far is kept and written, exit 130 (143 for SIGTERM)."""
    from ompl_tactical.errors import Terminated
    from ompl_tactical.guidance import loop as loop_mod

    real = loop_mod.GuidanceLoop.plan
    calls = {"n": 0}

    def plan_then_interrupt(self):
        calls["n"] += 1
        if calls["n"] == 3:
            cause = KeyboardInterrupt() if signal_name == "SIGINT" else Terminated()
            raise SystemError("CPUDispatcher(<function hybrid_astar>) returned a result with an exception set") \
                from cause
        return real(self)

    monkeypatch.setattr(loop_mod.GuidanceLoop, "plan", plan_then_interrupt)
    code = main(["simulate", "--mission", "mission1", "--cycles", "6", "--no-full-map", "--no-gif",
                 "--out", str(tmp_path / "s")])
    assert code == (130 if signal_name == "SIGINT" else 143)
    s = json.loads((tmp_path / "s" / "simulate.json").read_text())
    assert s["status"] == "interrupted" and s["cycles"] == 2
    assert len((tmp_path / "s" / "drive.csv").read_text().splitlines()) > 2


def test_interrupt_behind():
    from ompl_tactical.errors import Terminated, interrupt_behind

    try:
        try:
            raise Terminated()
        except KeyboardInterrupt as inner:
            raise SystemError("returned a result with an exception set") from inner
    except SystemError as exc:
        assert isinstance(interrupt_behind(exc), Terminated)
    assert interrupt_behind(SystemError("other")) is None
    assert interrupt_behind(ValueError("x")) is None


def test_the_online_map_weighs_the_visibility_prior_like_the_offline_field():
    """set_visibility: kappa + mu4 x prior per cell, every edge re-costed, and the term kept by the
    window updates of later scans (equal to a global recompute)."""
    cfg = mission_config("covert")
    m = OnlineMap(60.0, cfg, distance_cap_m=10.0, cost=None)
    rng = np.random.default_rng(0)
    ground = _field(rng, 0, 60, 0, 60, 20000)
    m.add_scan(ground, np.zeros(len(ground), np.int8))
    before = m.costs.copy()
    p = np.zeros(m.shape)
    p[:, 30:] = 0.5  # the east half seen by half the observers
    m.set_visibility(p)
    mu4 = cfg.planner.mu4
    np.testing.assert_allclose(m.kfield, m.cost.kappa(m.distance) + mu4 * p)
    finite = np.isfinite(before)
    assert (m.costs[:, 32:][finite[:, 32:]] > before[:, 32:][finite[:, 32:]]).all()  # dearer where seen
    np.testing.assert_array_equal(m.costs[:, :28], before[:, :28])  # unchanged where unseen
    wall = np.column_stack([rng.uniform(40, 41, 400), rng.uniform(10, 20, 400), rng.uniform(0.1, 1.5, 400)])
    m.add_scan(wall, np.ones(len(wall), np.int8))  # a window update after the prior was set
    np.testing.assert_allclose(m.kfield, m.cost.kappa(m.distance) + mu4 * p)
    with pytest.raises(TerrainError, match="probabilities in \\[0, 1\\]"):
        m.set_visibility(np.full(m.shape, 1.5))


def test_the_online_prior_is_lower_behind_a_wall_and_deterministic():
    from ompl_tactical.config import ExposureConfig, GuidanceConfig
    from ompl_tactical.guidance.online_prior import OnlinePrior

    n = 80
    ground = np.zeros((n, n))
    surface = ground.copy()
    surface[:, 40] = 6.0  # a tall wall along a column
    valid = np.ones((n, n), bool)
    valid[:, 40] = False
    exposure = ExposureConfig(threat="vantage", range_m=60.0)
    prior = OnlinePrior((n, n), 1.0, exposure, GuidanceConfig(prior_candidates=40, prior_cell_m=2.0))
    west = prior.rows * 0 + (prior.cols * 2 < 40)  # candidates west of the wall
    p = prior.compute(ground, surface, valid)
    assert p.shape == (n, n) and (0 <= p).all() and (p <= 1).all()
    assert np.array_equal(p, prior.compute(ground, surface, valid))  # the same map: the same prior
    open_p = prior.compute(ground, ground, np.ones((n, n), bool))
    # the wall hides each side from the other side's observers: less seen than in the open
    assert p[:, 2:38].mean() < open_p[:, 2:38].mean() and p[:, 43:78].mean() < open_p[:, 43:78].mean()
    assert 0 < west.sum() < len(west)
    again = OnlinePrior((n, n), 1.0, exposure, GuidanceConfig(prior_candidates=40, prior_cell_m=2.0))
    assert np.array_equal(again.rows, prior.rows) and np.array_equal(again.cols, prior.cols)
    seen = np.zeros((n, n), bool)
    seen[:30, :] = True  # the vehicle has looked at the south only: no exposure known elsewhere
    s = prior.compute(ground, surface, valid, seen)
    assert np.array_equal(s[seen], p[seen]) and (s[~seen] == 0).all()


@pytest.mark.slow
def test_a_covert_drive_sweeps_the_prior_on_schedule(world):
    """mu4 > 0 online: the prior is swept on cycles 0, prior_every, ..., and the edges carry it."""
    cfg = mission_config("covert")
    cfg = dataclasses.replace(cfg, guidance=dataclasses.replace(cfg.guidance, max_cycles=6, prior_every=5,
                                                                prior_candidates=16))
    loop = GuidanceLoop(world, cfg, seed=0)
    result = loop.run()
    assert len(result.cycles) == 6 and loop.prior.sweeps == 2
    assert [c.seconds["prior"] > 0 for c in result.cycles] == [True, False, False, False, False, True]
    m = loop.map
    assert m.visibility is not None and m.visibility.max() > 0
    assert (m.visibility[~m.seen] == 0).all() and m.visibility[m.seen].max() > 0  # unseen: none known
    np.testing.assert_allclose(m.kfield, m.cost.kappa(m.distance) + cfg.planner.mu4 * m.visibility)


def test_driven_cells_stay_a_way_back_when_their_walls_are_mapped_later():
    """A corridor the vehicle drove through, whose walls are then both mapped (too narrow for the
    clearance rule): the driven cells stay valid, so the way back is not cut off."""
    m = OnlineMap(60.0, TacticalConfig(), distance_cap_m=10.0)
    rng = np.random.default_rng(0)
    ground = _field(rng, 0, 60, 0, 60, 20000)
    m.add_scan(ground, np.zeros(len(ground), np.int8))
    track = np.column_stack([np.full(30, 30.5), np.linspace(15, 45, 30)])
    assert m.mark_driven(track) == 30 and m.mark_driven(track) == 0
    walls = np.vstack([np.column_stack([rng.uniform(28.6, 29.0, 600), rng.uniform(15, 45, 600),
                                        rng.uniform(0.5, 1.5, 600)]),
                       np.column_stack([rng.uniform(32.0, 32.4, 600), rng.uniform(15, 45, 600),
                                        rng.uniform(0.5, 1.5, 600)])])
    m.add_scan(walls, np.ones(len(walls), np.int8))
    assert not m.valid[20:40, 31].any()  # beside the track: closed by the clearance rule
    assert m.valid[15:45, 30].all()  # the driven cells: still a way through
    n = m.shape[0]
    finite = np.isfinite(m.costs.reshape(n, n, 8))
    assert finite[20:40, 30].any(axis=1).all()  # and their edges carry a cost
