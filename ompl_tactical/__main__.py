"""``python -m ompl_tactical`` and the ``ompl-tactical`` console script: the command line."""

from __future__ import annotations

import os
import signal
import sys


def _interrupted_while_starting(signum, frame) -> None:  # noqa: ARG001 (signal handler signature)
    """Ctrl-C or SIGTERM while the command line's modules load (0.3 s; more on a cold disk):
    nothing is written yet, so leave at once with the usual status and one line, not an
    import's traceback (or a kill by SIGINT)."""
    terminated = signum == signal.SIGTERM
    print(f"ompl-tactical: {'terminated' if terminated else 'interrupted'}", file=sys.stderr, flush=True)
    os._exit(143 if terminated else 130)


def entry() -> None:
    """Install the start-up handler, then load and run the command line (:func:`cli.main.run`,
    whose own handlers take over before any work starts)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _interrupted_while_starting)
    from .cli.main import run

    run()


if __name__ == "__main__":
    entry()
