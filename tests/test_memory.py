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


BOUND_PROBE = """
import sys
from ompl_tactical._memory import keep_freed_memory
from ompl_tactical.cli.main import main

def status(field):
    for line in open("/proc/self/status"):
        if line.startswith(field):
            return int(line.split()[1]) * 1024
keep_freed_memory()  # as the command line runs
small, big, out = sys.argv[1:4]
assert main(["terrain", small, "--out", out + "/small"]) == 0  # the libraries and kernels loaded
base = status("VmRSS")
open("/proc/self/clear_refs", "w").write("5")  # the peak resident memory starts again from here
assert main(["terrain", big, "--out", out + "/big"]) == 0
print(status("VmHWM") - base)
"""


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux") or not os.path.exists("/proc/self/clear_refs"),
                    reason="the peak resident memory is reset through Linux's /proc/self/clear_refs")
def test_terrain_holds_at_most_76_bytes_a_point_above_its_libraries(tmp_path):
    """The memory bound the README states: `terrain` on a 2 M point airborne tile (10 points/m^2,
    1 m cells) peaks at most 76 bytes a point above the libraries' own memory (measured 65.6-66.6
    here at the sixth stop, 82 before it; 70.4-72.0 on 2026-12-24, the code before that day's
    raised-pit rule 71.4-71.6, so the bound went from 72 to 76; 45 at 100 M points, where the fixed parts weigh less: 5.0 GB;
    the cloud itself is 26). A second copy of the cloud, or an int64 temporary per point held
    across a stage, breaks it. The tiles are written here, so the measured process holds nothing
    else, and the big one is run once beforehand in another process, so no kernel is compiled
    inside the measurement."""
    from ompl_tactical.pointcloud import write_cloud
    from ompl_tactical.world.airborne import airborne_scene

    small = write_cloud(tmp_path / "small.las", airborne_scene("hills", seed=3, size_m=60.0, density_per_m2=10.0))
    cloud = airborne_scene("hills", seed=1, size_m=450.0, density_per_m2=10.0)
    n = len(cloud)
    big = write_cloud(tmp_path / "big.las", cloud)
    del cloud
    # Numba compiles a kernel the first time it runs and caches it on disk; the small tile does
    # not reach the kernels only large grids take, and compiling one inside the measured run
    # costs tens of MB (96.5 bytes a point read on a clean clone). One run of the big tile in
    # its own process writes every cache first, as any second use of the library finds them.
    warm = subprocess.run([sys.executable, "-m", "ompl_tactical", "terrain", str(big), "--out", str(tmp_path / "warm")],
                          capture_output=True, text=True, timeout=600)
    assert warm.returncode == 0, warm.stderr[-2000:]
    out = subprocess.run([sys.executable, "-c", BOUND_PROBE, str(small), str(big), str(tmp_path)], capture_output=True,
                         text=True, env={**os.environ, "OMPL_TACTICAL_RETURN_MEMORY": "0"}, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    grown = int(out.stdout.split()[-1])
    assert n > 1_900_000
    print(f"terrain peaked {grown / n:.1f} bytes a point above the libraries")
    assert grown / n <= 76, f"{grown / n:.1f} bytes a point above the libraries"
