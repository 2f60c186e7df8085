"""One chunk of work per core: the chunks are np.array_split's, without an index array."""
import numpy as np
import pytest

from ompl_tactical import _parallel


@pytest.mark.parametrize("cores", [1, 2, 3, 8])
def test_chunks_are_array_splits(monkeypatch, cores):
    monkeypatch.setattr(_parallel, "core_count", lambda: cores)
    for n in range(0, 40):
        got = _parallel.over_cores(n, lambda chunk: (type(chunk), list(chunk)))
        assert all(t is range for t, _ in got)
        assert [c for _, c in got] == [list(c) for c in np.array_split(np.arange(n), max(1, min(cores, n))) if len(c)]


@pytest.mark.parametrize("cores", [1, 2, 3])
def test_tree_query_is_scipys(monkeypatch, cores):
    """Chunked over the cores, the k-d tree's answers are scipy's own (distances and indices)."""
    from scipy.spatial import cKDTree

    monkeypatch.setattr(_parallel, "core_count", lambda: cores)
    rng = np.random.default_rng(cores)
    tree = cKDTree(rng.random((2000, 3)))
    for n in (0, 1, 7, 500):
        q = rng.random((n, 3))
        for kwargs in ({"k": 1}, {"k": 1, "distance_upper_bound": 0.05}, {"k": 3}):
            got = _parallel.tree_query(tree, q, parallel_from=5, **kwargs)
            want = tree.query(q, **kwargs)
            for g, w in zip(got, want):
                np.testing.assert_array_equal(g, w)


CTRL_C_MID_QUERY = """
import os, signal, sys, threading, time
import numpy as np
from scipy.spatial import cKDTree
from ompl_tactical._parallel import tree_query

rng = np.random.default_rng(0)
tree = cKDTree(rng.random((300_000, 3)))
q = rng.random((3_000_000, 3))
timer = threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT))
t0 = time.monotonic()
timer.start()
try:
    for _ in range(100):
        tree_query(tree, q, k=1)
    print("never interrupted")
    sys.exit(3)
except KeyboardInterrupt:
    timer.join()
    left = [t.name for t in threading.enumerate() if t is not threading.main_thread()]
    print("left running:", left, f"after {time.monotonic() - t0:.2f} s")
    del tree, q
    sys.exit(4 if left else 0)
"""


@pytest.mark.slow
def test_ctrl_c_mid_query_leaves_no_thread_running():
    """Regression: scipy's ``query(workers=-1)`` interrupted by Ctrl-C leaves its threads running
    and the process segfaults (seen in the CLI's Ctrl-C test, -11 from `demo`); ``tree_query``'s
    threads are all joined before the KeyboardInterrupt leaves it, and the process exits cleanly."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", CTRL_C_MID_QUERY], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, (done.returncode, done.stdout, done.stderr[-2000:])


@pytest.mark.parametrize("cores", [1, 2, 3])
def test_side_by_side_runs_each_call_once_and_keeps_their_order(monkeypatch, cores):
    import threading

    monkeypatch.setattr(_parallel, "core_count", lambda: cores)
    seen = []
    lock = threading.Lock()

    def call(k):
        def run():
            with lock:
                seen.append(k)
            return k * k
        return run

    for n in (0, 1, 2, 5):
        seen.clear()
        assert _parallel.side_by_side(*[call(k) for k in range(n)]) == [k * k for k in range(n)]
        assert sorted(seen) == list(range(n))
    with pytest.raises(ZeroDivisionError):  # an error in one call reaches the caller
        _parallel.side_by_side(lambda: 1, lambda: 1 / 0)
