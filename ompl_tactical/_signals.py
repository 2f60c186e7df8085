"""Ctrl-C (SIGINT) and SIGTERM deferred while C++ code that calls back into Python runs.

Raised inside a callback that a C++ library invokes (OMPL's validity checker and objective,
FCL's collision callback), a KeyboardInterrupt either unwinds through the library's frames
(OMPL: "terminate called without an active exception", exit 134) or is swallowed and printed
as a traceback while the work goes on (FCL's Cython callback). Recorded instead, the signal
is raised by :meth:`DeferredSignals.raise_if_any` from plain Python, where unwinding is safe,
as the handler it replaced would have raised it.
"""

from __future__ import annotations

import os
import signal
import sys
import threading


class DeferredSignals:
    """Context manager: record SIGINT/SIGTERM (main thread only); ``raise_if_any`` raises the
    first as its previous handler would (KeyboardInterrupt for Ctrl-C; the caller's SIGTERM
    handler, e.g. the CLI's, for SIGTERM). ``notice`` is printed to stderr at the first signal."""

    def __init__(self, notice: str | None = None) -> None:
        self.notice = notice
        self.received: list[int] = []
        self.previous: dict[int, object] = {}

    def _record(self, signum, frame) -> None:  # noqa: ARG002 (signal handler signature)
        if not self.received and self.notice:
            print(self.notice, file=sys.stderr, flush=True)
        self.received.append(signum)

    def __enter__(self) -> DeferredSignals:
        if threading.current_thread() is threading.main_thread():
            self.previous = {sig: signal.signal(sig, self._record) for sig in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self.previous.items():  # kept: raise_if_any may still be called after
            signal.signal(sig, handler)

    def raise_if_any(self) -> None:
        if not self.received:
            return
        sig = self.received[0]
        handler = self.previous.get(sig)
        if callable(handler):
            handler(sig, None)
        raise KeyboardInterrupt


#: Where the Python code that native libraries call back lives: a KeyboardInterrupt raised in
#: there cannot unwind through the native frames and leaves the library's work half done.
_CALLBACK_PACKAGES = (f"{os.sep}llvmlite{os.sep}",)


def inside_native_callback(frame) -> bool:
    """Whether ``frame`` (the Python code a signal interrupted) runs inside a callback from
    native code that a raised signal would corrupt.

    The case that crashed: numba loading a cached kernel hands LLVM its machine code from
    llvmlite's object-cache callback, and forgets it. A KeyboardInterrupt raised in that
    callback is printed as ignored, LLVM links an empty module in its place, and the kernel's
    first call jumps to nothing: SIGSEGV with nothing on stderr (seen once in ten Ctrl-Cs of the
    CLI's test in a clean-clone CI run; a regression test reproduces it deterministically).
    """
    while frame is not None:
        if any(part in frame.f_code.co_filename for part in _CALLBACK_PACKAGES):
            return True
        frame = frame.f_back
    return False


def send_again_soon(signum: int, delay_s: float = 0.02) -> None:
    """Send ``signum`` to this process again in ``delay_s`` (from a timer thread), so it lands
    once the code it interrupted has returned to plain Python."""
    timer = threading.Timer(delay_s, os.kill, (os.getpid(), signum))
    timer.daemon = True
    timer.start()
