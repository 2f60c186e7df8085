"""Figures (matplotlib, imported lazily; the library core never imports this package)."""

from .benchmark_plot import plot_benchmark
from .frames_plot import frame_comparison, plot_frames
from .paths_plot import plot_paths_3d, plot_paths_top
from .terrain_plot import plot_terrain_map

__all__ = ["plot_terrain_map", "plot_paths_top", "plot_paths_3d", "plot_frames", "frame_comparison",
           "plot_benchmark"]
