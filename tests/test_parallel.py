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
