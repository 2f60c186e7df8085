"""Atomic outputs (``ompl_tactical._atomic``): storage failures named, nothing left behind."""

import pytest


def test_atomic_directory_names_a_full_disk_and_passes_other_errors(tmp_path):
    """ENOSPC (or a quota, a read-only device) while a command writes its outputs becomes the
    library's OutputError naming the directory; an unrelated OS error is not relabelled."""
    import errno

    from ompl_tactical._atomic import atomic_directory
    from ompl_tactical.errors import OutputError

    target = tmp_path / "run"
    with pytest.raises(OutputError, match=r"run: could not be written \(No space left on device\)"):
        with atomic_directory(target) as tmp:
            (tmp / "path.csv").write_text("x")
            raise OSError(errno.ENOSPC, "No space left on device")
    with pytest.raises(FileNotFoundError):
        with atomic_directory(target):
            raise FileNotFoundError(errno.ENOENT, "No such file", "cloud.las")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".run.lock"]
