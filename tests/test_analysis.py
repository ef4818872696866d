"""Analysis: spectra, Gaussian peak fits, the period-n criterion, compartments, temperature."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

import taichi_grains as tg
from taichi_grains import analysis as an

F_D = 70.0
FS = 50 * F_D  # M f, the paper's sampling [Hz]
G = 9.81


def _times(duration=6.5, fs=FS):
    return np.arange(round(duration * fs)) / fs


def _bouncing_layer(period_cycles: int, duration=6.5, noise=0.0, seed=0, f=F_D):
    """c.m. of a layer that flies for ``period_cycles`` cycles between impacts, on a vibrating
    floor: z = A sin(2 pi f t) + (g/2) tau (T - tau), tau = t mod T, T = period_cycles / f [m]."""
    t = _times(duration)
    amplitude = 30 * G / (2 * math.pi * f) ** 2
    period = period_cycles / f
    tau = np.mod(t + 0.123 / f, period)
    z = amplitude * np.sin(2 * math.pi * f * t) + 0.5 * G * tau * (period - tau)
    if noise:
        z = z + noise * np.random.default_rng(seed).normal(size=t.shape)
    return z


def _gaussian_spectrum_signal(peaks, duration=6.5, seed=0):
    """Sum of cosines on the FFT bins with amplitudes a_k = sqrt(h exp(-(f_k-c)^2 / 2 s^2)) and
    random phases: its periodogram is exactly the sum of Gaussians (no leakage on bins)."""
    t = _times(duration)
    n = t.shape[0]
    freqs = np.fft.rfftfreq(n, 1 / FS)
    rng = np.random.default_rng(seed)
    spectrum = np.zeros_like(freqs)
    for centre, sigma, height in peaks:
        spectrum += height * np.exp(-0.5 * ((freqs - centre) / sigma) ** 2)
    spectrum[0] = 0
    coeff = np.sqrt(spectrum) * np.exp(2j * math.pi * rng.uniform(size=freqs.shape))
    return np.fft.irfft(coeff, n=n)


# ---------------------------------------------------------------- steady state
def test_default_transient_is_max_of_half_second_and_35_cycles():
    assert an.default_transient(70.0) == 0.5
    assert an.default_transient(30.0) == pytest.approx(35 / 30)
    t = np.arange(0, 2.0, 1 / FS)
    assert t[an.steady_state_start(t, frequency=70.0)] == pytest.approx(0.5)
    assert an.steady_state_slice(t, transient=0.0) == slice(0, None)
    with pytest.raises(ValueError, match="leaves no frames"):
        an.steady_state_start(t, transient=5.0)


# ---------------------------------------------------------------- c.m. height
def test_com_height_lab_and_container_frames():
    position = np.zeros((3, 4, 2))
    position[..., 1] = np.array([[1, 2, 3, 6], [0, 0, 0, 4], [2, 2, 2, 2]], dtype=float)
    container_z = np.array([0.5, -1.0, 2.0])
    np.testing.assert_allclose(an.com_height(position), [3.0, 1.0, 2.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(an.com_height(position[..., 1], container_z, frame="container"),
                               [2.5, 2.0, 0.0], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="container_z"):
        an.com_height(position, frame="container")
    with pytest.raises(ValueError, match="frame"):
        an.com_height(position, frame="body")


# ---------------------------------------------------------------- spectra
def test_power_spectrum_of_sines_peaks_at_their_frequencies_normalised_to_one():
    t = _times()
    signal = 3.0 + np.sin(2 * math.pi * 70 * t) + 0.5 * np.sin(2 * math.pi * 20 * t)
    freqs, power = an.power_spectrum(signal, FS)
    assert freqs[1] == pytest.approx(FS / t.shape[0])
    assert power.max() == pytest.approx(1.0)
    assert power[0] < 1e-20  # the mean (3.0) is removed
    top2 = freqs[np.argsort(power)[-2:]]
    np.testing.assert_allclose(sorted(top2), [20.0, 70.0], atol=1e-9)
    # amplitude ratio 0.5 -> power ratio 0.25 (both frequencies on bins: no leakage)
    assert power[np.argmin(abs(freqs - 20))] == pytest.approx(0.25, rel=1e-9)
    # skipping a transient shortens the transform
    f2, _ = an.power_spectrum(signal, FS, transient_time=0.5)
    assert f2[1] == pytest.approx(1 / 6.0)


def test_fit_gaussian_peak_recovers_centres_and_widths_of_synthetic_peaks():
    peaks = [(70.0, 0.20, 1.0), (23.40, 0.45, 0.05)]
    signal = _gaussian_spectrum_signal(peaks)
    freqs, power = an.power_spectrum(signal, FS)
    for centre, sigma, height in peaks:
        fit = an.fit_gaussian_peak(freqs, power, round(centre), half_window=2.0)
        assert fit.success, fit.message
        # exact Gaussian samples: only the curve_fit tolerance and the baseline remain
        assert fit.centre == pytest.approx(centre, abs=1e-3)
        assert fit.sigma == pytest.approx(sigma, rel=1e-3)
        assert fit.height == pytest.approx(height / peaks[0][2], rel=1e-2)
        assert abs(fit.baseline) < 1e-3 * fit.height


def test_fit_gaussian_peak_with_noise_and_baseline():
    rng = np.random.default_rng(3)
    freqs = np.arange(0, 50, 0.1)
    power = an.gaussian(freqs, 23.3, 0.5, 1.0, 0.1) + 0.01 * rng.normal(size=freqs.shape)
    fit = an.fit_gaussian_peak(freqs, power, 23.0, half_window=3.0)
    # 1 % noise on 61 points: centre and width to a few percent of sigma
    assert fit.centre == pytest.approx(23.3, abs=0.02)
    assert fit.sigma == pytest.approx(0.5, rel=0.05)
    assert fit.baseline == pytest.approx(0.1, abs=0.01)
    # too few bins: a failed fit, not an exception
    bad = an.fit_gaussian_peak(freqs, power, 23.0, half_window=0.15)
    assert not bad.success and math.isnan(bad.sigma)


def test_fit_of_a_single_bin_line_sits_on_the_sigma_floor():
    t = _times()
    freqs, power = an.power_spectrum(np.sin(2 * math.pi * F_D * t), FS)
    fit = an.fit_gaussian_peak(freqs, power, F_D, 1.5)
    assert fit.success and fit.at_sigma_floor
    assert fit.sigma == pytest.approx(0.5 * freqs[1])


# ---------------------------------------------------------------- period criterion
@pytest.mark.parametrize("period", [1, 2, 3])
def test_bouncing_layer_period_is_recovered(period):
    z = _bouncing_layer(period, noise=2e-5, seed=period)
    result = an.classify_signal(z, FS, F_D)
    assert result.period == period, result.summary()
    assert result.reference_ok
    assert result.consistent


def test_period_four_also_passes_f_over_two_and_the_largest_n_wins():
    result = an.classify_signal(_bouncing_layer(4, noise=2e-5), FS, F_D)
    assert result.passing == (2, 4)
    assert result.period == 4 and result.consistent


def test_period_six_with_max_period_four_is_flagged_inconsistent():
    z = _bouncing_layer(6, noise=2e-5)
    short = an.classify_signal(z, FS, F_D, max_period=4)
    assert short.passing == (2, 3)
    assert short.period == 3 and not short.consistent and short.lcm_period == 6
    assert an.classify_signal(z, FS, F_D, max_period=6).period == 6


@pytest.mark.parametrize("seed", range(20))
def test_pure_noise_is_not_classified(seed):
    z = np.random.default_rng(seed).normal(size=_times().shape)
    result = an.classify_signal(z, FS, F_D)
    assert result.period == 1
    assert not result.tests[3].passed
    assert not result.reference_ok


def test_noise_plus_drive_line_is_period_one():
    t = _times()
    rng = np.random.default_rng(11)
    z = np.sin(2 * math.pi * F_D * t) + 0.3 * rng.normal(size=t.shape)
    result = an.classify_signal(z, FS, F_D)
    assert result.reference_ok and result.period == 1
    assert not any(test.passes_height for test in result.tests.values())


def _spectrum_with(sub_centre, sub_sigma, ref_sigma=0.2, seed=0):
    freqs = np.arange(0, 200, 0.05)
    rng = np.random.default_rng(seed)
    power = (an.gaussian(freqs, F_D, ref_sigma, 1.0)
             + an.gaussian(freqs, sub_centre, sub_sigma, 0.05)
             + 1e-5 * rng.exponential(size=freqs.shape))
    return freqs, power


def test_width_criterion_is_twice_the_drive_peak_sigma():
    narrow = an.classify_period(*_spectrum_with(F_D / 3, 0.35), F_D)
    assert narrow.period == 3
    assert narrow.tests[3].fit.sigma == pytest.approx(0.35, rel=0.02)
    wide = an.classify_period(*_spectrum_with(F_D / 3, 0.45), F_D)
    assert wide.period == 1
    t3 = wide.tests[3]
    assert t3.passes_height and t3.passes_centre and not t3.passes_width


def test_centre_criterion_is_one_hertz():
    inside = an.classify_period(*_spectrum_with(F_D / 3 + 0.8, 0.2), F_D)
    assert inside.period == 3
    outside = an.classify_period(*_spectrum_with(F_D / 3 + 1.25, 0.2), F_D)
    assert outside.period == 1 and not outside.tests[3].passes_centre
    assert "period 1" in outside.summary()


def _synthetic_trajectory(n_particles=40, duration=2.0, period=3, seed=0, gamma=30.0):
    config = tg.SimulationConfig(n_particles=n_particles, duration=duration, gamma=gamma)
    t = np.arange(config.n_frames) * config.frame_interval
    zc = config.amplitude * np.sin(config.angular_frequency * t)
    rng = np.random.default_rng(seed)
    T = period / config.frequency
    tau = np.mod(t, T)
    layer = zc + 0.5 * G * tau * (T - tau) + config.radius
    position = np.empty((t.shape[0], n_particles, 2))
    position[..., 0] = rng.uniform(0, config.width, size=(t.shape[0], n_particles))
    position[..., 1] = layer[:, None] + rng.uniform(0, 4 * config.diameter, size=n_particles)
    velocity = rng.normal(0, 0.05, size=position.shape)
    return tg.Trajectory(t, position, velocity, zc, config, {"source": "synthetic"})


def test_classify_trajectory_skips_the_transient_and_finds_period_three():
    traj = _synthetic_trajectory()
    result = an.classify_trajectory(traj)
    assert result.period == 3, result.summary()
    # 1.5 s of steady state: bins of 1/1.5 Hz
    assert an.classify_trajectory(traj, frame="container").period == 3


# ---------------------------------------------------------------- compartments
def test_compartment_index_is_periodic():
    width = 1.0
    x = np.array([0.0, 0.019, 0.02, 0.999, 1.0, 1.03, -0.01])
    np.testing.assert_array_equal(an.compartment_index(x, width, 50), [0, 0, 1, 49, 0, 1, 49])
    np.testing.assert_allclose(an.compartment_centres(width, 4), [0.125, 0.375, 0.625, 0.875])


def test_compartment_com_height_with_known_positions():
    width = 4.0
    position = np.array([[[0.5, 1.0], [0.2, 3.0], [2.5, 5.0], [4.7, 7.0]],
                         [[1.5, 2.0], [1.5, 4.0], [1.5, 6.0], [3.5, 1.0]]])
    container_z = np.array([0.5, -1.0])
    h = an.compartment_com_height(position, width, n_compartments=4)
    expected = np.array([[(1 + 3 + 7) / 3, np.nan, 5.0, np.nan],
                         [np.nan, 4.0, np.nan, 1.0]])
    np.testing.assert_allclose(h, expected, rtol=0, atol=1e-14)
    hc = an.compartment_com_height(position, width, container_z, 4, frame="container")
    np.testing.assert_allclose(hc, expected - container_z[:, None], rtol=0, atol=1e-14)
    counts = an.compartment_counts(position[..., 0], width, 4)
    np.testing.assert_array_equal(counts, [[3, 0, 1, 0], [0, 3, 0, 1]])


def test_rigid_body_layer_has_zero_temperature():
    traj = _synthetic_trajectory(n_particles=200, duration=0.2)
    velocity = np.empty_like(traj.velocity)
    velocity[...] = np.array([0.3, -0.7])[None, None, :] * np.linspace(1, 2, traj.n_frames)[
        :, None, None]
    rigid = tg.Trajectory(traj.time, traj.position, velocity, traj.container_z, traj.config)
    t_rescaled = an.rescaled_temperature_of(rigid)
    assert np.all(np.isfinite(t_rescaled))
    # two-pass deviations: only the round-off of the strip mean remains
    np.testing.assert_allclose(t_rescaled, 0.0, rtol=0, atol=1e-28)


def test_temperature_of_a_known_velocity_distribution():
    width = 3.0
    x = np.array([[0.1, 0.2, 0.3, 1.5, 1.6, 2.5]])
    u = 0.4
    v = np.array([[[u, 0.0], [-u, 0.0], [0.0, 0.0],   # strip 0: deviations (u,0),(-u,0),(0,0)
                   [0.1, 0.3], [0.1, -0.1],           # strip 1: deviations (0, +-0.2)
                   [5.0, 5.0]]])                      # strip 2: one particle -> NaN
    t = an.granular_temperature(v, x, width, n_compartments=3)
    np.testing.assert_allclose(t[0, :2], [2 * u**2 / 3, 0.2**2], rtol=1e-12)
    assert np.isnan(t[0, 2])
    t_bar = an.mean_temperature(v, x, width, n_compartments=3)
    np.testing.assert_allclose(t_bar, [(2 * u**2 / 3 + 0.04) / 2], rtol=1e-12)  # unweighted
    t_all = an.mean_temperature(v, x, width, n_compartments=3, min_count=1)
    np.testing.assert_allclose(t_all, [(2 * u**2 / 3 + 0.04 + 0.0) / 3], rtol=1e-12)
    v0 = 0.669
    np.testing.assert_allclose(an.rescaled_temperature(v, x, width, v0, 3), t_bar / v0**2)


def test_temperature_matches_a_loop_reference():
    rng = np.random.default_rng(5)
    n_frames, n, width, nc = 4, 80, 0.16, 50
    x = rng.uniform(0, width, (n_frames, n))
    v = rng.normal(0, 0.2, (n_frames, n, 2))
    t = an.granular_temperature(v, x, width, nc)
    j = np.floor(x / (width / nc)).astype(int)
    for k in range(n_frames):
        for c in range(nc):
            vs = v[k][j[k] == c]
            if vs.shape[0] < 2:
                assert np.isnan(t[k, c])
            else:
                ref = np.sum((vs - vs.mean(axis=0)) ** 2) / vs.shape[0]
                assert t[k, c] == pytest.approx(ref, rel=1e-12)


def test_temperature_and_heights_are_fast_for_a_full_paper_run():
    n_frames, n = 24_501, 700
    rng = np.random.default_rng(0)
    position = rng.uniform(0, 0.01, (n_frames, n, 2)).astype(np.float32)
    position[..., 0] *= 16
    velocity = rng.normal(0, 0.1, (n_frames, n, 2)).astype(np.float32)
    start = time.perf_counter()
    h = an.compartment_com_height(position, 0.16)
    t = an.rescaled_temperature(velocity, position[..., 0], 0.16, 0.669)
    elapsed = time.perf_counter() - start
    assert h.shape == (n_frames, 50) and t.shape == (n_frames,)
    assert elapsed < 20.0  # about 1.5 s here; a per-frame Python loop would take minutes


def test_unnormalised_spectrum_is_scipy_periodogram_density():
    import scipy.signal

    x = np.random.default_rng(2).normal(size=1001)
    freqs, power = an.power_spectrum(x, 100.0, normalise=False)
    f_ref, p_ref = scipy.signal.periodogram(x - x.mean(), 100.0)
    np.testing.assert_allclose(freqs, f_ref)
    np.testing.assert_allclose(power, p_ref, rtol=1e-10, atol=1e-14)
