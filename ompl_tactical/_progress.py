"""Progress bars on stderr for long work, shown only when stderr is a terminal."""

from __future__ import annotations

import sys

__all__ = ["progress_bar", "peak_rss_gb", "StageBar"]


def progress_bar(total: int, desc: str, unit: str, enabled: bool = True):
    """A tqdm bar on stderr, shown only when stderr is a terminal and ``enabled``."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False, disable=not (enabled and sys.stderr.isatty()))


class StageBar:
    """A bar over a command's stages (read, segment, map, graph, ...), each named as it begins:
    ``with StageBar("terrain", ["read", "segment"]) as bar: bar.stage("read"); ...``. Shown
    only when stderr is a terminal; the elapsed time tells how long the current stage has run."""

    def __init__(self, desc: str, stages: list[str], enabled: bool = True) -> None:
        self.stages = list(stages)
        self.desc = desc
        self._bar = progress_bar(len(self.stages), desc, "stage", enabled)
        self._done = 0
        self._current: str | None = None
        #: the process's peak resident memory (GB) by the end of each stage, in stage order
        self.peak_rss_gb: dict[str, float] = {}

    def _close_stage(self) -> None:
        if self._current is not None:
            self.peak_rss_gb[self._current] = peak_rss_gb()

    def stage(self, name: str) -> None:
        """Stage ``name`` begins (the stages before it are done)."""
        self._close_stage()
        self._current = name
        k = self.stages.index(name) if name in self.stages else self._done
        if k > self._done:
            self._bar.update(k - self._done)
            self._done = k
        self._bar.set_description_str(f"{self.desc}: {name}")

    def detail(self, text: str) -> None:
        """Say how far the current stage is (``text``, e.g. "tile 3 of 16") beside its name."""
        self._bar.set_description_str(f"{self.desc}: {self._current} ({text})")

    def __enter__(self) -> StageBar:
        return self

    def __exit__(self, *exc) -> None:
        self._close_stage()
        self._current = None
        self._bar.close()


def peak_rss_gb() -> float:
    """The process's peak resident memory so far, GB (NaN where the OS does not say)."""
    try:
        import resource
    except ImportError:  # not on a Unix
        return float("nan")
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / 1e6 if sys.platform != "darwin" else kb / 1e9  # macOS counts bytes
