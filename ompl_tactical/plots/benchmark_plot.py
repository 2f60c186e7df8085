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
    cost = [[r.cost for r in runs if r.planner == n and r.solved] for n in names]
    first = [[r.first_solution_s for r in runs if r.planner == n and r.solved] for n in names]
    success = [np.mean([r.solved for r in runs if r.planner == n]) for n in names]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), dpi=110)
    for ax, data, label in ((axes[0], cost, "solution cost (eq. 3) [m]"),
                            (axes[1], first, "time to first solution [s]")):
        shown = [d if d else [np.nan] for d in data]
        ax.boxplot(shown, tick_labels=names, showmeans=True)
        ax.set_ylabel(label)
        ax.tick_params(axis="x", rotation=30)
        ax.grid(alpha=0.3)
    axes[2].bar(names, success, color="#2e86c1")
    axes[2].set_ylim(0, 1.05)
    axes[2].set_ylabel("success rate")
    axes[2].tick_params(axis="x", rotation=30)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
