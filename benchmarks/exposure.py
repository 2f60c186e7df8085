"""Benchmark: is the covert mission less exposed than mission 1, against observers it never saw?

On the built-in world (seed 0): one terrain map, one search graph, the visibility prior of
the planner's threat model (``--threat``, ``prior_candidates`` spots drawn with ``prior_seed``
1) attached once; then missions 1-5 (Table I) and the covert preset (mission 1's cost plus
``mu4`` x the prior; ``--mu4`` lists further weights to sweep) are planned with the default
kinematic A*, and each path is scored by the true world's exposure meter (Open3D ray casting
against the world's mesh) for ``--seeds`` evaluation seeds (100, 101, ...: never the prior's),
under the vantage threat (10 observers within 200 m, drawn among 400 open spots with
probability proportional to their viewshed squared) and the uniform one (the project's
default meter: 50 observers within 100 m). Printed per path: length and its ratio to mission
1's, mean (and standard deviation over the seeds) of the share seen and of the mean number of
observers, and their ratios to mission 1's. Then the bound: per evaluation seed an *oracle* path
that knows that seed's vantage observers (their exact viewsheds on the true surface as its prior:
the share of them that see each cell, for the mean observers, and whether any does, for the share
seen; mission 1's and mission 5's kappa with weights 3-300; the least exposed path within the first
covert path's length, and within 1.15x mission 1's), and the share of the oracle's reduction the
covert mission achieves. Last the *blind* bound: one path for every seed, planned on the mean of
those seeds' exact fields (of either kind), which no planner blind to the seed's observers can
beat at the same length trade-off.

    python benchmarks/exposure.py [--seeds 20] [--mu4 5,20] [--threat vantage] [--prior-seeds 1]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from ompl_tactical.config import ExposureConfig, TacticalConfig
from ompl_tactical.pipeline import attach_visibility_prior, terrain_from_cloud
from ompl_tactical.planning import TacticalCost, TacticalPlanner, mission_config
from ompl_tactical.world import builtin_cloud
from ompl_tactical.world.exposure import ExposureMeter

VANTAGE = ExposureConfig(threat="vantage", observers=10, range_m=200.0)
UNIFORM = ExposureConfig()


def _path_length(xyz: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())


def _covert_name(paths: dict) -> str:
    """The covert preset's path, or the first covert weight's where the preset found none."""
    return "covert" if "covert" in paths else next(n for n in paths if n.startswith("covert"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="evaluation seeds (100, 101, ...)")
    ap.add_argument("--mu4", default="5,20", help="further covert weights to sweep (on the preset's kappa)")
    ap.add_argument("--threat", default="vantage", choices=("uniform", "vantage"), help="the planner's threat model")
    ap.add_argument("--candidates", type=int, default=None, help="the prior's candidate spots (default: the config's)")
    ap.add_argument("--prior-seeds", default="1", help="the prior's seeds: the first for every path, the others "
                    "for the covert preset again (how much its outcome owes to one draw of candidates)")
    ap.add_argument("--out", default="out/exposure", help="where the figures go")
    ap.add_argument("--no-oracle", dest="oracle", action="store_false",
                    help="skip the bound (an evaluation-aware path per seed)")
    ap.add_argument("--kinematics", default=None, choices=("none", "dubins", "reeds-shepp"),
                    help="planner kinematics (default: the configuration's, dubins)")
    args = ap.parse_args()
    base = TacticalConfig()
    if args.kinematics:
        base = dataclasses.replace(base, planner=dataclasses.replace(base.planner, kinematics=args.kinematics))
    prior_seeds = [int(v) for v in args.prior_seeds.split(",") if v]
    prior_cfg = dataclasses.replace(VANTAGE if args.threat == "vantage" else UNIFORM, prior_seed=prior_seeds[0])
    if args.candidates:
        prior_cfg = dataclasses.replace(prior_cfg, prior_candidates=args.candidates)
    base = dataclasses.replace(base, exposure=prior_cfg)
    world, cloud = builtin_cloud(base.world)
    stage = terrain_from_cloud(cloud, base, 0)
    planner = TacticalPlanner(stage.tmap, base.vehicle, base.planner)
    t0 = time.perf_counter()
    prior = attach_visibility_prior(planner.layer, cloud.points, base)
    print(f"visibility prior ({prior.threat}, {prior.candidates} candidate spots, {prior.range_m:g} m): "
          f"{time.perf_counter() - t0:.2f} s, {prior.rays_per_s:.3g} rays/s; mean probability "
          f"{prior.probability[planner.layer.valid].mean():.3f}")
    w = world.config
    paths = {}
    for name in [f"mission{k}" for k in range(1, 6)] + ["covert"] + [f"covert mu4={m}" for m in args.mu4.split(",") if m]:
        cfg = mission_config(name.split()[0], base)  # the covert rows: the preset's kappa, its mu4 or the swept one
        cost = TacticalCost.from_config(cfg.planner)
        if "=" in name:
            cost = dataclasses.replace(cost, mu4=float(name.split("=")[1]))
        res = planner.plan(w.start_xy_m, w.goal_xy_m, w.goal_radius_m, cost)
        if not res:
            print(f"{name}: did not reach the goal ({res.status})")
            continue
        paths[name] = np.asarray(res.waypoints)
    for seed in prior_seeds[1:]:
        other = attach_visibility_prior(planner.layer, cloud.points, dataclasses.replace(
            base, exposure=dataclasses.replace(base.exposure, prior_seed=seed)))
        res = planner.plan(w.start_xy_m, w.goal_xy_m, w.goal_radius_m,
                           TacticalCost.from_config(mission_config("covert", base).planner))
        print(f"visibility prior with seed {seed}: {other.seconds:.2f} s")
        if res:
            paths[f"covert, prior {seed}"] = np.asarray(res.waypoints)
    planner.layer.set_visibility(prior.probability)
    meters = {"vantage": [ExposureMeter(world, dataclasses.replace(VANTAGE, seed=100 + k)) for k in range(args.seeds)],
              "uniform": [ExposureMeter(world, dataclasses.replace(UNIFORM, seed=100 + k)) for k in range(args.seeds)]}
    ref = {}
    rows = {}
    print(f"{'path':18s} {'length':>8s} {'x m1':>6s} | {'vantage: seen':>14s} {'x m1':>6s} {'obs':>12s} {'x m1':>6s} "
          f"| {'uniform: seen':>14s} {'x m1':>6s} {'obs':>12s} {'x m1':>6s}")
    for name, xyz in paths.items():
        length = _path_length(xyz)
        cells = [f"{name:18s} {length:7.1f}m {length / _path_length(paths['mission1']):6.3f}"]
        for threat, ms in meters.items():
            ex = [m(xyz) for m in ms]
            share = np.array([e.share for e in ex])
            obs = np.array([e.mean_observers for e in ex])
            if name == "mission1":
                ref[threat] = (share.mean(), obs.mean())
            rows.setdefault(name, {})[threat] = (length, share.mean(), share.std(), obs.mean())
            cells.append(f"{share.mean():7.3f}+-{share.std():.3f} {share.mean() / ref[threat][0]:6.3f} "
                         f"{obs.mean():6.3f}+-{obs.std():.2f} {obs.mean() / ref[threat][1]:6.3f}")
        print(" | ".join(cells), flush=True)
    bound = oracle(world, planner, paths, meters["vantage"], base, args) if args.oracle else {}
    figures(Path(args.out), planner.layer, paths, rows, bound, args.seeds)


def figures(out: Path, layer, paths, rows, bound, seeds: int) -> None:
    """The prior under the paths (top-down) and exposure against length (vantage threat)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    g = layer.grid
    x0, y0 = g.origin_xy
    ny, nx = g.shape
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    im = ax.imshow(layer.visibility, origin="lower", cmap="magma", extent=(x0, x0 + nx * g.cell_m, y0, y0 + ny * g.cell_m))
    fig.colorbar(im, ax=ax, label="P(seen by one observer of the threat model)")
    for name, color in (("mission1", "tab:cyan"), ("mission5", "tab:green")):
        ax.plot(paths[name][:, 0], paths[name][:, 1], color=color, lw=1.6, label=name)
    covert = _covert_name(paths)
    ax.plot(paths[covert][:, 0], paths[covert][:, 1], color="white", lw=1.6, label=covert)
    ax.set(xlabel="x (m, local frame)", ylabel="y (m)", title="visibility prior (vantage) under the paths")
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(out / "prior_paths.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for name, r in rows.items():
        length, share, sd, _ = r["vantage"]
        ax.errorbar(length, share, yerr=sd / np.sqrt(max(seeds, 1)), fmt="o" if name.startswith("mission") else "s",
                    capsize=3, label=name)
    for label, (length, share) in bound.items():
        blind = label.startswith("blind, ")
        ax.plot(length, share, "kP" if blind else "k*", ms=10 if blind else 12)
        ax.annotate(f"blind bound ({label[7:]})" if blind else f"oracle ({label})", (length, share),
                    textcoords="offset points", xytext=(5, -10 if blind else 5), fontsize=7)
    ax.set(xlabel="path length (m)", ylabel="share seen (vantage; mean, standard error over seeds)",
           title="exposure against length")
    ax.legend(fontsize=7)
    fig.savefig(out / "exposure_vs_length.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    print(f"wrote {out / 'prior_paths.png'}, {out / 'exposure_vs_length.png'}")


def oracle(world, planner, paths, meters, base, args) -> None:
    """The bounds. Per evaluation seed, paths that know that seed's vantage observers (their exact
    viewsheds on the true surface as the prior, mission 1's and mission 5's kappa with weights
    3-300); for each length budget (the covert
    path's length, and the issue's 1.15x mission 1), the least exposed one within it. Then the
    *blind* bound: one path for all seeds, planned on the mean of those seeds' exact fields, known
    exactly for these seeds, on mission 1's and mission 5's kappa with weights 1-300. Each measure
    has its field: a path's mean observers is the path integral of the share of observers that
    see each cell, its share seen the path integral of whether any does (the seeds' mean of that:
    the probability that the cell is seen), up to the sweep's 2.5-D lines of sight; so at each
    weight's own trade-off of length no planner that does not see the seed's observers does
    better, however good its prior. Both fields are swept for both bounds and the best path
    within each budget kept. (Between two swept weights a path of intermediate length can do a
    little better than either: the bound is a Lagrangian one, as fine as its sweep.)
    Restores the planner's own prior afterwards."""
    from ompl_tactical._viewshed import viewsheds
    from ompl_tactical.world.exposure import true_surface

    layer = planner.layer
    own = layer.visibility
    covert_name = _covert_name(paths)
    budgets = {f"{covert_name}'s length": _path_length(paths[covert_name]),
               "1.15x mission 1": 1.15 * _path_length(paths["mission1"])}
    surface, ground = true_surface(world, layer.grid.cell_m)
    w = world.config
    m1, m5 = mission_config("mission1", base), mission_config("mission5", base)
    rows = {b: [] for b in budgets}
    ref = []
    fields = {"observers": [], "seen": []}
    for meter in meters:
        eyes = meter.observers
        rc = np.clip(np.floor(eyes[:, 1::-1] / layer.grid.cell_m).astype(np.int64), 0, surface.shape[0] - 1)
        acc, _ = viewsheds(surface, ground, layer.grid.cell_m, rc[:, 0], rc[:, 1], VANTAGE.eye_height_m,
                           VANTAGE.target_height_m, VANTAGE.range_m)
        # a path's mean observers integrates the share of observers that see each cell; its share
        # seen integrates whether any does: each measure has its own field to plan on
        fields["observers"].append(acc / len(eyes))
        fields["seen"].append((acc > 0).astype(np.float64))
        tried = []
        for field in fields.values():
            layer.set_visibility(np.clip(field[-1], 0.0, 1.0))
            for kappa, mu4 in [(k, m) for k in (m1, m5) for m in (3.0, 10.0, 30.0, 100.0, 300.0)]:
                cost = dataclasses.replace(TacticalCost.from_config(kappa.planner), mu4=mu4)
                res = planner.plan(w.start_xy_m, w.goal_xy_m, w.goal_radius_m, cost)
                if res:
                    xyz = np.asarray(res.waypoints)
                    tried.append((_path_length(xyz), meter(xyz)))
        e1, ec = meter(paths["mission1"]), meter(paths[covert_name])
        ref.append((e1.share, e1.mean_observers, ec.share, ec.mean_observers))
        for b, limit in budgets.items():
            fits = [(length, e) for length, e in tried if length <= limit * 1.0001] or \
                [(_path_length(paths[covert_name]), ec)]
            length, best = min(fits, key=lambda f: f[1].share)
            fewest = min(fits, key=lambda f: f[1].mean_observers)[1]
            rows[b].append((best.share, fewest.mean_observers, length))
    s1, o1, sc, oc = np.mean(ref, axis=0)
    found = {}
    for b, vals in rows.items():
        s, o, length = np.mean(vals, axis=0)
        found[b] = (length, s)
        print(f"oracle within {b} ({budgets[b]:.1f} m), knowing each seed's vantage observers: seen {s:.3f} "
              f"({s / s1:.3f}x mission 1), observers {o:.3f} ({o / o1:.3f}x); {covert_name} achieves "
              f"{(s1 - sc) / max(s1 - s, 1e-9):.0%} of its share reduction, {(o1 - oc) / max(o1 - o, 1e-9):.0%} of "
              "its observer reduction")
    blind = []
    for measure, field in fields.items():  # the mean over the seeds: each cell's expected value of the measure
        layer.set_visibility(np.clip(np.mean(field, axis=0), 0.0, 1.0))
        for kappa, cfg, weights in (("mission1", m1, (1, 2, 3, 5, 7, 10, 15, 20, 30, 50, 100, 300)),
                                    ("mission5", m5, (3, 10, 30, 100, 300))):
            for mu4 in map(float, weights):
                res = planner.plan(w.start_xy_m, w.goal_xy_m, w.goal_radius_m,
                                   dataclasses.replace(TacticalCost.from_config(cfg.planner), mu4=mu4))
                if res:
                    xyz = np.asarray(res.waypoints)
                    ex = [m(xyz) for m in meters]
                    blind.append((_path_length(xyz), np.mean([e.share for e in ex]),
                                  np.mean([e.mean_observers for e in ex]),
                                  f"{measure} field, {kappa} kappa, mu4={mu4:g}"))
    layer.set_visibility(own)
    for length, s, o, label in blind:
        print(f"blind bound path ({label}): {length:.1f} m ({length / _path_length(paths['mission1']):.3f}x), "
              f"seen {s:.3f} ({s / s1:.3f}x mission 1), observers {o:.3f} ({o / o1:.3f}x)")
    for b, limit in budgets.items():
        fits = [f for f in blind if f[0] <= limit * 1.0001]
        if not fits:
            print(f"blind bound within {b}: no path that short")
            continue
        by_share, by_obs = min(fits, key=lambda f: f[1]), min(fits, key=lambda f: f[2])
        found[f"blind, {b}"] = (by_share[0], by_share[1])
        print(f"blind bound within {b} ({limit:.1f} m), one path for all seeds, planned on their mean field: "
              f"seen {by_share[1]:.3f} ({by_share[1] / s1:.3f}x mission 1; {by_share[3]}), observers "
              f"{by_obs[2]:.3f} ({by_obs[2] / o1:.3f}x; {by_obs[3]}); {covert_name} achieves "
              f"{(s1 - sc) / max(s1 - by_share[1], 1e-9):.0%} / {(o1 - oc) / max(o1 - by_obs[2], 1e-9):.0%} of it")
    return found


if __name__ == "__main__":
    main()
