"""``render run.h5``: pictures of a saved run.

Draws a snapshot PNG of one frame (``--frame``, default the last of those read; default name
``<run>.snapshot.png``) and a time-space PNG of the frames ``--frames`` selects (default
``<run>.time_space.png``).

Does not import Taichi. Exit codes: 0 done; 2 a ``ConfigError`` (a file that is not a run, too
few frames, a ``--frame`` out of range); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

from ..errors import ConfigError
from .common import EXIT_OK, add_file_command, default_output, describe_run, load_trajectory


def add_command(sub):
    """The ``render`` subcommand."""
    p = add_file_command(sub, "render", "snapshot and time-space PNGs of a saved run", run)
    p.add_argument("--frame", type=int, default=-1,
                   help="frame of the snapshot, among those read (default: the last)")
    p.add_argument("--snapshot", default=None, help="snapshot PNG (default: <run>.snapshot.png)")
    p.add_argument("--time-space", default=None,
                   help="time-space PNG (default: <run>.time_space.png)")
    return p


def run(args) -> int:
    """Run ``render``: load the frames, draw the snapshot and the time-space plot."""
    from .. import render

    traj = load_trajectory(args)
    print(describe_run(args.path, traj))
    n = traj.n_frames
    if not -n <= args.frame < n:
        raise ConfigError(f"--frame {args.frame} is out of range: {n} frames are loaded (0.."
                          f"{n - 1}, or negative from the end).")
    snapshot = args.snapshot or default_output(args.path, "snapshot")
    render.render_snapshot(traj, args.frame, snapshot)
    print(f"wrote {snapshot}")
    time_space = args.time_space or default_output(args.path, "time_space")
    render.render_time_space_of([traj], time_space, labels=None)
    print(f"wrote {time_space}")
    return EXIT_OK
