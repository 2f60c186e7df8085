"""The command line keeps freed memory in its process (glibc), so large temporaries are not
faulted in again, and gives it back between the stages of a large map."""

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



RELEASE_PROBE = """
import numpy as np
from ompl_tactical._memory import keep_freed_memory, release_freed_memory
def rss_mb():
    return int(open("/proc/self/statm").read().split()[1]) * 4096 / 1e6
assert keep_freed_memory()
base = rss_mb()
a = np.ones(100_000_000)  # 800 MB kept in the heap once freed
keep = np.ones(1000)  # allocated above it: the heap's top cannot simply shrink
del a
kept = rss_mb() - base
small = release_freed_memory(min_bytes=2 ** 40)  # below the threshold: nothing done
freed = release_freed_memory()
print(round(kept), small, freed // 2 ** 20, round(rss_mb() - base))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux") or not os.path.exists("/proc/self/statm"),
                    reason="glibc's malloc_trim and /proc are Linux's")
def test_freed_memory_is_given_back_between_stages_when_it_is_large():
    out = subprocess.run([sys.executable, "-c", RELEASE_PROBE], capture_output=True, text=True,
                         env={**os.environ, "OMPL_TACTICAL_RETURN_MEMORY": "0"}, check=True)
    kept, small, freed_mb, after = (int(v) for v in out.stdout.split())
    assert kept > 700  # kept resident once freed
    assert small == 0  # less free than asked for: left alone
    assert freed_mb >= 760 and after < 100  # given back: the resident memory is down again
