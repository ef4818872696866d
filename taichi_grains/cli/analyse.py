"""``analyse run.h5`` (or ``analyze``): what a saved run did.

Prints the run's one-line description, the period classification of the centre-of-mass height,
the steady T~ = T_bar / v0^2 mean and standard deviation, and the kink summary of the f_d/n
component; draws the spectrum PNG (default ``<run>.spectrum.png``). Only the frames
``--frames`` selects are read, and the first ``--transient`` seconds are skipped. A quantity
that cannot be computed from the frames is reported as such; the command still succeeds.

Does not import Taichi. Exit codes: 0 done; 2 a ``ConfigError`` (a file that is not a run, too
few frames, a ``--transient`` past the end); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .common import (
    EXIT_OK,
    add_file_command,
    add_transient_flag,
    default_output,
    describe_run,
    load_trajectory,
)


def add_command(sub):
    """The ``analyse`` subcommand (alias ``analyze``)."""
    p = add_file_command(sub, "analyse", "period, steady T~ and kinks of a saved run; spectrum"
                         " PNG", run, aliases=["analyze"])
    add_transient_flag(p)
    p.add_argument("--kink-period", type=int, default=None,
                   help="n of the f_d/n component for kinks (default: the period found if >= 2,"
                        " else 3)")
    p.add_argument("--spectrum", default=None, help="spectrum PNG (default: <run>.spectrum.png)")
    return p


def run(args) -> int:
    """Run ``analyse``: load the frames, print what they show, draw the spectrum."""
    from .. import analysis, render

    traj = load_trajectory(args)
    c = traj.config
    transient = (analysis.default_transient(c.frequency) if args.transient is None
                 else args.transient)
    print(describe_run(args.path, traj))
    try:
        start = analysis.steady_state_start(traj.time, transient)
    except ValueError as err:
        raise ConfigError(f"{args.path}: {err} (--transient)") from None
    print(f"\nsteady state: t >= {transient:g} s ({traj.n_frames - start} frames)")
    period = None
    try:
        result = analysis.classify_trajectory(traj, transient=transient)
        period = result.period
        print("\nperiod of the c.m. height:")
        print(result.summary())
    except ValueError as err:
        print(f"\nperiod: not classified ({err})")
    tt = analysis.rescaled_temperature_of(traj)[start:]
    if np.any(np.isfinite(tt)):
        print(f"\nT~ = T_bar / v0^2 (steady): mean {np.nanmean(tt):.4g}, sd {np.nanstd(tt):.4g}"
              f" ({np.count_nonzero(np.isfinite(tt))} frames)")
    else:
        print("\nT~ = T_bar / v0^2: undefined (v0 = 0, or no compartment with 2 particles)")
    kink_period = args.kink_period or (period if period and period >= 2 else 3)
    print()
    try:
        kinks = analysis.detect_kinks_of(traj, period=kink_period, transient=transient)
        print(kinks.summary())
    except ValueError as err:
        print(f"kinks of the f_d/{kink_period} component: not computed ({err})")
    spectrum = args.spectrum or default_output(args.path, "spectrum")
    try:
        render.render_spectra_of([traj], spectrum, transient=transient)
    except ValueError as err:
        print(f"\nspectrum: not drawn ({err})")
    else:
        print(f"\nwrote {spectrum}")
    return EXIT_OK
