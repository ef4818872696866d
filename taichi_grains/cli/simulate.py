"""``simulate --out run.h5``: run one system and save its trajectory.

The config comes from ``--config`` and the field and law flags (``config_flags``); ``--arch``
and ``--threads`` choose the Taichi backend.

Output: ``.h5``/``.hdf5`` streams the frames into HDF5 as they are made
(``simulation.to_file.simulate_to_file``): memory stays at one chunk, and whatever stops the run
(Ctrl-C, an invalid state, a failed write, a kill) leaves the file with every frame written so
far, marked ``complete = false`` with the reason in its metadata. This is the recommended
output. ``.npz`` keeps the whole run in memory and writes it at the end; if the run stops on an
invalid state or Ctrl-C, the frames so far go to ``<out>.partial.npz``, and if the final save
fails the run is written to the temporary folder instead.

Exit codes: 0 done; 1 the run stopped on an invalid state (``SimulationError``) or its output
could not be written (the frames made are kept, see above); 2 a ``ConfigError`` (bad flag, bad
file, an output that is neither .h5 nor .npz); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

from ..errors import ConfigError, SimulationError
from .common import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    add_no_progress_flag,
    init_engine,
)
from .config_flags import add_config_flags, config_from_args

_OUTPUT_FORMATS = {".h5": "hdf5", ".hdf5": "hdf5", ".npz": "npz"}


def add_command(sub):
    """The ``simulate`` subcommand: the config flags and the run options."""
    p = sub.add_parser(
        "simulate", help="run one system and save its trajectory (.h5 streamed, or .npz)",
        description="Run one system. Flags override --config; unset fields keep their"
                    " defaults. Output .h5 is streamed to disk as frames are made (recommended:"
                    " an interrupted or failed run keeps its frames); .npz is written at the end.")
    add_config_flags(p)
    run_group = p.add_argument_group("run")
    run_group.add_argument("--arch", default="cpu", help="Taichi backend (cpu, cuda, ...)")
    run_group.add_argument("--threads", type=int, default=None,
                           help="CPU threads (default: all cores; one system runs on one"
                                " thread)")
    run_group.add_argument("--out", required=True,
                           help="output file: .h5 (streamed to disk, recommended) or .npz (in"
                                " memory)")
    run_group.add_argument("--compression", choices=["gzip", "none"], default=None,
                           help=".h5 only: gzip (default; about a quarter smaller, ~40 MB/s of"
                                " frames of CPU time) or none")
    add_no_progress_flag(run_group)
    p.set_defaults(handler=run)
    return p


def run(args) -> int:
    """Run ``simulate``: check the output, start the engine, run to .h5 or .npz."""
    config = config_from_args(args)
    fmt = _output_format(args.out)
    if args.compression is not None and fmt != "hdf5":
        raise ConfigError(f"--compression applies to .h5 outputs, not {args.out!r}.")
    from ..io.atomic import check_writable

    check_writable(args.out, "--out")  # before the engine starts, not after its first chunk
    if fmt == "hdf5":
        from ..io.hdf5 import check_free

        check_free(args.out)
    init_engine(arch=args.arch, threads=args.threads)
    start = time.perf_counter()
    if fmt == "hdf5":
        return _simulate_h5(config, args.out, args, start)
    return _simulate_npz(config, args.out, args, start)


def _output_format(out: str) -> str:
    ext = os.path.splitext(out)[1].lower()
    if ext not in _OUTPUT_FORMATS:
        raise ConfigError(f"--out {out!r}: use a .h5 file (frames streamed to disk as they are"
                          " made; recommended) or an .npz (kept in memory, written at the end).")
    return _OUTPUT_FORMATS[ext]


def _report(n_frames, config, out, start) -> None:
    print(f"wrote {out}: {n_frames} frames of {config.n_particles} particles,"
          f" {config.duration:g} s simulated in {time.perf_counter() - start:.1f} s")


# ----------------------------------------------------------------------------- .h5: streamed
def _stat(path):
    try:
        s = os.stat(path)
    except OSError:
        return None
    return (s.st_ino, s.st_mtime_ns, s.st_size)


def _kept(out: str, before) -> str:
    """What the streamed output holds after a stop."""
    if not os.path.exists(out):
        return "no frame was recorded, so nothing was written"
    if _stat(out) == before:
        return f"no frame was recorded; {out} is unchanged"
    from ..io.files import file_info

    try:
        info = file_info(out)
    except ConfigError as err:
        return f"{out} cannot be read back: {err}"
    return (f"kept the {info['n_frames']} frames written before in {out} (marked complete ="
            f" false; status {info['status']})")


def _simulate_h5(config, out, args, start) -> int:
    from ..simulation import to_file

    options = {"compression": None} if args.compression == "none" else {}
    before = _stat(out)
    try:
        to_file.simulate_to_file(config, out, progress=not args.no_progress, **options)
    except SimulationError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"interrupted: {_kept(out, before)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as err:
        if getattr(err, "n_frames", None) is not None:  # simulate_to_file said what it kept
            print(f"error: writing {out} failed: {err}", file=sys.stderr)
        else:
            print(f"error: writing {out} failed ({err}); {_kept(out, before)}", file=sys.stderr)
        return EXIT_FAILED
    _report(config.n_frames, config, out, start)
    return EXIT_OK


# ----------------------------------------------------------------------------- .npz: in memory
def _strip_kept(message: str) -> str:
    """The driver's message without its pointer to ``error.trajectory`` (the CLI says where
    the frames went instead)."""
    from ..simulation.to_file import KEPT_SENTENCE

    return message.replace(KEPT_SENTENCE, "")


def _save_or_fallback(traj, path: str) -> tuple[str, str]:
    """Save ``traj`` to ``path``, or to the temporary folder if that fails: (where, note)."""
    try:
        traj.save(path)
        return path, ""
    except OSError as err:
        fallback = os.path.join(tempfile.gettempdir(),
                                f"taichi_grains-{os.getpid()}-{os.path.basename(path)}")
        try:
            traj.save(fallback)
        except OSError as err2:
            raise OSError(f"could not write {path} ({err}) nor {fallback} ({err2}); the"
                          f" {traj.n_frames} frames are lost") from None
        return fallback, f"could not write {path} ({err}); "


def _partial_trajectory(recorder, config, status: int, message: str):
    """The frames recorded so far, marked ``complete = false`` (None if there are none)."""
    return recorder.trajectory({
        "complete": False, "status": status, "frames": recorder.n_frames,
        "resolved": config.resolved(), "message": message})


def _simulate_npz(config, out, args, start) -> int:
    from ..io.recorder import FrameRecorder
    from ..simulation import driver
    from ..simulation.to_file import deferred_interrupt

    recorder = FrameRecorder(config)
    partial = out[:-len(".npz")] + ".partial.npz"
    def on_chunk(*chunk):
        recorder(*chunk)
        interrupt.check()  # a Ctrl-C stops the run here, between chunks

    try:
        with deferred_interrupt() as interrupt:
            info = driver.stream([config], on_chunk, progress=not args.no_progress,
                                 with_spin=True)[0]
    except KeyboardInterrupt:
        return _keep_interrupted(recorder, config, partial)
    except Exception as err:  # a failure in the host side (memory, a bug): say so, keep frames
        _keep_failed(recorder, config, partial, err)
        raise
    return _save_finished(recorder, config, info, out, partial, start)


def _keep_interrupted(recorder, config, partial: str) -> int:
    """After Ctrl-C: write the frames so far to ``partial``, say where."""
    from ..io import format as io_format

    traj = _partial_trajectory(recorder, config, io_format.STATUS_INTERRUPTED,
                               f"interrupted (KeyboardInterrupt, e.g. Ctrl-C) after"
                               f" {recorder.n_frames} of {config.n_frames} frames")
    if traj is None:
        print("interrupted: no frame was recorded, so nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    try:
        where, note = _save_or_fallback(traj, partial)
    except OSError as err:
        print(f"interrupted: {err}", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"interrupted: {note}wrote the {traj.n_frames} frames recorded so far to {where}",
          file=sys.stderr)
    return EXIT_INTERRUPTED


def _keep_failed(recorder, config, partial: str, err: Exception) -> None:
    """After a host-side failure (not a ConfigError): write the frames so far to ``partial``,
    say where; the caller raises ``err`` on."""
    from ..io import format as io_format

    traj = _partial_trajectory(recorder, config, io_format.STATUS_FAILED,
                               f"stopped by {type(err).__name__}: {err}")
    if traj is not None and not isinstance(err, ConfigError):
        where, note = _save_or_fallback(traj, partial)
        print(f"error: {type(err).__name__}: {err}\n{note}wrote the {traj.n_frames} frames"
              f" recorded so far to {where}", file=sys.stderr)


def _save_finished(recorder, config, info: dict, out: str, partial: str, start) -> int:
    """After the run: write it to ``out`` (or to ``partial`` if it stopped on an invalid
    state, or to the temporary folder if the save fails)."""
    from ..simulation import driver

    ok = info["status"] == 0
    meta = driver.run_metadata(config, info)
    meta.update(complete=ok, frames=recorder.n_frames)
    traj = recorder.trajectory(meta, info)
    try:
        where, note = _save_or_fallback(traj, out if ok else partial)
    except OSError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_FAILED
    if not ok:
        print(f"error: {_strip_kept(info['message'])}\n{note}wrote the {traj.n_frames} frames"
              f" recorded so far to {where}", file=sys.stderr)
        return EXIT_FAILED
    if note:
        print(f"error: {note}wrote the whole run ({traj.n_frames} frames) to {where} instead",
              file=sys.stderr)
        return EXIT_FAILED
    _report(traj.n_frames, config, out, start)
    return EXIT_OK
