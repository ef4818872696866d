"""What every trajectory file shares: kind tags, format versions, stop codes, and the checks
that turn a damaged or foreign file into a ``ConfigError`` naming the path.

The formats themselves are ``io/npz.py`` and ``io/hdf5.py``; ``io/files.py`` tells them apart.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..config import SimulationConfig
from ..errors import ConfigError
from ..jsonutil import dumps

# Version 2: the ``kind`` tag, strict-JSON metadata, and the HDF5 format. Version 1 files (.npz
# without the tag) are still read.
FORMAT_VERSION = 2

TRAJECTORY_KIND = "taichi_grains.trajectory"
"""The ``kind`` tag of a trajectory file (sweep tables carry ``"taichi_grains.sweep"``)."""

SWEEP_KIND = "taichi_grains.sweep"
"""The ``kind`` tag of a sweep table (``studies/table.py``)."""

READABLE_VERSIONS = (1, 2)
"""Trajectory format versions this library reads (1: ``.npz`` without the kind tag)."""

HDF5_SUFFIXES = (".h5", ".hdf5")

# Host-side stop codes in ``metadata["status"]`` (engine codes are >= 0; 0 = finished).
STATUS_RUNNING = -1
"""The writer has not closed the file: still running, or killed before it could close it."""

STATUS_INTERRUPTED = -2
"""Stopped by KeyboardInterrupt (Ctrl-C)."""

STATUS_FAILED = -3
"""Stopped by an error on the host side (a failed write, an exception in a consumer)."""

STATUS_INCOMPLETE = -4
"""Closed without an error before every configured frame arrived."""

EXPECTED = (f"a trajectory file written by tg.Trajectory.save or io.hdf5.TrajectoryWriter"
             f" (an .npz or HDF5 .h5 file with kind {TRAJECTORY_KIND!r})")
# The arrays of a trajectory that have one row per frame.
FRAME_ARRAYS = ("position", "velocity", "angular_velocity")
# The engine state after the last step (N, 2), (N, 2), (N,).
FINAL_ARRAYS = ("final_position", "final_velocity", "final_angular_velocity")
SERIES = ("time", "container_z")


class MissingFile(ConfigError, FileNotFoundError):
    """No trajectory at the path (a ``ConfigError`` that is also a ``FileNotFoundError``)."""

def dumps_sorted(value) -> str:
    """Strict JSON with sorted keys (non-finite floats as null)."""
    return dumps(value, sort_keys=True)

def frame_range(frames, n: int, path) -> range:
    """The frame indices ``frames`` selects from ``n`` frames (None: all)."""
    if frames is None:
        return range(n)
    if isinstance(frames, (int, np.integer)) and not isinstance(frames, bool):
        k = int(frames)
        if not -n <= k < n:
            raise ConfigError(f"{path}: frames={k} is out of range: the file has {n} frames"
                              f" (0..{n - 1}, or -{n}..-1 from the end).")
        k %= n
        return range(k, k + 1)
    if isinstance(frames, range):
        frames = slice(frames.start, frames.stop, frames.step)
    if not isinstance(frames, slice):
        raise ConfigError(f"{path}: frames={frames!r} is invalid: give None (all frames), a"
                          " slice such as slice(100, 200) or slice(None, None, 10), a range,"
                          " or one frame index.")
    try:
        return range(*frames.indices(n))
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{path}: frames={frames!r} is invalid ({err}): slice bounds and step"
                          " must be integers, the step non-zero.") from None

def is_hdf5_name(path) -> bool:
    return os.path.splitext(os.fspath(path))[1].lower() in HDF5_SUFFIXES

def parse_config(path, text: str) -> SimulationConfig:
    try:
        return SimulationConfig.from_json(text)
    except ConfigError as err:
        raise ConfigError(f"{path}: the stored config cannot be used by this version of"
                          f" taichi_grains: {err}") from None
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(f"{path}: the stored config_json is damaged ({type(err).__name__}:"
                          f" {err}); expected {EXPECTED}.") from None

def parse_metadata(path, text: str) -> dict:
    try:
        meta = json.loads(text)
    except ValueError as err:
        raise ConfigError(f"{path}: the stored metadata_json is damaged ({err}); expected"
                          f" {EXPECTED}.") from None
    if not isinstance(meta, dict):
        raise ConfigError(f"{path}: metadata_json is not a JSON object; expected {EXPECTED}.")
    return meta

def check_version(path, version: int) -> None:
    if version not in READABLE_VERSIONS:
        raise ConfigError(f"{path}: trajectory format_version = {version} is not supported (this"
                          f" library reads {list(READABLE_VERSIONS)}); read it with the"
                          " taichi_grains version that wrote it.")


class FieldView:
    """The fields of a trajectory (the dict of ``Trajectory.fields()``) read as attributes,
    with ``n_frames``: what the format writers read."""

    def __init__(self, fields: dict):
        self.__dict__.update(fields)
        self.n_frames = len(fields["time"])
