"""Figures of planned paths: 3-D over the terrain (like the paper's Fig. 1) and top-down
(like Fig. 2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geo.frame import unit_symbol
from ..terrain.terrain_map import TerrainMap
from .native_axes import label_native_axes
from .terrain_plot import draw_map, map_figsize, save_figure

__all__ = ["plot_paths_top", "plot_paths_3d", "MISSION_COLOURS"]

#: Mission 1 red (most reckless) ... mission 5 white (most tactical), as in the paper's Fig. 1.
MISSION_COLOURS = ["#e41a1c", "#ff7f00", "#4daf4a", "#377eb8", "#ffffff"]

#: The 3-D view's surface has at most this many facets across (every 5 m up to a 750 m map).
MAX_FACETS = 150


def _colour(i: int) -> str:
    return MISSION_COLOURS[i % len(MISSION_COLOURS)]


def plot_paths_top(tmap: TerrainMap, paths: list[tuple[str, np.ndarray]], path: str | Path,
                   start_xy, goal_xy, goal_radius_m: float, title: str = "Paths, top-down",
                   trajectories: list[np.ndarray | None] | None = None) -> Path:
    """Top-down map with each (label, (K, 3) waypoints) path; with ``trajectories`` ((N, 3+)
    sampled positions, one per path, or None), each trajectory is drawn solid over its path
    (then thin and dotted)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    fig, ax = plt.subplots(figsize=map_figsize(tmap), dpi=110)
    handles, sm = draw_map(ax, tmap, unexplored=False)
    for i, (label, wp) in enumerate(paths):
        traj = trajectories[i] if trajectories is not None else None
        if traj is None:
            ax.plot(wp[:, 0], wp[:, 1], "-", color=_colour(i), lw=1.8, label=label, path_effects=_outline())
            continue
        ax.plot(wp[:, 0], wp[:, 1], ":", color=_colour(i), lw=0.9)
        ax.plot(traj[:, 0], traj[:, 1], "-", color=_colour(i), lw=1.6, label=f"{label}: trajectory",
                path_effects=_outline())
    if trajectories is not None:
        ax.plot([], [], ":", color="grey", lw=0.9, label="planned path")
    ax.plot(*start_xy, "o", color="white", mec="black", ms=9, label="start $\\hat r_0$")
    ax.add_patch(Circle(goal_xy, goal_radius_m, fc="gold", ec="black", lw=1.0, zorder=5))
    ax.plot([], [], "o", color="gold", mec="black", label="goal disk $\\mathcal{G}$")
    ax.legend(handles=handles + ax.get_legend_handles_labels()[0], loc="upper center", bbox_to_anchor=(0.5, -0.09),
              ncol=4, fontsize=8, frameon=False)
    fig.colorbar(sm, ax=ax, shrink=0.8, label=f"terrain height [{unit_symbol(tmap.unit_scale)}]")
    ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


def _outline():
    import matplotlib.patheffects as pe

    return [pe.Stroke(linewidth=3.2, foreground="black"), pe.Normal()]


def plot_paths_3d(tmap: TerrainMap, paths: list[tuple[str, np.ndarray]], path: str | Path,
                  obstacle_points: np.ndarray | None = None, title: str = "Paths over the terrain",
                  step_m: float = 5.0, max_obstacle_points: int = 40000, seed: int = 0) -> Path:
    """3-D view: the ground surface, obstacle points and the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = tmap.voxels
    k = max(1, int(round(step_m / v.cell_m)), -(-max(v.shape) // MAX_FACETS))  # mplot3d slows with facets
    c = v.grid.centres()[::k, ::k]
    z = v.ground[::k, ::k]
    fig = plt.figure(figsize=(12, 9), dpi=110)
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(c[..., 0], c[..., 1], z, cmap="terrain", linewidth=0, antialiased=False, alpha=0.75,
                    rcount=z.shape[0], ccount=z.shape[1])
    if obstacle_points is not None and len(obstacle_points):
        rng = np.random.default_rng(seed)
        sel = obstacle_points if len(obstacle_points) <= max_obstacle_points else \
            obstacle_points[rng.choice(len(obstacle_points), max_obstacle_points, replace=False)]
        ax.scatter(sel[:, 0], sel[:, 1], sel[:, 2], s=0.3, c="#3b2f2f", alpha=0.5, depthshade=False)
    for i, (label, wp) in enumerate(paths):
        ax.plot(wp[:, 0], wp[:, 1], wp[:, 2] + 0.8, "-", color=_colour(i) if i < 4 else "#f5f5f5",
                lw=2.2, label=label, zorder=10)
    label_native_axes(ax, tmap.offset, tmap.unit_scale, "xyz")
    zr = np.nanmax(v.ground) - np.nanmin(v.ground)
    ext = v.grid.extent
    ax.set_box_aspect((ext[1] - ext[0], ext[3] - ext[2], max(zr * 4, 40)))
    ax.view_init(elev=38, azim=-120)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)
