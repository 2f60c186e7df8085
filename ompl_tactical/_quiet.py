"""Silencing third-party console output (Open3D now; OMPL's logger later)."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

__all__ = ["open3d_quiet", "silence_stderr_fd"]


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


@contextlib.contextmanager
def silence_stderr_fd() -> Iterator[None]:
    """Send C-level writes to file descriptor 2 to /dev/null for the duration.

    Open3D's PLY reader (RPly) prints parse errors with ``fprintf(stderr)``, which
    neither Python nor Open3D's verbosity level controls. The caller reports the
    failure itself, as one clear line.
    """
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # no real stderr (e.g. captured)
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)
