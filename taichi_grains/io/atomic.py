"""Atomic writes: a file appears under its name complete, or not at all.

A writer writes a temporary file next to the target and renames it onto the target when it has
finished (``os.replace`` is atomic on one file system), so a reader, a crash or a kill never
leaves a half-written file under the final name. The file is fsynced before the rename and
its folder after it, so a power cut cannot leave a renamed but empty file either.
"""

from __future__ import annotations

import contextlib
import os
import tempfile

from ..errors import ConfigError

__all__ = ["atomic_path", "atomic_write", "check_writable", "fsync_file", "fsync_folder"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None):
    """Yield a temporary file name next to ``path``; rename it onto ``path`` when the block ends
    without an error (removing it otherwise), so a reader never sees a half-written file.

    ``suffix`` (default: the extension of ``path``) lets writers that pick a format from the
    file name (imageio, gsd) see the right one.

    The temporary file is ``.tmp-<random><suffix>`` in the target's folder (so the final rename
    stays on one file system). Any exception, KeyboardInterrupt included, removes it; a hard kill
    (SIGKILL, power loss) cannot, and leaves it behind. ``sweep`` removes such leftovers in its
    own folders when it starts; elsewhere a ``.tmp-*`` file whose writer is gone is safe to
    delete. Streamed HDF5 trajectories (``io.hdf5.TrajectoryWriter``) do not use this:
    they are written in place so that a killed run keeps its frames.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    if suffix is None:
        suffix = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-", suffix=suffix)
    os.close(fd)
    try:
        yield tmp
        # mkstemp creates mode 0600; give the file the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        # Durable: the data on disk before the rename, and the rename on disk after it, so
        # that a power cut leaves the old file or the whole new one, never a renamed empty one.
        fsync_file(tmp)
        os.replace(tmp, path)
        fsync_folder(directory)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def check_writable(path: str | os.PathLike, what: str = "the output") -> None:
    """``ConfigError`` now, before any work, if a file cannot be written at ``path``: its folder
    cannot be made or written (tried with a real file: permission bits do not tell for root or
    a read-only mount), or ``path`` is a folder. Makes the folder, as the writers do."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    problem = None
    if os.path.isdir(path):
        problem = "it is a folder"
    else:
        try:
            os.makedirs(directory, exist_ok=True)
            fd, probe = tempfile.mkstemp(dir=directory, prefix=".tmp-probe-")
            os.close(fd)
            os.unlink(probe)
        except OSError as err:
            problem = f"its folder {directory} cannot be written ({err.strerror or err})"
    if problem:
        raise ConfigError(f"{what} {path!r} cannot be written: {problem}. Choose a path in a"
                          " folder you can write to.")


def fsync_file(path: str) -> None:
    """Flush the file's data and size to the disk (``os.fsync``)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_folder(directory: str) -> None:
    """Flush a folder's entries (a rename or a new file in it) to the disk; a no-op where
    folders cannot be opened (not POSIX) or the file system refuses the fsync."""
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # e.g. some network file systems: the rename itself has happened
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike, write) -> None:
    """Call ``write(file_object)`` on a temporary file next to ``path``, then rename it there."""
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        write(handle)
