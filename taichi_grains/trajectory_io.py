"""Trajectory files: the ``.npz`` and HDF5 formats, frames streamed to disk, partial reads.

Two formats hold a ``Trajectory``; ``Trajectory.load`` reads both and tells them apart by their
content (the first bytes: a zip archive is an ``.npz``, the HDF5 signature is HDF5), so a file
with the wrong extension still loads. ``Trajectory.save`` picks the format by extension:
``.h5`` / ``.hdf5`` write HDF5, anything else ``.npz``.

* ``.npz`` (NumPy): the whole run in one zip, written at the end from memory. Simple and fast
  for short runs; but a 7 s run of the paper's scene is ~275 MB, all in RAM before anything is
  written, and reading a few frames (``frames=``) still reads every frame array whole.
* HDF5 (``.h5``, through ``h5py``): the format for long runs. ``TrajectoryWriter`` creates the
  file with the config and a kind tag, then appends each chunk of frames as the engine makes it
  and flushes the file, so memory stays at one chunk and a crash, a kill or a full disk leaves a
  readable file holding every frame written so far. ``simulate_to_file`` runs one system that
  way; ``python -m taichi_grains simulate --out run.h5`` uses it.

Why HDF5 (h5py) and not zarr or GSD: HDF5 gives one self-describing file (easy to copy, share
and attach) with datasets chunked along the frame axis, gzip + shuffle compression that every
HDF5 reader decodes (h5py, the HDF5 C/Fortran tools and ``h5dump``, MATLAB, Julia, ParaView),
partial reads that touch only the chunks of the requested frames, resizable datasets to append
to, attributes for the config and metadata, and a flushed file that stays readable after a
kill. zarr has the same chunking, but a store is a directory of many small files (or a zip that
cannot be appended to safely) and fewer tools read it. GSD (HOOMD) appends frames too, but it
has no compression, and the tools that read it expect its particle schema; it stays the export
format for visualisation (``render.export_gsd``). h5py ships wheels with HDF5 built in, so it is
a plain dependency.

Compression: gzip level 4 + shuffle saves about a quarter (float32 positions and velocities of
a granular gas are mostly mantissa noise) and runs at about 40 MB/s of frames (measured on the
project's shared 2-core machine), i.e. roughly 1 s of CPU per simulated second of the paper's
scene (700 particles, 3500 frames/s, ~39 MB), next to the ~3 s it takes to simulate that
second. ``compression=None`` (CLI: ``--compression none``) writes uncompressed chunks at disk
speed; h5py reads both the same way.

Layout of an HDF5 trajectory (all SI units, lab frame):

* root attributes: ``kind = "taichi_grains.trajectory"``, ``format_version``, ``config_json``
  (``SimulationConfig.to_json()``), ``metadata_json`` (strict JSON, see below), ``n_frames``
  (frames completely written; a reader trusts this, not the dataset lengths), ``complete``,
  ``status``, ``message``;
* datasets ``time`` (F,) and ``container_z`` (F,) float64, ``position`` and ``velocity``
  (F, N, 2) and, for rough spheres, ``angular_velocity`` (F, N) in the recording dtype
  (float32 by default), chunked along frames (about 1 MiB a chunk), gzip level 4 + shuffle;
* after a finished run: ``final_position``, ``final_velocity`` (N, 2) and
  ``final_angular_velocity`` (N,) float64, the engine state after the last step.

Metadata: ``metadata_json`` is strict JSON (non-finite floats as ``null``). While a writer is
open it says ``complete: false, status: -1`` (``STATUS_RUNNING``); a writer killed before it
closed leaves exactly that. On close it holds the run's metadata (``driver._metadata``: versions,
backend, resolved values, counters, timings) with ``complete``, ``status`` (the engine's code,
0 = ok; or ``STATUS_INTERRUPTED`` / ``STATUS_FAILED`` / ``STATUS_INCOMPLETE`` for a run stopped
on the host side), ``message`` and ``frames``. The same keys go into an ``.npz``'s
``metadata_json`` when the CLI saves a partial run.

Kind tag and errors: both formats carry ``kind = "taichi_grains.trajectory"`` (sweep tables
carry ``"taichi_grains.sweep"``). Reading a missing, text, truncated, foreign or sweep file
raises ``ConfigError`` (a ``ValueError``; ``FileNotFoundError`` too for a missing file) naming
the path and what was expected. Files of format version 1 (``.npz`` without the tag) still load.

Concurrency: a writer holds an exclusive ``flock`` on its file for as long as it is open (taken
before h5py truncates anything); a second writer into the same path, in any process, is refused
with ``ConfigError``, and so are other HDF5 programs that lock files (they report the file as
locked). Where there is no ``flock`` (Windows, some network file systems) no lock is taken and
two writers into one path are not detected. Readers here open files without taking a lock
(``locking=False``), so a run can be inspected while it is being written: they see the frames
of the last flush.

This module imports no Taichi; ``simulate_to_file`` imports the driver when it runs.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
import zipfile
import zlib
from collections.abc import Mapping

import numpy as np

from .buffers import frame_buffer
from .config import SimulationConfig
from .errors import ConfigError, SimulationError
from .jsonutil import dumps
from .trajectory import FORMAT_VERSION, TRAJECTORY_KIND, Trajectory, atomic_path, atomic_write

__all__ = [
    "HDF5_SUFFIXES",
    "READABLE_VERSIONS",
    "STATUS_FAILED",
    "STATUS_INCOMPLETE",
    "STATUS_INTERRUPTED",
    "STATUS_RUNNING",
    "FrameRecorder",
    "TrajectoryWriter",
    "deferred_interrupt",
    "file_format",
    "file_info",
    "load",
    "save",
    "simulate_to_file",
]

READABLE_VERSIONS = (1, 2)
"""Trajectory format versions this library reads (1: ``.npz`` without the kind tag)."""

HDF5_SUFFIXES = (".h5", ".hdf5")

SWEEP_KIND = "taichi_grains.sweep"  # sweep.SWEEP_KIND (not imported: sweep imports this side)

# Host-side stop codes in ``metadata["status"]`` (engine codes are >= 0; 0 = finished).
STATUS_RUNNING = -1
"""The writer has not closed the file: still running, or killed before it could close it."""
STATUS_INTERRUPTED = -2
"""Stopped by KeyboardInterrupt (Ctrl-C)."""
STATUS_FAILED = -3
"""Stopped by an error on the host side (a failed write, an exception in a consumer)."""
STATUS_INCOMPLETE = -4
"""Closed without an error before every configured frame arrived."""

_EXPECTED = (f"a trajectory file written by tg.Trajectory.save or trajectory_io.TrajectoryWriter"
             f" (an .npz or HDF5 .h5 file with kind {TRAJECTORY_KIND!r})")
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_ZIP_SIGNATURES = (b"PK\x03\x04", b"PK\x05\x06")
_CHUNK_BYTES = 2**20  # target size of one HDF5 chunk of position/velocity frames
_FRAME_ARRAYS = ("position", "velocity", "angular_velocity")
_SERIES = ("time", "container_z")


def _h5py():
    try:
        import h5py
    except ImportError as err:  # a hard dependency; only a broken install gets here
        raise ImportError("HDF5 trajectories need the h5py package (a dependency of"
                          " taichi_grains): pip install h5py") from err
    return h5py


class _MissingFile(ConfigError, FileNotFoundError):
    """No trajectory at the path (a ``ConfigError`` that is also a ``FileNotFoundError``)."""


# ----------------------------------------------------------------------------- small helpers



def _dumps(value) -> str:
    return dumps(value, sort_keys=True)


def _frame_range(frames, n: int, path) -> range:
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


def _read_h5_rows(dataset, rows: range) -> np.ndarray:
    """``dataset[rows]`` reading only the chunks of those rows (h5py needs a positive step)."""
    if len(rows) == 0:
        return dataset[0:0]
    if rows.step > 0:
        return dataset[rows.start:rows.stop:rows.step]
    lo = rows[-1]
    return dataset[lo:rows.start + 1:-rows.step][::-1]


def _is_hdf5_name(path) -> bool:
    return os.path.splitext(os.fspath(path))[1].lower() in HDF5_SUFFIXES


def file_format(path: str | os.PathLike) -> str:
    """``"npz"`` or ``"hdf5"``, from the file's first bytes; ``ConfigError`` naming the path
    for a missing, empty, text or other file."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise _MissingFile(f"{path}: no such file; expected {_EXPECTED}.")
    if os.path.isdir(path):
        raise ConfigError(f"{path} is a directory; expected {_EXPECTED}.")
    try:
        with open(path, "rb") as handle:
            head = handle.read(8)
    except OSError as err:
        raise ConfigError(f"{path} cannot be opened ({err}); expected {_EXPECTED}.") from None
    if head[:4] in _ZIP_SIGNATURES:
        return "npz"
    if head == _HDF5_SIGNATURE or (len(head) == 8 and _h5py().is_hdf5(path)):  # user block
        return "hdf5"
    if not head:
        raise ConfigError(f"{path} is empty (0 bytes; a write that never started, or was"
                          f" killed at once); expected {_EXPECTED}.")
    if _is_hdf5_name(path) and _HDF5_SIGNATURE.startswith(head):
        raise ConfigError(f"{path} is a truncated HDF5 file ({os.path.getsize(path)} bytes);"
                          f" expected {_EXPECTED}.")
    what = "a text file" if _looks_like_text(path) else "neither an .npz (zip) nor an HDF5 file"
    raise ConfigError(f"{path} is {what}, not a trajectory; expected {_EXPECTED}.")


def _looks_like_text(path) -> bool:
    with open(path, "rb") as handle:
        sample = handle.read(4096)
    try:
        sample.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return b"\0" not in sample


def _parse_config(path, text: str) -> SimulationConfig:
    try:
        return SimulationConfig.from_json(text)
    except ConfigError as err:
        raise ConfigError(f"{path}: the stored config cannot be used by this version of"
                          f" taichi_grains: {err}") from None
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(f"{path}: the stored config_json is damaged ({type(err).__name__}:"
                          f" {err}); expected {_EXPECTED}.") from None


def _parse_metadata(path, text: str) -> dict:
    try:
        meta = json.loads(text)
    except ValueError as err:
        raise ConfigError(f"{path}: the stored metadata_json is damaged ({err}); expected"
                          f" {_EXPECTED}.") from None
    if not isinstance(meta, dict):
        raise ConfigError(f"{path}: metadata_json is not a JSON object; expected {_EXPECTED}.")
    return meta


def _check_version(path, version: int) -> None:
    if version not in READABLE_VERSIONS:
        raise ConfigError(f"{path}: trajectory format_version = {version} is not supported (this"
                          f" library reads {list(READABLE_VERSIONS)}); read it with the"
                          " taichi_grains version that wrote it.")


# ----------------------------------------------------------------------------- .npz
def _npz_kind(path, files: set, data) -> None:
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
                              f" {_EXPECTED}.")
        else:
            raise ConfigError(f"{path} is an .npz without a kind tag that is not a trajectory"
                              f" (arrays: {sorted(files)}); expected {_EXPECTED}.")
    if kind == SWEEP_KIND:
        raise ConfigError(f"{path} is a sweep table (kind {SWEEP_KIND!r}), not a trajectory:"
                          f" read it with tg.SweepResult.load({os.fspath(path)!r}); expected"
                          f" {_EXPECTED}.")
    if kind != TRAJECTORY_KIND:
        raise ConfigError(f"{path} has kind {kind!r}; expected {_EXPECTED}.")


_NPZ_ERRORS = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error)


def _npz_header(path, data) -> tuple[set, SimulationConfig, dict, int]:
    """(array names, config, metadata, frames) of an open trajectory npz, checked."""
    files = set(data.files)
    _npz_kind(path, files, data)
    missing = {"format_version", "config_json", "time", "position", "velocity",
               "container_z"} - files
    if missing:
        raise ConfigError(f"{path} is a trajectory file without {sorted(missing)}: it is"
                          " damaged or was written by another program.")
    _check_version(path, int(data["format_version"]))
    config = _parse_config(path, str(data["config_json"]))
    meta = (_parse_metadata(path, str(data["metadata_json"])) if "metadata_json" in files
            else {})
    return files, config, meta, int(data["time"].shape[0])


def _npz_failed(path, err) -> ConfigError:
    return ConfigError(f"{path} cannot be read as a trajectory ({type(err).__name__}: {err});"
                       f" the file is truncated or damaged; expected {_EXPECTED}.")


def _load_npz(path, frames) -> Trajectory:
    """Read an ``.npz``; ``frames`` selects frames after reading each array whole (an npz has no
    partial reads: use HDF5 for those)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            files, config, meta, n = _npz_header(path, data)
            rows = _frame_range(frames, n, path)
            pick = slice(rows.start, rows.stop if rows.stop >= 0 else None, rows.step)

            def get(name, sliced=True):
                if name not in files:
                    return None
                if not sliced or frames is None:
                    return data[name]
                return data[name][pick].copy()  # a copy frees the whole array read

            arrays = {name: get(name) for name in (*_SERIES, *_FRAME_ARRAYS)}
            finals = {name: get(name, False) for name in
                      ("final_position", "final_velocity", "final_angular_velocity")}
    except ConfigError:
        raise
    except _NPZ_ERRORS as err:
        raise _npz_failed(path, err) from None
    if arrays["angular_velocity"] is not None and not config.rough:
        arrays["angular_velocity"] = None
    return _build(path, config, meta, arrays, finals)


def _build(path, config, meta, arrays, finals) -> Trajectory:
    try:
        return Trajectory(time=arrays["time"], position=arrays["position"],
                          velocity=arrays["velocity"], container_z=arrays["container_z"],
                          config=config, metadata=meta, final_position=finals["final_position"],
                          final_velocity=finals["final_velocity"],
                          angular_velocity=arrays["angular_velocity"],
                          final_angular_velocity=finals["final_angular_velocity"])
    except ValueError as err:
        raise ConfigError(f"{path}: the stored arrays do not fit together ({err}); the file is"
                          " damaged.") from None


def _save_npz(traj: Trajectory, path) -> None:
    arrays = {
        "kind": np.array(TRAJECTORY_KIND),
        "time": traj.time,
        "position": traj.position,
        "velocity": traj.velocity,
        "container_z": traj.container_z,
        "config_json": np.array(traj.config.to_json()),
        "metadata_json": np.array(_dumps(traj.metadata)),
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


# ----------------------------------------------------------------------------- HDF5
def _attr_str(attrs, name):
    value = attrs.get(name)
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value.item()
    return value


def _open_h5(path):
    """Open an HDF5 file for reading without the file lock (a run being written stays
    readable); ``ConfigError`` for a truncated or damaged one."""
    h5py = _h5py()
    try:
        return h5py.File(path, "r", locking=False)
    except OSError as err:
        raise ConfigError(f"{path} cannot be read as an HDF5 trajectory ({err}); the file is"
                          f" truncated or damaged; expected {_EXPECTED}.") from None


def _h5_check(path, f) -> int:
    """Check the kind and version of an open HDF5 file; returns the frames written."""
    kind = _attr_str(f.attrs, "kind")
    if kind is None:
        raise ConfigError(f"{path} is an HDF5 file without the kind tag (objects:"
                          f" {sorted(f.keys())[:10]}); expected {_EXPECTED}.")
    if kind == SWEEP_KIND:
        raise ConfigError(f"{path} is a sweep table (kind {SWEEP_KIND!r}), not a trajectory:"
                          f" read it with tg.SweepResult.load; expected {_EXPECTED}.")
    if kind != TRAJECTORY_KIND:
        raise ConfigError(f"{path} has kind {kind!r}; expected {_EXPECTED}.")
    _check_version(path, int(f.attrs.get("format_version", -1)))
    missing = [name for name in ("position", "velocity", *_SERIES) if name not in f]
    if missing or "config_json" not in f.attrs:
        raise ConfigError(f"{path} is an HDF5 trajectory without"
                          f" {missing or ['config_json']}: it is damaged.")
    written = int(f.attrs.get("n_frames", 0))
    lengths = [f[name].shape[0] for name in ("position", "velocity", *_SERIES)]
    return max(0, min(written, *lengths))


def _load_h5(path, frames) -> Trajectory:
    f = _open_h5(path)
    try:
        n = _h5_check(path, f)
        config = _parse_config(path, _attr_str(f.attrs, "config_json"))
        meta = _parse_metadata(path, _attr_str(f.attrs, "metadata_json") or "{}")
        rows = _frame_range(frames, n, path)
        arrays = {name: (_read_h5_rows(f[name], rows) if name in f else None)
                  for name in (*_SERIES, *_FRAME_ARRAYS)}
        finals = {name: (f[name][()] if name in f else None)
                  for name in ("final_position", "final_velocity", "final_angular_velocity")}
    except ConfigError:
        raise
    except (OSError, KeyError, ValueError, TypeError) as err:
        raise ConfigError(f"{path} cannot be read as an HDF5 trajectory ({type(err).__name__}:"
                          f" {err}); the file is truncated or damaged; expected"
                          f" {_EXPECTED}.") from None
    finally:
        f.close()
    if not config.rough:
        arrays["angular_velocity"] = None
    return _build(path, config, meta, arrays, finals)


def _save_h5(traj: Trajectory, path) -> None:
    meta = dict(traj.metadata)
    status = meta.get("status", 0)
    complete = meta.get("complete", status == 0 and traj.n_frames == traj.config.n_frames)
    with atomic_path(path, suffix=".h5") as tmp:
        writer = TrajectoryWriter(tmp, traj.config, dtype=traj.position.dtype)
        with writer:
            step = max(1, writer.chunk_frames * 8)
            for a in range(0, traj.n_frames, step):
                b = min(a + step, traj.n_frames)
                spin = traj.angular_velocity[a:b] if traj.config.rough else None
                writer.append(traj.position[a:b], traj.velocity[a:b], spin,
                              time=traj.time[a:b], container_z=traj.container_z[a:b])
            writer.finish(metadata=meta, final_position=traj.final_position,
                          final_velocity=traj.final_velocity,
                          final_angular_velocity=(traj.final_angular_velocity
                                                  if traj.config.rough else None),
                          complete=bool(complete), status=status, message=meta.get("message"))


# ----------------------------------------------------------------------------- dispatch
def load(path: str | os.PathLike, frames=None) -> Trajectory:
    """Read a trajectory file (``.npz`` or HDF5, told apart by content); see
    ``Trajectory.load``."""
    kind = file_format(path)
    return _load_npz(path, frames) if kind == "npz" else _load_h5(path, frames)


def save(traj: Trajectory, path: str | os.PathLike) -> None:
    """Write ``traj`` atomically: HDF5 for a ``.h5``/``.hdf5`` name, else ``.npz``."""
    if _is_hdf5_name(path):
        _save_h5(traj, path)
    else:
        _save_npz(traj, path)


def file_info(path: str | os.PathLike) -> dict:
    """What a trajectory file holds, without reading its frames: ``format``, ``n_frames``,
    ``n_particles``, ``complete``, ``status``, ``message``, ``config``, ``metadata``.

    ``complete`` is None for a file that does not record it (written by ``save`` of an
    in-memory run before format version 2). Raises ``ConfigError`` like ``load``.
    """
    path = os.fspath(path)
    kind = file_format(path)
    if kind == "npz":
        try:
            with np.load(path, allow_pickle=False) as data:
                _, config, meta, n = _npz_header(path, data)
        except ConfigError:
            raise
        except _NPZ_ERRORS as err:
            raise _npz_failed(path, err) from None
    else:
        f = _open_h5(path)
        try:
            n = _h5_check(path, f)
            config = _parse_config(path, _attr_str(f.attrs, "config_json"))
            meta = _parse_metadata(path, _attr_str(f.attrs, "metadata_json") or "{}")
        finally:
            f.close()
    return {"format": kind, "n_frames": n, "n_particles": config.n_particles,
            "complete": meta.get("complete"), "status": meta.get("status"),
            "message": meta.get("message", ""), "config": config, "metadata": meta}


# ----------------------------------------------------------------------------- writer
def _in_use(path: str) -> ConfigError:
    return ConfigError(
        f"{path} is open in another process (a TrajectoryWriter, or an HDF5 reader that holds"
        " its lock): writing it now would destroy that file. Wait until that process has"
        " finished, or write to another path.")


def _lock_for_writing(path: str, create: bool):
    """An open descriptor of ``path`` holding an exclusive ``flock`` (None where the platform
    or file system has none); ``ConfigError`` if another process holds a lock on it.

    HDF5's own lock would come too late: h5py truncates the file before HDF5 tries to lock it.
    """
    try:
        import fcntl
    except ImportError:  # not POSIX
        return None
    flags = os.O_RDWR | (os.O_CREAT if create else 0)
    try:
        fd = os.open(path, flags, 0o666)
    except OSError:
        return None  # h5py reports the problem (a missing folder, permissions) when it opens
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise _in_use(path) from None
    except OSError:
        os.close(fd)
        return None  # no flock on this file system
    return fd


def _unlock(fd) -> None:
    if fd is not None:
        os.close(fd)  # closing the descriptor releases its flock


def _check_free(path: str) -> None:
    """Raise ``ConfigError`` now if another process holds ``path`` open for HDF5 (so a run does
    not compute for minutes before it finds out)."""
    if os.path.exists(path):
        _unlock(_lock_for_writing(path, create=False))


class TrajectoryWriter:
    """Write a run to an HDF5 file frame chunk by frame chunk (a context manager).

    ``append`` adds frames and flushes the file, so after it returns those frames survive a
    crash or a kill. ``finish`` writes the final state and metadata and closes the file; leaving
    the ``with`` block without ``finish`` closes it marked ``complete = false`` with the reason
    (``STATUS_INTERRUPTED`` for KeyboardInterrupt, ``STATUS_FAILED`` for another exception,
    ``STATUS_INCOMPLETE`` when fewer than ``config.n_frames`` frames arrived) and re-raises any
    exception. See the module docstring for the layout.

    Parameters
    ----------
    path : str or PathLike
        The ``.h5`` / ``.hdf5`` file, created (an existing file is replaced, unless another
        process has it open: ``ConfigError``). Written in place, not through a temporary file,
        so that a crash leaves the frames written so far.
    config : SimulationConfig
        The run's config, embedded; fixes N and whether spins are stored (``config.rough``).
    metadata : mapping, optional
        Extra metadata recorded from the start (merged under the final metadata).
    dtype : NumPy dtype
        Storage type of positions, velocities and spins (float32 like the in-memory frames).
    chunk_frames : int, optional
        Frames per HDF5 chunk (default: about 1 MiB of positions, at most 4096); the unit of a
        partial read.
    compression : str or None, compression_opts : int or None
        HDF5 filter; default gzip level 4 with shuffle (readable everywhere).
    """

    def __init__(self, path: str | os.PathLike, config: SimulationConfig, *,
                 metadata: Mapping | None = None, dtype=np.float32,
                 chunk_frames: int | None = None, compression: str | None = "gzip",
                 compression_opts: int | None = 4):
        h5py = _h5py()
        if not isinstance(config, SimulationConfig):
            raise ConfigError(f"TrajectoryWriter(config={config!r}) is invalid: give a"
                              " SimulationConfig.")
        path = os.fspath(path)
        if not _is_hdf5_name(path):
            raise ConfigError(f"TrajectoryWriter({path!r}): it writes HDF5, so the file name must"
                              f" end in {' or '.join(HDF5_SUFFIXES)} (use Trajectory.save for an"
                              " .npz).")
        self.path = path
        self.config = config
        self.dtype = np.dtype(dtype)
        n = config.n_particles
        if chunk_frames is None:
            chunk_frames = _CHUNK_BYTES // (n * 2 * self.dtype.itemsize)
            chunk_frames = int(min(max(chunk_frames, 1), 4096, max(config.n_frames, 1)))
        if not isinstance(chunk_frames, (int, np.integer)) or chunk_frames < 1:
            raise ConfigError(f"TrajectoryWriter(chunk_frames={chunk_frames!r}) is invalid: give"
                              " an integer >= 1.")
        self.chunk_frames = int(chunk_frames)
        self.n_frames = 0
        self._metadata = dict(metadata or {})
        self._finished = False
        directory = os.path.dirname(os.path.abspath(path))
        os.makedirs(directory, exist_ok=True)
        # Our lock, held until close; HDF5's is off so that readers in this process (which
        # open without it, see _open_h5) can open the file while it is being written.
        existed = os.path.exists(path)
        self._lock = _lock_for_writing(path, create=True)
        chunk_bytes = self.chunk_frames * n * 2 * self.dtype.itemsize
        try:
            self._file = h5py.File(path, "w", locking=False,
                                   rdcc_nbytes=max(2**20, 4 * chunk_bytes))
        except BaseException:
            if not existed and self._lock is not None:
                os.unlink(path)  # the empty file our lock created
            _unlock(self._lock)
            raise
        try:
            f = self._file
            f.attrs["kind"] = TRAJECTORY_KIND
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["config_json"] = config.to_json()
            f.attrs["n_frames"] = 0
            filters = {"compression": compression, "compression_opts": compression_opts,
                       "shuffle": compression is not None}
            if compression is None:
                filters = {}
            shapes = {"position": (n, 2), "velocity": (n, 2)}
            if config.rough:
                shapes["angular_velocity"] = (n,)
            for name, shape in shapes.items():
                f.create_dataset(name, shape=(0, *shape), maxshape=(None, *shape),
                                 chunks=(self.chunk_frames, *shape), dtype=self.dtype, **filters)
            for name in _SERIES:
                f.create_dataset(name, shape=(0,), maxshape=(None,),
                                 chunks=(max(self.chunk_frames, 1024),), dtype=np.float64,
                                 **filters)
            self._write_metadata(STATUS_RUNNING, False,
                                 "the writer has not closed this file: the run is still being"
                                 " written, or its process was killed; the file holds the frames"
                                 " written so far")
            f.flush()
        except BaseException:
            self._file.close()
            _unlock(self._lock)
            raise

    # -- writing
    def _write_metadata(self, status, complete: bool, message) -> None:
        meta = dict(self._metadata)
        meta.setdefault("resolved", self.config.resolved())
        from . import __version__

        meta.setdefault("taichi_grains_version", __version__)
        meta.update(complete=bool(complete), status=status, message=message or "",
                    frames=self.n_frames)
        attrs = self._file.attrs
        attrs["metadata_json"] = _dumps(meta)
        attrs["complete"] = bool(complete)
        attrs["status"] = int(status) if isinstance(status, (int, np.integer)) else -3
        attrs["message"] = str(message or "")

    def append(self, position, velocity, angular_velocity=None, *, first_frame: int | None = None,
               time=None, container_z=None) -> None:
        """Append frames (F, N, 2) positions [m] and velocities [m/s] and, for rough spheres,
        (F, N) spins [rad/s]; then flush the file.

        ``first_frame``, if given, must be the number of frames written so far (frames arrive
        in order, as from ``tg.stream``). ``time`` [s] and ``container_z`` [m] default to
        frame k at k / (M f) and A sin(omega t).
        """
        if self._finished:
            raise ConfigError(f"TrajectoryWriter({self.path!r}) is closed: no more frames can"
                              " be appended.")
        c = self.config
        n = self.n_frames
        if first_frame is not None and int(first_frame) != n:
            raise ConfigError(f"TrajectoryWriter({self.path!r}).append(first_frame={first_frame})"
                              f": {n} frames are written, so the next chunk must start at frame"
                              f" {n} (frames are appended in order, without gaps).")
        pos = np.asarray(position)
        vel = np.asarray(velocity)
        m = pos.shape[0] if pos.ndim == 3 else -1
        for name, value in (("position", pos), ("velocity", vel)):
            if value.shape != (m, c.n_particles, 2):
                raise ConfigError(f"TrajectoryWriter.append: {name} has shape {value.shape}, but"
                                  f" it must be (frames, n_particles, 2) = (F, {c.n_particles},"
                                  " 2).")
        spin = None
        if c.rough:
            if angular_velocity is None:
                spin = np.zeros((m, c.n_particles), self.dtype)
            else:
                spin = np.asarray(angular_velocity)
                if spin.shape != (m, c.n_particles):
                    raise ConfigError(f"TrajectoryWriter.append: angular_velocity has shape"
                                      f" {spin.shape}, but it must be (frames, n_particles) ="
                                      f" ({m}, {c.n_particles}).")
        elif angular_velocity is not None and np.any(np.asarray(angular_velocity)):
            raise ConfigError("TrajectoryWriter.append: non-zero angular_velocity for smooth"
                              " spheres (config.friction is None): spins are stored only for"
                              " rough runs.")
        if time is None:
            t = (n + np.arange(m)) * c.frame_interval
        else:
            t = np.asarray(time, dtype=np.float64).reshape(m)
        if container_z is None:
            cz = c.amplitude * np.sin(c.angular_frequency * t)
        else:
            cz = np.asarray(container_z, dtype=np.float64).reshape(m)
        if m == 0:
            return
        f = self._file
        values = {"position": pos, "velocity": vel, "time": t, "container_z": cz}
        if spin is not None:
            values["angular_velocity"] = spin
        # Datasets first, the frame count last: a reader (or a kill between the two) never
        # sees a frame that is not completely written.
        for name, value in values.items():
            dset = f[name]
            dset.resize(n + m, axis=0)
            dset[n:n + m] = value
        f.attrs["n_frames"] = n + m
        self.n_frames = n + m
        f.flush()

    def finish(self, *, metadata: Mapping | None = None, final_position=None,
               final_velocity=None, final_angular_velocity=None, complete: bool | None = None,
               status: int | None = None, message: str | None = None) -> None:
        """Write the final state and metadata, and close the file.

        ``metadata`` (e.g. ``driver._metadata(config, info)``) is merged over the writer's;
        ``complete`` defaults to all ``config.n_frames`` frames written with ``status`` 0
        (default: 0 if all frames arrived, else ``STATUS_INCOMPLETE``).
        """
        if self._finished:
            return
        try:
            f = self._file
            n = self.n_frames
            for name in (*_FRAME_ARRAYS, *_SERIES):
                if name in f and f[name].shape[0] != n:
                    f[name].resize(n, axis=0)  # drop rows of an interrupted append
            for name, value, shape in (("final_position", final_position, (-1, 2)),
                                       ("final_velocity", final_velocity, (-1, 2)),
                                       ("final_angular_velocity", final_angular_velocity, (-1,))):
                if value is None:
                    continue
                value = np.asarray(value, dtype=np.float64)
                if name in f:
                    del f[name]
                f.create_dataset(name, data=value.reshape(shape))
            if metadata:
                self._metadata.update(metadata)
            if status is None:
                status = self._metadata.get("status", 0 if n == self.config.n_frames
                                            else STATUS_INCOMPLETE)
                if status == STATUS_RUNNING:
                    status = STATUS_INCOMPLETE
            if complete is None:
                complete = status == 0 and n == self.config.n_frames
            if message is None:
                message = self._metadata.get("message", "")
                if status == STATUS_INCOMPLETE and not message:
                    message = (f"closed after {n} of {self.config.n_frames} frames (the run did"
                               " not reach its duration)")
            self._write_metadata(status, complete, message)
            f.flush()
        finally:
            self._finished = True
            try:
                self._file.close()
            finally:
                _unlock(self._lock)

    def close(self) -> None:
        """``finish()`` with the defaults (a no-op once finished)."""
        self.finish()

    @property
    def closed(self) -> bool:
        return self._finished

    def __enter__(self) -> TrajectoryWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if self._finished:
            return False
        total = self.config.n_frames
        if exc_type is None:
            self.finish()
            return False
        if issubclass(exc_type, KeyboardInterrupt):
            status, message = STATUS_INTERRUPTED, (
                f"interrupted (KeyboardInterrupt, e.g. Ctrl-C) after {self.n_frames} of {total}"
                " frames; the frames written so far are kept")
        else:
            status, message = STATUS_FAILED, (
                f"stopped by {exc_type.__name__}: {exc} after {self.n_frames} of {total} frames;"
                " the frames written so far are kept")
        try:
            self.finish(status=status, message=message, complete=False)
        except Exception:  # e.g. the disk is still full: the last flush's state stays
            pass
        return False


# ----------------------------------------------------------------------------- runs
class _InterruptFlag:
    requested = False

    def check(self) -> None:
        """Raise KeyboardInterrupt here if Ctrl-C was pressed since the block began."""
        if self.requested:
            raise KeyboardInterrupt


@contextlib.contextmanager
def deferred_interrupt():
    """Within the block, a first Ctrl-C (SIGINT) only sets a flag, and ``flag.check()`` raises
    the KeyboardInterrupt at a point of the caller's choosing (between two chunks of frames);
    a second Ctrl-C interrupts at once.

    Python raises KeyboardInterrupt wherever the main thread happens to be, and where that is a
    garbage-collection callback or a ``__del__`` it is printed and *ignored*: the run would go
    on. Deferring it makes a Ctrl-C stop a run reliably, after the chunk being made is written.
    Only in the main thread and when SIGINT has Python's default handler; otherwise the flag
    never rises and Ctrl-C behaves as usual.
    """
    flag = _InterruptFlag()
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield flag
        return

    def handler(signum, frame):
        if flag.requested:
            raise KeyboardInterrupt
        flag.requested = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


_KEPT_SENTENCE = " The frames recorded before are kept in error.trajectory."


def simulate_to_file(config: SimulationConfig, path: str | os.PathLike, *,
                     progress: bool | None = None, initial_state=None,
                     record_dtype=np.float32, **writer_options) -> str:
    """Simulate one system and stream its frames into the HDF5 file ``path``; returns ``path``.

    Memory stays at one engine chunk: each chunk of frames is appended and flushed as it is
    made (``TrajectoryWriter``), and the run's metadata (``driver._metadata``) is written at the
    end. The file is created when the first frame arrives, so a config or initial-state error
    leaves an existing file at ``path`` untouched. On KeyboardInterrupt or any other exception
    the file keeps every frame written, marked ``complete = false`` with the reason, and the
    exception propagates. Ctrl-C stops the run after the chunk being made is written
    (``deferred_interrupt``; a second Ctrl-C stops it at once). If the run stops on an invalid
    state, ``SimulationError`` is raised with ``error.path`` (and ``error.trajectory = None``:
    load the frames from the file).

    ``writer_options`` go to ``TrajectoryWriter`` (``chunk_frames``, ``compression``, ...).
    """
    from . import driver

    path = os.fspath(path)
    if not _is_hdf5_name(path):
        raise ConfigError(f"simulate_to_file(path={path!r}): the file name must end in"
                          f" {' or '.join(HDF5_SUFFIXES)} (frames are streamed into HDF5).")
    _check_free(path)
    writer: TrajectoryWriter | None = None
    from .placement import start_step

    # A continued run (InitialState.time > 0) records its frames at their true times.
    t_start = start_step(config, initial_state) * config.time_step

    def on_chunk(k, first, pos, vel, spin=None):
        nonlocal writer
        if writer is None:
            writer = TrajectoryWriter(path, config, dtype=record_dtype, **writer_options)
        writer.append(pos, vel, spin, first_frame=first,
                      time=t_start + (first + np.arange(len(pos))) * config.frame_interval)
        interrupt.check()

    try:
        with deferred_interrupt() as interrupt:
            info = driver.stream([config], on_chunk, initial_states=[initial_state],
                                 progress=progress, record_dtype=record_dtype,
                                 with_spin=True)[0]
        meta = driver._metadata(config, info)
    except BaseException as err:
        if writer is not None:
            writer.__exit__(type(err), err, err.__traceback__)
        raise
    ok = info["status"] == 0
    writer.finish(metadata=meta, final_position=info["final_position"],
                  final_velocity=info["final_velocity"],
                  final_angular_velocity=info["final_angular_velocity"] if config.rough else None,
                  status=info["status"], message=info["message"], complete=ok)
    if not ok:
        message = info["message"]
        where = (f" The {writer.n_frames} frames recorded before are in {path} (marked"
                 " complete = false; read them with tg.Trajectory.load).")
        message = (message.replace(_KEPT_SENTENCE, where) if _KEPT_SENTENCE in message
                   else message + where)
        err = SimulationError(message, trajectory=None, system=0)
        err.path = path
        err.n_frames = writer.n_frames
        raise err
    return path


class FrameRecorder:
    """Collect the frames of one run from ``tg.stream`` in memory, as ``simulate`` does, and
    build a ``Trajectory`` of whatever arrived so far (so an interrupted run keeps its frames).

    Use as the ``on_chunk`` of ``stream([config], recorder, with_spin=True)``.
    """

    def __init__(self, config: SimulationConfig, dtype=np.float32):
        self.config = config
        self.dtype = np.dtype(dtype)
        self.n_frames = 0
        self._pos = self._vel = self._spin = None

    def __call__(self, k, first, position, velocity, angular_velocity=None):
        c = self.config
        if self._pos is None:
            shape = (c.n_frames, c.n_particles)
            # Memory maps: ~10x faster to fill than np.empty here (taichi_grains/buffers.py).
            self._pos = frame_buffer((*shape, 2), self.dtype)
            self._vel = frame_buffer((*shape, 2), self.dtype)
            self._spin = frame_buffer(shape, self.dtype, zeros=True) if c.rough else None
        m = len(position)
        self._pos[first:first + m] = position
        self._vel[first:first + m] = velocity
        if self._spin is not None and angular_velocity is not None:
            self._spin[first:first + m] = angular_velocity
        self.n_frames = max(self.n_frames, first + m)

    def trajectory(self, metadata: Mapping | None = None, info: Mapping | None = None):
        """The frames so far as a Trajectory (None if no frame arrived); ``info`` (a stream
        info dict) adds the final state."""
        if self._pos is None:
            return None
        c = self.config
        f = self.n_frames
        info = info or {}
        t = info.get("start_time", 0.0) + np.arange(f) * c.frame_interval
        return Trajectory(
            time=t, position=self._pos[:f], velocity=self._vel[:f],
            container_z=c.amplitude * np.sin(c.angular_frequency * t), config=c,
            metadata=dict(metadata or {}), final_position=info.get("final_position"),
            final_velocity=info.get("final_velocity"),
            angular_velocity=None if self._spin is None else self._spin[:f],
            final_angular_velocity=info.get("final_angular_velocity") if c.rough else None)
