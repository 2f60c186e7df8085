"""The OMPL adapters, and a regression test for every binding crash worked around."""

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tactical.config import config_from_dict
from ompl_tactical.errors import ConfigError

pytest.importorskip("ompl")


@pytest.fixture(autouse=True, scope="module")
def _quiet():
    from ompl_tactical._quiet import quiet_ompl

    quiet_ompl(False)


@pytest.fixture(scope="module")
def field_map(wall_field):
    return wall_field


def _problem(tmap, mission=(2.0, 0.0, 2.0), kinematics="none"):
    """The wall field's problem from (10, 10) to the disk at (50, 10); ``mission`` None: the defaults."""
    from ompl_tactical.ompl_plugin.problem import TerrainProblem
    from ompl_tactical.planning import GoalDisk

    cfg = config_from_dict({} if mission is None else {"planner": dict(zip(("mu1", "mu2", "mu3"), mission))})
    return TerrainProblem(tmap, cfg, (10.0, 10.0), GoalDisk((50.0, 10.0), 3.0), kinematics=kinematics)


def _iterations(n):
    from ompl import base as ob

    count = [0]

    def stop():
        count[0] += 1
        return count[0] > n

    return ob.PlannerTerminationCondition(stop)


def test_astar_path_is_valid_for_the_ompl_motion_validator(field_map):
    prob = _problem(field_map)
    res = prob.astar.plan((10, 10), (50, 10), 3.0).raise_for_status()
    mv = prob.motion_validator
    si = prob.si
    a, b = si.allocState(), si.allocState()
    for p, q in zip(res.waypoints[:-1], res.waypoints[1:]):
        a[0], a[1] = float(p[0]), float(p[1])
        b[0], b[1] = float(q[0]), float(q[1])
        assert mv.checkMotion(a, b), (p, q)
    # and a motion through the wall is not
    a[0], a[1], b[0], b[1] = 20.0, 10.0, 40.0, 10.0
    assert not mv.checkMotion(a, b)


@pytest.mark.parametrize("mission", [(2.0, 0.0, 2.0), (1.0, 0.9, 0.7), (0.1, 0.5, 0.5)])
def test_objective_cost_of_the_astar_path_is_astar_cost(field_map, mission):
    """One cost: the OMPL objective's (unscaled) eq. (3) cost of the A* path equals A*'s own
    reported cost to 1e-9, and the graph's stored edge weights add up to it within their
    float32 rounding (always from above)."""
    from ompl_tactical.planning import TacticalCost

    prob = _problem(field_map, mission)
    cost = TacticalCost(*mission)
    res = prob.astar.plan((10, 10), (50, 10), 3.0, cost).raise_for_status()
    ompl_cost = prob.objective.path_cost(res.waypoints[:, :2])
    assert ompl_cost == pytest.approx(res.cost, rel=1e-9)
    scaled = 0.0
    a, b = prob.si.allocState(), prob.si.allocState()
    for p, q in zip(res.waypoints[:-1], res.waypoints[1:]):
        a[0], a[1], b[0], b[1] = float(p[0]), float(p[1]), float(q[0]), float(q[1])
        scaled += prob.objective.motionCost(a, b).value()
    assert scaled * (1 - mission[1]) == pytest.approx(res.cost, rel=1e-9)


@pytest.mark.parametrize("mission", [(2.0, 0.0, 2.0), (1.0, 0.9, 0.7)])
def test_shortcut_astar_is_valid_and_never_costs_more(field_map, mission):
    """A* + shortcut: every motion passes the OMPL motion validator, and the eq. (3) cost is
    at most A*'s (strictly less here: the graph path zig-zags along mesh edges)."""
    prob = _problem(field_map, mission)
    costs = {}
    for name in ("astar", "astar_shortcut"):
        ss = prob.simple_setup()
        ss.setPlanner(prob.make_planner(name))
        assert ss.solve(1.0) and ss.haveExactSolutionPath()
        path = ss.getSolutionPath()
        for k in range(path.getStateCount() - 1):
            assert prob.motion_validator.checkMotion(path.getState(k), path.getState(k + 1))
        costs[name] = prob.objective.path_cost(prob.path_xy(ss))
    assert costs["astar_shortcut"] <= costs["astar"] + 1e-9
    assert costs["astar_shortcut"] < costs["astar"] - 0.1, costs


@settings(max_examples=100, deadline=None)
@given(x1=st.floats(1, 59), y1=st.floats(1, 39), x2=st.floats(1, 59), y2=st.floats(1, 39),
       mu=st.tuples(st.floats(0.05, 3), st.floats(0, 0.95), st.floats(0.05, 3)))
def test_objective_is_admissible_for_the_euclidean_cost_to_go(field_map, x1, y1, x2, y2, mu):
    from ompl_tactical.ompl_plugin.objective import KappaObjective
    from ompl_tactical.planning import TacticalCost
    from ompl_tactical.terrain import TraversabilityMap

    prob = _objective_problem(field_map)
    obj = KappaObjective(prob.si, prob.layer, TacticalCost(*mu))
    a, b = prob.si.allocState(), prob.si.allocState()
    a[0], a[1], b[0], b[1] = x1, y1, x2, y2
    cost = obj.motionCost(a, b).value()
    euclid = float(np.hypot(x2 - x1, y2 - y1))
    assert cost >= euclid - 1e-9
    assert obj.motionCostHeuristic(a, b).value() <= cost + 1e-9
    # same minimisers: the scaled cost is the eq. (3) cost / (1 - mu2)
    assert cost == pytest.approx(obj.segment_cost(x1, y1, x2, y2) / (1 - mu[1]))
    assert isinstance(prob.layer, TraversabilityMap) and prob.layer is prob.astar.layer


_PROBLEMS = {}


def _objective_problem(tmap):
    if "p" not in _PROBLEMS:
        _PROBLEMS["p"] = _problem(tmap)
    return _PROBLEMS["p"]


def test_mu2_one_is_handled(field_map, caplog):
    import logging

    from ompl_tactical.ompl_plugin.objective import KappaObjective
    from ompl_tactical.planning import TacticalCost

    prob = _objective_problem(field_map)
    with caplog.at_level(logging.WARNING):
        obj = KappaObjective(prob.si, prob.layer, TacticalCost(1.0, 1.0, 1.0))
    assert obj.scale == 1.0 and "no admissible cost-to-go" in caplog.text


def test_goal_samples_lie_in_the_disk_and_are_valid(field_map):
    prob = _objective_problem(field_map)
    s = prob.si.allocState()
    for _ in range(50):
        prob.goal_region.sampleGoal(s)
        assert prob.goal_region.distanceGoal(s) == 0.0
        assert prob.goal_region.isSatisfied(s)
        assert prob.checker.isValid(s) is True
    s[0], s[1] = 10.0, 10.0
    assert prob.goal_region.distanceGoal(s) == pytest.approx(40.0 - 3.0)


@pytest.mark.parametrize("name", [pytest.param("RRTstar", marks=pytest.mark.slow),
                                  pytest.param("InformedRRTstar", marks=pytest.mark.slow),
                                  "BITstar", "FMT", "RRTConnect"])
def test_sampling_planners_solve_on_an_iteration_budget(field_map, name):
    from ompl import util as ou

    ou.RNG.setSeed(7)
    prob = _objective_problem(field_map)
    ss = prob.simple_setup()
    ss.setPlanner(prob.make_planner(name))
    ss.getProblemDefinition().clearSolutionPaths()
    status = ss.solve(_iterations(20000 if name != "FMT" else 200000))
    assert ss.haveExactSolutionPath(), (name, status)
    xy = prob.path_xy(ss)
    assert np.hypot(*(xy[-1] - (50.0, 10.0))) <= 3.0 + 1e-6
    assert xy[:, 1].max() > 27.0  # round the wall


def test_validity_checker_returns_python_bool_to_cpp(field_map):
    """Regression: a numpy.bool_ from isValid gives std::bad_cast inside C++ planners."""
    from ompl import base as ob
    from ompl import geometric as og

    from ompl_tactical.ompl_plugin.checkers import TerrainValidityChecker

    prob = _objective_problem(field_map)
    si = ob.SpaceInformation(prob.space)  # no custom motion validator: C++ calls isValid itself
    checker = TerrainValidityChecker(si, prob.layer)
    si.setStateValidityChecker(checker)
    si.setup()
    s = si.allocState()
    s[0], s[1] = 10.0, 10.0
    assert type(checker.isValid(s)) is bool
    ss = og.SimpleSetup(si)
    start = si.allocState()
    start[0], start[1] = 10.0, 10.0
    goal = si.allocState()
    goal[0], goal[1] = 50.0, 10.0
    ss.setStartAndGoalStates(start, goal, 2.0)
    ss.setPlanner(og.RRTConnect(si))
    ss.solve(_iterations(20000))
    assert ss.haveExactSolutionPath()
    assert checker.calls > 50  # C++ called the Python checker, and took its answers


def test_astar_planner_status_is_a_plannerstatus(field_map):
    """Regression: returning a bool or the bare enum from solve() raises std::bad_cast."""
    from ompl import base as ob

    prob = _objective_problem(field_map)
    ss = prob.simple_setup()
    planner = prob.make_planner("astar")
    ss.setPlanner(planner)
    status = ss.solve(1.0)
    assert status == ob.PlannerStatus.EXACT_SOLUTION
    assert isinstance(planner.solve(_iterations(1)), ob.PlannerStatus)
    assert planner.last_result.reached_goal


BENCH_SCRIPT = textwrap.dedent("""
    import sys
    import numpy as np
    sys.path.insert(0, {tests!r})
    from conftest import flat_field
    from test_ompl_plugin import _problem
    from ompl_tactical.ompl_plugin.benchmark import run_benchmark, read_runs
    prob = _problem(flat_field([60, 40], [(29.5, 30.5, 0, 28, 3000)], 40000, 0))
    paths = run_benchmark(prob, ["astar", "RRTstar", "BITstar"], 0.3, 3, {out!r}, progress=False,
                          experiment="flat_field_none")
    runs = read_runs(paths["db"])
    print("RUNS", len(runs), sum(r.solved for r in runs if r.planner == "TacticalAStar"))
""")


@pytest.mark.slow
def test_python_planner_inside_ompl_benchmark_survives_repeated_runs(tmp_path):
    """Regression: a Python planner in ompl.tools.Benchmark read a freed start state on its second
    run and segfaulted (getStartState ownership), and got no start at all when clear() skipped
    super().clear(). In a subprocess, so a crash fails the test instead of the suite."""
    from pathlib import Path

    code = BENCH_SCRIPT.format(tests=str(Path(__file__).parent), out=str(tmp_path / "bm"))
    # The crashes this guards against are deterministic (every attempt crashes once the workaround
    # is removed); one unexplained failure was seen once in a full-suite run and never reproduced
    # in 30 attempts, so a second attempt is allowed before failing.
    attempts = []
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
        attempts.append(f"rc={out.returncode}\n{out.stdout[-800:]}\n{out.stderr[-1500:]}")
        if out.returncode == 0 and "RUNS 9 3" in out.stdout:  # 3 planners x 3 runs; A* solved all 3
            break
    else:
        pytest.fail("\n---\n".join(attempts))
    import sqlite3

    con = sqlite3.connect(str(tmp_path / "bm" / "benchmark.db"))
    names = {r[0] for r in con.execute("SELECT name FROM plannerConfigs")}
    cols = {r[1] for r in con.execute("PRAGMA table_info(runs)")}
    exp = con.execute("SELECT * FROM experiments").fetchone()
    exp_cols = [r[1] for r in con.execute("PRAGMA table_info(experiments)")]
    con.close()
    assert names == {"geometric_TacticalAStar", "geometric_RRTstar", "geometric_kBITstar"}
    assert {"solution_cost", "path_length_3d", "solution_valid", "time", "solved", "status"} <= cols
    # the experiment's properties: Planner Arena tells experiments apart by them
    props = dict(zip(exp_cols, exp))
    assert props["name"] == "flat_field_none"  # the whole name, not its last word
    assert {"mu1", "mu2", "mu3", "mission", "map", "kinematics", "vehicle_width_m", "objective"} <= set(props)
    assert float(props["mu1"]) == 2.0 and float(props["mu2"]) == 0.0 and props["kinematics"] == "none"
    log = (tmp_path / "bm" / "benchmark.log").read_text()
    assert log.startswith("OMPL version") and "solution cost REAL" in log and "path length 3d REAL" in log
    assert "Optimization Objective: Path Length" not in log
    assert "Optimization Objective: kappa-weighted length, eq. (3), mu1 = 2, mu2 = 0, mu3 = 2" in log
    assert "16 experiment properties" in log
    con = sqlite3.connect(str(tmp_path / "bm" / "benchmark.db"))
    astar = con.execute("SELECT best_cost, solution_cost, graph_states FROM runs JOIN plannerConfigs ON "
                        "runs.plannerid = plannerConfigs.id WHERE plannerConfigs.name = 'geometric_TacticalAStar'"
                        ).fetchall()
    progress = con.execute("SELECT COUNT(*) FROM progress JOIN runs ON progress.runid = runs.id JOIN plannerConfigs "
                           "ON runs.plannerid = plannerConfigs.id WHERE plannerConfigs.name = "
                           "'geometric_TacticalAStar'").fetchone()[0]
    con.close()
    # from each run's finish to the 0.3 s limit every 0.05 s (A* takes < 0.3 s here)
    assert all(b == pytest.approx(c) and n > 0 for b, c, n in astar) and progress >= 3 * 2


def test_merge_run_columns_keeps_the_grammar():
    from ompl_tactical.ompl_plugin.benchmark import merge_run_columns

    log = ("geometric_RRTstar\n1 common properties\nrange = 0\n2 properties for each run\ntime REAL\n"
           "solved BOOLEAN\n2 runs\n0.5; 1; \n0.7; 0; \n.\n")
    out = merge_run_columns(log, {"RRTstar": [(12.5, 11.0, True), (float("nan"), float("nan"), False)]})
    assert "5 properties for each run" in out and "solution valid BOOLEAN" in out
    assert "0.5; 1; 12.500000; 11.000000; 1; " in out and "0.7; 0; nan; nan; 0; " in out


def test_prm_is_refused_with_the_reason():
    from ompl_tactical.ompl_plugin.benchmark import parse_planners

    with pytest.raises(ConfigError, match=r"planner 'PRMstar' is refused: PRM and PRM\* deadlock with Python callbacks"):
        parse_planners("astar,PRMstar")
    with pytest.raises(ConfigError, match=r"unknown planner 'magic'; offered: astar, astar_shortcut, BFMT, BITstar"):
        parse_planners("astar,magic")
    assert parse_planners("astar, RRTstar") == ["astar", "RRTstar"]


def test_every_planner_of_the_wheel_is_discovered():
    """From ``ompl.geometric`` itself: OMPL 2.0.1's wheel has 14 geometric planners; all but the
    PRM family and AORRTC are offered, BFMT not with Dubins curves (each refusal has its reason)."""
    from ompl_tactical.ompl_plugin.benchmark import parse_planners
    from ompl_tactical.ompl_plugin.planners import (
        geometric_planners,
        offered_planners,
        refusal,
    )

    wheel = set(geometric_planners())
    assert {"RRTstar", "BITstar", "FMT", "BFMT", "AORRTC", "SORRTstar", "KPIECE1", "PRM", "PRMstar"} <= wheel
    offered = parse_planners("all")
    assert set(offered) == (wheel | {"astar", "astar_shortcut"}) - {"PRM", "PRMstar", "AORRTC"}
    assert "BFMT" not in offered_planners("dubins") and "BFMT" in offered_planners("reeds-shepp")
    assert "astar_shortcut" not in parse_planners("all", "dubins")
    assert "not" in refusal("BFMT", "dubins") and refusal("RRT", "dubins") is None
    with pytest.raises(ConfigError, match=r"planner 'BFMT' is refused under kinematics 'dubins': bidirectional"):
        parse_planners("astar,BFMT", "dubins")


@pytest.mark.slow
def test_every_offered_planner_solves_a_small_field(field_map):
    """Each planner the wheel offers, 1 s on the wall field: an exact solution the problem's own
    check accepts (FMT* / BFMT* with the sample count that fits the second)."""
    from ompl_tactical.ompl_plugin.benchmark import parse_planners

    prob = _problem(field_map, (1.0, 0.9, 0.7))
    for name in parse_planners("all"):
        ss = prob.simple_setup()
        ss.setPlanner(prob.make_planner(name, time_s=1.0))
        ss.solve(1.0)
        assert ss.haveExactSolutionPath(), name
        assert prob.check_solution(ss) is None, (name, prob.check_solution(ss))


@pytest.mark.slow
def test_aorrtc_still_breaks_inside_the_benchmark(tmp_path):
    """Why AORRTC is refused: inside ompl.tools.Benchmark the binding calls our goal region's
    distanceGoal with a SpaceInformation (a TypeError here, a segfault on the built-in world).
    Run in a child process, bypassing the refusal; when a wheel fixes it, this fails: lift it.
    Up to three children: the bug is intermittent (a clean-clone CI run once saw a child finish;
    here 20 of 20 broke: 12 TypeErrors, 8 segfaults), so one child that finishes is no fix; a
    fixed wheel finishes all three."""
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from conftest import flat_field
        from ompl_tactical import config
        from ompl_tactical._quiet import quiet_ompl
        from ompl_tactical.config import config_from_dict
        from ompl_tactical.ompl_plugin.benchmark import run_benchmark
        from ompl_tactical.ompl_plugin.problem import TerrainProblem
        from ompl_tactical.planning import GoalDisk
        quiet_ompl(False)
        config.REFUSED_PLANNERS.pop("AORRTC")
        tmap = flat_field([60, 40], [(29.5, 30.5, 0, 28, 3000)], 40000, 0)
        cfg = config_from_dict({{"planner": {{"mu1": 1.0, "mu2": 0.9, "mu3": 0.7}}}})
        prob = TerrainProblem(tmap, cfg, (10.0, 10.0), GoalDisk((50.0, 10.0), 3.0), kinematics="none")
        run_benchmark(prob, ["AORRTC"], 0.5, 2, {str(tmp_path / "b")!r}, progress=False)
        print("BENCHMARK RAN")
    """)
    for _ in range(3):
        out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                             cwd=tmp_path)
        broken = out.returncode != 0 or "not subscriptable" in out.stderr or "BENCHMARK RAN" not in out.stdout
        if broken:
            break
        shutil.rmtree(tmp_path / "b", ignore_errors=True)
    assert broken, "AORRTC now runs inside the Benchmark: lift its refusal in config.REFUSED_PLANNERS"


def test_batch_planners_get_samples_that_fit_the_time(field_map):
    prob = _problem(field_map)
    n1 = prob.make_planner("FMT", time_s=0.5).getNumSamples()
    n2 = prob.make_planner("FMT", time_s=8.0).getNumSamples()
    assert 200 <= n1 <= n2 <= 20000 and n2 > n1
    assert prob.make_planner("FMT").getNumSamples() == 1000  # OMPL's default without a time


@pytest.mark.slow
def test_cli_benchmark_is_quiet(tmp_path):
    """No OMPL log lines and no nanobind leak report in normal output."""
    cfg = tmp_path / "small.yaml"
    cfg.write_text("world:\n  size_m: 150\n  start_xy_m: [20, 20]\n  goal_offset_m: [100, 90]\n"
                   "  drive_line_spacing_m: 40\n  scan_spacing_m: 25\n")
    out = subprocess.run([sys.executable, "-m", "ompl_tactical.cli.main", "benchmark", "--config", str(cfg),
                          "--mission", "mission1", "--planners", "astar,RRTstar", "--time", "0.2", "--runs", "2",
                          "--kinematics", "none",
                          "--out", str(tmp_path / "b")], capture_output=True, text=True, timeout=600,
                         env={**__import__("os").environ, "OMPL_TACTICAL_CACHE": str(tmp_path / "cache")})
    assert out.returncode == 0, out.stderr[-2000:]
    assert "leaked" not in out.stderr and "Info:" not in out.stdout + out.stderr
    assert "TacticalAStar" in out.stdout
    assert (tmp_path / "b" / "benchmark.png").stat().st_size > 5000


def _wall_cloud_file(path):
    """A 60 m x 40 m flat cloud with a wall across it (x = 30 m, y < 28 m), 5 km east of the origin."""
    rng = np.random.default_rng(3)
    g = rng.uniform([0, 0], [60, 40], (30000, 2))
    ground = np.column_stack([g, rng.normal(0, 0.02, len(g))])
    wall = np.column_stack([rng.uniform(29.5, 30.5, 3000), rng.uniform(0, 28, 3000), rng.uniform(0.3, 1.5, 3000)])
    np.save(path, np.vstack([ground, wall]) + [5000.0, 0.0, 0.0])


@pytest.mark.slow
def test_cli_benchmark_on_a_cloud_file(tmp_path):
    """`benchmark --cloud` plans between the given points of a user's cloud (its frame and units)."""
    _wall_cloud_file(tmp_path / "c.npy")
    out = subprocess.run([sys.executable, "-m", "ompl_tactical.cli.main", "benchmark", "--cloud",
                          str(tmp_path / "c.npy"), "--start", "5010", "10", "--goal", "5050", "10",
                          "--goal-radius", "3", "--mission", "mission5", "--planners", "astar,BITstar", "--kinematics", "none",
                          "--time", "0.3", "--runs", "2", "--out", str(tmp_path / "b")],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    import sqlite3

    con = sqlite3.connect(str(tmp_path / "b" / "benchmark.db"))
    rows = con.execute("SELECT plannerConfigs.name, runs.solved, runs.solution_cost FROM runs JOIN plannerConfigs "
                       "ON runs.plannerid = plannerConfigs.id").fetchall()
    con.close()
    astar = [r for r in rows if r[0].endswith("TacticalAStar")]
    assert len(astar) == 2 and all(r[1] == 1 and r[2] > 40 for r in astar)
    bad = subprocess.run([sys.executable, "-m", "ompl_tactical.cli.main", "benchmark", "--cloud",
                          str(tmp_path / "c.npy"), "--mission", "mission5", "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "--start X Y and --goal X Y are required" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def test_bad_start_or_goal_is_refused_before_ompl_sees_it(field_map):
    """Regression: a NaN start passed the cell test and crashed the validity checker; now the
    problem refuses it (and starts in obstacles, off-map goals) with the library's error."""
    from ompl_tactical.errors import ConfigError, PlanningError
    from ompl_tactical.ompl_plugin.problem import TerrainProblem
    from ompl_tactical.planning import GoalDisk, mission_config
    from ompl_tactical.status import PlanStatus

    cfg = mission_config("mission5")
    with pytest.raises(PlanningError, match=r"`start` must be two finite numbers") as e:
        TerrainProblem(field_map, cfg, (float("nan"), 10.0), GoalDisk((50.0, 10.0), 3.0))
    assert e.value.status is PlanStatus.INVALID_START
    strict = mission_config("mission5", config_from_dict({"planner": {"snap_radius_m": 0.5}}))
    with pytest.raises(PlanningError, match=r"start \(30.00, 10.00\) m is in an obstacle") as e:
        TerrainProblem(field_map, strict, (30.0, 10.0), GoalDisk((50.0, 10.0), 3.0))
    with pytest.raises(PlanningError, match=r"goal disk .* is outside the map") as e:
        TerrainProblem(field_map, cfg, (10.0, 10.0), GoalDisk((500.0, 10.0), 3.0))
    assert e.value.status is PlanStatus.INVALID_GOAL
    with pytest.raises(ConfigError, match=r"`goal` centre must be two finite numbers"):
        GoalDisk((float("nan"), 1.0), 3.0)
    with pytest.raises(ConfigError, match=r"`goal` centre must be two finite numbers"):
        GoalDisk(("a", 1.0), 3.0)
    # the checkers themselves are safe for NaN
    prob = _objective_problem(field_map)
    s = prob.si.allocState()
    s[0], s[1] = float("nan"), 10.0
    assert prob.checker.isValid(s) is False


def test_astar_reports_infeasible_as_infeasible(cut_off_field):
    """A goal cut off by a wall: our A* inside OMPL answers INFEASIBLE (it was TIMEOUT)."""
    from ompl import base as ob

    from ompl_tactical.ompl_plugin.problem import TerrainProblem
    from ompl_tactical.planning import GoalDisk, mission_config

    tmap = cut_off_field
    prob = TerrainProblem(tmap, mission_config("mission1"), (10.0, 20.0), GoalDisk((50.0, 20.0), 3.0),
                          kinematics="none")
    ss = prob.simple_setup()
    ss.setPlanner(prob.make_planner("astar"))
    status = ss.solve(1.0)
    assert status.getStatus() == ob.PlannerStatus.INFEASIBLE


def test_prm_is_refused_by_the_library_too(field_map):
    """Regression: make_planner('PRMstar') was accepted and solve() never returned."""
    prob = _objective_problem(field_map)
    for name in ("PRM", "PRMstar"):
        with pytest.raises(ConfigError, match=rf"planner '{name}' is refused: PRM and PRM\* deadlock"):
            prob.make_planner(name)


def test_ompl_misuse_gives_the_library_errors(field_map):
    from ompl_tactical.errors import PlanningError
    from ompl_tactical.ompl_plugin.astar_planner import TacticalAStar

    prob = _objective_problem(field_map)
    with pytest.raises(ConfigError, match=r"`max_skip` must be >= 2, got 1"):
        TacticalAStar(prob.si, prob.astar, prob.cost, prob.goal, shortcut=True, max_skip=1)
    ss = prob.simple_setup()
    with pytest.raises(PlanningError, match=r"the planner found no solution path"):
        prob.path_xy(ss)


@pytest.mark.parametrize("kinematics", ["dubins", "reeds-shepp"])
def test_se2_problem_kinematic_astar_and_a_sampling_planner(field_map, kinematics):
    """In the wheel's Dubins / Reeds-Shepp space: our kinematic A* (an ob.Planner) solves, every
    state of its path is valid at its own heading, and the curve objective's cost of the path
    equals the planner's own eq. (3) cost within the chord error; RRTConnect solves too."""
    from ompl import util as ou

    from ompl_tactical.ompl_plugin.problem import TerrainProblem
    from ompl_tactical.planning import GoalDisk, mission_config

    ou.RNG.setSeed(3)
    cfg = mission_config("mission5")
    prob = TerrainProblem(field_map, cfg, (10.0, 10.0), GoalDisk((50.0, 10.0), 3.0), kinematics=kinematics)
    assert prob.radius_m == pytest.approx(cfg.planning_radius_m)
    ss = prob.simple_setup()
    planner = prob.make_planner("astar")
    assert planner.getName() == "TacticalKinematicAStar"
    ss.setPlanner(planner)
    ss.solve(5.0)
    assert ss.haveExactSolutionPath()
    path = ss.getSolutionPath()
    assert all(prob.checker.isValid(path.getState(i)) for i in range(path.getStateCount()))
    xy = prob.path_xy(ss)
    assert np.hypot(*(xy[-1] - (50.0, 10.0))) <= 3.0 + 1e-6 and xy[:, 1].max() > 27.0  # round the wall
    own = planner.last_result.cost
    assert prob.objective.path_cost(xy) == pytest.approx(own, rel=0.02)
    with pytest.raises(ConfigError, match="astar_shortcut' is refused under kinematics .*: it shortcuts with straight"):
        prob.make_planner("astar_shortcut")
    with pytest.raises(ConfigError, match=r"simplify\(\) shortcuts with straight motions, which kinematics"):
        prob.simplify(path)
    ss2 = prob.simple_setup()
    ss2.setPlanner(prob.make_planner("RRTConnect"))
    ss2.solve(5.0)
    assert ss2.haveExactSolutionPath()
    xy2 = prob.path_xy(ss2)
    assert np.hypot(*(xy2[-1] - (50.0, 10.0))) <= 3.0 + 1e-6


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "code"), [("SIGINT", 130), ("SIGTERM", 143)])
def test_signal_while_ompl_plans_exits_cleanly(tmp_path, sig, code):
    """Regression: Ctrl-C (or SIGTERM) while BIT* planned aborted the process ('terminate called
    without an active exception', exit 134) and left a temporary output directory; now the
    signal waits for the end of the run, then unwinds: exit 130 / 143, no output, no debris."""
    import signal
    import time

    _wall_cloud_file(tmp_path / "c.npy")
    proc = subprocess.Popen([sys.executable, "-m", "ompl_tactical.cli.main", "benchmark", "--cloud",
                             str(tmp_path / "c.npy"), "--start", "5010", "10", "--goal", "5050", "10",
                             "--goal-radius", "3", "--mission", "mission5", "--planners", "BITstar",
                             "--kinematics", "none", "--time", "2", "--runs", "60", "--out", str(tmp_path / "b")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(12)  # setup takes ~3 s: by now BIT* is planning
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err[-2000:]
    assert "terminate called" not in err and "stopping after the current run" in err
    assert not (tmp_path / "b").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".b.tmp")]


def test_a_start_the_layer_rejects_is_snapped_for_every_planner(field_map):
    """Regression: a start beside the wall (too close for the vehicle) was snapped by our A* but
    handed as it was to OMPL's planners, which then failed every run ('invalid start')."""
    from ompl import util as ou

    from ompl_tactical.ompl_plugin.problem import TerrainProblem
    from ompl_tactical.planning import GoalDisk, mission_config

    ou.RNG.setSeed(5)
    prob = TerrainProblem(field_map, mission_config("mission1"), (28.9, 10.0), GoalDisk((50.0, 10.0), 3.0),
                          kinematics="none")
    assert 0 < prob.start_snapped_m <= 5.0 and prob.layer.is_valid(*prob.start_xy)
    ss = prob.simple_setup()
    ss.setPlanner(prob.make_planner("RRTConnect"))
    ss.solve(5.0)
    assert ss.haveExactSolutionPath()
    np.testing.assert_allclose(prob.path_xy(ss)[0], prob.start_xy)


def test_claimed_solutions_are_checked(field_map):
    """A solution is checked, not taken on the planner's word: a path that starts elsewhere,
    one that stops short of the goal disk and one that crosses the wall are refused, each with
    why; the A* path passes."""
    from ompl import geometric as og

    prob = _problem(field_map)
    ss = prob.simple_setup()
    ss.setPlanner(prob.make_planner("astar"))
    ss.solve(1.0)
    assert prob.check_solution(ss) is None
    pdef = ss.getProblemDefinition()

    def claim(points):
        pdef.clearSolutionPaths()
        path = og.PathGeometric(prob.si)
        st = prob.si.allocState()
        for x, y in points:
            st[0], st[1] = float(x), float(y)
            path.append(st)
        pdef.addSolutionPath(path, False, 0.0, "test")
        return prob.check_solution(ss)

    assert claim([(12.0, 10.0), (50.0, 10.0)]).startswith("it starts at (12.00, 10.00), not at the start")
    assert claim([(10.0, 10.0), (20.0, 10.0), (50.0, 10.0)]) == "motion 1 of 2 is not valid"  # through the wall
    assert "outside the goal disk" in claim([(10.0, 10.0), (15.0, 10.0)])


def test_simplify_never_raises_the_kappa_cost(field_map):
    """Our simplifier on an RRTConnect path: fewer states, same ends, valid, and the eq. (3) cost
    never higher (OMPL's PathSimplifier optimises length and can raise it)."""
    from ompl import util as ou

    ou.RNG.setSeed(11)
    prob = _problem(field_map, mission=(1.0, 0.9, 0.7))
    ss = prob.simple_setup()
    ss.setPlanner(prob.make_planner("RRTConnect"))
    ss.solve(5.0)
    assert ss.haveExactSolutionPath()
    path = ss.getSolutionPath()
    path.interpolate(200)  # dense, so there is something to shortcut
    before = np.array([[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())])
    short = prob.simplify(path)
    after = np.array([[short.getState(i)[0], short.getState(i)[1]] for i in range(short.getStateCount())])
    assert len(after) < len(before)
    np.testing.assert_allclose(after[[0, -1]], before[[0, -1]])
    assert prob.objective.path_cost(after) <= prob.objective.path_cost(before) + 1e-9
    assert all(prob.layer.motion_valid(a, b) for a, b in zip(after[:-1], after[1:]))
    with pytest.raises(ConfigError, match=r"`max_skip` must be an integer >= 2, got 1"):
        prob.simplify(path, max_skip=1)


@pytest.mark.parametrize("kinematics", ["none", "dubins"])
def test_any_ompl_path_to_a_trajectory(field_map, kinematics, tmp_path):
    """One call from any planner's solution to the trajectory and attitude (issue 15, item 5)."""
    from ompl import geometric as og

    from ompl_tactical.errors import PlanningError
    prob = _problem(field_map, None, kinematics)
    ss = prob.simple_setup()
    ss.setPlanner(og.RRTConnect(prob.si))
    ss.solve(2.0)
    traj = prob.trajectory(ss)
    assert np.hypot(*(traj.position[0, :2] - (10.0, 10.0))) < 0.5
    assert np.hypot(*(traj.position[-1, :2] - (50.0, 10.0))) <= 3.0 + 0.5
    assert np.isfinite(traj.euler_ypr).all() and traj.t[-1] > 0
    traj.to_csv(tmp_path / "t.csv", offset_m=np.zeros(3))
    if kinematics != "none":  # RRTConnect's raw Dubins path: strict says where the spline overshoots
        from ompl_tactical.errors import TrajectoryError

        try:
            prob.trajectory(ss, strict=True)
        except TrajectoryError as exc:
            assert "tighter than min_turn_radius_m" in str(exc) or "outside" in str(exc)
    assert (tmp_path / "t.csv").read_text().startswith("t,x,y,z")
    ss2 = prob.simple_setup()
    with pytest.raises(PlanningError, match=r"not a solution of this problem: no exact solution path"):
        prob.trajectory(ss2)


def test_best_cost_is_reported_in_eq3_metres():
    """OMPL's best cost (run column and progress samples) is the objective's internal
    eq. (3) x 1 / (1 - mu2); the log gets it back in the unit of ``solution cost``."""
    from ompl_tactical.ompl_plugin.benchmark import rescale_best_cost

    log = ("geometric_RRTstar\n1 common properties\nrange = 0\n3 properties for each run\nbest cost DOUBLE\n"
           "time REAL\nsolution cost REAL\n2 runs\n4000; 1.5; 400.0; \ninf; 1.5; nan; \n"
           "2 progress properties for each run\nbest cost DOUBLE\ntime REAL\n2 runs\n"
           "inf,0.05,;4500,0.1,;4000,0.15,;\ninf,0.05,;\n.\n")
    out = rescale_best_cost(log, 0.1)
    assert "400; 1.5; 400.0; " in out and "inf; 1.5; nan; " in out
    assert "inf,0.05,;450,0.1,;400,0.15,;" in out
    assert rescale_best_cost(log, 1.0) == log
    assert out.count("\n") == log.count("\n")


def test_our_planner_rows_get_best_cost_states_and_progress():
    from ompl_tactical.ompl_plugin.benchmark import fill_our_planner_rows

    log = ("geometric_TacticalAStar\n1 common properties\nx = 0\n3 properties for each run\n"
           "graph motions INTEGER\ngraph states INTEGER\ntime REAL\n2 runs\n0; 0; 0.2; \n0; 0; 0.1; \n.\n"
           "geometric_RRTstar\n0 common properties\n1 properties for each run\ntime REAL\n1 runs\n1.0; \n.\n")
    out = fill_our_planner_rows(log, {"TacticalAStar": [(400.5, 0.2, 1234), (400.5, 0.1, 1200)]}, 99)
    assert "4 properties for each run\ngraph motions INTEGER\ngraph states INTEGER\ntime REAL\nbest cost DOUBLE" in out
    assert "99; 1234; 0.2; 400.500000; " in out and "99; 1200; 0.1; 400.500000; " in out
    assert "2 progress properties for each run\nbest cost DOUBLE\ntime REAL\n2 runs\n400.500000,0.200000,;" in out
    assert out.split("geometric_RRTstar")[1] == log.split("geometric_RRTstar")[1]  # others untouched
    # sampled as OMPL samples an anytime planner, from the finish to the time limit (Planner
    # Arena's loess smoother crashes on a planner with a handful of rows); a failed run: one row
    out = fill_our_planner_rows(log, {"TacticalAStar": [(400.5, 0.12, 1234), (float("nan"), 0.1, 1200)]}, 99,
                                time_limit_s=0.3, period_s=0.05)
    progress = out.split("2 runs\n")[-1].split("\n")
    assert progress[0] == "".join(f"400.500000,{t:.6f},;" for t in (0.12, 0.15, 0.2, 0.25, 0.3))
    assert progress[1] == "nan,0.100000,;"


def test_benchmark_figure_labels_every_planner(tmp_path):
    """Short labels for our planners (the long class names ran into their neighbours), and a
    planner that never solved keeps a labelled column saying so."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ompl_tactical.ompl_plugin.benchmark import BenchmarkRun
    from ompl_tactical.plots import plot_benchmark

    runs = [BenchmarkRun("TacticalAStarShortcut", True, 0.2, 0.2, 400.0, 420.0),
            BenchmarkRun("RRTstar", True, 1.0, 0.05, 410.0, 415.0),
            BenchmarkRun("FMT", False, 1.0, float("nan"), float("nan"), float("nan"))]
    shown = {}
    real_savefig = plt.Figure.savefig

    def spy(fig, *a, **k):
        shown["labels"] = [t.get_text() for t in fig.axes[-1].get_xticklabels()]
        shown["texts"] = [t.get_text() for ax in fig.axes for t in ax.texts]
        return real_savefig(fig, *a, **k)

    plt.Figure.savefig = spy
    try:
        path = plot_benchmark(runs, tmp_path / "b.png")
    finally:
        plt.Figure.savefig = real_savefig
    assert path.stat().st_size > 10_000
    assert shown["labels"] == ["A* + shortcut", "RRTstar", "FMT"]
    assert shown["texts"].count("no solution") == 2


def test_benchmark_simplification_never_raises_the_cost(field_map, tmp_path):
    """With ``simplify``, OMPL's 'simplified solution' columns hold the cost-non-increasing
    shortcut of every valid path: never above the unsimplified cost, in any run."""
    import sqlite3

    from ompl_tactical.ompl_plugin.benchmark import run_benchmark

    prob = _problem(field_map, (1.0, 0.9, 0.7))
    paths = run_benchmark(prob, ["astar", "RRTConnect"], 0.3, 3, tmp_path / "b", progress=False, simplify=True)
    con = sqlite3.connect(str(paths["db"]))
    rows = con.execute("SELECT solution_cost, simplified_solution_cost, simplified_solution_length, "
                       "simplification_time FROM runs WHERE solution_valid = 1").fetchall()
    con.close()
    assert len(rows) == 6
    for cost, s_cost, s_len, s_time in rows:
        assert s_cost <= cost + 1e-6 and s_len > 0 and s_time >= 0
    assert any(s_cost < cost - 1.0 for cost, s_cost, _, _ in rows)  # RRTConnect's detours do get cut
    with pytest.raises(ConfigError, match=r"`simplify` shortcuts with straight motions"):
        run_benchmark(_problem(field_map, None, "dubins"), ["astar"], 0.3, 1, tmp_path / "c", progress=False, simplify=True)


def test_benchmark_refuses_an_experiment_name_that_ompls_log_reader_would_cut(field_map, tmp_path):
    """OMPL's log reader keeps only the last word of the 'Experiment' line: the CLI once wrote
    'mission5 (none)' and Planner Arena's problem menu showed '(none)'. A name with whitespace is
    refused before any planning, with a one-word suggestion."""
    from ompl_tactical.ompl_plugin.benchmark import run_benchmark

    with pytest.raises(ConfigError, match=r"`experiment` must be one non-empty word .* e\.g\. 'mission5_\(none\)'"):
        run_benchmark(_problem(field_map), ["astar"], 0.3, 1, tmp_path / "b", progress=False,
                      experiment="mission5 (none)")
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("mission", [(2.0, 0.0, 2.0), (1.0, 0.9, 0.7)])
def test_relaxation_lowers_the_shortcut_and_keeps_every_motion_valid(field_map, mission):
    """The corners of the straight shortcut settle towards the eq. (3) optimum: never above the
    plain shortcut's cost (strictly below with the tactical mu), every motion still valid, the
    ends unchanged; densifying never splits a motion into invalid pieces."""
    from ompl_tactical.planning.simplify import shortcut_polyline

    prob = _problem(field_map, mission)
    ss = prob.simple_setup()
    ss.setPlanner(prob.make_planner("astar"))
    assert ss.solve(1.0)
    xy = prob.path_xy(ss)
    plain = shortcut_polyline(prob.layer, prob.objective.field, xy, relax=False)
    relaxed = shortcut_polyline(prob.layer, prob.objective.field, xy)
    cost = prob.objective.path_cost
    assert cost(relaxed) <= cost(plain) + 1e-9 <= cost(xy) + 2e-9
    if mission[1] > 0:
        assert cost(relaxed) < cost(plain) - 0.05, (cost(relaxed), cost(plain))
    assert np.allclose(relaxed[0], xy[0]) and np.allclose(relaxed[-1], xy[-1])
    assert all(prob.layer.motion_valid(a, b) for a, b in zip(relaxed[:-1], relaxed[1:]))


@pytest.fixture(scope="module")
def bumpy_field():
    """``wall_field``'s layout on wavy ground (0.8 m waves): splitting a segment there changes its
    3-D length, which a flat field never shows."""
    from ompl_tactical.pointcloud import prepare_cloud
    from ompl_tactical.terrain import build_terrain_map

    rng = np.random.default_rng(4)
    g = rng.uniform([0, 0], [60, 40], (40000, 2))
    ground = np.column_stack([g, 0.8 * np.sin(g[:, 0] / 2.0) * np.cos(g[:, 1] / 3.0)])
    w = np.column_stack([rng.uniform(29.5, 30.5, 3000), rng.uniform(0, 28, 3000), rng.uniform(1.0, 2.5, 3000)])
    labels = np.r_[np.zeros(len(ground)), np.ones(len(w))].astype(np.int8)
    return build_terrain_map(prepare_cloud(np.vstack([ground, w]), labels), labels)


@pytest.mark.parametrize("seed", range(4))
def test_shortcut_never_raises_the_cost_on_uneven_ground(bumpy_field, seed):
    """Regression: densifying for the relaxation split segments whose 3-D length then grew over
    the waves, and SORRT*'s simplified cost came out above its own in 3 runs of 10 (built-in
    world, mission 1). Any polyline, its simplification costs no more, relaxed or not."""
    from ompl_tactical.planning.simplify import shortcut_polyline

    prob = _problem(bumpy_field, (1.0, 0.9, 0.7))
    res = prob.astar.plan((10, 10), (50, 10), 3.0).raise_for_status()
    rng = np.random.default_rng(seed)
    xy = np.asarray(res.waypoints, np.float64)[:, :2]
    xy = xy[np.sort(rng.choice(len(xy), size=max(3, len(xy) // (seed + 2)), replace=False))]
    xy[1:-1] += rng.normal(0, 0.3 * seed, (len(xy) - 2, 2))
    cost = prob.objective.path_cost
    for relax in (False, True):
        out = shortcut_polyline(prob.layer, prob.objective.field, xy, relax=relax)
        assert cost(out) <= cost(xy) + 1e-6, (relax, cost(out), cost(xy))
        # a near-optimal input (an anytime planner's late path) is where the split showed
        again = shortcut_polyline(prob.layer, prob.objective.field, out, relax=relax)
        assert cost(again) <= cost(out) + 1e-6, (relax, cost(again), cost(out))
