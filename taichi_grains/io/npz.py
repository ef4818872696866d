"""The ``.npz`` trajectory format: the whole run in one NumPy zip, written at the end.

Simple and fast for short runs; but a 7 s run of the paper's scene is ~275 MB, all in RAM before
anything is written, and reading a few frames (``frames=``) still reads every frame array whole
(use HDF5, ``io/hdf5.py``, for long runs and partial reads). Functions take and return the
fields of a ``Trajectory`` as a dict (``Trajectory.fields()``), so this module knows no class
that holds them.
"""

from __future__ import annotations

import os
import zipfile
import zlib

import numpy as np

from ..config import SimulationConfig
from ..errors import ConfigError
from .atomic import atomic_write
from .format import (
    EXPECTED,
    FINAL_ARRAYS,
    FORMAT_VERSION,
    FRAME_ARRAYS,
    SERIES,
    SWEEP_KIND,
    TRAJECTORY_KIND,
    FieldView,
    check_version,
    dumps_sorted,
    frame_range,
    parse_config,
    parse_metadata,
)

KNOWN_ARRAYS = {"kind", "format_version", "config_json", "metadata_json", *SERIES, *FRAME_ARRAYS,
                *FINAL_ARRAYS}

# ----------------------------------------------------------------------------- .npz
def check_kind(path, files: set, data) -> None:
    """Raise ``ConfigError`` unless the open npz ``data`` is a trajectory."""
    kind = str(data["kind"]) if "kind" in files else None
    if kind is None:
        if {"meta_json", "rows_json"} <= files:
            kind = SWEEP_KIND  # a version-1 sweep table (untagged)
        elif {"config_json", "position"} <= files:
            return  # a version-1 trajectory (untagged)
        elif "config_json" in files and "zcm" in files:
            raise ConfigError(f"{path} is the series of one sweep point (a file of a sweep's"
                              " .points folder), not a trajectory: read it with"
                              " tg.SweepResult.load(<sweep out>).series(index); expected"
                              f" {EXPECTED}.")
        else:
            raise ConfigError(f"{path} is an .npz without a kind tag that is not a trajectory"
                              f" (arrays: {sorted(files)}); expected {EXPECTED}.")
    if kind == SWEEP_KIND:
        raise ConfigError(f"{path} is a sweep table (kind {SWEEP_KIND!r}), not a trajectory:"
                          f" read it with tg.SweepResult.load({os.fspath(path)!r}); expected"
                          f" {EXPECTED}.")
    if kind != TRAJECTORY_KIND:
        raise ConfigError(f"{path} has kind {kind!r}; expected {EXPECTED}.")

# What np.load raises on a damaged zip (NotImplementedError: a flipped compression method).
READ_ERRORS = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error,
               NotImplementedError, RuntimeError, OverflowError, IndexError)

def read_header(path, data) -> tuple[set, SimulationConfig, dict, int]:
    """(array names, config, metadata, frames) of an open trajectory npz, checked."""
    files = set(data.files)
    check_kind(path, files, data)
    missing = {"format_version", "config_json", "time", "position", "velocity",
               "container_z"} - files
    if missing:
        raise ConfigError(f"{path} is a trajectory file without {sorted(missing)}: it is"
                          " damaged or was written by another program.")
    check_version(path, int(data["format_version"]))
    unknown = files - KNOWN_ARRAYS
    if "kind" in files and unknown:  # a damaged member name (a flipped bit), or a foreign file
        raise ConfigError(f"{path} is a trajectory file with unknown arrays {sorted(unknown)}: it"
                          " is damaged or was written by another program; expected"
                          f" {EXPECTED}.")
    config = parse_config(path, str(data["config_json"]))
    meta = (parse_metadata(path, str(data["metadata_json"])) if "metadata_json" in files
            else {})
    return files, config, meta, int(data["time"].shape[0])

def read_failed(path, err) -> ConfigError:
    return ConfigError(f"{path} cannot be read as a trajectory ({type(err).__name__}: {err});"
                       f" the file is truncated or damaged; expected {EXPECTED}.")

def read_info(path) -> tuple:
    """(config, metadata, frames) of an ``.npz`` trajectory, without reading its frames."""
    try:
        with np.load(path, allow_pickle=False) as data:
            _, config, meta, n = read_header(path, data)
    except ConfigError:
        raise
    except READ_ERRORS as err:
        raise read_failed(path, err) from None
    return config, meta, n


def read(path, frames) -> dict:
    """Read an ``.npz``; ``frames`` selects frames after reading each array whole (an npz has no
    partial reads: use HDF5 for those)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            files, config, meta, n = read_header(path, data)
            rows = frame_range(frames, n, path)
            pick = slice(rows.start, rows.stop if rows.stop >= 0 else None, rows.step)

            def get(name, sliced=True):
                if name not in files:
                    return None
                if not sliced or frames is None:
                    return data[name]
                return data[name][pick].copy()  # a copy frees the whole array read

            arrays = {name: get(name) for name in (*SERIES, *FRAME_ARRAYS)}
            finals = {name: get(name, False) for name in FINAL_ARRAYS}
    except ConfigError:
        raise
    except READ_ERRORS as err:
        raise read_failed(path, err) from None
    if arrays["angular_velocity"] is not None and not config.rough:
        arrays["angular_velocity"] = None
    return {"config": config, "metadata": meta, **arrays, **finals}

def write(fields: dict, path) -> None:
    """Write trajectory ``fields`` to the ``.npz`` ``path``, atomically."""
    traj = FieldView(fields)
    arrays = {
        "kind": np.array(TRAJECTORY_KIND),
        "time": traj.time,
        "position": traj.position,
        "velocity": traj.velocity,
        "container_z": traj.container_z,
        "config_json": np.array(traj.config.to_json()),
        "metadata_json": np.array(dumps_sorted(traj.metadata)),
        "format_version": np.array(FORMAT_VERSION),
    }
    if traj.final_position is not None:
        arrays["final_position"] = traj.final_position
        arrays["final_velocity"] = traj.final_velocity
    if traj.config.rough:
        arrays["angular_velocity"] = np.ascontiguousarray(traj.angular_velocity)
        if traj.final_angular_velocity is not None:
            arrays["final_angular_velocity"] = traj.final_angular_velocity
    atomic_write(path, lambda handle: np.savez(handle, **arrays))

