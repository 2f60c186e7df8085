r"""From frames to what a vehicle follows: 3-2-1 Euler angles, roll rate, steering.

- Euler angles (yaw, pitch, roll) of the 3-2-1 sequence from :math:`{}^I R^J`
  (scipy's ``Rotation.as_euler("ZYX")``).
- The frame's roll rate about T per metre: the x component of the rotation vector
  between consecutive frames divided by the arc length between them. For the
  Frenet-Serret frame this is the torsion (eq. 22); a rotation-minimizing frame keeps
  it near zero.
- Steering for a car-like vehicle with wheelbase L: the curvature about the body z
  axis, :math:`\kappa_z = \langle dT/ds, y_{body} \rangle`, gives
  :math:`\delta = \arctan(L \kappa_z)` and a yaw rate :math:`v \kappa_z`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["euler_321", "frame_roll_rate", "steering_angle", "body_z_curvature"]


def euler_321(frames: np.ndarray) -> np.ndarray:
    """(n, 3) [yaw, pitch, roll] in radians of the rotations (n, 3, 3)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(frames).as_euler("ZYX")


def frame_roll_rate(frames: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(n,) rotation rate about the frame's own x axis (T), rad/m; last value repeated."""
    from scipy.spatial.transform import Rotation

    n = len(frames)
    if n < 2:
        return np.zeros(n)
    rel = np.einsum("nji,njk->nik", frames[:-1], frames[1:])  # R_i^T R_{i+1}
    rotvec = Rotation.from_matrix(rel).as_rotvec()
    ds = np.diff(s)
    rate = np.where(ds > 1e-9, rotvec[:, 0] / np.where(ds > 1e-9, ds, 1.0), 0.0)
    return np.r_[rate, rate[-1]]


def body_z_curvature(curvature_vector: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """(n,) curvature about body z, 1/m: the curvature vector dT/ds on the body y axis."""
    return np.einsum("ij,ij->i", curvature_vector, frames[:, :, 1])


def steering_angle(kappa_z: np.ndarray, wheelbase_m: float) -> np.ndarray:
    """(n,) front-wheel angle (rad) of a bicycle model: atan(L * kappa_z)."""
    return np.arctan(wheelbase_m * np.asarray(kappa_z))
