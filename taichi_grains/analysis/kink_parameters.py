"""Inputs of the kink detector (docs/kinks.md): the defaults, and the checks that resolve them.

``detect_kinks`` takes compartment heights z_j(t) [m] on a uniform time grid [s] and a dozen
tuning parameters. This module checks them in the order they are listed, fills in the defaults
that depend on the run (``window_cycles`` = 2 n, ``hop_cycles`` = n, ``max_jump`` and
``travel_distance`` in compartment widths L_x/N_c) and converts the window and hop from drive
cycles into frames. Every bad value raises a ``ConfigError`` that names the parameter, the rule
and a fix. The reasons for each default are in docs/kinks.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

DEFAULT_MIN_SNR = 3.0
"""Amplitude signal-to-noise ratio a cell needs for a phase [-]."""
DEFAULT_MIN_COVERAGE = 0.25
"""Fraction of significant cells below which the run has no period-n component [-]."""
DEFAULT_FLAT_TOLERANCE = 0.25
"""``|Delta|`` up to this fraction of 2 pi/n is a continuous phase [-]."""
DEFAULT_JUMP_TOLERANCE = 0.375
"""A run of steps is a kink when its sum is within this fraction of 2 pi/n of m 2 pi/n [-]."""
DEFAULT_MAX_SPREAD = 3
"""Widest kink, in compartment widths [-]."""
DEFAULT_MAX_BRIDGE = 2
"""Insignificant compartments a phase difference may bridge [-]."""
DEFAULT_MIN_WINDOWS = 5
"""Windows a kink must be detected in to be a front [-]."""
DEFAULT_MAX_GAP_WINDOWS = 3
"""Consecutive windows a front may go undetected and still be the same front [-]."""
DEFAULT_MAX_JUMP_WIDTHS = 3.0
"""Default ``max_jump``, in compartment widths per hop [-]."""
DEFAULT_TRAVEL_WIDTHS = 2.0
"""Default ``travel_distance``, in compartment widths [-]."""
DEFAULT_MAX_MISSING = 0.2
"""Largest fraction of NaN frames a cell may have and still get a phase [-]."""


@dataclass(frozen=True)
class KinkOptions:
    """Every parameter of ``detect_kinks``, checked and resolved (``KinkResult.parameters``).

    Window and hop are given both in drive cycles [-] and in frames [-]; ``max_jump`` and
    ``travel_distance`` are in metres, the tolerances in units of 2 pi/n [-].
    """

    period: int
    window_cycles: int
    hop_cycles: float
    window_frames: int
    hop_frames: int
    min_snr: float
    min_coverage: float
    flat_tolerance: float
    jump_tolerance: float
    max_spread: int
    max_bridge: int
    min_windows: int
    max_gap_windows: int
    max_jump: float
    travel_distance: float
    max_missing: float

    @property
    def periods_per_window(self) -> int:
        """q: periods of f_d/n in a window [-]; the window's Fourier bins are f_d/(q n) apart."""
        return self.window_cycles // self.period

    def as_dict(self) -> dict:
        """The parameters in signature order, with the definitions of noise and phase."""
        return dict(dataclasses.asdict(self),
                    noise="median |c|^2 / ln 2 over bins f_d/n +- 1/T_w, per window",
                    phase="z_j ~ |c| cos(2 pi f_d t / n + phi), t from time = 0")


def _fail(name: str, value, unit: str, rule: str, fix: str):
    shown = f"{value!r} {unit}".rstrip()
    raise ConfigError(f"detect_kinks: {name} = {shown} is invalid: {rule}. {fix}".rstrip())


def _check_int(name, value, low, fix):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        _fail(name, value, "", f"it must be an integer >= {low}", fix)
    return int(value)


def _check_real(name, value, unit, rule, ok, fix):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(value) or not ok(value):
        _fail(name, value, unit, rule, fix)
    return float(value)


def check_series(heights, time):
    """Heights (F, N_c) [m] and frame times (F,) [s] as float arrays, and the frame interval [s].

    The lock-in fits a fixed frame interval, so the times must be finite and uniformly spaced.
    """
    heights = np.asarray(heights, dtype=np.float64)
    time = np.asarray(time, dtype=np.float64)
    if heights.ndim != 2:
        _fail("heights", f"<array of shape {heights.shape}>", "", "it must be a 2D array"
              " (frames F, compartments N_c) of compartment c.m. heights [m]",
              "Use analysis.compartment_com_height(...) or detect_kinks_of(traj).")
    n_frames, n_comp = heights.shape
    if n_comp < 3:
        _fail("heights", f"<array of shape {heights.shape}>", "", f"it has {n_comp}"
              " compartments; a ring needs at least 3", "Use N_c = 50 compartments (the paper's).")
    if time.ndim != 1 or time.shape[0] != n_frames:
        _fail("time", f"<array of shape {time.shape}>", "", f"it must be 1D with one time per"
              f" frame of heights ({n_frames})", "Pass the frame times that match heights.")
    if n_frames < 2:
        _fail("time", f"<{n_frames} frame(s)>", "", "it needs at least 2 frames",
              "Give a longer run.")
    if not np.all(np.isfinite(time)):
        _fail("time", "<array with NaN/inf>", "", "every frame time must be finite",
              "Pass the recorded frame times.")
    steps = np.diff(time)
    dt = float(np.mean(steps))
    if not dt > 0 or np.max(np.abs(steps - dt)) > 1e-6 * dt:
        _fail("time", f"<spacing {steps.min():.6g}..{steps.max():.6g} s>", "",
              "it must be increasing and uniformly spaced (the lock-in assumes a fixed frame"
              " interval)", "Resample heights onto a uniform time grid first.")
    return heights, time, dt


def check_drive(drive_frequency, width):
    """f_d [Hz] and L_x [m] as floats > 0."""
    drive_frequency = _check_real("drive_frequency", drive_frequency, "Hz", "it must be a finite"
                                  " number > 0", lambda v: v > 0, "Use the config's frequency.")
    width = _check_real("width", width, "m", "it must be a finite number > 0", lambda v: v > 0,
                        "Use the container width L_x, e.g. 0.16.")
    return drive_frequency, width


def _check_window(period, window_cycles, hop_cycles):
    """period n, window length (a multiple q n, q >= 2) and hop, all in drive cycles [-]."""
    period = _check_int("period", period, 2, "Use 3 for period tripling, 2 for period doubling"
                        " (period 1 has no subharmonic and no kinks).")
    if window_cycles is None:
        window_cycles = 2 * period
    window_cycles = _check_int("window_cycles", window_cycles, 1, f"Use {2 * period}.")
    if window_cycles % period or window_cycles // period < 2:
        _fail("window_cycles", window_cycles, "cycles", f"it must be a multiple q x {period}"
              f" of period = {period} with q >= 2 (noise bins lie between the harmonics of"
              " f_d/n only then)", f"Use {2 * period} or {3 * period}.")
    if hop_cycles is None:
        hop_cycles = period
    hop_cycles = _check_real("hop_cycles", hop_cycles, "cycles", "it must be a number > 0",
                             lambda v: v > 0, f"Use {period}.")
    return period, window_cycles, hop_cycles


def _window_frames(window_cycles, hop_cycles, period, n_frames, dt, drive_frequency):
    """Window and hop in frames; the run must hold one window sampled above Nyquist for f_d."""
    q = window_cycles // period
    frames_per_cycle = 1.0 / (drive_frequency * dt)
    window_frames = int(round(window_cycles * frames_per_cycle))
    hop_frames = max(1, int(round(hop_cycles * frames_per_cycle)))
    if period * q * 2 >= window_frames:
        _fail("time", f"<{frames_per_cycle:.3g} frames per cycle>", "", "the sampling is too"
              " coarse to resolve f_d within a window (Nyquist)", "Record more frames per cycle.")
    if n_frames < window_frames:
        _fail("heights", f"<{n_frames} frames = {n_frames * dt:.4g} s>", "", f"one window needs"
              f" {window_frames} frames ({window_cycles} cycles ="
              f" {window_cycles / drive_frequency:.4g} s)",
              "Give a longer run, or a smaller window_cycles (a multiple of period, at least"
              " 2 x period).")
    return window_frames, hop_frames


def resolve_options(period, *, window_cycles, hop_cycles, min_snr, min_coverage, flat_tolerance,
                    jump_tolerance, max_spread, max_bridge, min_windows, max_gap_windows,
                    max_jump, travel_distance, max_missing, n_frames, n_compartments, dt,
                    drive_frequency, width) -> KinkOptions:
    """Check the tuning parameters of ``detect_kinks`` and fill in the run-dependent defaults.

    ``n_frames``, ``n_compartments`` and ``dt`` [s] describe the checked series
    (``check_series``), ``drive_frequency`` [Hz] and ``width`` [m] the checked drive
    (``check_drive``). None for ``max_jump`` or ``travel_distance`` means the default number of
    compartment widths L_x/N_c.
    """
    period, window_cycles, hop_cycles = _check_window(period, window_cycles, hop_cycles)
    min_snr = _check_real("min_snr", min_snr, "", "it must be a number >= 0", lambda v: v >= 0,
                          f"Use {DEFAULT_MIN_SNR}.")
    min_coverage = _check_real("min_coverage", min_coverage, "", "it must be in [0, 1]",
                               lambda v: 0 <= v <= 1, f"Use {DEFAULT_MIN_COVERAGE}.")
    flat_tolerance = _check_real("flat_tolerance", flat_tolerance, "x 2 pi/n", "it must be in"
                                 " (0, 0.5)", lambda v: 0 < v < 0.5,
                                 f"Use {DEFAULT_FLAT_TOLERANCE}.")
    jump_tolerance = _check_real("jump_tolerance", jump_tolerance, "x 2 pi/n", "it must be in"
                                 " (0, 0.5]", lambda v: 0 < v <= 0.5,
                                 f"Use {DEFAULT_JUMP_TOLERANCE}.")
    max_spread = _check_int("max_spread", max_spread, 1, f"Use {DEFAULT_MAX_SPREAD}.")
    max_bridge = _check_int("max_bridge", max_bridge, 0, f"Use {DEFAULT_MAX_BRIDGE}.")
    min_windows = _check_int("min_windows", min_windows, 1, f"Use {DEFAULT_MIN_WINDOWS}.")
    max_gap_windows = _check_int("max_gap_windows", max_gap_windows, 0,
                                 f"Use {DEFAULT_MAX_GAP_WINDOWS}.")
    dx = width / n_compartments
    if max_jump is None:
        max_jump = DEFAULT_MAX_JUMP_WIDTHS * dx
    max_jump = _check_real("max_jump", max_jump, "m", "it must be a number > 0",
                           lambda v: v > 0, "Use None (3 compartment widths).")
    if travel_distance is None:
        travel_distance = DEFAULT_TRAVEL_WIDTHS * dx
    travel_distance = _check_real("travel_distance", travel_distance, "m", "it must be a"
                                  " number >= 0", lambda v: v >= 0,
                                  "Use None (2 compartment widths).")
    max_missing = _check_real("max_missing", max_missing, "", "it must be in [0, 1]",
                              lambda v: 0 <= v <= 1, f"Use {DEFAULT_MAX_MISSING}.")
    window_frames, hop_frames = _window_frames(window_cycles, hop_cycles, period, n_frames, dt,
                                               drive_frequency)
    return KinkOptions(period=period, window_cycles=window_cycles, hop_cycles=hop_cycles,
                       window_frames=window_frames, hop_frames=hop_frames, min_snr=min_snr,
                       min_coverage=min_coverage, flat_tolerance=flat_tolerance,
                       jump_tolerance=jump_tolerance, max_spread=max_spread,
                       max_bridge=max_bridge, min_windows=min_windows,
                       max_gap_windows=max_gap_windows, max_jump=max_jump,
                       travel_distance=travel_distance, max_missing=max_missing)
