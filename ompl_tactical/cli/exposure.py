"""``ompl-tactical exposure RUN_DIR``: score the paths of a ``plan``, ``demo`` or ``simulate`` run
against observers of a threat model, and write ``RUN_DIR/exposure.json``.

Built-in world runs are scored on the true world (:class:`~ompl_tactical.world.exposure.ExposureMeter`:
observers at open spots, lines of sight ray-cast through the world's mesh). A ``plan`` on a real
cloud is scored against the cloud's own surface (the highest return of each 1 m cell; open spots
are cells whose highest return is within 0.5 m of their lowest), lines of sight by viewshed
sweeps (:mod:`ompl_tactical._viewshed`). The planner never reads these observers: their seed is
``--observer-seed`` (default: the configuration's ``exposure.seed``).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ..errors import ConfigError, TacticalError
from ._common import load, say

__all__ = ["run"]

#: An open spot of a real cloud: its highest return within this of its lowest (m).
OPEN_SPOT_M = 0.5


def _read_csv(path: Path, columns=("x", "y", "z")) -> np.ndarray:
    try:
        header = path.read_text().splitlines()[0].split(",")
        idx = [header.index(c) for c in columns]
        return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)[:, idx]
    except (OSError, IndexError, ValueError) as exc:
        raise TacticalError(f"{path}: not a path file with columns {','.join(columns)} ({exc})") from None


def _run_paths(run_dir: Path) -> tuple[dict[str, np.ndarray], str | None, int | None]:
    """(name -> path in the run's file frame, the cloud it was planned on or None, built-in seed)."""
    if (run_dir / "simulate.json").is_file():  # the built-in world of the configuration given
        try:
            info = json.loads((run_dir / "simulate.json").read_text())
        except (OSError, ValueError) as exc:
            raise TacticalError(f"{run_dir / 'simulate.json'}: not readable JSON ({exc})") from None
        return {info.get("mission") or "drive": _read_csv(run_dir / "drive.csv")}, None, None
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        raise TacticalError(f"{run_dir}: no summary.json or simulate.json: not a plan, demo or simulate run directory")
    try:
        summary = json.loads(summary_path.read_text())
    except (OSError, ValueError) as exc:
        raise TacticalError(f"{summary_path}: not readable JSON ({exc})") from None
    if isinstance(summary.get("missions"), list):  # demo
        seed = int((summary.get("world") or {}).get("seed", 0))
        paths = {m["name"]: _read_csv(run_dir / m["name"] / "path.csv") for m in summary["missions"]
                 if m.get("reached_goal") and (run_dir / m["name"] / "path.csv").is_file()}
        return paths, None, seed
    source = str(summary.get("cloud", ""))
    name = summary.get("name") or "plan"
    path = _read_csv(run_dir / "path.csv")
    if source.startswith("builtin world seed "):
        return {name: path}, None, int(source.rsplit(" ", 1)[1])
    return {name: path}, source, None


def _cloud_meter(cloud, config):
    """A scorer of local-frame paths against the cloud's own surface."""
    from .._viewshed import draw_observers, viewsheds
    from ..terrain.grid import Grid
    from ..terrain.lowest_surface import cell_minimum, fill_push_pull
    from ..terrain.visibility import max_height_surface
    from ..world.exposure import exposure_of_counts, path_samples

    pts = cloud.points
    grid = Grid.covering(pts[:, :2], 1.0, origin=pts[:, :2].min(axis=0))
    low = cell_minimum(pts[:, 2], grid.flat_index(pts[:, :2]), grid.size).reshape(grid.shape)
    seen = np.isfinite(low)
    ground = fill_push_pull(low)
    surface = max_height_surface(pts, grid, ground)
    open_rc = np.argwhere(seen & (surface - ground <= OPEN_SPOT_M))
    if len(open_rc) == 0:
        raise TacticalError(f"{cloud.source}: no open spot to stand an observer on")
    rng = np.random.default_rng([config.seed, 0x0B5E7E])
    pick = open_rc[rng.choice(len(open_rc), size=config.candidates if config.threat == "vantage" else config.observers,
                              replace=len(open_rc) < config.candidates)]
    if config.threat == "vantage":
        _, sizes = viewsheds(surface, ground, 1.0, pick[:, 0], pick[:, 1], config.eye_height_m,
                             config.target_height_m, config.range_m)
        pick = pick[draw_observers(pick, sizes, "vantage", config.observers, rng)]
    count, _ = viewsheds(surface, ground, 1.0, pick[:, 0], pick[:, 1], config.eye_height_m,
                         config.target_height_m, config.range_m)

    def score(path_local: np.ndarray) -> dict:
        r, c, _ = grid.index(path_samples(path_local, config.sample_step_m)[:, :2])
        ex = exposure_of_counts(count[r, c])
        return {**ex.as_dict(), "samples": ex.samples}

    return score


def run(args) -> int:
    """Carry out ``exposure``; returns the exit status."""
    from .._atomic import atomic_path

    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise TacticalError(f"{run_dir}: no such run directory")
    config = load(args)
    e = config.exposure
    changes = {k: v for k, v in (("threat", args.threat), ("observers", args.observers), ("seed", args.observer_seed),
                                 ("range_m", args.range)) if v is not None}
    try:
        e = dataclasses.replace(e, **changes)
    except ConfigError as exc:
        raise ConfigError(f"exposure: {exc}") from None
    paths, source, world_seed = _run_paths(run_dir)
    if not paths:
        raise TacticalError(f"{run_dir}: no path reached its goal; nothing to score")
    scores = {}
    if source is None:
        from ..world import build_world
        from ..world.exposure import ExposureMeter

        world_seed = config.world.seed if world_seed is None else world_seed
        world = build_world(dataclasses.replace(config.world, seed=world_seed))
        meter = ExposureMeter(world, e)
        where = f"the true built-in world (seed {world_seed})"
        for name, xyz in paths.items():
            ex = meter(xyz)
            scores[name] = {**ex.as_dict(), "samples": ex.samples}
    else:
        from ..pointcloud import read_cloud

        if not Path(source).is_file():
            raise TacticalError(f"{run_dir / 'summary.json'}: the cloud it was planned on, {source}, is not there "
                                "(run from the directory the plan ran in)")
        cloud = read_cloud(source)
        score = _cloud_meter(cloud, e)
        where = f"the surface of {source}"
        for name, xyz in paths.items():
            scores[name] = score(cloud.from_native(xyz))
    out = {"threat": e.threat, "observers": e.observers, "observer_seed": e.seed, "range_m": e.range_m,
           "eye_height_m": e.eye_height_m, "target_height_m": e.target_height_m, "evaluated_on": where,
           "paths": scores}
    if len(scores) == 1:
        out.update(next(iter(scores.values())))
    with atomic_path(run_dir / "exposure.json") as tmp:
        tmp.write_text(json.dumps(out, indent=2) + "\n")
    for name, s in scores.items():
        say(f"{name}: seen {100 * s['exposure_share']:.1f} % of its length, {s['exposure_mean_observers']:.2f} "
            f"observers on average ({e.observers} {e.threat} observers, seed {e.seed}, {e.range_m:g} m, on {where})")
    say(f"wrote {run_dir / 'exposure.json'}")
    return 0
