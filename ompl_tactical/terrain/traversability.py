r"""The traversability layer: what the vehicle may do in every cell, and what d2 is there.

One layer, one rule. The offline search graph (:mod:`ompl_tactical.planning.graph`), the
OMPL validity checker, motion validator and objective (:mod:`ompl_tactical.ompl_plugin`)
and the online map (:mod:`ompl_tactical.guidance.online_map`) all read a
:class:`TraversabilityMap` through the same numba readers
(:mod:`ompl_tactical.terrain._traversability_kernels`), so a motion A* takes is a motion
OMPL accepts, offline and online alike.

Per cell of a :class:`~ompl_tactical.terrain.grid.Grid`:

``ground`` (m)
    The terrain height; read bilinearly between cell centres.
``known``
    The ground there was measured (offline: every cell; online: cells with terrain
    returns). Grades and 3-D lengths are only taken between known cells: where the
    ground is unseen, a motion is horizontal and traversable, as in the paper.
``slope_ok``
    The grade of ``ground`` (central differences) is within ``max_slope_deg``, or unknown.
``clearance`` (m)
    Distance from the cell centre to the nearest blocked cell's edge (Euclidean
    distance transform of the occupied and void cells).
``footprint`` (ny, nx, B)
    The vehicle's box, centred on the cell with heading bin b, is clear of obstacles
    (the FCL table of :mod:`ompl_tactical.terrain.footprint` offline; online the disc
    rule ``clearance >= width / 2 + margin`` at every heading).
``d2`` (m)
    :math:`d_2(\cdot, \mathcal{O})` for kappa (eq. 5), one value per cell (the eq. (3)
    kernel integrates kappa of it exactly, cell by cell, along a motion). Offline
    (``terrain.obstacle_distance: points``, the default) the 3-D distance from the
    ground at the cell centre to the nearest thinned obstacle point (a KD-tree,
    :mod:`ompl_tactical.terrain.obstacle_distance`), which sees every obstacle point,
    canopies and overhangs included; ``cells`` takes ``clearance`` instead, which is
    what the online map can afford per scan (it keeps no obstacle points). Both are
    capped (``obstacle_distance_cap_m``, ``guidance.distance_cap_m``): kappa is flat
    far from obstacles.

A cell is **valid** when it is supported (on the terrain mesh offline), not blocked,
``slope_ok``, and the box fits at some heading; a motion is valid by
:func:`~ompl_tactical.terrain._traversability_kernels.motion_valid`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import VehicleConfig
from ..errors import TerrainError
from .footprint import HEADING_BINS
from .grid import Grid, grade

__all__ = ["TraversabilityMap", "slope_ok", "HEADING_BINS"]


def slope_ok(ground: np.ndarray, known: np.ndarray, cell_m: float, max_slope_deg: float) -> np.ndarray:
    """(ny, nx) bool: the ground's grade (central differences) is within the limit, or unknown."""
    if min(ground.shape) < 2:
        return np.ones(ground.shape, bool)
    return ~known | (grade(ground, cell_m) <= np.tan(np.deg2rad(max_slope_deg)))


@dataclass(eq=False)
class TraversabilityMap:
    """The layer (see the module docstring); arrays are (ny, nx) unless stated.

    Attributes
    ----------
    grid : Grid
    ground : float64, metres
    known : bool
    cell_ok : bool — supported, not blocked, slope within the limit
    clearance : float64, metres
    footprint : (ny, nx, B) bool
    d2 : float64, metres
    max_grade : float — tan(max_slope_deg)
    valid_heading : (ny, nx, B) bool — ``footprint & cell_ok`` (derived)
    valid : bool — ``valid_heading.any(axis=2)`` (derived)
    """

    grid: Grid
    ground: np.ndarray
    known: np.ndarray
    cell_ok: np.ndarray
    clearance: np.ndarray
    footprint: np.ndarray
    d2: np.ndarray
    max_grade: float
    valid_heading: np.ndarray = None
    valid: np.ndarray = None
    visibility: np.ndarray | None = None
    visibility_version: int = 0

    def set_visibility(self, probability: np.ndarray) -> None:
        """Attach the visibility prior (per cell, the probability that an observer of the threat
        model sees the vehicle there; :mod:`ompl_tactical.terrain.visibility`), which a cost with
        ``mu4 > 0`` adds to kappa. Replacing it invalidates the search graph's cached costs."""
        p = np.asarray(probability, np.float64)
        if p.shape != self.grid.shape or not np.isfinite(p).all() or p.min() < 0 or p.max() > 1:
            raise TerrainError(f"the visibility prior must be a {self.grid.shape} grid of probabilities in [0, 1], "
                               f"got shape {p.shape}")
        self.visibility = np.ascontiguousarray(p)
        self.visibility_version += 1

    def __post_init__(self) -> None:
        shape = self.grid.shape
        for name in ("ground", "known", "cell_ok", "clearance", "d2"):
            if np.shape(getattr(self, name)) != shape:
                raise TerrainError(f"`{name}` must have the grid's shape {shape}, got {np.shape(getattr(self, name))}")
        if self.footprint.shape[:2] != shape:
            raise TerrainError(f"`footprint` must be {shape} x bins, got {self.footprint.shape}")
        self.ground = np.ascontiguousarray(self.ground, np.float64)
        self.known = np.ascontiguousarray(self.known, np.bool_)
        self.d2 = np.ascontiguousarray(self.d2, np.float64)
        self.valid_heading = np.ascontiguousarray(self.footprint & self.cell_ok[:, :, None])
        self.valid = self.valid_heading.any(axis=2)

    # -- construction ------------------------------------------------------------------
    @classmethod
    def from_terrain_map(cls, tmap, vehicle: VehicleConfig, margin_m: float = 0.0, footprint=None,
                         obstacle_distance: str | None = None) -> TraversabilityMap:
        """The offline layer of a :class:`~ompl_tactical.terrain.terrain_map.TerrainMap`.

        ``footprint`` (a :class:`~ompl_tactical.terrain.footprint.FootprintGrid`) is
        built with FCL when not given; ``obstacle_distance`` is ``points`` or ``cells``
        (the module docstring; default: the map's ``terrain.obstacle_distance``).
        """
        from .footprint import FootprintGrid

        obstacle_distance = obstacle_distance or tmap.obstacle_distance_mode
        if obstacle_distance not in ("points", "cells"):
            raise TerrainError(f"`obstacle_distance` must be 'points' or 'cells', got {obstacle_distance!r}")
        v = tmap.voxels
        grid = v.grid
        if footprint is None:
            footprint = FootprintGrid.build(tmap, vehicle, margin_m)
        centres = grid.flat_centres()
        prim, z = tmap.mesh.locate_cells(grid)
        on_mesh = (prim >= 0).reshape(grid.shape)
        ground = np.where(np.isfinite(z), z, v.ground.reshape(-1)).reshape(grid.shape)
        known = np.ones(grid.shape, bool)
        ok = on_mesh & ~v.blocked & slope_ok(ground, known, grid.cell_m, vehicle.max_slope_deg)
        if obstacle_distance == "points":
            d2 = tmap.distance(np.column_stack([centres, ground.reshape(-1)])).reshape(grid.shape)
        else:
            d2 = np.minimum(footprint.clearance, tmap.distance.cap_m)
        return cls(grid, ground, known, ok, footprint.clearance, footprint.valid, d2,
                   float(np.tan(np.deg2rad(vehicle.max_slope_deg))))

    @classmethod
    def open_field(cls, grid: Grid, ground: np.ndarray, max_slope_deg: float, d2_cap_m: float,
                   bins: int = HEADING_BINS) -> TraversabilityMap:
        """A layer with nothing seen yet: unknown ground, no obstacle, every cell valid."""
        shape = grid.shape
        return cls(grid, np.asarray(ground, float), np.zeros(shape, bool), np.ones(shape, bool),
                   np.full(shape, np.inf), np.ones((*shape, bins), bool), np.full(shape, float(d2_cap_m)),
                   float(np.tan(np.deg2rad(max_slope_deg))))

    def set_window(self, rows: slice, cols: slice, *, ground: np.ndarray, known: np.ndarray, cell_ok: np.ndarray,
                   clearance: np.ndarray, footprint: np.ndarray, d2: np.ndarray) -> None:
        """Overwrite the layer in ``rows`` x ``cols`` (the online map's update); derived arrays follow."""
        self.ground[rows, cols] = ground
        self.known[rows, cols] = known
        self.cell_ok[rows, cols] = cell_ok
        self.clearance[rows, cols] = clearance
        self.footprint[rows, cols] = footprint
        self.d2[rows, cols] = d2
        self.valid_heading[rows, cols] = self.footprint[rows, cols] & self.cell_ok[rows, cols, None]
        self.valid[rows, cols] = self.valid_heading[rows, cols].any(axis=2)

    # -- the readers -------------------------------------------------------------------
    @property
    def kernel_args(self) -> tuple:
        """The arrays and scalars every validity reader takes first, in order."""
        ox, oy = self.grid.origin
        return (self.valid, self.valid_heading, self.ground, self.known, ox, oy, self.grid.cell_m, self.max_grade)

    def cost_args(self, kfield: np.ndarray) -> tuple:
        """The arrays and scalars the eq. (3) cost kernels take first, in order, for a kappa field
        (kappa of ``d2`` per cell: ``TacticalCost.field``)."""
        ox, oy = self.grid.origin
        return (kfield, self.ground, self.known, ox, oy, self.grid.cell_m)

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape

    def is_valid(self, x: float, y: float) -> bool:
        """The validity checker's rule at one point."""
        from ._traversability_kernels import cell_valid

        ox, oy = self.grid.origin
        return bool(cell_valid(self.valid, ox, oy, self.grid.cell_m, float(x), float(y)))

    def motion_valid(self, a, b) -> bool:
        """The motion validator's rule for one straight motion between (x, y) points."""
        from ._traversability_kernels import motion_valid

        return bool(motion_valid(*self.kernel_args, float(a[0]), float(a[1]), float(b[0]), float(b[1])))

    def motions_valid(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        """(E,) bool: the rule for (E, 2) motion starts and ends."""
        from ._traversability_kernels import motions_valid

        a = np.asarray(a_xy, np.float64)
        b = np.asarray(b_xy, np.float64)
        return motions_valid(*self.kernel_args, np.ascontiguousarray(a[:, 0]), np.ascontiguousarray(a[:, 1]),
                             np.ascontiguousarray(b[:, 0]), np.ascontiguousarray(b[:, 1]))

    def height(self, xy: np.ndarray) -> np.ndarray:
        """(N,) ground height at (N, 2) points (bilinear)."""
        return self.grid.bilinear(self.ground, xy)

    def obstacle_distance(self, xy: np.ndarray) -> np.ndarray:
        """(N,) d2 at (N, 2) points: the value of their cell (the nearest edge cell off the grid),
        as the eq. (3) kernel reads it."""
        r, c, _ = self.grid.index(xy)
        return self.d2[r, c]
