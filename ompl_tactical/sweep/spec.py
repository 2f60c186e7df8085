"""The sweep specification (``SPEC.yaml``), validated at the edge.

.. code-block:: yaml

    config: my.yaml          # optional, relative to this file; default: the built-in defaults
    worlds:                  # each: a name and one of builtin / cloud / map
      - {name: world0, builtin: {seed: 0}}           # r0 and the goal disk of the built-in world
      - {name: park, cloud: park.las, start: [x, y], goal: [x, y], goal_radius: 16, units: ft}
      - {name: saved, map: out/map, start: [x, y], goal: [x, y]}   # `terrain --out` directory
    missions: [mission1, mission5]
    planners: [astar, RRTstar, BITstar, FMT]
    kinematics: [none]       # none | dubins | reeds-shepp
    time: 1.0                # seconds per run
    runs: 5                  # runs per (problem, planner)
    runs_per_task: 5         # a task runs this many (the last one of a planner the rest)
    seed: 0

A *problem* is (world, mission, kinematics); a *task* is (problem, planner, chunk of runs).
Coordinates and ``goal_radius`` are in the cloud's own frame and units, as for ``plan``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ConfigError

__all__ = ["SweepSpec", "WorldSpec", "Task", "load_spec"]

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
KINEMATICS = ("none", "dubins", "reeds-shepp")


@dataclass(frozen=True)
class WorldSpec:
    """One world: the built-in one (``seed``), a cloud file or a saved terrain map."""

    name: str
    kind: str  # builtin | cloud | map
    seed: int = 0
    path: str | None = None
    start: tuple[float, float] | None = None
    goal: tuple[float, float] | None = None
    goal_radius: float | None = None
    units: str | None = None


@dataclass(frozen=True)
class Task:
    """One Dask task: ``runs`` runs of ``planner`` on (world, mission, kinematics), chunk ``chunk``."""

    world: str
    mission: str
    kinematics: str
    planner: str
    chunk: int
    runs: int
    seed: int

    @property
    def problem(self) -> str:
        return f"{self.world}__{self.mission}__{self.kinematics}"

    @property
    def key(self) -> str:
        return f"{self.problem}__{self.planner}__c{self.chunk}"


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep (see the module docstring); ``source`` is the spec file."""

    worlds: tuple[WorldSpec, ...]
    missions: tuple[str, ...]
    planners: tuple[str, ...]
    kinematics: tuple[str, ...] = ("none",)
    time: float = 1.0
    runs: int = 5
    runs_per_task: int = 5
    seed: int = 0
    config: str | None = None
    source: str = "<memory>"
    _extra: dict = field(default_factory=dict, compare=False, repr=False)

    def tasks(self) -> list[Task]:
        """Every task, in a stable order (world, mission, kinematics, planner, chunk)."""
        out = []
        for w in self.worlds:
            for m in self.missions:
                for k in self.kinematics:
                    for p in self.planners:
                        done = 0
                        for c in range((self.runs + self.runs_per_task - 1) // self.runs_per_task):
                            n = min(self.runs_per_task, self.runs - done)
                            out.append(Task(w.name, m, k, p, c, n, self.seed + 1 + 7919 * c))
                            done += n
        return out

    def world(self, name: str) -> WorldSpec:
        return next(w for w in self.worlds if w.name == name)


def _where(source: str, key: str) -> str:
    return f"{source}: `{key}`"


def _number(value, where: str, positive: bool = True, integer: bool = False):
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or (positive and not value > 0) or value != value:
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{where} must be {kind}{' > 0' if positive else ''}, got {value!r}")
    return value


def _xy(value, where: str) -> tuple[float, float]:
    if not (isinstance(value, (list, tuple)) and len(value) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and v == v for v in value)):
        raise ConfigError(f"{where} must be [x, y] (two numbers, the cloud's frame and units), got {value!r}")
    return float(value[0]), float(value[1])


def _names(value, where: str, allowed=None) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not (isinstance(value, list) and value and all(isinstance(v, str) and v for v in value)):
        raise ConfigError(f"{where} must be a non-empty list of names, got {value!r}")
    if allowed is not None:
        bad = [v for v in value if v not in allowed]
        if bad:
            raise ConfigError(f"{where}: {bad[0]!r} is not one of {', '.join(allowed)}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{where} lists a name twice: {value}")
    return tuple(value)


def _world(raw, i: int, source: str, base: Path) -> WorldSpec:
    where = f"{source}: `worlds[{i}]`"
    if not isinstance(raw, dict):
        raise ConfigError(f"{where} must be a mapping with a name and one of builtin, cloud, map, got {raw!r}")
    unknown = set(raw) - {"name", "builtin", "cloud", "map", "start", "goal", "goal_radius", "units"}
    if unknown:
        raise ConfigError(f"{where}: unknown field {sorted(unknown)[0]!r} (expected name, builtin, cloud, map, start, "
                          "goal, goal_radius, units)")
    name = raw.get("name")
    if not (isinstance(name, str) and _NAME.match(name) and "__" not in name):
        raise ConfigError(f"{where}.name must be a word of letters, digits, '_', '-', '.' (no '__'), got {name!r}")
    kinds = [k for k in ("builtin", "cloud", "map") if k in raw]
    if len(kinds) != 1:
        raise ConfigError(f"{where} ({name}) must have exactly one of builtin, cloud, map, got {kinds or 'none'}")
    kind = kinds[0]
    radius = raw.get("goal_radius")
    if radius is not None:
        _number(radius, f"{where}.goal_radius")
    if kind == "builtin":
        b = raw["builtin"] or {}
        if not isinstance(b, dict) or set(b) - {"seed"}:
            raise ConfigError(f"{where}.builtin must be a mapping with an optional seed, got {b!r}")
        seed = _number(b.get("seed", 0), f"{where}.builtin.seed", positive=False, integer=True)
        return WorldSpec(name, "builtin", seed=seed, goal_radius=radius,
                         start=_xy(raw["start"], f"{where}.start") if "start" in raw else None,
                         goal=_xy(raw["goal"], f"{where}.goal") if "goal" in raw else None)
    path = raw[kind]
    if not isinstance(path, str) or not path:
        raise ConfigError(f"{where}.{kind} must be a path, got {path!r}")
    p = Path(path) if Path(path).is_absolute() else (base / path)
    if not p.exists():
        raise ConfigError(f"{where}.{kind}: {p} does not exist")
    for key in ("start", "goal"):
        if key not in raw:
            raise ConfigError(f"{where} ({name}): a {kind} needs `{key}: [x, y]` in its own frame and units")
    return WorldSpec(name, kind, path=str(p.resolve()), start=_xy(raw["start"], f"{where}.start"),
                     goal=_xy(raw["goal"], f"{where}.goal"), goal_radius=radius, units=raw.get("units"))


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate ``SPEC.yaml``; :class:`~ompl_tactical.errors.ConfigError` names the field."""
    import yaml

    from .._yaml import load_yaml

    path = Path(path)
    source = str(path)
    try:
        raw = load_yaml(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such sweep spec") from None
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: not readable YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: a sweep spec is a mapping (worlds, missions, planners, ...), got {type(raw).__name__}")
    known = {"config", "worlds", "missions", "planners", "kinematics", "time", "runs", "runs_per_task", "seed"}
    unknown = set(raw) - known
    if unknown:
        raise ConfigError(f"{path}: unknown field {sorted(unknown)[0]!r} (expected one of {', '.join(sorted(known))})")
    for key in ("worlds", "missions", "planners"):
        if key not in raw:
            raise ConfigError(f"{_where(source, key)} is required")
    base = path.resolve().parent
    worlds = raw["worlds"]
    if not isinstance(worlds, list) or not worlds:
        raise ConfigError(f"{_where(source, 'worlds')} must be a non-empty list, got {worlds!r}")
    ws = tuple(_world(w, i, source, base) for i, w in enumerate(worlds))
    if len({w.name for w in ws}) != len(ws):
        raise ConfigError(f"{_where(source, 'worlds')}: two worlds share a name")
    config = raw.get("config")
    if config is not None:
        p = Path(config) if Path(config).is_absolute() else base / config
        if not p.is_file():
            raise ConfigError(f"{_where(source, 'config')}: {p} does not exist")
        config = str(p.resolve())
    missions = _names(raw["missions"], _where(source, "missions"))
    for m in missions:
        if not _NAME.match(Path(m).stem) or "__" in m:
            raise ConfigError(f"{_where(source, 'missions')}: {m!r} is not a mission name")
    planners = _names(raw["planners"], _where(source, "planners"))
    kinematics = _names(raw.get("kinematics", ["none"]), _where(source, "kinematics"), KINEMATICS)
    runs = _number(raw.get("runs", 5), _where(source, "runs"), integer=True)
    per = _number(raw.get("runs_per_task", runs), _where(source, "runs_per_task"), integer=True)
    return SweepSpec(worlds=ws, missions=missions, planners=planners, kinematics=kinematics,
                     time=float(_number(raw.get("time", 1.0), _where(source, "time"))), runs=runs, runs_per_task=per,
                     seed=_number(raw.get("seed", 0), _where(source, "seed"), positive=False, integer=True),
                     config=config, source=source)
