"""Trajectory files by content: which format a file is, reading and writing either, file info.

``Trajectory.load`` reads both formats and tells them apart by their content (the first bytes:
a zip archive is an ``.npz``, the HDF5 signature is HDF5), so a file with the wrong extension
still loads. ``Trajectory.save`` picks the format by extension: ``.h5`` / ``.hdf5`` write HDF5,
anything else ``.npz``. Fields travel as the dict of ``Trajectory.fields()``.
"""

from __future__ import annotations

import os

from ..errors import ConfigError
from . import hdf5, npz
from .format import EXPECTED, MissingFile, is_hdf5_name

__all__ = ["file_format", "file_info", "read", "write"]

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_ZIP_SIGNATURES = (b"PK\x03\x04", b"PK\x05\x06")


def file_format(path: str | os.PathLike) -> str:
    """``"npz"`` or ``"hdf5"``, from the file's first bytes; ``ConfigError`` naming the path
    for a missing, empty, text or other file."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise MissingFile(f"{path}: no such file; expected {EXPECTED}.")
    if os.path.isdir(path):
        raise ConfigError(f"{path} is a directory; expected {EXPECTED}.")
    try:
        with open(path, "rb") as handle:
            head = handle.read(8)
    except OSError as err:
        raise ConfigError(f"{path} cannot be opened ({err}); expected {EXPECTED}.") from None
    if head[:4] in _ZIP_SIGNATURES:
        return "npz"
    # An HDF5 file may start with a user block before its signature.
    if head == _HDF5_SIGNATURE or (len(head) == 8 and hdf5.h5py_module().is_hdf5(path)):
        return "hdf5"
    if not head:
        raise ConfigError(f"{path} is empty (0 bytes; a write that never started, or was"
                          f" killed at once); expected {EXPECTED}.")
    if is_hdf5_name(path) and _HDF5_SIGNATURE.startswith(head):
        raise ConfigError(f"{path} is a truncated HDF5 file ({os.path.getsize(path)} bytes);"
                          f" expected {EXPECTED}.")
    what = "a text file" if _looks_like_text(path) else "neither an .npz (zip) nor an HDF5 file"
    raise ConfigError(f"{path} is {what}, not a trajectory; expected {EXPECTED}.")

def _looks_like_text(path) -> bool:
    with open(path, "rb") as handle:
        sample = handle.read(4096)
    try:
        sample.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return b"\0" not in sample


def read(path: str | os.PathLike, frames=None) -> dict:
    """The fields of the trajectory in ``path`` (``.npz`` or HDF5, told apart by content)."""
    kind = file_format(path)
    return npz.read(path, frames) if kind == "npz" else hdf5.read(path, frames)


def write(fields: dict, path: str | os.PathLike) -> None:
    """Write trajectory ``fields`` atomically: HDF5 for a ``.h5``/``.hdf5`` name, else ``.npz``."""
    if is_hdf5_name(path):
        hdf5.write(fields, path)
    else:
        npz.write(fields, path)


def file_info(path: str | os.PathLike) -> dict:
    """What a trajectory file holds, without reading its frames: ``format``, ``n_frames``,
    ``n_particles``, ``complete``, ``status``, ``message``, ``config``, ``metadata``.

    ``complete`` is None for a file that does not record it (written by ``save`` of an
    in-memory run before format version 2). Raises ``ConfigError`` like ``load``.
    """
    path = os.fspath(path)
    kind = file_format(path)
    config, meta, n = npz.read_info(path) if kind == "npz" else hdf5.read_header(path)
    return {"format": kind, "n_frames": n, "n_particles": config.n_particles,
            "complete": meta.get("complete"), "status": meta.get("status"),
            "message": meta.get("message", ""), "config": config, "metadata": meta}
