"""Atomic file writes: write to a temporary file in the target's folder, then rename."""

from __future__ import annotations

import contextlib
import os
import tempfile


def _new_file_mode(path):
    """The mode a plain ``open(path, "w")`` would give: the existing file's, else 0666 & ~umask."""
    with contextlib.suppress(OSError):
        return os.stat(path).st_mode & 0o7777
    mask = os.umask(0)  # reading the umask means setting it; restored at once
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def _temporary_next_to(path):
    """``(fd, tmp)``: a new file beside ``path`` with the mode other tools would give it
    (the caller closes ``fd``); on success it replaces ``path``, on any exception it is
    removed.  An ``OSError`` names ``path``, never the temporary file."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.basename(path))
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, path) from None
    try:
        os.fchmod(fd, _new_file_mode(path))
        yield fd, tmp
        try:
            os.replace(tmp, path)
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, path) from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_write(path, mode="w", **kwargs):
    """Open a temporary file next to ``path``; on success it replaces ``path`` atomically.

    On any exception the temporary file is removed and ``path`` is left untouched, so an
    interrupted write never loses the previous contents.  The file gets the mode other
    tools would give it (the umask's, or the replaced file's), not ``mkstemp``'s 0600, and
    an ``OSError`` names ``path``, never the temporary file.
    """
    path = os.fspath(path)
    with _temporary_next_to(path) as (fd, _tmp), os.fdopen(fd, mode, **kwargs) as fh:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())


@contextlib.contextmanager
def atomic_path(path):
    """A temporary path next to ``path`` for a library that opens files by name (gsd);
    on success the file there replaces ``path`` atomically (as `atomic_write`)."""
    path = os.fspath(path)
    with _temporary_next_to(path) as (fd, tmp):
        os.close(fd)
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
