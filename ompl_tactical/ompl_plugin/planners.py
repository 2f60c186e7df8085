"""Which planners run on a terrain problem: ours, and every geometric planner the installed
OMPL wheel has, discovered from ``ompl.geometric`` (not a hard-coded list), each either
offered or refused with the reason; sample counts for the batch planners (FMT*, BFMT*)
that fit the time they are given.
"""

from __future__ import annotations

import functools
import time

import numpy as np

from ..config import REFUSED_PLANNERS
from ..errors import ConfigError

__all__ = ["OUR_PLANNERS", "geometric_planners", "offered_planners", "refusal", "check_planner",
           "check_planner_kinematics", "batch_samples"]

#: Our planners (``ob.Planner`` subclasses in :mod:`.astar_planner`).
OUR_PLANNERS = ("astar", "astar_shortcut")

#: Refused under some kinematics: planner -> (the kinematics, the reason).
_REFUSED_UNDER_KINEMATICS = {
    "astar_shortcut": (("dubins", "reeds-shepp"), "it shortcuts with straight motions, which a turning radius "
                                                  "forbids; use 'astar' (the kinematic A*)"),
    "BFMT": (("dubins",), "bidirectional FMT* joins trees through motions it takes as reversible; Dubins curves "
                          "are not, and on a 60 m field it overran a 2 s budget 8x without a solution"),
}


@functools.lru_cache(maxsize=1)
def geometric_planners() -> tuple[str, ...]:
    """Names of the installed wheel's geometric planners: the ``ompl.geometric`` classes
    deriving from ``ompl.base.Planner`` (14 in OMPL 2.0.1's wheel)."""
    import inspect

    from ompl import base as ob
    from ompl import geometric as og

    names = []
    for name in dir(og):
        obj = getattr(og, name)
        if inspect.isclass(obj) and obj is not ob.Planner:
            try:
                if issubclass(obj, ob.Planner):
                    names.append(name)
            except TypeError:
                continue
    return tuple(sorted(names))


def refusal(name: str, kinematics: str = "none") -> str | None:
    """Why ``name`` is not run on a problem with these kinematics, or None when it is."""
    if name in REFUSED_PLANNERS:
        return REFUSED_PLANNERS[name]
    under, why = _REFUSED_UNDER_KINEMATICS.get(name, ((), None))
    return why if kinematics in under else None


def offered_planners(kinematics: str = "none") -> tuple[str, ...]:
    """Every planner that runs with these kinematics: ours, then the wheel's, refused ones left out."""
    names = OUR_PLANNERS + geometric_planners()
    return tuple(n for n in names if refusal(n, kinematics) is None)


def check_planner_kinematics(name: str, kinematics: str) -> None:
    """Refuse a planner the kinematics forbid (a ConfigError saying why and what to use)."""
    under, why = _REFUSED_UNDER_KINEMATICS.get(name, ((), None))
    if kinematics in under:
        raise ConfigError(f"planner {name!r} is refused under kinematics {kinematics!r}: {why}")


def check_planner(name: str, kinematics: str = "none") -> None:
    """Raise :class:`ConfigError` unless ``name`` is a planner that runs with these kinematics."""
    check_planner_kinematics(name, kinematics)
    if name in REFUSED_PLANNERS:
        raise ConfigError(f"planner {name!r} is refused: {REFUSED_PLANNERS[name]}")
    if name not in OUR_PLANNERS + geometric_planners():
        raise ConfigError(f"unknown planner {name!r}; offered: {', '.join(offered_planners(kinematics))}")


def batch_samples(problem, time_s: float, share: float = 0.5, floor: int = 200, ceiling: int = 20000) -> int:
    """A sample count for FMT* / BFMT* that fits ``time_s``: they draw all their samples first and
    do not stop on time, so too many overrun the budget and too few find no way.

    Calibrated on this problem: one FMT* run with ``floor`` samples is timed (motion checks
    and the objective's costs included), and the time is taken to grow as ``n log n``; the
    largest doubling of ``floor`` expected to take at most ``share`` of ``time_s`` is used.
    """
    from ompl import geometric as og

    ss = problem.simple_setup()
    probe = og.FMT(problem.si)
    probe.setNumSamples(floor)
    ss.setPlanner(probe)
    t0 = time.perf_counter()
    ss.solve(max(1.0, time_s))
    per = (time.perf_counter() - t0) / (floor * np.log(floor))
    n = floor
    while n * 2 <= ceiling and per * (2 * n) * np.log(2 * n) <= share * time_s:
        n *= 2
    return int(n)
