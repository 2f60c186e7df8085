r"""Plane RANSAC within a cone angle (the paper's Algorithm 1), vectorised.

A hypothesis is the plane through three random points. It is admissible only if its
normal :math:`\hat n` makes an angle :math:`\cos^{-1}\langle \hat n, Z'\rangle \le
\epsilon_\phi` with the vehicle's :math:`Z'` axis (line 6 of Algorithm 1); among
admissible hypotheses the one with the most inliers (distance :math:`\eta \le
\epsilon`) wins, and is refitted by least squares to its inliers.

Open3D's ``segment_plane`` has no normal constraint, so on a cloud where a wall or a
roof is the largest plane it returns that; the cone test must sit inside the loop.
Hypotheses are drawn and scored all at once in NumPy; scoring uses a random subset of
the points (at most ``score_points``), the final inlier set uses all of them.

References
----------
M. A. Fischler and R. C. Bolles, "Random sample consensus", Comm. ACM 24(6), 1981.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SegmentationError

__all__ = ["Plane", "fit_plane_ransac", "plane_tilt_deg", "well_shaped"]


@dataclass(frozen=True)
class Plane:
    """A plane :math:`\\langle n, p\\rangle + d = 0` with unit ``normal`` (n_z >= 0)."""

    normal: np.ndarray  # (3,)
    offset: float  # d, metres

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) metres, positive above the plane (on the side the normal points to)."""
        return points @ self.normal + self.offset


def plane_tilt_deg(normal: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Angle (degrees) between unit normals (..., 3) and ``axis``, ignoring orientation."""
    c = np.clip(np.abs(normal @ axis), 0.0, 1.0)
    return np.rad2deg(np.arccos(c))


def well_shaped(tri: np.ndarray, cross_norm: np.ndarray, min_height_m: float) -> np.ndarray:
    """Hypothesis triangles (..., 3, 3) whose smallest height is at least ``min_height_m``.

    Three nearly collinear points define a plane whose normal is mostly noise: it may
    fall inside the cone by chance and win on a cloud that has no admissible plane.
    ``cross_norm`` is the norm of the triangle's edge cross product (twice its area).
    """
    e = np.stack([tri[..., 1, :] - tri[..., 0, :], tri[..., 2, :] - tri[..., 1, :],
                  tri[..., 0, :] - tri[..., 2, :]], axis=-2)
    longest = np.linalg.norm(e, axis=-1).max(axis=-1)
    return cross_norm >= min_height_m * np.maximum(longest, 1e-12)


def _refit(points: np.ndarray) -> tuple[np.ndarray, float]:
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    n = vt[-1]
    return n, float(-n @ centroid)


def fit_plane_ransac(
    points: np.ndarray,
    distance_threshold_m: float,
    cone_angle_deg: float,
    iterations: int,
    rng: np.random.Generator,
    axis: np.ndarray = np.array([0.0, 0.0, 1.0]),
    score_points: int = 20000,
    below_penalty: float = 0.0,
) -> tuple[Plane, np.ndarray]:
    """Algorithm 1: the best admissible plane and its inlier mask.

    Parameters
    ----------
    points : (N, 3) float64
        The cloud, in the frame whose ``axis`` is the vehicle's Z'.
    distance_threshold_m : float
        :math:`\\epsilon`, inlier distance.
    cone_angle_deg : float
        :math:`\\epsilon_\\phi`, largest admissible angle between normal and ``axis``.
    iterations : int
        Number of random 3-point hypotheses.
    rng : numpy.random.Generator
    below_penalty : float
        Lowest-surface prior: each scored point lying more than epsilon below a
        hypothesis subtracts this much from its inlier count (0 = plain Algorithm 1).

    Raises
    ------
    SegmentationError
        When no hypothesis lies within the cone; the message gives the best tilt found.
    """
    pts = np.asarray(points, dtype=np.float64)
    n_pts = len(pts)
    if n_pts < 3:
        raise SegmentationError(f"RANSAC needs at least 3 points, got {n_pts}")
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    cos_cone = np.cos(np.deg2rad(cone_angle_deg))
    tri = pts[rng.integers(0, n_pts, size=(iterations, 3))]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normals, axis=1)
    ok = (length > 1e-12) & well_shaped(tri, length, distance_threshold_m / 3)
    normals[ok] /= length[ok, None]
    normals *= np.where(normals @ axis < 0, -1.0, 1.0)[:, None]
    cosines = normals @ axis
    admissible = ok & (cosines >= cos_cone)
    if not admissible.any():
        best_tilt = float(np.rad2deg(np.arccos(np.clip(cosines[ok].max(), -1, 1)))) if ok.any() else 90.0
        raise SegmentationError(
            f"no ground plane within the cone angle: the flattest of {iterations} RANSAC planes is "
            f"tilted {best_tilt:.1f} deg from the vehicle's Z' axis, above cone_angle_deg = "
            f"{cone_angle_deg:g}"
        )
    normals, offsets = normals[admissible], -np.einsum("ij,ij->i", normals[admissible], tri[admissible, 0])
    sample = pts if n_pts <= score_points else pts[rng.choice(n_pts, score_points, replace=False)]
    resid = sample @ normals.T + offsets  # (M, H)
    score = (np.abs(resid) <= distance_threshold_m).sum(axis=0).astype(np.float64)
    if below_penalty:
        score -= below_penalty * (resid < -distance_threshold_m).sum(axis=0)
    best = int(np.argmax(score))
    plane = Plane(normals[best], float(offsets[best]))
    inliers = np.abs(plane.signed_distance(pts)) <= distance_threshold_m
    if inliers.sum() >= 3:
        n, d = _refit(pts[inliers])
        if n @ axis < 0:
            n, d = -n, -d
        if n @ axis >= cos_cone:  # keep the refit only if it stays inside the cone
            plane = Plane(n, d)
            inliers = np.abs(plane.signed_distance(pts)) <= distance_threshold_m
    return plane, inliers
