"""The command line keeps freed memory in its process (glibc), so large temporaries are not
faulted in again."""

import os
import subprocess
import sys

import pytest

PROBE = """
import numpy as np
from ompl_tactical._memory import keep_freed_memory
def rss_mb():
    return int(open("/proc/self/statm").read().split()[1]) * 4096 / 1e6
kept = keep_freed_memory()
base = rss_mb()
a = np.ones(40_000_000)  # 320 MB: above glibc's mmap threshold
del a
print(kept, round(rss_mb() - base))
"""


def _probe(env_extra: dict) -> tuple[bool, int]:
    env = {**os.environ, **env_extra}
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, check=True)
    kept, grown = out.stdout.split()
    return kept == "True", int(grown)


@pytest.mark.skipif(not sys.platform.startswith("linux") or not os.path.exists("/proc/self/statm"),
                    reason="glibc's mallopt and /proc are Linux's")
def test_freed_memory_stays_in_the_process_unless_asked_to_return_it():
    kept, grown = _probe({"OMPL_TACTICAL_RETURN_MEMORY": "0"})
    assert kept and grown > 250  # the 320 MB block stays resident, ready for the next temporary
    kept, grown = _probe({"OMPL_TACTICAL_RETURN_MEMORY": "1"})
    assert not kept and grown < 50  # glibc's default: the block went back to the kernel

