"""Silencing third-party console output: Open3D, OMPL, C libraries writing to fds 1/2.

OMPL logs from C++ (not through Python's streams); ``ompl.util.setLogLevel`` silences
it. At interpreter exit nanobind reports OMPL objects still alive through reference
cycles (space information -> Python checker -> space information); redirecting file
descriptor 2 to /dev/null in an ``atexit`` handler silences that report (and anything
else written to stderr after it), which is what the CLI does by default.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import functools
import os
import sys
from collections.abc import Iterator

__all__ = ["open3d_quiet", "silence_fds", "silence_stderr_fd", "quiet_ompl", "silence_exit_leak_report"]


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


def quiet_ompl(verbose: bool = False) -> None:
    """Set OMPL's log level: information and above when ``verbose``, nothing otherwise."""
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_INFO if verbose else ou.LOG_NONE)


@functools.cache
def silence_exit_leak_report() -> None:
    """At exit, send fd 2 to /dev/null before nanobind prints its leak report (once per process)."""

    def _mute() -> None:
        try:
            sys.stderr.flush()
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 2)
        except OSError:  # pragma: no cover
            pass

    atexit.register(_mute)
