"""Power spectrum of the c.m. height and Gaussian fits of its peaks (paper, section 3, Fig. 2).

docs/model.md#observables: P(f) = ``|FFT(z_cm - <z_cm>)|^2``, "normalized". The paper does not say
how it normalises; here **P is divided by its maximum over f > 0**, so the tallest peak (in
practice the driving frequency f_d) has P = 1. The frequency resolution is 1/T for T seconds of
data (6.5 s of steady state gives 0.154 Hz) and the Nyquist frequency is M f / 2 = 25 f.

The paper fits "the peak at both f_d and f_d/3 with normal distributions";
``fit_gaussian_peak`` fits P(f) ~ b + h exp(-(f - c)^2 / (2 sigma^2)) in a window around a peak.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.signal


def power_spectrum(signal, sample_rate: float, transient_frames: int = 0,
                   transient_time: float | None = None, window: str = "boxcar",
                   normalise: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectrum of ``signal`` with its mean removed, normalised to its maximum.

    Parameters
    ----------
    signal : (F,) array
        Uniformly sampled signal, e.g. the c.m. height z_cm [m].
    sample_rate : float
        Samples per second, M f for a trajectory [Hz].
    transient_frames : int
        Leading samples to drop before the transform [-].
    transient_time : float or None
        Alternatively, leading time to drop [s] (``round(transient_time * sample_rate)``
        samples); if both are given the larger skip is used.
    window : str
        A ``scipy.signal.get_window`` name applied after removing the mean. ``"boxcar"`` (no
        window, the plain periodogram of docs/model.md#observables) is the default; ``"hann"``
        reduces
        leakage at the cost of a peak about 1.5 bins wider.
    normalise : bool
        Divide by max P over f > 0 (default). ``False`` returns ``|FFT|^2 / (sum w^2 * fs)``, the
        power spectral density [unit^2 / Hz].

    Returns
    -------
    freqs : (F'//2 + 1,) array [Hz], from 0 to the Nyquist frequency in steps of fs / F'.
    power : array of the same shape, P / max P [-] (P[0] is ~0 since the mean is removed).
    """
    x = np.asarray(signal, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"signal has shape {x.shape}: expected a 1-D array.")
    if not sample_rate > 0:
        raise ValueError(f"sample_rate = {sample_rate!r} Hz is invalid: it must be > 0.")
    skip = int(transient_frames)
    if transient_time is not None:
        skip = max(skip, round(transient_time * sample_rate))
    x = x[skip:]
    if x.shape[0] < 4:
        raise ValueError(f"only {x.shape[0]} samples are left after skipping {skip}: need >= 4.")
    x = x - x.mean()
    w = scipy.signal.get_window(window, x.shape[0], fftbins=True)
    power = np.abs(np.fft.rfft(x * w)) ** 2
    freqs = np.fft.rfftfreq(x.shape[0], d=1.0 / sample_rate)
    if normalise:
        peak = power[1:].max() if power.shape[0] > 1 else 0.0
        if peak > 0:
            power = power / peak
    else:
        power = power / (np.sum(w * w) * sample_rate)
        power[1:-1 if x.shape[0] % 2 == 0 else None] *= 2.0
    return freqs, power


def gaussian(f, centre: float, sigma: float, height: float, baseline: float = 0.0):
    """b + h exp(-(f - c)^2 / (2 sigma^2)), the peak model of ``fit_gaussian_peak``."""
    f = np.asarray(f, dtype=np.float64)
    return baseline + height * np.exp(-0.5 * ((f - centre) / sigma) ** 2)


@dataclass(frozen=True)
class GaussianPeak:
    """A Gaussian fitted to one spectral peak, P ~ baseline + height exp(-(f-centre)^2/2 sigma^2).

    Attributes
    ----------
    centre : float
        Fitted centre frequency [Hz].
    sigma : float
        Fitted standard deviation [Hz] (the paper's peak width).
    height : float
        Fitted peak height above the baseline, in the units of P [-].
    baseline : float
        Fitted constant background, units of P (0 when fitted without a baseline).
    success : bool
        The fit converged to finite values. A failed fit has NaN values.
    window : (float, float)
        Frequency window that was fitted [Hz].
    n_points : int
        Spectral bins inside the window [-].
    sigma_floor : float
        Lower bound put on sigma [Hz] (half a bin by default: narrower peaks are unresolved).
    message : str
        Why a fit failed, or "ok".
    """

    centre: float
    sigma: float
    height: float
    baseline: float
    success: bool
    window: tuple[float, float]
    n_points: int
    sigma_floor: float
    message: str = "ok"

    @property
    def at_sigma_floor(self) -> bool:
        """The peak is narrower than the resolution (sigma sits on its lower bound)."""
        return bool(self.success and self.sigma <= self.sigma_floor * (1 + 1e-6))

    def __call__(self, f):
        """The fitted curve at frequencies ``f`` [Hz]."""
        return gaussian(f, self.centre, self.sigma, self.height, self.baseline)


def _failed(window, n_points, sigma_floor, message) -> GaussianPeak:
    nan = float("nan")
    return GaussianPeak(nan, nan, nan, nan, False, window, n_points, sigma_floor, message)


def fit_gaussian_peak(freqs, power, centre_guess: float, half_window: float,
                      fit_baseline: bool = True, sigma_floor: float | None = None) -> GaussianPeak:
    """Fit a Gaussian (plus a constant baseline) to ``power`` within centre_guess ± half_window.

    Uses ``scipy.optimize.curve_fit`` (trust-region, bounded) on the linear P values. Start
    values: the centre at the window's highest bin, the height from that bin, sigma from the
    number of bins above half of it. Bounds: the centre stays between the window's first and last
    bins, sigma between
    ``sigma_floor`` and the window width, height and baseline >= 0.

    Parameters
    ----------
    freqs, power : (K,) arrays
        Frequencies [Hz] (uniformly spaced) and spectrum (any units; normalised in practice).
    centre_guess : float
        Where the peak is expected [Hz], e.g. f_d or f_d/3.
    half_window : float
        Half-width of the fitted window [Hz].
    fit_baseline : bool
        Fit a constant background b (default) or fix b = 0.
    sigma_floor : float or None
        Smallest allowed sigma [Hz]; ``None`` uses half the bin spacing, 0.5 / T. A line
        narrower than one bin cannot be resolved, so without a floor sigma would run to 0.
    """
    freqs = np.asarray(freqs, dtype=np.float64)
    power = np.asarray(power, dtype=np.float64)
    if freqs.shape != power.shape or freqs.ndim != 1:
        raise ValueError(f"freqs {freqs.shape} and power {power.shape} must be 1-D, same shape.")
    if not half_window > 0:
        raise ValueError(f"half_window = {half_window!r} Hz is invalid: it must be > 0.")
    df = float(freqs[1] - freqs[0]) if freqs.shape[0] > 1 else 1.0
    if sigma_floor is None:
        sigma_floor = 0.5 * df
    lo, hi = centre_guess - half_window, centre_guess + half_window
    window = (float(lo), float(hi))
    inside = (freqs >= lo) & (freqs <= hi)
    f, p = freqs[inside], power[inside]
    n = int(f.shape[0])
    n_params = 4 if fit_baseline else 3
    if n < n_params + 1:
        return _failed(window, n, sigma_floor, f"only {n} bins in the window {window} Hz")
    if not np.all(np.isfinite(p)):
        return _failed(window, n, sigma_floor, "non-finite power in the window")
    k = int(np.argmax(p))
    base0 = float(np.median(p)) if fit_baseline else 0.0
    base0 = min(base0, float(p[k]))
    height0 = max(float(p[k]) - base0, np.finfo(float).tiny)
    n_half = int(np.count_nonzero(p - base0 >= 0.5 * height0))
    sigma_max = max(hi - lo, 2 * sigma_floor)
    sigma0 = float(np.clip(n_half * df / 2.3548, 1.01 * sigma_floor, 0.99 * sigma_max))
    # The centre stays between the first and last sampled bins: a centre beyond the data would
    # let a Gaussian tail fit an edge bin with an unbounded height.
    lo_c, hi_c = float(f[0]), float(f[-1])
    centre0 = float(f[k])
    scale = max(float(p.max()), np.finfo(float).tiny)  # fit P / scale so the numbers are O(1)

    if fit_baseline:
        def model(x, c, s, h, b):
            return gaussian(x, c, s, h, b)
        p0 = [centre0, sigma0, height0 / scale, base0 / scale]
        bounds = ([lo_c, sigma_floor, 0.0, 0.0], [hi_c, sigma_max, np.inf, np.inf])
    else:
        def model(x, c, s, h):
            return gaussian(x, c, s, h)
        p0 = [centre0, sigma0, height0 / scale]
        bounds = ([lo_c, sigma_floor, 0.0], [hi_c, sigma_max, np.inf])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.optimize.OptimizeWarning)
            params, _ = scipy.optimize.curve_fit(model, f, p / scale, p0=p0, bounds=bounds,
                                                 method="trf", maxfev=20000)
    except (RuntimeError, ValueError) as exc:
        return _failed(window, n, sigma_floor, f"curve_fit failed: {exc}")
    if not np.all(np.isfinite(params)):
        return _failed(window, n, sigma_floor, "curve_fit returned non-finite values")
    c, s, h = (float(v) for v in params[:3])
    b = float(params[3]) * scale if fit_baseline else 0.0
    return GaussianPeak(c, s, h * scale, b, True, window, n, float(sigma_floor))
