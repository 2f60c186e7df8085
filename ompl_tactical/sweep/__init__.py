"""Benchmark sweeps on Dask: many problems x planners x runs, from a laptop to a cluster, with
the same command (:mod:`~ompl_tactical.sweep.spec`, :mod:`~ompl_tactical.sweep.tasks`,
:mod:`~ompl_tactical.sweep.logs`, :mod:`~ompl_tactical.sweep.runner`; ``ompl-tactical sweep``).
Needs ``dask[distributed]`` (``pip install 'ompl_tactical[sweep]'``)."""

from .logs import merge_logs, parse_log
from .spec import SweepSpec, Task, WorldSpec, load_spec

__all__ = ["SweepSpec", "WorldSpec", "Task", "load_spec", "merge_logs", "parse_log", "run_sweep", "merge_sweep"]


def __getattr__(name: str):
    if name in ("run_sweep", "merge_sweep", "SweepResult"):  # imports Dask: only when asked for
        from . import runner

        return getattr(runner, name)
    raise AttributeError(name)
