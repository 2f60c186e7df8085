"""benchmark.png: per planner, final kappa cost, time to first solution and success rate."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .terrain_plot import save_figure

__all__ = ["plot_benchmark"]


def plot_benchmark(runs, path: str | Path, title: str = "Planner benchmark") -> Path:
    """``runs``: :class:`~ompl_tactical.ompl_plugin.benchmark.BenchmarkRun` records."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r.planner for r in runs))
    labels = [_short(n) for n in names]
    cost = [[r.cost for r in runs if r.planner == n and r.solved] for n in names]
    first = [[r.first_solution_s for r in runs if r.planner == n and r.solved] for n in names]
    success = [np.mean([r.solved for r in runs if r.planner == n]) for n in names]
    fig, axes = plt.subplots(3, 1, figsize=(max(8.0, 0.75 * len(names) + 3.0), 11.0), dpi=110, sharex=True)
    for ax, data, label in ((axes[0], cost, "solution cost (eq. 3) [m]"),
                            (axes[1], first, "time to first solution [s]")):
        shown = [d if d else [np.nan] for d in data]
        ax.boxplot(shown, positions=np.arange(1, len(names) + 1), showmeans=True)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        top = ax.get_ylim()[1]
        for k, d in enumerate(data, start=1):  # a planner that never solved: say so in its column
            if not d:
                ax.text(k, top, "no solution", rotation=90, ha="center", va="top", fontsize=8, color="#c0392b")
    axes[2].bar(np.arange(1, len(names) + 1), success, color="#2e86c1")
    axes[2].set_ylim(0, 1.05)
    axes[2].set_ylabel("success rate")
    axes[2].set_xticks(np.arange(1, len(names) + 1), labels, rotation=45, ha="right")
    axes[2].set_xlim(0.4, len(names) + 0.6)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def _short(name: str) -> str:
    """A planner's label: our planners' long class names shortened (they ran into their neighbours)."""
    return {"TacticalAStar": "A*", "TacticalAStarShortcut": "A* + shortcut",
            "TacticalKinematicAStar": "kinematic A*"}.get(name, name)
