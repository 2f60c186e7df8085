"""OMPL's console and nanobind's exit-time leak report: off unless asked for.

OMPL logs from C++ (not through Python's streams); ``ompl.util.setLogLevel`` silences
it. At interpreter exit nanobind reports OMPL objects still alive through reference
cycles (space information -> Python checker -> space information); redirecting file
descriptor 2 to /dev/null in an ``atexit`` handler silences that report (and anything
else written to stderr after it), which is what the CLI does by default.
"""

from __future__ import annotations

import atexit
import os
import sys

__all__ = ["quiet_ompl", "silence_exit_leak_report"]

_REGISTERED: list[bool] = []


def quiet_ompl(verbose: bool = False) -> None:
    """Set OMPL's log level: warnings and above when ``verbose``, nothing otherwise."""
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_INFO if verbose else ou.LOG_NONE)


def silence_exit_leak_report() -> None:
    """At exit, send fd 2 to /dev/null before nanobind prints its leak report (idempotent)."""
    if _REGISTERED:
        return
    _REGISTERED.append(True)

    def _mute() -> None:
        try:
            sys.stderr.flush()
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 2)
        except OSError:  # pragma: no cover
            pass

    atexit.register(_mute)
