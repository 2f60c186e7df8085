"""The OMPL extension points for terrain validity: a state validity checker and a
motion validator, reading the traversability layer (:mod:`ompl_tactical.terrain.traversability`)
with the kernels A*'s graph uses, so both accept the same states and motions.

A state (x, y) is valid when the layer's cell is (on the terrain, not blocked, slope
within the limit, the vehicle's box fits at some heading). A motion is valid when
both ends are, its grade is within the vehicle's limit, and the box, heading along
the motion, fits at both ends and every half cell along it.
"""

from __future__ import annotations

from ompl import base as ob

from ..terrain import _traversability_kernels as tk
from ..terrain.traversability import TraversabilityMap

__all__ = ["TerrainValidityChecker", "TerrainMotionValidator"]


class TerrainValidityChecker(ob.StateValidityChecker):
    """``isValid`` reads :attr:`TraversabilityMap.valid`; counts its calls."""

    def __init__(self, si, layer: TraversabilityMap):
        super().__init__(si)
        self.layer = layer
        ox, oy = layer.grid.origin
        self._args = (layer.valid, ox, oy, layer.grid.cell_m)
        self.calls = 0

    def isValid(self, state) -> bool:  # noqa: N802 (OMPL's name)
        self.calls += 1
        return bool(tk.cell_valid(*self._args, state[0], state[1]))


class TerrainMotionValidator(ob.MotionValidator):
    """``checkMotion(s1, s2)``: the layer's motion rule (:func:`motion_valid`)."""

    def __init__(self, si, layer: TraversabilityMap):
        super().__init__(si)
        self.layer = layer
        self._args = layer.kernel_args
        self.calls = 0

    def checkMotion(self, s1, s2) -> bool:  # noqa: N802 (OMPL's name)
        self.calls += 1
        return bool(tk.motion_valid(*self._args, s1[0], s1[1], s2[0], s2[1]))


class TerrainPoseValidityChecker(ob.StateValidityChecker):
    """``isValid`` for SE(2) states (Dubins / Reeds-Shepp spaces): the layer's footprint at the
    state's own heading (:attr:`TraversabilityMap.valid_heading`), the rule the kinematic A*'s
    arcs and the trajectory check use. OMPL's discrete motion validator calls it along each
    Dubins or Reeds-Shepp curve."""

    def __init__(self, si, layer: TraversabilityMap):
        super().__init__(si)
        self.layer = layer
        ox, oy = layer.grid.origin
        self._args = (layer.valid_heading, ox, oy, layer.grid.cell_m)
        self.calls = 0

    def isValid(self, state) -> bool:  # noqa: N802 (OMPL's name)
        self.calls += 1
        yaw = state.getYaw()
        return bool(tk.pose_valid(*self._args, state.getX(), state.getY(), yaw))
