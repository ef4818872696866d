"""Atomic writes: a file appears under its name complete, or not at all.

A writer writes a temporary file next to the target and renames it onto the target when it has
finished (``os.replace`` is atomic on one file system), so a reader, a crash or a kill never
leaves a half-written file under the final name.
"""

from __future__ import annotations

import contextlib
import os
import tempfile

__all__ = ["atomic_path", "atomic_write"]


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
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write(path: str | os.PathLike, write) -> None:
    """Call ``write(file_object)`` on a temporary file next to ``path``, then rename it there."""
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        write(handle)
