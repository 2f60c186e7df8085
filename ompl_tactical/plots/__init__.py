"""Figures (matplotlib, imported lazily; the library core never imports this package)."""

from .terrain_plot import plot_terrain_map

__all__ = ["plot_terrain_map"]
