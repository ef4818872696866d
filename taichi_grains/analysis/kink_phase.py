"""Steps 1 and 2 of the kink detector (docs/kinks.md): the f_d/n phase of every compartment.

**Lock-in per window.** The run is cut into windows of T_w = q n drive cycles. In each window and
compartment a least-squares fit of

    z_j(t) ~ a + b t + sum_k Re[c_k exp(i 2 pi f_k t)]

gives the complex amplitudes c_k [m] at f_d/n, its harmonics up to f_d, and the two neighbouring
Fourier bins f_d/n +- 1/T_w ("noise bins"). With T_w an integer number of f_d/n periods the bins
are orthogonal, so a strictly period-n signal leaves the noise bins empty. The phase is referred
to t = 0 of ``time``: the component is ``|c|`` cos(2 pi f_d t/n + phi), phi = arg c [rad].

**Significance.** The noise level sigma_w [m] of a window is the median of ``|c|^2`` over both
noise bins of all its compartments divided by ln 2 (the mean of an exponential, i.e. of Gaussian
noise), square-rooted. A cell (window, compartment) has a phase only if
``|c(f_d/n)| >= min_snr sigma_w``; the run has a period-n component when at least
``min_coverage`` of the cells pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .kink_parameters import KinkOptions

TWO_PI = 2.0 * math.pi


def wrap_phase(angle):
    """Angle(s) wrapped into [-pi, pi) [rad]."""
    return np.mod(np.asarray(angle) + math.pi, TWO_PI) - math.pi


@dataclass(frozen=True)
class PhaseMap:
    """The f_d/n component per analysis window (W) and compartment (N_c).

    ``window_time`` (W,): window centres [s]; ``amplitude`` (W, N_c): ``|c(f_d/n)|`` [m];
    ``noise`` (W,): sigma_w [m]; ``snr`` (W, N_c): amplitude / noise [-]; ``significant``
    (W, N_c) bool; ``phase`` (W, N_c): phi in [-pi, pi) [rad], NaN where not significant;
    ``coverage``: fraction of significant cells [-]; ``has_period``: coverage >= min_coverage.
    """

    window_time: np.ndarray
    amplitude: np.ndarray
    noise: np.ndarray
    snr: np.ndarray
    significant: np.ndarray
    phase: np.ndarray
    coverage: float
    has_period: bool


def _fill_missing(heights):
    """Heights with NaN frames interpolated per compartment (0 where a compartment is empty),
    and the (F, N_c) mask of the missing frames."""
    n_frames = heights.shape[0]
    missing = ~np.isfinite(heights)
    filled = heights
    if missing.any():
        filled = heights.copy()
        frames = np.arange(n_frames)
        for j in np.flatnonzero(missing.any(axis=0)):
            ok = ~missing[:, j]
            if ok.any():
                filled[~ok, j] = np.interp(frames[~ok], frames[ok], heights[ok, j])
            else:
                filled[:, j] = 0.0
    return filled, missing


def lock_in(heights, time, drive_frequency, period, window_frames, hop_frames, q):
    """Least-squares amplitudes per window and compartment.

    Returns window start indices (W,), c at f_d/n (W, N) [m], c at the two noise bins
    (W, N, 2) [m], and the fraction of missing frames per cell (W, N) [-].
    """
    n_frames, n_comp = heights.shape
    filled, missing = _fill_missing(heights)
    filled = filled - np.mean(filled, axis=0)
    starts = np.arange(0, n_frames - window_frames + 1, hop_frames)
    dt = (time[-1] - time[0]) / (n_frames - 1)
    tau = np.arange(window_frames) * dt
    bin_frequency = drive_frequency / (q * period)  # 1 / T_w
    bins = sorted({q * k for k in range(1, period + 1)} | {q - 1, q + 1})
    columns = [np.ones(window_frames), (tau - tau.mean()) / max(tau[-1], dt)]
    for b in bins:
        omega = TWO_PI * b * bin_frequency
        columns += [np.cos(omega * tau), np.sin(omega * tau)]
    design = np.stack(columns, axis=1)
    pinv = np.linalg.pinv(design)  # (p, L)
    index = {b: 2 + 2 * i for i, b in enumerate(bins)}
    wanted = [q, q - 1, q + 1]
    rows = np.concatenate([[index[b], index[b] + 1] for b in wanted])
    proj = pinv[rows]  # (6, L)
    windows = sliding_window_view(filled, window_frames, axis=0)[starts]  # (W, N, L)
    coef = windows @ proj.T  # (W, N, 6)
    c = coef[..., 0::2] - 1j * coef[..., 1::2]  # A e^{i phi} in local time
    # Refer the phases to t = 0: phi = phi_local - omega t_start.
    t_start = time[starts]
    for k, b in enumerate(wanted):
        omega = TWO_PI * b * bin_frequency
        c[..., k] *= np.exp(-1j * omega * t_start)[:, None]
    cum = np.concatenate([np.zeros((1, n_comp)), np.cumsum(missing, axis=0)])
    missing_fraction = (cum[starts + window_frames] - cum[starts]) / window_frames
    return starts, c[..., 0], c[..., 1:], missing_fraction


def measure_phases(heights, time, dt, drive_frequency, options: KinkOptions) -> PhaseMap:
    """Lock-in and significance test of heights (F, N_c) [m] at frame times (F,) [s].

    ``dt`` is the frame interval [s] and ``drive_frequency`` f_d [Hz], both checked.
    """
    window_frames = options.window_frames
    starts, c, c_noise, missing_fraction = lock_in(heights, time, drive_frequency,
                                                   options.period, window_frames,
                                                   options.hop_frames, options.periods_per_window)
    window_time = time[starts] + 0.5 * (window_frames - 1) * dt
    amplitude = np.abs(c)
    noise_power = np.median(np.abs(c_noise) ** 2, axis=(1, 2)) / math.log(2.0)
    noise = np.sqrt(noise_power)
    # A floor far below any amplitude keeps a noiseless window finite instead of 0/0.
    tiny = 1e-12 * max(float(np.max(amplitude)) if amplitude.size else 0.0, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        snr = amplitude / np.maximum(noise, tiny)[:, None]
    significant = ((snr >= options.min_snr) & (missing_fraction <= options.max_missing)
                   & (amplitude > 0))
    phase = np.where(significant, np.angle(c), np.nan)
    phase = np.where(np.isnan(phase), np.nan, wrap_phase(phase))
    coverage = float(np.mean(significant)) if significant.size else 0.0
    has_period = coverage >= options.min_coverage and coverage > 0
    return PhaseMap(window_time=window_time, amplitude=amplitude, noise=noise, snr=snr,
                    significant=significant, phase=phase, coverage=coverage,
                    has_period=bool(has_period))
