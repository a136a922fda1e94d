"""Atomic file output.

A file is first written to a temporary file in the same folder, flushed and ``os.fsync``-ed, and
then moved over the target with ``os.replace`` (atomic on POSIX and Windows); finally the folder
itself is ``fsync``-ed so that the rename survives a power cut.  If the process is killed at any
moment, the target is either the complete old file or the complete new one.  If the body of the
context manager raises, the temporary file is removed and the old file stays untouched.

Two context managers are provided:

* :func:`atomic_write` yields an open file object (text or binary);
* :func:`atomic_path` yields the path of the temporary file, for libraries (such as meshio) that
  insist on opening the output file themselves.
"""
from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from ..errors import ValidationError

__all__ = ["atomic_write", "atomic_path", "fsync_directory"]

_MODES = ("w", "wb")


def _current_umask() -> int:
    """The process umask, read without changing it where the platform allows."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_NEW_FILE_MODE = 0o666 & ~_current_umask()


def fsync_directory(directory: str | os.PathLike) -> None:
    """``fsync`` a folder so that a rename inside it is durable (a no-op where unsupported)."""
    try:
        fd = os.open(os.fspath(directory), os.O_RDONLY)
    except OSError:  # Windows cannot open folders; some file systems refuse
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _target_mode(target: Path) -> int:
    """Permission bits for the new file: those of the file it replaces, else the umask default."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        return _NEW_FILE_MODE


def _make_temporary(target: Path, suffix: str) -> tuple[int, Path]:
    directory = target.parent
    if not directory.is_dir():
        raise ValidationError(f"path = {str(target)!r}: the folder {str(directory)!r} does not exist")
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp" + suffix, dir=directory)
    return fd, Path(name)


def _commit(temporary: Path, target: Path) -> None:
    os.chmod(temporary, _target_mode(target))
    os.replace(temporary, target)
    fsync_directory(target.parent)


def _remove_quietly(path: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", *, encoding: str | None = "utf-8",
                 newline: str | None = None) -> Iterator[IO]:
    """Open ``path`` for writing so that it is replaced atomically when the block ends.

    ``mode`` is ``"w"`` (text; ``encoding`` and ``newline`` as for :func:`open`) or ``"wb"``
    (binary).  On normal exit the data is flushed, ``fsync``-ed and moved over ``path``; if the
    block raises, the temporary file is deleted, ``path`` keeps its old content and the exception
    propagates.
    """
    if mode not in _MODES:
        raise ValidationError(f"mode = {mode!r} is not allowed: choose one of {list(_MODES)}")
    target = Path(path)
    fd, temporary = _make_temporary(target, "")
    try:
        if mode == "wb":
            handle = os.fdopen(fd, "wb")
        else:
            handle = os.fdopen(fd, "w", encoding=encoding, newline=newline)
    except BaseException:
        os.close(fd)
        _remove_quietly(temporary)
        raise
    try:
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        _commit(temporary, target)
    except BaseException:
        _remove_quietly(temporary)
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it over ``path`` when the block ends.

    The temporary name ends with ``suffix`` (default: the suffix of ``path``) so that libraries
    which choose the format from the file name (meshio, matplotlib) still do the right thing.
    The temporary file exists (empty) when the block starts; whatever was written to it is
    ``fsync``-ed before the atomic replace.  If the block raises, the temporary file is removed
    and ``path`` is left untouched.
    """
    target = Path(path)
    fd, temporary = _make_temporary(target, target.suffix if suffix is None else suffix)
    os.close(fd)
    try:
        yield temporary
        if not temporary.is_file():
            raise FileNotFoundError(f"nothing was written to the temporary file {str(temporary)!r}")
        fd = os.open(temporary, os.O_RDWR)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        _commit(temporary, target)
    except BaseException:
        _remove_quietly(temporary)
        raise
