"""Atomic outputs: a file or a whole directory is written beside its target, then renamed over it.

A failure or an interrupt while writing leaves no partial file or directory behind, a
reader never sees one, and an output directory is replaced as a set (never a new
``path.csv`` beside an old ``summary.json``). Concurrent writers of one directory are
refused (an advisory lock on a ``.NAME.lock`` file beside it, which is kept).
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import OutputError

__all__ = ["atomic_path", "atomic_directory", "storage_error"]

# errors that mean the storage, not the program, failed while writing
_STORAGE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO}


def storage_error(exc: OSError, target: Path) -> OutputError | None:
    """An :class:`OutputError` naming ``target`` for a full disk, a quota, a read-only or failing
    device; None for any other OS error (which is not about the output)."""
    if isinstance(exc, OutputError) or exc.errno not in _STORAGE_ERRNOS:
        return None
    return OutputError(f"{target}: could not be written ({exc.strerror or exc}); nothing was left behind")


@contextlib.contextmanager
def _storage_errors_named(target: Path) -> Iterator[None]:
    """Re-raise a storage failure inside the block as :func:`storage_error`'s OutputError."""
    try:
        yield
    except OSError as exc:
        err = storage_error(exc, target)
        if err is None:
            raise
        raise err from None


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it to ``target`` on success.

    The temporary name keeps the target's suffix, so writers that choose the format
    from the extension (laspy, Open3D, matplotlib) behave as for the target.
    On any exception the temporary file is removed and the target is left untouched.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.stem}.tmp{os.getpid()}{target.suffix}")
    try:
        with _storage_errors_named(target):
            yield tmp
            if not tmp.exists():
                raise OutputError(f"{target}: the writer produced no file")
            os.replace(tmp, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


@contextlib.contextmanager
def atomic_directory(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield an empty temporary directory beside ``target``; on success it replaces ``target`` whole.

    Checked before any work: ``target`` is not a file, its parent can be created and written,
    and no other process is writing it. On any exception (Ctrl-C included) the temporary
    directory is removed and ``target`` is left as it was.
    """
    import fcntl

    target = Path(target)
    if target.exists() and not target.is_dir():
        raise OutputError(f"{target}: is a file; the output must be a directory")
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        lock = open(parent / f".{target.name}.lock", "w")  # noqa: SIM115 (held for the block)
    except OSError as exc:
        raise OutputError(f"{target}: cannot write here ({exc.strerror or exc})") from None
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputError(f"{target}: another process is writing this output directory") from None
        try:  # mkdir, not mkdtemp: the directory gets the user's umask, not mode 0700
            tmp = parent / f".{target.name}.tmp{os.getpid()}-{secrets.token_hex(4)}"
            tmp.mkdir()
        except OSError as exc:
            raise OutputError(f"{target}: cannot write here ({exc.strerror or exc})") from None
        try:
            with _storage_errors_named(target):
                yield tmp
                if target.exists():
                    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old", dir=parent))
                    os.replace(target, old / "previous")
                    os.replace(tmp, target)
                    shutil.rmtree(old, ignore_errors=True)
                else:
                    os.replace(tmp, target)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    finally:
        lock.close()
