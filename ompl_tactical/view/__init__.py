"""The interactive 3-D view of a run directory: ``scene.npz`` (:mod:`~ompl_tactical.view.scene`,
written by ``plan``, ``demo`` and ``simulate``) and the self-contained plotly page built from it
and the run's CSVs (:mod:`~ompl_tactical.view.page`, ``ompl-tactical view``)."""

from .page import (
           DEFAULT_MAX_POINTS,
           MAX_POINTS,
           VIEW_EXTRA,
           build_figure,
           render_page,
           write_page,
)
from .scene import SCENE_FILE, Scene, read_scene, sample_mesh_surface, write_scene

__all__ = ["Scene", "read_scene", "write_scene", "sample_mesh_surface", "build_figure", "render_page",
           "write_page", "SCENE_FILE", "DEFAULT_MAX_POINTS", "MAX_POINTS", "VIEW_EXTRA"]
