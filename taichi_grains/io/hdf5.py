"""The HDF5 trajectory format: frames streamed to disk chunk by chunk, partial reads.

Two formats hold a ``Trajectory`` (``io/npz.py`` is the other); ``Trajectory.load`` reads both
and tells them apart by their content (the first bytes: a zip archive is an ``.npz``, the HDF5
signature is HDF5; ``io/files.py``), so a file with the wrong extension still loads.
``Trajectory.save`` picks the format by extension: ``.h5`` / ``.hdf5`` write HDF5, anything else
``.npz``.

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
  ``status``, ``message``, and ``header_digest`` (SHA-256 of config_json, metadata_json and
  n_frames; a reader refuses a file whose header does not match it);
* datasets ``time`` (F,) and ``container_z`` (F,) float64, ``position`` and ``velocity``
  (F, N, 2) ((F, N, 3) for spheres) and, for rough spheres, ``angular_velocity`` (F, N)
  ((F, N, 3)) in the recording dtype
  (float32 by default), chunked along frames (about 1 MiB a chunk), gzip level 4 + shuffle,
  and a Fletcher-32 checksum on every chunk (so a damaged chunk is an error, not silently
  wrong values; files without them still load);
* after a finished run: ``final_position``, ``final_velocity`` (N, 2) and
  ``final_angular_velocity`` (N,) float64, the engine state after the last step.

Metadata: ``metadata_json`` is strict JSON (non-finite floats as ``null``). While a writer is
open it says ``complete: false, status: -1`` (``STATUS_RUNNING``); a writer killed before it
closed leaves exactly that. On close it holds the run's metadata (``driver.run_metadata``: versions,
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

Functions take and return the fields of a ``Trajectory`` as a dict (``Trajectory.fields()``), so
this module knows no class that holds them. No Taichi.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from collections.abc import Mapping

import numpy as np

from ..config import SimulationConfig
from ..errors import ConfigError
from .atomic import atomic_path
from .format import (
    EXPECTED,
    FINAL_ARRAYS,
    FORMAT_VERSION,
    FRAME_ARRAYS,
    HDF5_SUFFIXES,
    SERIES,
    STATUS_FAILED,
    STATUS_INCOMPLETE,
    STATUS_INTERRUPTED,
    STATUS_RUNNING,
    SWEEP_KIND,
    TRAJECTORY_KIND,
    FieldView,
    check_version,
    dumps_sorted,
    frame_range,
    is_hdf5_name,
    parse_config,
    parse_metadata,
)

__all__ = ["TrajectoryWriter", "check_free", "read", "read_header", "write"]

_CHUNK_BYTES = 2**20  # target size of one HDF5 chunk of position/velocity frames


def h5py_module():
    try:
        import h5py
    except ImportError as err:  # a hard dependency; only a broken install gets here
        raise ImportError("HDF5 trajectories need the h5py package (a dependency of"
                          " taichi_grains): pip install h5py") from err
    return h5py

def read_rows(dataset, rows: range) -> np.ndarray:
    """``dataset[rows]`` reading only the chunks of those rows (h5py needs a positive step)."""
    if len(rows) == 0:
        return dataset[0:0]
    if rows.step > 0:
        return dataset[rows.start:rows.stop:rows.step]
    lo = rows[-1]
    return dataset[lo:rows.start + 1:-rows.step][::-1]

# ----------------------------------------------------------------------------- HDF5
def attr_str(attrs, name):
    value = attrs.get(name)
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value.item()
    return value

# What h5py raises on a damaged file (a RuntimeError for a broken B-tree or free-space block,
# an OSError for a bad checksum or a short read, ...): each becomes a ConfigError naming it.
READ_ERRORS = (OSError, KeyError, ValueError, TypeError, RuntimeError, IndexError,
               AttributeError, OverflowError)


def header_digest(attrs) -> str:
    """SHA-256 of what a reader trusts in the root attributes: config, metadata, frame count."""
    text = "\n".join([str(attr_str(attrs, "config_json")), str(attr_str(attrs, "metadata_json")),
                      str(int(attrs.get("n_frames", 0)))])
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def open_file(path):
    """Open an HDF5 file for reading without the file lock (a run being written stays
    readable); ``ConfigError`` for a truncated or damaged one."""
    h5py = h5py_module()
    try:
        return h5py.File(path, "r", locking=False)
    except READ_ERRORS as err:
        raise ConfigError(f"{path} cannot be read as an HDF5 trajectory ({err}); the file is"
                          f" truncated or damaged; expected {EXPECTED}.") from None

def check_types(path, f) -> None:
    """Every array must be stored as a standard little-endian IEEE float: a damaged datatype
    message (no checksum covers it) would otherwise convert the values silently."""
    h5t = h5py_module().h5t
    standard = (h5t.IEEE_F32LE, h5t.IEEE_F64LE)
    for name in (*SERIES, *FRAME_ARRAYS, *FINAL_ARRAYS):
        if name in f and not any(f[name].id.get_type().equal(t) for t in standard):
            raise ConfigError(f"{path}: the dataset {name!r} has a non-standard datatype"
                              f" ({f[name].dtype}): the file is damaged; expected {EXPECTED}.")


def check_file(path, f) -> int:
    """Check the kind and version of an open HDF5 file; returns the frames written."""
    kind = attr_str(f.attrs, "kind")
    if kind is None:
        raise ConfigError(f"{path} is an HDF5 file without the kind tag (objects:"
                          f" {sorted(f.keys())[:10]}); expected {EXPECTED}.")
    if kind == SWEEP_KIND:
        raise ConfigError(f"{path} is a sweep table (kind {SWEEP_KIND!r}), not a trajectory:"
                          f" read it with tg.SweepResult.load; expected {EXPECTED}.")
    if kind != TRAJECTORY_KIND:
        raise ConfigError(f"{path} has kind {kind!r}; expected {EXPECTED}.")
    check_version(path, int(f.attrs.get("format_version", -1)))
    missing = [name for name in ("position", "velocity", *SERIES) if name not in f]
    # Every HDF5 trajectory has both JSON attributes (the writer puts them in when it opens).
    missing += [name for name in ("config_json", "metadata_json") if name not in f.attrs]
    if missing:
        raise ConfigError(f"{path} is an HDF5 trajectory without {missing}: it is damaged.")
    stored = attr_str(f.attrs, "header_digest")
    if stored is not None and stored != header_digest(f.attrs):
        raise ConfigError(f"{path}: the header (config_json, metadata_json, n_frames) does not"
                          " match its checksum (header_digest): the file is damaged; expected"
                          f" {EXPECTED}.")
    unknown = sorted(set(f.keys()) - {*SERIES, *FRAME_ARRAYS, *FINAL_ARRAYS})
    if unknown:  # a damaged link name (a flipped bit), or a foreign file
        raise ConfigError(f"{path} is an HDF5 trajectory with unknown objects {unknown[:5]}: it"
                          f" is damaged or was written by another program; expected {EXPECTED}.")
    check_types(path, f)
    written = int(f.attrs.get("n_frames", 0))
    lengths = [f[name].shape[0] for name in ("position", "velocity", *SERIES)]
    return max(0, min(written, *lengths))


@contextlib.contextmanager
def reading(path):
    """The open HDF5 file at ``path``; a damaged file's error becomes a ``ConfigError``."""
    f = open_file(path)
    try:
        yield f
    except ConfigError:
        raise
    except READ_ERRORS as err:
        raise ConfigError(f"{path} cannot be read as an HDF5 trajectory ({type(err).__name__}:"
                          f" {err}); the file is truncated or damaged; expected"
                          f" {EXPECTED}.") from None
    finally:
        with contextlib.suppress(*READ_ERRORS):
            f.close()


def read_header(path) -> tuple[SimulationConfig, dict, int]:
    """(config, metadata, frames written) of an HDF5 trajectory, without reading frames."""
    with reading(path) as f:
        n = check_file(path, f)
        config = parse_config(path, attr_str(f.attrs, "config_json"))
        meta = parse_metadata(path, attr_str(f.attrs, "metadata_json") or "{}")
    return config, meta, n


def read(path, frames) -> dict:
    with reading(path) as f:
        n = check_file(path, f)
        config = parse_config(path, attr_str(f.attrs, "config_json"))
        meta = parse_metadata(path, attr_str(f.attrs, "metadata_json") or "{}")
        if config.rough and "angular_velocity" not in f:
            raise ConfigError(f"{path} is an HDF5 trajectory of rough spheres without"
                              " angular_velocity: it is damaged.")
        rows = frame_range(frames, n, path)
        arrays = {name: (read_rows(f[name], rows) if name in f else None)
                  for name in (*SERIES, *FRAME_ARRAYS)}
        finals = {name: (f[name][()] if name in f else None) for name in FINAL_ARRAYS}
    if not config.rough:
        arrays["angular_velocity"] = None
    return {"config": config, "metadata": meta, **arrays, **finals}

def write(fields: dict, path) -> None:
    """Write trajectory ``fields`` to the HDF5 file ``path``, atomically."""
    traj = FieldView(fields)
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

# ----------------------------------------------------------------------------- writer
def in_use_error(path: str) -> ConfigError:
    return ConfigError(
        f"{path} is open in another process (a TrajectoryWriter, or an HDF5 reader that holds"
        " its lock): writing it now would destroy that file. Wait until that process has"
        " finished, or write to another path.")

def lock_for_writing(path: str, create: bool):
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
        raise in_use_error(path) from None
    except OSError:
        os.close(fd)
        return None  # no flock on this file system
    return fd

def unlock(fd) -> None:
    if fd is not None:
        os.close(fd)  # closing the descriptor releases its flock

def check_free(path: str) -> None:
    """Raise ``ConfigError`` now if another process holds ``path`` open for HDF5 (so a run does
    not compute for minutes before it finds out)."""
    if os.path.exists(path):
        unlock(lock_for_writing(path, create=False))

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
        h5py = h5py_module()
        if not isinstance(config, SimulationConfig):
            raise ConfigError(f"TrajectoryWriter(config={config!r}) is invalid: give a"
                              " SimulationConfig.")
        path = os.fspath(path)
        if not is_hdf5_name(path):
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
        # open without it, see open_file) can open the file while it is being written.
        existed = os.path.exists(path)
        self._lock = lock_for_writing(path, create=True)
        chunk_bytes = self.chunk_frames * n * 2 * self.dtype.itemsize
        try:
            self._file = h5py.File(path, "w", locking=False,
                                   rdcc_nbytes=max(2**20, 4 * chunk_bytes))
        except BaseException:
            if not existed and self._lock is not None:
                os.unlink(path)  # the empty file our lock created
            unlock(self._lock)
            raise
        try:
            f = self._file
            f.attrs["kind"] = TRAJECTORY_KIND
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["config_json"] = config.to_json()
            f.attrs["n_frames"] = 0
            filters = {"compression": compression, "compression_opts": compression_opts,
                       "shuffle": compression is not None, "fletcher32": True}
            if compression is None:
                filters = {"fletcher32": True}
            dim = config.dim
            shapes = {"position": (n, dim), "velocity": (n, dim)}
            if config.rough:
                # Spins about y in 2D, vectors in 3D.
                shapes["angular_velocity"] = (n,) if dim == 2 else (n, 3)
            for name, shape in shapes.items():
                f.create_dataset(name, shape=(0, *shape), maxshape=(None, *shape),
                                 chunks=(self.chunk_frames, *shape), dtype=self.dtype, **filters)
            for name in SERIES:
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
            unlock(self._lock)
            raise

    # -- writing
    def _write_metadata(self, status, complete: bool, message) -> None:
        meta = dict(self._metadata)
        meta.setdefault("resolved", self.config.resolved())
        from .. import __version__

        meta.setdefault("taichi_grains_version", __version__)
        meta.update(complete=bool(complete), status=status, message=message or "",
                    frames=self.n_frames)
        attrs = self._file.attrs
        attrs["metadata_json"] = dumps_sorted(meta)
        attrs["complete"] = bool(complete)
        attrs["status"] = int(status) if isinstance(status, (int, np.integer)) else -3
        attrs["message"] = str(message or "")
        attrs["header_digest"] = header_digest(attrs)

    def append(self, position, velocity, angular_velocity=None, *, first_frame: int | None = None,
               time=None, container_z=None) -> None:
        """Append frames (F, N, 2) positions [m] and velocities [m/s] ((F, N, 3) for spheres in
        three dimensions) and, for rough spheres, (F, N) spins [rad/s] ((F, N, 3)); then flush
        the file.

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
        dim = c.dim
        for name, value in (("position", pos), ("velocity", vel)):
            if value.shape != (m, c.n_particles, dim):
                raise ConfigError(f"TrajectoryWriter.append: {name} has shape {value.shape}, but"
                                  f" it must be (frames, n_particles, {dim}) = (F,"
                                  f" {c.n_particles}, {dim}).")
        spin = None
        spin_shape = (m, c.n_particles) if dim == 2 else (m, c.n_particles, 3)
        if c.rough:
            if angular_velocity is None:
                spin = np.zeros(spin_shape, self.dtype)
            else:
                spin = np.asarray(angular_velocity)
                if spin.shape != spin_shape:
                    raise ConfigError(f"TrajectoryWriter.append: angular_velocity has shape"
                                      f" {spin.shape}, but it must be {spin_shape} (frames,"
                                      " n_particles, and 3 components in three dimensions).")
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
        f.attrs["header_digest"] = header_digest(f.attrs)
        self.n_frames = n + m
        f.flush()

    def finish(self, *, metadata: Mapping | None = None, final_position=None,
               final_velocity=None, final_angular_velocity=None, complete: bool | None = None,
               status: int | None = None, message: str | None = None) -> None:
        """Write the final state and metadata, and close the file.

        ``metadata`` (e.g. ``driver.run_metadata(config, info)``) is merged over the writer's;
        ``complete`` defaults to all ``config.n_frames`` frames written with ``status`` 0
        (default: 0 if all frames arrived, else ``STATUS_INCOMPLETE``).
        """
        if self._finished:
            return
        try:
            f = self._file
            n = self.n_frames
            for name in (*FRAME_ARRAYS, *SERIES):
                if name in f and f[name].shape[0] != n:
                    f[name].resize(n, axis=0)  # drop rows of an interrupted append
            dim = self.config.dim
            for name, value, shape in (("final_position", final_position, (-1, dim)),
                                       ("final_velocity", final_velocity, (-1, dim)),
                                       ("final_angular_velocity", final_angular_velocity,
                                        (-1,) if dim == 2 else (-1, 3))):
                if value is None:
                    continue
                value = np.asarray(value, dtype=np.float64)
                if name in f:
                    del f[name]
                f.create_dataset(name, data=value.reshape(shape), chunks=True, fletcher32=True)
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
                unlock(self._lock)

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
