"""Property-based fuzzing of every reader (issue 14): random and mutated bytes never escape
the library's exceptions, never hang, and never allocate without bound.

Each example writes a valid small file of one format, then flips bytes, truncates it,
splices in random bytes or replaces it whole, and reads it back. Bounds: each read finishes
within 5 s (SIGALRM), and the process's peak resident memory grows by less than 1 GB over
the whole run (the hostile cases once asked for 24 GB to 69 PiB).
"""

from __future__ import annotations

import resource
import signal

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ompl_tactical.errors import TacticalError
from ompl_tactical.pointcloud import prepare_cloud, read_cloud, write_cloud
from ompl_tactical.pointcloud.readers import SUPPORTED_EXTENSIONS

READ_SECONDS = 5
MEMORY_GROWTH_KB = 1_000_000


class _Hang(Exception):
    pass


def _valid_bytes(ext: str, tmp) -> bytes:
    r = np.random.default_rng(0)
    xyz = np.column_stack([r.uniform(0, 20, 300), r.uniform(0, 20, 300), r.normal(0, 0.1, 300)])
    path = tmp / f"valid{ext}"
    if ext in (".ply", ".las", ".laz"):
        write_cloud(path, prepare_cloud(xyz, (r.random(300) < 0.3).astype(np.int8)))
    elif ext == ".pcd":
        import open3d as o3d

        o3d.io.write_point_cloud(str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz)),
                                 write_ascii=False)
    elif ext == ".npy":
        np.save(path, xyz)
    else:
        np.savetxt(path, xyz, delimiter="," if ext == ".csv" else " ")
    return path.read_bytes()


_BASES: dict[str, bytes] = {}

mutation = st.one_of(
    st.tuples(st.just("flip"), st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)), min_size=1, max_size=24)),
    st.tuples(st.just("truncate"), st.floats(0, 1)),
    st.tuples(st.just("splice"), st.tuples(st.floats(0, 1), st.binary(min_size=1, max_size=64))),
    st.tuples(st.just("header"), st.lists(st.tuples(st.floats(0, 0.05), st.integers(0, 255)), min_size=1, max_size=8)),
    st.tuples(st.just("random"), st.binary(max_size=2048)),
)


def _mutate(data: bytes, m) -> bytes:
    kind, arg = m
    b = bytearray(data)
    if kind in ("flip", "header"):
        for pos, val in arg:
            if b:
                b[min(int(pos * len(b)), len(b) - 1)] = val
    elif kind == "truncate":
        b = b[: int(arg * len(b))]
    elif kind == "splice":
        pos, extra = arg
        i = int(pos * len(b))
        b[i:i] = extra
    else:
        b = bytearray(arg)
    return bytes(b)


@pytest.mark.slow
@pytest.mark.parametrize("ext", SUPPORTED_EXTENSIONS)
def test_readers_survive_hostile_bytes(ext, tmp_path_factory):
    tmp = tmp_path_factory.mktemp(f"fuzz{ext[1:]}")
    if ext not in _BASES:
        _BASES[ext] = _valid_bytes(ext, tmp)
    base = _BASES[ext]
    start_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

    def on_alarm(signum, frame):
        raise _Hang()

    @settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck))
    @given(mutation)
    def read_mutated(m):
        path = tmp / f"case{ext}"
        path.write_bytes(_mutate(base, m))
        old = signal.signal(signal.SIGALRM, on_alarm)
        signal.alarm(READ_SECONDS)
        try:
            cloud = read_cloud(path)
        except TacticalError:
            return
        except _Hang:
            pytest.fail(f"reading a mutated {ext} took over {READ_SECONDS} s ({m!r})")
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, old)
        assert cloud.points.ndim == 2 and cloud.points.shape[1] == 3 and np.isfinite(cloud.points).all()

    read_mutated()
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - start_rss
    assert grown < MEMORY_GROWTH_KB, f"peak memory grew by {grown / 1e6:.1f} GB reading mutated {ext} files"
