"""Steady-state selection: which frames of a run are past the initial transient.

The paper analyses the steady state "within 0.5 s", which it also calls "25 vibration cycles";
at f = 70 Hz 0.5 s is 35 cycles, so docs/model.md#choices-the-paper-leaves-open recommends a
transient of
max(0.5 s, 35 cycles). That is the default here.
"""

from __future__ import annotations

import numpy as np

DEFAULT_TRANSIENT_TIME = 0.5
"""Shortest default transient [s] (paper, section 4)."""

DEFAULT_TRANSIENT_CYCLES = 35
"""Default transient in driving cycles [-] (docs/model.md#choices-the-paper-leaves-open)."""


def default_transient(frequency: float | None) -> float:
    """max(0.5 s, 35 / f): the default transient [s] for driving frequency ``frequency`` [Hz].

    ``None`` (no driving frequency known) gives 0.5 s.
    """
    if frequency is None or frequency <= 0:
        return DEFAULT_TRANSIENT_TIME
    return max(DEFAULT_TRANSIENT_TIME, DEFAULT_TRANSIENT_CYCLES / float(frequency))


def steady_state_start(time, transient: float | None = None,
                       frequency: float | None = None) -> int:
    """Index of the first frame with ``time >= transient`` (time since the start of the run).

    Parameters
    ----------
    time : (F,) array
        Frame times [s], as in ``Trajectory.time`` (the run starts at t = 0).
    transient : float or None
        Time to skip [s]; ``None`` uses ``default_transient(frequency)``.
    frequency : float or None
        Driving frequency f [Hz], only used when ``transient`` is None.
    """
    time = np.asarray(time, dtype=np.float64)
    if transient is None:
        transient = default_transient(frequency)
    if transient < 0:
        raise ValueError(f"transient = {transient!r} s is invalid: it must be >= 0.")
    # A frame recorded at k / (M f) may land a rounding error below an exact transient.
    tol = 1e-9 * max(1.0, abs(float(transient)))
    start = int(np.searchsorted(time, transient - tol, side="left"))
    if start >= time.shape[0]:
        raise ValueError(f"transient = {transient:g} s leaves no frames: the run ends at"
                         f" t = {time[-1]:g} s. Use a shorter transient or a longer run.")
    return start


def steady_state_slice(time, transient: float | None = None,
                       frequency: float | None = None) -> slice:
    """``slice(start, None)`` selecting the steady-state frames (see ``steady_state_start``)."""
    return slice(steady_state_start(time, transient, frequency), None)


def steady_state_of(traj, transient: float | None = None):
    """The steady-state part of a ``Trajectory`` (a view), skipping ``transient`` [s].

    ``None`` uses max(0.5 s, 35 / f) with f = ``traj.config.frequency``.
    """
    start = steady_state_start(traj.time, transient, traj.config.frequency)
    return traj.slice_frames(start)
