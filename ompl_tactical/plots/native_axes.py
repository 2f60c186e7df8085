"""Axes labelled in the input cloud's own frame and units (those of ``path.csv``).

The figures draw in the local metric frame; when the input was recentred or is not in metres,
:func:`label_native_axes` puts tick marks at round values of the input's coordinates
(``native = local / unit_scale + offset``) and names the unit, so a value read off a figure is
one that ``path.csv`` and the GIS outputs hold.
"""

from __future__ import annotations

import numpy as np

from ..geo.frame import unit_symbol

__all__ = ["label_native_axes", "native_locator"]


def native_locator(scale: float, offset: float, nbins: int = 7):
    """A matplotlib Locator: round native values (``local / scale + offset``) at their local positions."""
    from matplotlib.ticker import Locator, MaxNLocator

    class NativeLocator(Locator):
        def __init__(self) -> None:
            self.inner = MaxNLocator(nbins=nbins, steps=[1, 2, 2.5, 5, 10])

        def __call__(self):
            lo, hi = sorted(self.axis.get_view_interval())
            return self.tick_values(lo, hi)

        def tick_values(self, vmin: float, vmax: float) -> np.ndarray:
            native = self.inner.tick_values(vmin / scale + offset, vmax / scale + offset)
            return (np.asarray(native) - offset) * scale

    return NativeLocator()


def _native_label(scale: float, offset: float):
    from matplotlib.ticker import FuncFormatter

    def fmt(v, _pos=None):
        n = v / scale + offset
        return f"{n:.0f}" if abs(n) >= 100 else f"{n:.4g}"

    return FuncFormatter(fmt)


def label_native_axes(ax, offset, unit_scale: float, axes: str = "xy") -> None:
    """Label ``ax``'s ``axes`` (any of 'x', 'y', 'z') in the input's frame: ticks at round native
    values, ``x [ft]`` style titles. A frame in metres with no offset only gets the titles."""
    offset = np.asarray(offset, np.float64).reshape(3)
    unit = unit_symbol(unit_scale)
    local = unit_scale == 1.0 and not np.any(offset)
    for k, name in enumerate("xyz"):
        if name not in axes:
            continue
        axis = getattr(ax, f"{name}axis")
        if not local:
            axis.set_major_locator(native_locator(unit_scale, offset[k]))
            axis.set_major_formatter(_native_label(unit_scale, offset[k]))
        getattr(ax, f"set_{name}label")(f"{name} [{unit}]" + ("" if local else ", input frame"))
