"""What the commands share: their exit codes, starting the engine, the ``--no-progress`` and
``--transient`` flags, and what the commands that read a saved run (``analyse``, ``render``)
share: the ``path`` and ``--frames`` arguments, loading the frames asked for, the one-line
description of the run, and the default names of the PNGs drawn next to it.

Nothing here imports Taichi: ``init_engine`` loads the driver only when a command calls it.
"""

from __future__ import annotations

import argparse
import os

from ..errors import ConfigError

EXIT_OK = 0
"""The command did what it was asked."""
EXIT_FAILED = 1
"""The run stopped on an invalid state (``SimulationError``) or its output could not be
written; the frames made are kept."""
EXIT_CONFIG_ERROR = 2
"""A ``ConfigError``: a bad flag or file, printed as one line on stderr, no traceback."""
EXIT_INTERRUPTED = 130
"""Interrupted (Ctrl-C, SIGINT)."""


def init_engine(**options) -> None:
    """``driver.init(**options)``; a bad ``--threads`` or ``--arch`` becomes a ConfigError (the
    init message names the fix)."""
    from ..simulation import driver

    try:
        driver.init(**options)
    except ValueError as err:
        raise ConfigError(str(err)) from None


def add_no_progress_flag(group) -> None:
    """``--no-progress`` (of the commands that run the engine)."""
    group.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def add_transient_flag(group) -> None:
    """``--transient`` (of the commands that analyse runs: sweep and analyse)."""
    group.add_argument("--transient", type=float, default=None,
                       help="time skipped before the analysis [s] (default: max(0.5 s, 35"
                            " cycles))")


def parse_frames(text: str):
    """``START:STOP[:STEP]`` or one index -> a slice or an int (for ``Trajectory.load``)."""
    try:
        if ":" not in text:
            return int(text)
        parts = [int(p) if p.strip() else None for p in text.split(":")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not START:STOP[:STEP] or an index (e.g."
                                         " 1000:2000, ::10, -1)") from None
    if len(parts) > 3:
        raise argparse.ArgumentTypeError(f"{text!r} has more than START:STOP:STEP")
    return slice(*parts)


def add_file_command(sub, name: str, help_text: str, handler, **kwargs):
    """A subcommand that reads a saved run: its ``path`` and ``--frames`` arguments."""
    p = sub.add_parser(name, help=help_text, description=help_text, **kwargs)
    p.add_argument("path", help="a trajectory file (.h5 or .npz)")
    p.add_argument("--frames", type=parse_frames, default=None, metavar="START:STOP[:STEP]",
                   help="read only these frames (from .h5 only their chunks are read)")
    p.set_defaults(handler=handler)
    return p


def load_trajectory(args):
    """The frames ``--frames`` selects of the run at ``args.path`` (at least 2 of them)."""
    from ..io.trajectory import Trajectory

    traj = Trajectory.load(args.path, frames=args.frames)
    if traj.n_frames < 2:
        raise ConfigError(f"{args.path}: {traj.n_frames} frame(s) selected; need at least 2.")
    return traj


def describe_run(path, traj) -> str:
    """One line: the size, times, drive and law of the run, and whether it is complete."""
    c = traj.config
    meta = traj.metadata
    state = "complete" if meta.get("complete", True) else (
        f"PARTIAL (complete = false, status {meta.get('status')}: {meta.get('message', '')})")
    return (f"{path}: N = {c.n_particles}, {traj.n_frames} frames, t = {traj.time[0]:.4g} .."
            f" {traj.time[-1]:.4g} s, f = {c.frequency:g} Hz, Gamma = {c.gamma:g},"
            f" {c.restitution.describe()}; {state}")


def default_output(path: str, what: str) -> str:
    """``<run>.<what>.png`` next to the run at ``path``."""
    root = os.path.splitext(path)[0]
    return f"{root}.{what}.png"
