"""Silencing third-party console output (Open3D now; OMPL's logger later)."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator

__all__ = ["open3d_quiet", "silence_fds", "silence_stderr_fd"]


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
def silence_fds(*fds: int) -> Iterator[None]:
    """Send C-level writes to the file descriptors ``fds`` (1 stdout, 2 stderr) to /dev/null.

    For libraries that print with ``printf``/``std::cout``/``fprintf(stderr)``, which
    neither Python's logging nor their own options control (Open3D's PLY reader, the
    cloth simulation filter, Patchwork++). Python's and C's stdio buffers are flushed
    before and after, so nothing buffered leaks out afterwards or is lost.
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, OSError, ValueError):
            stream.flush()
    _flush_c_stdio()
    devnull = os.open(os.devnull, os.O_WRONLY)
    saved = []
    try:
        for fd in fds:
            saved.append((fd, os.dup(fd)))
            os.dup2(devnull, fd)
        yield
    finally:
        _flush_c_stdio()
        for fd, old in saved:
            os.dup2(old, fd)
            os.close(old)
        os.close(devnull)


def silence_stderr_fd() -> contextlib.AbstractContextManager[None]:
    """:func:`silence_fds` on stderr only (the caller reports failures itself, in one line)."""
    return silence_fds(2)


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # pragma: no cover - no libc symbol table
        pass
