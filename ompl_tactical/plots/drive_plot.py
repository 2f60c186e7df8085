"""Pictures of an online drive: the final map with the driven path, and an animation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from .terrain_plot import save_figure

__all__ = ["plot_drive", "animate_drive"]

_SEEN = "#d9d2c3"
_UNSEEN = "#f4f4f4"
_OCC = "#c0392b"


def _map_rgb(seen: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    from matplotlib.colors import to_rgb

    img = np.empty(seen.shape + (3,))
    img[:] = to_rgb(_UNSEEN)
    img[seen] = to_rgb(_SEEN)
    img[occupied] = to_rgb(_OCC)
    return img


def plot_drive(seen: np.ndarray, occupied: np.ndarray, size_m: float, driven_xy: np.ndarray,
               full_map_path: np.ndarray | None, start_xy, goal_xy, goal_radius_m: float, path: str | Path,
               title: str = "Online drive") -> Path:
    """The map as built at the end, the driven path, and the plan made with the full map known."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Patch

    fig, ax = plt.subplots(figsize=(9.5, 9), dpi=110)
    ax.imshow(_map_rgb(seen, occupied), origin="lower", extent=(0, size_m, 0, size_m), interpolation="nearest")
    if full_map_path is not None and len(full_map_path):
        ax.plot(full_map_path[:, 0], full_map_path[:, 1], "--", color="#2c3e50", lw=1.6,
                label="plan with the full map known")
    ax.plot(driven_xy[:, 0], driven_xy[:, 1], "-", color="#1f77b4", lw=2.0, label="driven (online)")
    ax.plot(*start_xy, "o", color="white", mec="black", ms=9, label="start")
    ax.add_patch(Circle(goal_xy, goal_radius_m, fc="gold", ec="black", zorder=5))
    handles = [Patch(color=_SEEN, label="seen"), Patch(color=_UNSEEN, label="unexplored (traversable)"),
               Patch(color=_OCC, label="occupied")]
    ax.legend(handles=handles + ax.get_legend_handles_labels()[0], loc="upper center",
              bbox_to_anchor=(0.5, -0.07), ncol=3, fontsize=8, frameon=False)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


def animate_drive(snapshots: list, size_m: float, goal_xy, goal_radius_m: float, path: str | Path,
                  fps: int = 6, title: str = "Online drive") -> Path:
    """A GIF: the map growing, the current plan and the vehicle, one frame per snapshot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Circle

    fig, ax = plt.subplots(figsize=(5.5, 5.5), dpi=80)
    first = snapshots[0]
    im = ax.imshow(_map_rgb(first[1], first[2]), origin="lower", extent=(0, size_m, 0, size_m),
                   interpolation="nearest")
    (plan_line,) = ax.plot([], [], "-", color="#1f77b4", lw=1.5)
    (trail,) = ax.plot([], [], "-", color="#2c3e50", lw=1.0)
    (veh,) = ax.plot([], [], "o", color="white", mec="black", ms=7)
    ax.add_patch(Circle(goal_xy, goal_radius_m, fc="gold", ec="black", zorder=5))
    ax.set_xticks([])
    ax.set_yticks([])
    label = ax.set_title(title, fontsize=9)
    xs = np.array([s[4] for s in snapshots])

    def frame(k):
        i, seen, occ, plan, here = snapshots[k]
        im.set_data(_map_rgb(seen, occ))
        plan_line.set_data(plan[:, 0], plan[:, 1]) if len(plan) else plan_line.set_data([], [])
        trail.set_data(xs[: k + 1, 0], xs[: k + 1, 1])
        veh.set_data([here[0]], [here[1]])
        label.set_text(f"{title} - cycle {i}")
        return im, plan_line, trail, veh, label

    anim = FuncAnimation(fig, frame, frames=len(snapshots), blit=False)
    path = Path(path)
    with atomic_path(path) as tmp:
        anim.save(str(tmp), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
