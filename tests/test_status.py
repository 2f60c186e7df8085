"""Outcomes are values of one enum family; failures are the library's exceptions."""

import pytest

from ompl_tactical.errors import PlanningError, SimulationError, TacticalError
from ompl_tactical.status import DriveStatus, PlanStatus, Status


def test_one_family():
    assert issubclass(PlanStatus, Status) and issubclass(DriveStatus, Status)
    assert PlanStatus.EXACT_SOLUTION.ok and DriveStatus.REACHED_GOAL.ok
    assert not any(s.ok for s in PlanStatus if s is not PlanStatus.EXACT_SOLUTION)
    assert not any(s.ok for s in DriveStatus if s is not DriveStatus.REACHED_GOAL)
    assert str(DriveStatus.NO_PATH) == "no_path" and str(PlanStatus.INVALID_GOAL) == "Invalid goal"


def test_plan_status_mirrors_ompl():
    ob = pytest.importorskip("ompl.base")
    for s in PlanStatus:
        converted = s.to_ompl()
        assert isinstance(converted, ob.PlannerStatus)
        assert converted.getStatus() == getattr(ob.PlannerStatus, s.name)


def test_planning_error_carries_its_status():
    e = PlanningError("start is in an obstacle", PlanStatus.INVALID_START)
    assert isinstance(e, TacticalError) and isinstance(e, ValueError) and e.status is PlanStatus.INVALID_START


def test_guidance_loop_refuses_a_bad_seed():
    from ompl_tactical.config import TacticalConfig
    from ompl_tactical.guidance import GuidanceLoop

    for seed in (-1, 1.5, "3", True):
        with pytest.raises(SimulationError, match=r"`seed` must be an integer >= 0, got"):
            GuidanceLoop(None, TacticalConfig(), seed=seed)
