"""``simulate_to_file``: one run streamed into an HDF5 file, and Ctrl-C between chunks.

Memory stays at one engine chunk: each chunk of frames is appended to the file and flushed as
it is made (``io.hdf5.TrajectoryWriter``), so a crash, a kill or a full disk leaves a readable
file with every frame written so far. ``python -m taichi_grains simulate --out run.h5`` uses it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading

import numpy as np

from ..config import SimulationConfig
from ..errors import ConfigError, SimulationError
from ..io.atomic import check_writable
from ..io.format import HDF5_SUFFIXES, is_hdf5_name
from ..io.hdf5 import TrajectoryWriter, check_free
from . import driver
from .placement import start_step

__all__ = ["deferred_interrupt", "simulate_to_file"]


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

KEPT_SENTENCE = " The frames recorded before are kept in error.trajectory."

def simulate_to_file(config: SimulationConfig, path: str | os.PathLike, *,
                     progress: bool | None = None, initial_state=None,
                     record_dtype=np.float32, **writer_options) -> str:
    """Simulate one system and stream its frames into the HDF5 file ``path``; returns ``path``.

    Memory stays at one engine chunk: each chunk of frames is appended and flushed as it is
    made (``TrajectoryWriter``), and the run's metadata (``driver.run_metadata``) is written at the
    end. The file is created when the first frame arrives, so a config or initial-state error
    leaves an existing file at ``path`` untouched. On KeyboardInterrupt or any other exception
    the file keeps every frame written, marked ``complete = false`` with the reason, and the
    exception propagates. Ctrl-C stops the run after the chunk being made is written
    (``deferred_interrupt``; a second Ctrl-C stops it at once). If the run stops on an invalid
    state, ``SimulationError`` is raised with ``error.path`` (and ``error.trajectory = None``:
    load the frames from the file).

    ``writer_options`` go to ``TrajectoryWriter`` (``chunk_frames``, ``compression``, ...).
    """
    path = os.fspath(path)
    if not is_hdf5_name(path):
        raise ConfigError(f"simulate_to_file(path={path!r}): the file name must end in"
                          f" {' or '.join(HDF5_SUFFIXES)} (frames are streamed into HDF5).")
    check_writable(path, f"simulate_to_file(path={path!r}): the file")
    check_free(path)
    writer: TrajectoryWriter | None = None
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
        meta = driver.run_metadata(config, info)
    except BaseException as err:
        if writer is not None:
            writer.__exit__(type(err), err, err.__traceback__)
        if isinstance(err, OSError):  # a failed write (a full disk): say what was kept, where
            kept = writer.n_frames if writer is not None else 0
            failed = OSError(err.errno, f"{err.strerror or err}; kept the {kept} frames written"
                             f" before in {path} (marked complete = false; read them with"
                             " tg.Trajectory.load)" if kept else f"{err.strerror or err}; no"
                             f" frame was written to {path}")
            failed.path, failed.n_frames = path, kept
            raise failed from err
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
        message = (message.replace(KEPT_SENTENCE, where) if KEPT_SENTENCE in message
                   else message + where)
        err = SimulationError(message, trajectory=None, system=0)
        err.path = path
        err.n_frames = writer.n_frames
        raise err
    return path
