"""Silencing third-party console output (Open3D now; OMPL's logger later)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__ = ["open3d_quiet"]


@contextlib.contextmanager
def open3d_quiet(verbose: bool = False) -> Iterator[None]:
    """Raise Open3D's verbosity threshold to Error for the duration (unless ``verbose``)."""
    import open3d as o3d

    if verbose:
        yield
        return
    level = o3d.utility.VerbosityLevel
    with o3d.utility.VerbosityContextManager(level.Error):
        yield
