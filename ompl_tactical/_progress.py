"""Progress bars on stderr for long work, shown only when stderr is a terminal."""

from __future__ import annotations

import sys

__all__ = ["progress_bar"]


def progress_bar(total: int, desc: str, unit: str, enabled: bool = True):
    """A tqdm bar on stderr, shown only when stderr is a terminal and ``enabled``."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False, disable=not (enabled and sys.stderr.isatty()))
