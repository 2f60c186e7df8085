"""The kinematic A* (Hybrid-A*) and the trajectory checked like the path (issue: drivable trajectories)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.config import (
    ConfigError,
    PlannerConfig,
    SpeedConfig,
    config_from_dict,
    load_config,
)
from ompl_tactical.errors import PlanningError, TrajectoryError
from ompl_tactical.planning.cost import GoalDisk, TacticalCost
from ompl_tactical.planning.kinematic import KinematicPlanner
from ompl_tactical.terrain.grid import Grid
from ompl_tactical.terrain.traversability import TraversabilityMap
from ompl_tactical.trajectory.corridor import fit_trajectory

R_VEHICLE = 4.0
R_PLAN = R_VEHICLE * 1.15


def _layer(blocked: np.ndarray, cell: float = 1.0) -> TraversabilityMap:
    """A flat open layer with ``blocked`` (ny, nx) cells invalid (d2 = distance to them)."""
    from scipy.ndimage import distance_transform_edt

    grid = Grid((0.0, 0.0), cell, blocked.shape)
    lay = TraversabilityMap.open_field(grid, np.zeros(blocked.shape), 30.0, 20.0)
    lay.cell_ok[...] = ~blocked
    lay.footprint[...] = ~blocked[:, :, None]
    lay.d2[...] = np.minimum(distance_transform_edt(~blocked) * cell, 20.0) if blocked.any() else 20.0
    lay.valid_heading[...] = lay.footprint & lay.cell_ok[:, :, None]
    lay.valid[...] = lay.valid_heading.any(axis=2)
    return lay


def _path_curvature(xy: np.ndarray, heading: np.ndarray) -> np.ndarray:
    ds = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    dth = np.diff(np.unwrap(heading))
    return np.abs(dth) / np.maximum(ds, 1e-9)


@settings(max_examples=15, deadline=None)
@given(gap_y=st.floats(8.0, 32.0), wall_x=st.integers(20, 40), seed=st.integers(0, 1000))
def test_no_sample_turns_tighter_than_the_radius(gap_y, wall_x, seed):
    """Random corridors (a wall with a 6 m gap, scattered boulders): the kinematic path turns at
    no more than 1/R_plan anywhere, and the fitted trajectory's turn curvature stays within
    1/R (+1 %) with every sample in the corridor."""
    rng = np.random.default_rng(seed)
    blocked = np.zeros((40, 70), bool)
    blocked[:, wall_x:wall_x + 2] = True
    g0 = int(gap_y)
    blocked[g0 - 3:g0 + 3, wall_x:wall_x + 2] = False
    for _ in range(6):
        by, bx = rng.integers(3, 37), rng.integers(8, 62)
        if abs(bx - wall_x) > 4 and abs(bx - 5) > 4 and abs(bx - 64) > 4:
            blocked[by - 1:by + 1, bx - 1:bx + 1] = True
    lay = _layer(blocked)
    cost = TacticalCost(1.0, 0.9, 0.7)
    kp = KinematicPlanner(lay, R_PLAN, PlannerConfig())
    path = kp.plan((5.0, 20.0), GoalDisk((64.0, 20.0), 3.0), cost)
    assert _path_curvature(path.xy, path.heading).max() <= 1.0 / R_PLAN * (1 + 1e-3)  # chord vs arc length
    assert np.hypot(*(path.xy[-1] - (64.0, 20.0))) <= 3.0 + 1e-9
    assert path.cost >= cost.kappa_min * np.hypot(59.0, 0.0) - 3.0  # eq. (4) lower bound (disk radius)
    wp = np.column_stack([path.xy, np.zeros(len(path.xy))])
    knots = np.arange(0, len(wp), 8)
    fitted = fit_trajectory(wp, knots, lay, lambda p: lay.obstacle_distance(p[:, :2]), SpeedConfig(),
                            min_turn_radius_m=R_VEHICLE, end_headings=(path.heading[0], path.heading[-1]))
    traj = fitted.trajectory
    assert np.abs(traj.turn_curvature).max() <= 1.01 / R_VEHICLE
    v = traj.speed
    assert (v ** 2 * np.abs(traj.turn_curvature)).max() <= 2.0 * 1.02
    assert (np.abs(np.diff(v)) / np.diff(traj.t)).max() <= 1.5 * 1.02


def test_an_impossible_corridor_gives_the_clear_error():
    """A 3 m wide dead-end corridor, the vehicle heading in and the goal behind it: the graph
    turns on the spot, a 4.6 m radius (a 9.2 m circle) cannot turn round in 3 m."""
    blocked = np.ones((40, 40), bool)
    blocked[5:8, 2:38] = False  # a corridor along y = 5..8
    lay = _layer(blocked)
    kp = KinematicPlanner(lay, R_PLAN, PlannerConfig())
    with pytest.raises(PlanningError, match=r"goal disk is out of reach at turning radius 4\.60 m: no sequence of "
                                            r"arcs .* a passage may be narrower or a bend tighter") as exc:
        kp.plan((12.0, 6.5), GoalDisk((4.0, 6.5), 1.5), TacticalCost(2, 0, 2), start_heading=0.0)
    assert exc.value.status.name == "INFEASIBLE"
    # a wide bend is fine
    blocked[2:12, 2:30] = False
    blocked[2:38, 14:30] = False
    path = KinematicPlanner(_layer(blocked), R_PLAN).plan((4.0, 6.5), GoalDisk((22.0, 35.0), 2.0),
                                                           TacticalCost(2, 0, 2), start_heading=0.0)
    assert abs(path.heading[0]) < 1e-12 and path.xy[-1, 1] > 32


def test_a_start_heading_is_kept():
    lay = _layer(np.zeros((30, 60), bool))
    path = KinematicPlanner(lay, R_PLAN).plan((10.0, 15.0), GoalDisk((50.0, 15.0), 2.0), TacticalCost(2, 0, 2),
                                              start_heading=np.pi / 2)
    assert path.heading[0] == pytest.approx(np.pi / 2)
    assert path.xy[:, 1].max() > 15.0 + 2.0  # it has to swing round: no turning on the spot


def test_trajectory_that_cannot_be_fitted_names_where():
    """A straight knot sequence through a blocked cell: the corridor check fails there and no
    knot can cure it (the path itself is blocked), so the error names the place."""
    blocked = np.zeros((20, 40), bool)
    blocked[9:11, 20] = True
    lay = _layer(blocked)
    wp = np.column_stack([np.linspace(2, 38, 37), np.full(37, 10.0), np.zeros(37)])
    with pytest.raises(TrajectoryError, match=r"leaves the traversable corridor .* at \(2\d\.\d, 10\.0\) m"):
        fit_trajectory(wp, np.arange(0, 37, 6), lay, lambda p: np.full(len(p), 5.0), SpeedConfig())
    fitted = fit_trajectory(wp, np.arange(0, 37, 6), lay, lambda p: np.full(len(p), 5.0), SpeedConfig(),
                            strict=False)
    assert fitted.failures > 0


def test_vehicle_limits_are_validated():
    with pytest.raises(ConfigError, match=r"`vehicle.min_turn_radius_m` must be > 0, got -1"):
        config_from_dict({"vehicle": {"min_turn_radius_m": -1}})
    with pytest.raises(ConfigError, match=r"`vehicle.max_steering_deg` must be in \(0, 90\) degrees"):
        config_from_dict({"vehicle": {"max_steering_deg": 95}})
    with pytest.raises(ConfigError, match=r"`vehicle.min_turn_radius_m` \(2 m\) is tighter than the steering allows: "
                                          r"attitude.wheelbase_m = 2 m and vehicle.max_steering_deg = 30 turn no "
                                          r"tighter than 3.46 m"):
        config_from_dict({"vehicle": {"min_turn_radius_m": 2.0, "max_steering_deg": 30}})
    with pytest.raises(ConfigError, match=r"`planner.kinematics` must be none \| dubins \| reeds-shepp, got 'car'"):
        config_from_dict({"planner": {"kinematics": "car"}})
    with pytest.raises(ConfigError, match=r"`planner.turn_radius_margin` must be in \[0, 1\]"):
        config_from_dict({"planner": {"turn_radius_margin": 2}})
    cfg = load_config()
    assert cfg.max_steering_deg == pytest.approx(np.degrees(np.arctan(2.0 / 4.0)))
    assert cfg.planning_radius_m == pytest.approx(R_PLAN)
    assert cfg.speed.timing == "toppra" and cfg.planner.kinematics == "dubins"


def test_kinematics_none_is_the_graph_astar(wall_and_box_field):
    """`kinematics: none` plans exactly as the paper's graph A* (the Table I path)."""
    from ompl_tactical.config import VehicleConfig
    from ompl_tactical.planning import TacticalPlanner

    tmap = wall_and_box_field
    a = TacticalPlanner(tmap, VehicleConfig(), PlannerConfig(kinematics="none")).plan((10, 10), (45, 10), 3.0)
    b = TacticalPlanner(tmap, VehicleConfig()).plan((10, 10), (45, 10), 3.0, kinematics="none")
    k = TacticalPlanner(tmap, VehicleConfig()).plan((10, 10), (45, 10), 3.0)
    assert a.kinematics == "none" and k.kinematics == "dubins"
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert a.heading is None and k.heading is not None and len(k.heading) == len(k.waypoints)
    assert k.metrics.path_length_m <= 1.04 * a.metrics.path_length_m


def test_bad_kinematic_arguments_say_what_is_wrong(wall_and_box_field, capsys, tmp_path):
    from ompl_tactical.cli.main import main
    from ompl_tactical.config import VehicleConfig
    from ompl_tactical.planning import TacticalPlanner

    lay = _layer(np.zeros((10, 10), bool))
    with pytest.raises(ConfigError, match=r"`radius_m` must be a finite radius > 0 m, got nan"):
        KinematicPlanner(lay, float("nan"))
    planner = TacticalPlanner(wall_and_box_field, VehicleConfig())
    with pytest.raises(ConfigError, match=r"`kinematics` must be none, dubins or reeds-shepp, got 'car'"):
        planner.plan((10, 10), (45, 10), 3.0, kinematics="car")
    r = planner.plan((10, 10), (45, 10), 3.0, start_heading=float("nan"))
    assert r.status.name == "INVALID_START" and "`start_heading` must be finite, got nan" in r.message
    code = main(["benchmark", "--mission", "mission1", "--kinematics", "dubins", "--planners", "astar_shortcut",
                 "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert code == 2 and "planner 'astar_shortcut' is refused under kinematics 'dubins': it shortcuts with straight motions" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "b").exists()
