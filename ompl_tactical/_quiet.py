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
    """Raise Open3D's verbosity threshold to Error for the duration (unless ``verbose``).

    Open3D is not imported for this (the import takes ~1 s, and ``plan`` on a saved map, for
    one, never needs it): when it is not yet imported, the threshold is raised the moment it is
    imported inside the block (:class:`_QuietWhenImported`), and put back when the block ends.
    """
    if verbose:
        yield
        return
    o3d = sys.modules.get("open3d")
    if o3d is not None:
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            yield
        return
    hook = _QuietWhenImported()
    sys.meta_path.insert(0, hook)
    try:
        yield
    finally:
        with contextlib.suppress(ValueError):
            sys.meta_path.remove(hook)
        hook.restore()


class _QuietWhenImported:
    """A meta-path finder that sets Open3D's verbosity to Error as soon as ``open3d`` has been
    imported (it finds nothing itself: the other finders locate the package, and its loader's
    ``exec_module`` is wrapped to set the level once the package has initialised)."""

    def __init__(self) -> None:
        self.previous = None  # the level Open3D started with, once it is imported

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "open3d":
            return None
        import importlib.util

        sys.meta_path.remove(self)  # one package, once; the other finders locate it
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run = spec.loader.exec_module

        def exec_then_quiet(module) -> None:
            run(module)
            utility = module.utility
            self.previous = utility.get_verbosity_level()
            utility.set_verbosity_level(utility.VerbosityLevel.Error)

        spec.loader.exec_module = exec_then_quiet
        return spec

    def restore(self) -> None:
        """Put back the level Open3D had when it was imported (nothing when it was not)."""
        o3d = sys.modules.get("open3d")
        if self.previous is not None and o3d is not None:
            o3d.utility.set_verbosity_level(self.previous)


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
