"""The built-in world's ground: rolling hills, a steep escarpment and fine roughness.

The height field is an analytic function of (x, y), seeded, so the ground truth is
known everywhere; :meth:`Relief.mesh` samples it into a triangle mesh for ray casting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Relief"]


@dataclass(frozen=True)
class Relief:
    """A seeded height field :math:`h(x, y)` over ``[0, size_m]^2`` (metres)."""

    size_m: float
    hills: np.ndarray  # (K, 4): cx, cy, amplitude, sigma
    waves: np.ndarray  # (W, 4): kx, ky, amplitude, phase
    escarpment: np.ndarray  # (7,): px, py, nx, ny, rise, width, half_length

    @classmethod
    def generate(cls, size_m: float, rng: np.random.Generator) -> Relief:
        k = 9
        hills = np.column_stack([
            rng.uniform(0.05, 0.95, k) * size_m,
            rng.uniform(0.05, 0.95, k) * size_m,
            rng.uniform(3.0, 12.0, k) * rng.choice([1.0, 1.0, -0.6], k),
            rng.uniform(25.0, 60.0, k),
        ])
        w = 5
        wavelength = rng.uniform(60.0, 180.0, w)
        angle = rng.uniform(0, np.pi, w)
        waves = np.column_stack([
            2 * np.pi / wavelength * np.cos(angle),
            2 * np.pi / wavelength * np.sin(angle),
            rng.uniform(0.5, 1.5, w),
            rng.uniform(0, 2 * np.pi, w),
        ])
        # An escarpment of ~35 degrees at its steepest, across the north-west quarter.
        theta = rng.uniform(0, np.pi)
        escarpment = np.array([
            size_m * 0.3, size_m * 0.75, np.cos(theta), np.sin(theta), 7.0, 5.0, size_m * 0.18,
        ])
        return cls(size_m=float(size_m), hills=hills, waves=waves, escarpment=escarpment)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Ground height (m) at the given coordinates (any matching shapes)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        z = np.zeros(np.broadcast(x, y).shape)
        for cx, cy, a, s in self.hills:
            z += a * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * s * s))
        for kx, ky, a, ph in self.waves:
            z += a * np.sin(kx * x + ky * y + ph)
        px, py, nx, ny, rise, width, half = self.escarpment
        across = (x - px) * nx + (y - py) * ny
        along = -(x - px) * ny + (y - py) * nx
        window = 0.5 * (1 - np.tanh((np.abs(along) - half) / 15.0))
        z += rise * 0.5 * (1 + np.tanh(across / width)) * window
        # fine roughness, a few centimetres
        z += 0.06 * np.sin(0.9 * x + 0.3) * np.sin(0.7 * y + 1.1)
        return z

    def normal(self, x: np.ndarray, y: np.ndarray, h: float = 0.25) -> np.ndarray:
        """Unit upward normals (..., 3) by central differences of :meth:`height`."""
        dzdx = (self.height(x + h, y) - self.height(x - h, y)) / (2 * h)
        dzdy = (self.height(x, y + h) - self.height(x, y - h)) / (2 * h)
        n = np.stack([-dzdx, -dzdy, np.ones_like(dzdx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def mesh(self, resolution_m: float = 1.0, margin_m: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (V, 3) and triangles (T, 3) of the height field on a regular grid."""
        lo, hi = -margin_m, self.size_m + margin_m
        n = int(round((hi - lo) / resolution_m)) + 1
        g = np.linspace(lo, hi, n)
        xx, yy = np.meshgrid(g, g, indexing="xy")
        verts = np.column_stack([xx.ravel(), yy.ravel(), self.height(xx, yy).ravel()])
        i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="xy")
        a = (j * n + i).ravel()
        b, c, d = a + 1, a + n, a + n + 1
        tris = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])])
        return verts, tris.astype(np.int32)
