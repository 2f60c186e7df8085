"""ompl_tactical: tactical motion planning for UGVs over point-cloud terrain.

Importing the package is cheap and silent: heavy dependencies (Open3D, OMPL, FCL,
matplotlib) are imported by the modules that use them, when they are used.
"""

from __future__ import annotations

import logging

from .errors import (
    CloudContentError,
    CloudFileNotFoundError,
    CloudFormatError,
    ConfigError,
    PlanningError,
    SegmentationError,
    TacticalError,
    TerrainError,
)

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "__version__",
    "TacticalError",
    "ConfigError",
    "CloudFileNotFoundError",
    "CloudFormatError",
    "CloudContentError",
    "SegmentationError",
    "TerrainError",
    "PlanningError",
]
