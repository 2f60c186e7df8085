r"""Reference frames along a curve: Frenet-Serret (eqs. 18-22), rotation-minimizing
(Algorithm 2) and terrain-aligned.

Every function returns frames as (n, 3, 3) arrays whose columns are the body axes
[T, N, B] expressed in I, i.e. the rotation matrix :math:`{}^I R^J` (Section IV).

Frenet-Serret: :math:`T = r'/\|r'\|` (18), :math:`N = T'/\|T'\|` (19), curvature
:math:`\gamma = \|r' \times r''\| / \|r'\|^3` (20), :math:`B = T \times N` (21), torsion
:math:`\tau = \langle r' \times r'', r''' \rangle / \|r' \times r''\|^2` (22). Where the
curvature vanishes (straight stretches, inflections) N is undefined: there the last
defined normal is carried forward (projected to stay perpendicular to T), so no NaN.

Rotation-minimizing frame by double reflection (Wang, Jüttler, Zheng and Liu,
"Computation of rotation minimizing frames", ACM TOG 27(1), 2008), started from a
right-handed frame at :math:`\xi_0` with B along the world's up direction projected
perpendicular to T (so the vehicle starts level), then lines 3-11 of Algorithm 2.

Terrain-aligned: body z along the terrain normal, x along the tangent projected onto
the terrain plane, y = z x x — a ground vehicle's roll and pitch follow the ground.
"""

from __future__ import annotations

import numpy as np

__all__ = ["frenet_serret", "rotation_minimizing", "terrain_aligned", "up_reference"]

_EPS = 1e-9


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > _EPS, n, 1.0)


def up_reference(t: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to unit ``t`` (3,), as close to world up as possible."""
    for ref in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])):
        b = ref - t * (ref @ t)
        if np.linalg.norm(b) > 1e-6:
            return b / np.linalg.norm(b)
    raise AssertionError("unreachable")  # pragma: no cover


def frenet_serret(d1: np.ndarray, d2: np.ndarray, d3: np.ndarray):
    """Frenet-Serret frames, curvature (1/m) and torsion (1/m) from r', r'', r''' (n, 3).

    Returns ``(frames (n, 3, 3), curvature (n,), torsion (n,))``.
    """
    speed = np.linalg.norm(d1, axis=1)
    t = _unit(d1)
    cross = np.cross(d1, d2)
    cn = np.linalg.norm(cross, axis=1)
    curvature = cn / np.maximum(speed, _EPS) ** 3
    torsion = np.where(cn > _EPS, np.einsum("ij,ij->i", cross, d3) / np.maximum(cn, _EPS) ** 2, 0.0)
    # N is along the component of r'' perpendicular to T (eq. 19 without differentiating T)
    n_raw = d2 - t * np.einsum("ij,ij->i", d2, t)[:, None]
    defined = np.linalg.norm(n_raw, axis=1) > _EPS * np.maximum(speed, 1.0) ** 2
    n = _unit(n_raw)
    if not defined.all():  # carry the last defined normal (the first one before it) forward
        count = len(t)
        idx = np.maximum.accumulate(np.where(defined, np.arange(count), -1))
        if defined.any():
            idx[idx < 0] = int(np.argmax(defined))
            ref = n[idx]
        else:
            ref = np.cross(np.array([up_reference(tt) for tt in t]), t)
        v = ref - t * np.einsum("ij,ij->i", ref, t)[:, None]
        ok = np.linalg.norm(v, axis=1) > 1e-9
        v[~ok] = np.cross(np.array([up_reference(tt) for tt in t[~ok]]).reshape(-1, 3), t[~ok])
        n = np.where(defined[:, None], n, _unit(v))
    b = np.cross(t, n)
    return np.stack([t, n, b], axis=2), curvature, torsion


def rotation_minimizing(points: np.ndarray, tangents: np.ndarray, b0: np.ndarray | None = None) -> np.ndarray:
    """Algorithm 2 (double reflection): frames (n, 3, 3) with columns [T, N, B].

    ``points`` (n, 3) and unit ``tangents`` (n, 3) along the curve; ``b0`` the initial
    binormal (default: world up made perpendicular to T0).
    """
    from ._rmf_kernel import double_reflection

    t = _unit(np.asarray(tangents, dtype=np.float64))
    b_init = up_reference(t[0]) if b0 is None else _unit(b0 - t[0] * (b0 @ t[0]))
    b = double_reflection(np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(t), b_init)
    n = np.cross(b, t)  # line 10: N = B x T
    return np.stack([t, n, b], axis=2)


def terrain_aligned(tangents: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Frames (n, 3, 3): z along the terrain ``normals``, x the tangent projected on the terrain."""
    t = _unit(np.asarray(tangents, float))
    z = _unit(np.asarray(normals, float))
    bad = ~np.isfinite(z).all(axis=1)
    z[bad] = [0.0, 0.0, 1.0]
    x = t - z * np.einsum("ij,ij->i", t, z)[:, None]
    degenerate = np.linalg.norm(x, axis=1) < 1e-9
    x = _unit(x)
    if degenerate.any():  # tangent along the normal: keep any horizontal direction
        x[degenerate] = np.array([up_reference(zz) for zz in z[degenerate]])
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=2)
