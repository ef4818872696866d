"""Period-n detection from the c.m.-height spectrum (paper, section 3; docs/model.md#observables).

The paper's criterion for period tripling, applied here to every n = 2..max_period: fit Gaussians
to the peaks at f_d and at f_d/n; period n holds when

1. sigma(f_d/n) < 2 sigma(f_d)                        (``width_ratio`` = 2), and
2. ``|centre(f_d/n) - f_d/n| <= 1 Hz``                 (``centre_tolerance`` = 1 Hz).

Choices the paper leaves open (recorded in ``PeriodResult``):

* **A peak must exist.** On pure noise a Gaussian fitted to a random spike can pass both tests, so
  a third test requires the fitted height above the local noise: height >= ``min_snr`` x noise,
  default 15. The noise level is the median of P over f_c ± ``noise_half_band`` (default
  5 half-windows) outside the fitted window, divided by ln 2. That is the mean of a white-noise
  periodogram, whose bins are exponentially distributed. One noise bin then exceeds 15 times the
  mean with probability e^-15 = 3e-7, about 6e-6 for the ~20 bins of one 3 Hz window at
  0.154 Hz resolution. A threshold of 10 gave one false pass in 2000 noise windows. The median
  keeps other peaks in the band from inflating the estimate. The f_d peak must pass the same
  test, or nothing is classified.
* **Several n can pass.** A signal of period n has lines at k f_d / n, so a period-4 signal also
  shows f_d/2, and a period-6 one shows f_d/2 and f_d/3. The period is therefore the **largest
  passing n**: its f_d/n is the lowest subharmonic present, the fundamental. The result also
  says whether every passing n divides it (``consistent``); if not (say 2 and 3 pass with
  max_period = 4), the period may be the least common multiple (``lcm_period``). In that case
  raise ``max_period``.
* The default fitting half-window is 1.5 Hz. That is wider than the 1 Hz tolerance, yet keeps
  f_d/3 and f_d/4 apart down to f_d = 30 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .centre_of_mass import com_height_of
from .spectra import GaussianPeak, fit_gaussian_peak, power_spectrum
from .steady import steady_state_start


@dataclass(frozen=True)
class PeakTest:
    """The tests of one candidate peak at ``expected`` = f_d / n.

    Attributes
    ----------
    n : int
        Candidate period in driving cycles (1 for the f_d reference peak) [-].
    expected : float
        f_d / n [Hz].
    fit : GaussianPeak
        The Gaussian fitted around ``expected``.
    noise : float
        Local noise level of P (median / ln 2 over the noise band), units of P.
    snr : float
        fit.height / noise [-].
    passes_height, passes_width, passes_centre : bool
        height >= min_snr noise; sigma < width_ratio sigma(f_d); ``|centre - f_d/n| <= tolerance``.
        For the f_d reference itself only the height and centre tests apply (its width test is
        True by definition).
    """

    n: int
    expected: float
    fit: GaussianPeak
    noise: float
    snr: float
    passes_height: bool
    passes_width: bool
    passes_centre: bool

    @property
    def passed(self) -> bool:
        return bool(self.fit.success and self.passes_height and self.passes_width
                    and self.passes_centre)


@dataclass(frozen=True)
class PeriodResult:
    """Outcome of ``classify_period``.

    Attributes
    ----------
    period : int
        The largest n that passes all tests, or 1 if none does (or the f_d peak fails) [-].
    passing : tuple of int
        Every n that passed.
    reference : PeakTest
        The f_d peak (n = 1).
    tests : dict n -> PeakTest
        All candidates n = 2..max_period, with their fits, so a user sees why.
    drive_frequency : float
        f_d [Hz].
    parameters : dict
        The criterion's parameters (width_ratio, centre_tolerance, min_snr, half_window,
        noise_half_band, rule).
    """

    period: int
    passing: tuple[int, ...]
    reference: PeakTest
    tests: dict[int, PeakTest]
    drive_frequency: float
    parameters: dict = field(default_factory=dict)

    @property
    def reference_ok(self) -> bool:
        """The f_d peak was fitted and stands above the noise."""
        return self.reference.passed

    @property
    def consistent(self) -> bool:
        """Every passing n divides ``period`` (what a single period-n signal produces)."""
        return all(self.period % n == 0 for n in self.passing)

    @property
    def lcm_period(self) -> int:
        """Least common multiple of the passing n (1 if none)."""
        return math.lcm(1, *self.passing)

    def summary(self) -> str:
        """A table of the fits and tests, one row per peak."""
        lines = [(f"f_d = {self.drive_frequency:g} Hz -> period {self.period}"
                  f" (passing: {list(self.passing) or 'none'}; consistent: {self.consistent})"),
                 "   n  f_d/n[Hz]  centre[Hz]  sigma[Hz]   height      snr  height width centre"]
        for t in (self.reference, *self.tests.values()):
            lines.append(f"{t.n:4d} {t.expected:10.4f} {t.fit.centre:11.4f} {t.fit.sigma:10.4f}"
                         f" {t.fit.height:9.3g} {t.snr:8.3g}  {t.passes_height!s:6}"
                         f" {t.passes_width!s:5} {t.passes_centre!s:6}")
        return "\n".join(lines)


def local_noise(freqs, power, centre: float, half_window: float,
                noise_half_band: float) -> float:
    """Mean noise level of P near ``centre``: median of P over centre ± noise_half_band,
    excluding centre ± half_window and f = 0, divided by ln 2 (see module docstring)."""
    freqs = np.asarray(freqs)
    power = np.asarray(power)
    dist = np.abs(freqs - centre)
    band = (dist <= noise_half_band) & (dist > half_window) & (freqs > 0)
    if np.count_nonzero(band) < 3:
        band = (dist > half_window) & (freqs > 0)
    if not np.any(band):
        return float("nan")
    return float(np.median(power[band]) / math.log(2.0))


def _test_peak(freqs, power, n, drive_frequency, half_window, noise_half_band, min_snr,
               centre_tolerance, sigma_reference, width_ratio, sigma_floor) -> PeakTest:
    expected = drive_frequency / n
    fit = fit_gaussian_peak(freqs, power, expected, half_window, sigma_floor=sigma_floor)
    noise = local_noise(freqs, power, expected, half_window, noise_half_band)
    if fit.success and noise > 0:
        snr = fit.height / noise
    else:
        snr = float("inf") if fit.success and fit.height > 0 else 0.0
    passes_height = bool(fit.success and snr >= min_snr)
    passes_centre = bool(fit.success and abs(fit.centre - expected) <= centre_tolerance)
    if sigma_reference is None:
        passes_width = True
    else:
        passes_width = bool(fit.success and np.isfinite(sigma_reference)
                            and fit.sigma < width_ratio * sigma_reference)
    return PeakTest(n, expected, fit, float(noise), float(snr), passes_height, passes_width,
                    passes_centre)


def classify_period(freqs, power, drive_frequency: float, max_period: int = 4,
                    half_window: float = 1.5, width_ratio: float = 2.0,
                    centre_tolerance: float = 1.0, min_snr: float = 15.0,
                    noise_half_band: float | None = None,
                    sigma_floor: float | None = None) -> PeriodResult:
    """Period of the c.m. motion in driving cycles, by the paper's spectral criterion.

    Parameters
    ----------
    freqs, power : (K,) arrays
        A spectrum from ``power_spectrum`` [Hz], [-].
    drive_frequency : float
        f_d [Hz].
    max_period : int
        Largest n tested [-] (n = 2..max_period).
    half_window : float
        Half-width of each Gaussian fit window [Hz].
    width_ratio : float
        Period n needs sigma(f_d/n) < width_ratio sigma(f_d) [-] (paper: 2).
    centre_tolerance : float
        Period n needs ``|centre - f_d/n| <= centre_tolerance`` [Hz] (paper: 1 Hz).
    min_snr : float
        Period n (and the f_d reference) needs a fitted height >= min_snr times the local noise
        level [-]. This is not in the paper: it stops pure noise from being classified.
    noise_half_band : float or None
        Half-width of the band for the noise estimate [Hz]; None gives 5 half_window.
    sigma_floor : float or None
        Lower bound on the fitted sigmas [Hz]; None gives half a frequency bin.

    Returns
    -------
    PeriodResult (``period`` = largest passing n, or 1).
    """
    if not drive_frequency > 0:
        raise ValueError(f"drive_frequency = {drive_frequency!r} Hz is invalid: it must be > 0.")
    if int(max_period) != max_period or max_period < 1:
        raise ValueError(f"max_period = {max_period!r} is invalid: it must be an integer >= 1.")
    if noise_half_band is None:
        noise_half_band = 5.0 * half_window
    freqs = np.asarray(freqs, dtype=np.float64)
    power = np.asarray(power, dtype=np.float64)
    common = {"half_window": half_window, "noise_half_band": noise_half_band,
              "min_snr": min_snr, "centre_tolerance": centre_tolerance,
              "width_ratio": width_ratio, "sigma_floor": sigma_floor}
    reference = _test_peak(freqs, power, 1, drive_frequency, sigma_reference=None, **common)
    tests = {n: _test_peak(freqs, power, n, drive_frequency,
                           sigma_reference=reference.fit.sigma, **common)
             for n in range(2, int(max_period) + 1)}
    passing = tuple(n for n, t in tests.items() if t.passed) if reference.passed else ()
    period = max(passing) if passing else 1
    parameters = dict(common, max_period=int(max_period), rule="largest passing n",
                      noise_estimate="median/ln2 outside the fit window")
    return PeriodResult(period, passing, reference, tests, float(drive_frequency), parameters)


def classify_signal(signal, sample_rate: float, drive_frequency: float,
                    transient_frames: int = 0, **criterion) -> PeriodResult:
    """``power_spectrum`` of ``signal`` [any unit] sampled at ``sample_rate`` [Hz], then
    ``classify_period`` with ``criterion`` keywords."""
    freqs, power = power_spectrum(signal, sample_rate, transient_frames=transient_frames)
    return classify_period(freqs, power, drive_frequency, **criterion)


def classify_trajectory(traj, transient: float | None = None, frame: str = "lab",
                        **criterion) -> PeriodResult:
    """Period of a ``Trajectory``'s c.m. height in its steady state.

    ``transient`` [s] is skipped (None: max(0.5 s, 35 cycles),
    docs/model.md#choices-the-paper-leaves-open); the sample
    rate is M f and f_d = ``traj.config.frequency``. ``frame`` is "lab" or "container".
    """
    config = traj.config
    start = steady_state_start(traj.time, transient, config.frequency)
    zcm = com_height_of(traj, frame=frame)
    sample_rate = config.frames_per_cycle * config.frequency
    return classify_signal(zcm, sample_rate, config.frequency, transient_frames=start,
                           **criterion)
