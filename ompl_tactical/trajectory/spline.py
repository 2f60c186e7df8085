r"""The C2 cubic spline through the waypoints (eqs. 6-9) and its arc length (eqs. 10-11).

The spatial parameter :math:`\xi` is the cumulative chord length of the waypoints, so
:math:`\|r'(\xi)\| \approx 1` and :math:`\xi` is close to arc length. The coefficients
come from scipy's ``CubicSpline`` with natural end conditions (the tridiagonal system
of the paper's Hermite construction); the curve is C2 at every knot. A kinematic plan,
whose headings are known, clamps the end tangents to them instead. Consecutive
repeated waypoints are merged first (they would give a zero chord).

Arc length :math:`L(\xi) = \int_0^\xi \|r'(\zeta)\| d\zeta` is integrated by 8-point
Gauss-Legendre quadrature on 16 sub-intervals per segment, tabulated once; a query adds
the integral from the table node below it; :meth:`WaypointSpline.xi_at` inverts it by
interpolation in a dense table followed by Newton steps
:math:`\xi \leftarrow \xi - (L(\xi) - s)/\|r'(\xi)\|`, using eq. (13).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import TrajectoryError

__all__ = ["WaypointSpline"]

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_SUBDIVISIONS = 16


def _clamp(chord: np.ndarray, heading: float) -> tuple[int, np.ndarray]:
    """A first-derivative end condition: unit length (xi is near arc length), horizontal
    direction ``heading``, the chord's grade."""
    horiz = float(np.hypot(chord[0], chord[1]))
    grade = chord[2] / horiz if horiz > 0 else 0.0
    d = np.array([np.cos(heading), np.sin(heading), grade])
    return (1, d / np.linalg.norm(d))


@dataclass(eq=False)
class WaypointSpline:
    """r(xi) through (K, 3) waypoints (metres); ``knots`` (K,) are their xi values."""

    waypoints: np.ndarray
    knots: np.ndarray
    _spline: Any = field(repr=False)
    segment_lengths: np.ndarray = field(default=None)  # (K-1,) arc length of each segment, m
    cumulative: np.ndarray = field(default=None)  # (K,) arc length at each knot, m
    _table_xi: np.ndarray = field(default=None, repr=False)  # dense xi nodes
    _table_s: np.ndarray = field(default=None, repr=False)  # arc length at them

    @classmethod
    def through(cls, waypoints: np.ndarray, start_heading: float | None = None,
                end_heading: float | None = None) -> WaypointSpline:
        """The spline through (K, 3) ``waypoints``: natural ends, or clamped to the given
        headings (radians; a kinematic plan knows the vehicle's heading at both ends)."""
        from scipy.interpolate import CubicSpline

        wp = np.asarray(waypoints, dtype=np.float64)
        if wp.ndim != 2 or wp.shape[1] != 3:
            raise TrajectoryError(f"`waypoints` must have shape (K, 3), got {wp.shape}")
        if not np.isfinite(wp).all():
            raise TrajectoryError("`waypoints` must be finite")
        wp = wp[cls.distinct(wp)]
        if len(wp) < 2:
            raise TrajectoryError("a trajectory needs at least 2 distinct waypoints")
        chord = np.linalg.norm(np.diff(wp, axis=0), axis=1)
        knots = np.r_[0.0, np.cumsum(chord)]
        if start_heading is not None and end_heading is not None:
            bc = (_clamp(wp[1] - wp[0], start_heading), _clamp(wp[-1] - wp[-2], end_heading))
        else:
            bc = "natural" if len(wp) > 2 else "not-a-knot"
        spline = CubicSpline(knots, wp, bc_type=bc)
        obj = cls(wp, knots, spline)
        sub = np.linspace(0.0, 1.0, _SUBDIVISIONS + 1)[:-1]
        txi = np.r_[(knots[:-1, None] + np.diff(knots)[:, None] * sub[None, :]).reshape(-1), knots[-1]]
        ts = np.r_[0.0, np.cumsum(obj._integrate(txi[:-1], txi[1:]))]
        obj._table_xi, obj._table_s = txi, ts
        obj.cumulative = ts[::_SUBDIVISIONS].copy()
        obj.cumulative[-1] = ts[-1]
        obj.segment_lengths = np.diff(obj.cumulative)
        return obj

    @staticmethod
    def distinct(waypoints: np.ndarray) -> np.ndarray:
        """(K,) bool: the waypoints the spline keeps (a repeat of the previous one is merged)."""
        return np.r_[True, np.linalg.norm(np.diff(waypoints, axis=0), axis=1) > 1e-9]

    @property
    def length(self) -> float:
        """Total arc length, metres."""
        return float(self.cumulative[-1])

    def __call__(self, xi: np.ndarray, order: int = 0) -> np.ndarray:
        """r(xi) or its ``order``-th derivative, (N, 3)."""
        return self._spline(np.asarray(xi, dtype=np.float64), order)

    def speed_xi(self, xi: np.ndarray) -> np.ndarray:
        """||r'(xi)||, eq. (11)."""
        return np.linalg.norm(self(xi, 1), axis=-1)

    def _integrate(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Integral of ||r'|| from a to b (arrays), within one segment each."""
        half = 0.5 * (b - a)
        mid = 0.5 * (b + a)
        x = mid[:, None] + half[:, None] * _GL_X[None, :]
        return half * (self.speed_xi(x.reshape(-1)).reshape(x.shape) @ _GL_W)

    def segment_of(self, xi: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.knots, xi, side="right") - 1, 0, len(self.knots) - 2)

    def arc_length(self, xi: np.ndarray) -> np.ndarray:
        """L(xi), eq. (10), metres."""
        xi = np.clip(np.asarray(xi, dtype=np.float64), self.knots[0], self.knots[-1])
        node = np.clip(np.searchsorted(self._table_xi, xi, side="right") - 1, 0, len(self._table_xi) - 2)
        return self._table_s[node] + self._integrate(self._table_xi[node], xi)

    def xi_at(self, s: np.ndarray, newton_steps: int = 3) -> np.ndarray:
        """xi with L(xi) = s (metres), vectorised."""
        s = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        xi = np.interp(s, self._table_s, self._table_xi)
        for _ in range(newton_steps):
            xi = xi - (self.arc_length(xi) - s) / np.maximum(self.speed_xi(xi), 1e-12)
            xi = np.clip(xi, self.knots[0], self.knots[-1])
        return xi
