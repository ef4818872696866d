"""Kink wave fronts (analysis.detect_kinks, render.render_kink_map) on synthetic layers.

Every layer is built here with its kinks placed by hand: compartment heights

    z_j(t) = 5 mm + A cos(2 pi f_d t / n + phi_j(t)) + B cos(2 pi f_d t + 0.3) + noise,

where phi_j(t) is 0 in one region and 2 pi/n (or another multiple) in the other. The expected
positions, counts and speeds are the ones put in, never values computed by the detector.
"""

from __future__ import annotations

import dataclasses
import math

import imageio.v2 as imageio
import numpy as np
import pytest

import taichi_grains as tg
from taichi_grains import analysis as an
from taichi_grains import render as rd
from taichi_grains.errors import ConfigError

F_D = 70.0  # drive frequency [Hz]
WIDTH = 0.16  # L_x [m]
NC = 50  # compartments
M = 50  # frames per drive cycle
DX = WIDTH / NC  # 3.2 mm
XC = (np.arange(NC) + 0.5) * DX  # compartment centres [m]
A = 2e-3  # f_d/n amplitude [m]
THIRD = 2 * math.pi / 3


def layer(duration, phase, *, period=3, amplitude=A, drive=1e-3, noise=0.0,
          drive_jitter=0.0, seed=0):
    """(heights (F, NC) [m], time (F,) [s]); ``phase(t, x)`` gives phi_j(t) [rad]."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration * M * F_D)) + 1) / (M * F_D)
    phi = np.broadcast_to(phase(t[:, None], XC[None, :]), (t.size, NC))
    amplitude = np.broadcast_to(amplitude, (NC,))
    z = 5e-3 + amplitude * np.cos(2 * np.pi * F_D * t[:, None] / period + phi)
    jitter = np.cumsum(rng.normal(0.0, drive_jitter, z.shape), axis=0) if drive_jitter else 0.0
    z = z + drive * np.cos(2 * np.pi * F_D * t[:, None] + 0.3 + jitter)
    if noise:
        z = z + rng.normal(0.0, noise, z.shape)
    return z, t


def ring_distance(a, b):
    """Shortest distance between positions on the periodic ring [m]."""
    d = np.mod(np.asarray(a) - b, WIDTH)
    return np.minimum(d, WIDTH - d)


def half_and_half(t, x):
    """Compartments 0-24 in one collision cycle, 25-49 in the next: kinks at 0 and 80 mm."""
    return np.where(x < WIDTH / 2, 0.0, THIRD) + 0 * t


# ------------------------------------------------------------------------------ lock-in, no kinks


def test_uniform_layer_has_the_put_in_phase_and_no_kinks():
    z, t = layer(1.5, lambda t, x: 0.4 + 0 * x)
    k = an.detect_kinks(z, t, drive_frequency=F_D, width=WIDTH, period=3)
    assert k.has_period and k.coverage == 1.0
    np.testing.assert_allclose(k.phase, 0.4, atol=1e-6)
    np.testing.assert_allclose(k.amplitude, A, rtol=1e-6)
    assert k.count.sum() == 0 and k.fronts == () and all(p.size == 0 for p in k.positions)
    assert math.isnan(k.front_speed) and k.mean_count == 0 and k.fraction_with_kinks == 0
    assert "no persistent kinks" in k.summary()
    # Windows of 6 cycles, 3 cycles apart; centres at the middle of each window.
    assert k.window_duration == pytest.approx(6 / F_D, rel=1e-9)
    assert k.hop == pytest.approx(3 / F_D, rel=1e-9)
    assert k.window_time[0] == pytest.approx(0.5 * 299 / (M * F_D), rel=1e-9)


def test_sine_form_gives_the_phase_minus_a_quarter_turn_and_noise_changes_nothing():
    t = np.arange(int(1.5 * M * F_D) + 1) / (M * F_D)
    rng = np.random.default_rng(3)
    z = A * np.sin(2 * np.pi * F_D * t / 3 + 1.0)[:, None] + 1e-3 * np.sin(2 * np.pi * F_D * t
                                                                           )[:, None]
    z = z + rng.normal(0, 1e-3, (t.size, NC))
    k = an.detect_kinks(z, t, period=3)
    assert k.coverage > 0.99
    assert np.nanmax(np.abs(np.angle(np.exp(1j * (k.phase - (1.0 - math.pi / 2)))))) < 0.5
    assert k.n_fronts == 0 and k.count.sum() == 0


# ------------------------------------------------------------------------------ standing kinks


def test_two_standing_kinks_at_the_region_boundaries():
    z, t = layer(2.0, half_and_half)
    k = an.detect_kinks(z, t, period=3)
    assert np.all(k.count == 2)
    for p in k.positions:
        assert p.size == 2
        assert ring_distance(p, 0.0).min() <= DX and ring_distance(p, 0.08).min() <= DX
    assert k.n_fronts == 2 and not k.traveling_fronts
    assert abs(k.front_speed) < 1e-3
    by_place = {round(float(f.positions[0]) / DX) % NC: f for f in k.fronts}
    # +x across 80 mm the phase rises by 2 pi/3 (charge +1); across 0 it falls back (-1).
    assert by_place[25].charge == 1 and by_place[0].charge == -1
    for f in k.fronts:
        assert f.alive_at_start and f.alive_at_end and f.detected.all()
        assert f.lifetime == pytest.approx(k.window_time[-1] - k.window_time[0])
    assert k.births.size == 0 and k.deaths.size == 0
    assert k.mean_count == 2 and k.fraction_with_kinks == 1


def test_result_is_frozen_and_summary_lists_the_fronts():
    z, t = layer(1.0, half_and_half)
    k = an.detect_kinks(z, t)
    with pytest.raises(dataclasses.FrozenInstanceError):
        k.count = None
    text = k.summary()
    assert "persistent fronts (>= 5 windows): 2" in text and "traveling: 0 of 2" in text


def test_region_labels_give_the_collision_cycle_relative_to_the_majority():
    # Compartments 30-49 run the same motion one drive cycle later: z(t - 1/f_d).
    delayed = XC >= 30 * DX
    t = np.arange(int(1.0 * M * F_D) + 1) / (M * F_D)
    shift = np.where(delayed, 1.0 / F_D, 0.0)
    tt = t[:, None] - shift[None, :]
    z = A * np.cos(2 * np.pi * F_D * tt / 3) + 1e-3 * np.cos(2 * np.pi * F_D * tt)
    k = an.detect_kinks(z, t)
    labels = an.region_labels(k, 0.5)
    np.testing.assert_array_equal(labels, np.where(delayed, 1, 0))
    np.testing.assert_array_equal(k.regions(0.5), labels)
    # Two cycles later is label 2.
    z2 = A * np.cos(2 * np.pi * F_D * (t[:, None] - 2 * shift[None, :]) / 3)
    np.testing.assert_array_equal(an.region_labels(an.detect_kinks(z2, t), 0.5),
                                  np.where(delayed, 2, 0))


# ------------------------------------------------------------------------------ traveling fronts


V = 0.03  # front speed [m/s]
X0, W0 = 0.08, 0.02  # the region 2 pi/3 apart is |x - X0| < W0 + V t
T_MEET = (WIDTH / 2 - W0) / V  # the fronts meet across the periodic boundary at 2.0 s


def expanding(t, x):
    return np.where(np.abs(x - X0) < W0 + V * t, THIRD, 0.0)


@pytest.mark.parametrize("noise", [
    {},
    {"noise": 2e-3},  # per-frame sigma = A
    {"noise": 3e-3, "seed": 1},
    {"noise": 2e-3, "drive": 4e-3, "drive_jitter": 0.05, "seed": 2},  # a noisy f_d line
], ids=["clean", "noise", "more_noise", "noisy_drive"])
def test_two_fronts_traveling_apart_then_annihilating(noise):
    z, t = layer(3.0, expanding, **noise)
    k = an.detect_kinks(z, t, period=3)
    before = k.window_time < T_MEET - k.window_duration
    after = k.window_time > T_MEET + k.window_duration
    assert np.mean(k.count[before] == 2) >= 0.85
    assert np.all(k.count[after] == 0)
    long_lived = [f for f in k.fronts if f.lifetime >= 1.0]
    assert len(long_lived) == 2
    assert sorted(np.sign(f.speed) for f in long_lived) == [-1, 1]
    for f in long_lived:
        assert abs(f.speed) == pytest.approx(V, rel=0.1)
        assert f.traveling
    assert k.front_speed == pytest.approx(V, rel=0.1)
    # Both die where they meet (x = 0 = L_x) when they meet, within one window.
    assert k.deaths.size >= 2
    assert np.abs(np.sort(k.deaths)[-2:] - T_MEET).max() <= k.window_duration + k.hop
    for f in long_lived:
        assert ring_distance(f.positions[-1], 0.0) <= 2 * DX


def test_a_translating_region_crosses_the_periodic_boundary():
    v = 0.05  # both fronts move +x, wrapping through x = L_x

    def region(t, x):
        left = np.mod(0.10 + v * t, WIDTH)
        return np.where(np.mod(x - left, WIDTH) < 0.04, THIRD, 0.0)

    z, t = layer(2.0, region, noise=1e-3)
    k = an.detect_kinks(z, t)
    assert k.n_fronts == 2
    for f in k.fronts:
        assert f.speed == pytest.approx(v, rel=0.1) and f.traveling
        assert f.unwrapped[-1] - f.unwrapped[0] == pytest.approx(v * f.lifetime, rel=0.1)
        assert f.positions.min() >= 0 and f.positions.max() < WIDTH
    assert np.mean(k.count == 2) >= 0.9


# ------------------------------------------------------------------------------ kink shapes


def test_a_jump_spread_over_two_compartments_is_one_kink_at_the_middle():
    # 0 | pi/3 (compartment 20) | 2 pi/3 ... 2 pi/3 | pi/3 (compartment 40) | 0
    j = np.arange(NC)
    phi = np.where((j > 20) & (j < 40), THIRD, 0.0)
    phi[[20, 40]] = THIRD / 2
    z, t = layer(1.0, lambda t, x: phi + 0 * t)
    k = an.detect_kinks(z, t)
    assert np.all(k.count == 2)
    for p in k.positions:
        np.testing.assert_allclose(np.sort(p), [20.5 * DX, 40.5 * DX], atol=0.5 * DX)


def test_a_kink_across_a_compartment_with_no_signal():
    j = np.arange(NC)
    phi = np.where(j >= 20, THIRD, 0.0)
    amp = np.full(NC, A)
    amp[20] = 0.0  # compartment 20 carries no f_d/3 component: no phase
    z, t = layer(1.0, lambda t, x: phi + 0 * t, amplitude=amp, noise=1e-4)
    k = an.detect_kinks(z, t)
    assert np.all(np.isnan(k.phase[:, 20]))
    assert np.all(k.count == 2)
    for p in k.positions:
        assert ring_distance(p, 20.5 * DX).min() <= 0.5 * DX
        assert ring_distance(p, 0.0).min() <= 0.5 * DX


def test_a_single_odd_compartment_is_not_a_kink_pair():
    j = np.arange(NC)
    phi = np.where(j == 17, THIRD, 0.0)
    z, t = layer(1.0, lambda t, x: phi + 0 * t)
    k = an.detect_kinks(z, t)
    assert k.count.sum() == 0


def test_three_regions_wind_once_around_the_ring():
    j = np.arange(NC)
    phi = THIRD * (j * 3 // NC)  # 0 | 2pi/3 | 4pi/3, then back to 0 = 2 pi across x = L_x
    z, t = layer(1.0, lambda t, x: phi + 0 * t)
    k = an.detect_kinks(z, t)
    assert np.all(k.count == 3)
    assert sorted(f.charge for f in k.fronts) == [1, 1, 1]
    edges = np.array([0, 17, 34]) * DX  # j * 3 // 50 changes at j = 17 and 34
    for p in k.positions:
        assert max(ring_distance(p, e).min() for e in edges) <= 0.5 * DX


# ------------------------------------------------------------------ other periods, noise


def test_period_two_layer_with_a_jump_of_pi():
    j = np.arange(NC)
    phi = np.where((j >= 9) & (j <= 30), math.pi, 0.0)
    z, t = layer(1.5, lambda t, x: phi + 0 * t, period=2, noise=1e-3)
    k = an.detect_kinks(z, t, period=2)
    assert k.window_duration == pytest.approx(4 / F_D)
    assert np.all(k.count == 2) and k.n_fronts == 2
    for p in k.positions:
        np.testing.assert_allclose(np.sort(p), [9 * DX, 31 * DX], atol=DX)
    assert all(abs(f.charge) == 1 for f in k.fronts)
    # The same layer has no f_d/3 component.
    none = an.detect_kinks(z, t, period=3)
    assert not none.has_period and none.count.sum() == 0


def test_period_three_layer_analysed_for_period_two_has_no_period():
    z, t = layer(1.5, half_and_half, noise=1e-3)
    k = an.detect_kinks(z, t, period=2)
    assert not k.has_period and k.fronts == () and k.count.sum() == 0
    assert "no period-2 component" in k.summary()


@pytest.mark.parametrize("kind", ["white", "red", "period_one"])
def test_noise_and_a_period_one_layer_give_no_period_and_no_kinks(kind):
    rng = np.random.default_rng(11)
    t = np.arange(int(3.0 * M * F_D) + 1) / (M * F_D)
    if kind == "white":
        z = rng.normal(0, 1e-3, (t.size, NC))
    elif kind == "red":  # AR(1) noise, correlated over ~20 frames
        e = rng.normal(0, 1e-4, (t.size, NC))
        z = np.empty_like(e)
        z[0] = e[0]
        for i in range(1, t.size):
            z[i] = 0.95 * z[i - 1] + e[i]
    else:  # only the drive frequency and noise: a period-1 layer
        z = 3e-3 * np.cos(2 * np.pi * F_D * t)[:, None] + rng.normal(0, 1e-3, (t.size, NC))
    k = an.detect_kinks(z, t, period=3)
    assert not k.has_period
    assert k.coverage < 0.01
    assert k.count.sum() == 0 and k.fronts == () and math.isnan(k.front_speed)
    assert "no period-3 component" in k.summary() and "no kinks are reported" in k.message
    # Even when forced to look, noise gives no persistent front.
    forced = an.detect_kinks(z, t, period=3, min_coverage=0.0)
    assert forced.n_fronts == 0


def test_empty_compartments_are_bridged_or_dropped():
    z, t = layer(1.0, half_and_half, noise=1e-4)
    z[::7, 10] = np.nan  # a few empty frames: interpolated
    z[:, 33] = np.nan  # always empty: no phase
    k = an.detect_kinks(z, t)
    assert np.all(np.isfinite(k.phase[:, 10])) and np.all(np.isnan(k.phase[:, 33]))
    assert np.all(k.count == 2)


def test_a_long_run_keeps_its_fronts():
    # 17 500 frames (5 s) x 50 compartments; its speed is measured by benchmarks, not here.
    z, t = layer(17500 / (M * F_D), half_and_half)
    assert z.shape == (17501, NC)
    k = an.detect_kinks(z, t)
    assert np.all(k.count == 2)


# ------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize("change, words", [
    (lambda z, t: (z[:, 0], t, {}), ["heights", "2D"]),
    (lambda z, t: (z, t[:-1], {}), ["time", "one time per frame"]),
    (lambda z, t: (z[:, :2], t, {}), ["heights", "at least 3"]),
    (lambda z, t: (z, t * (1 + 0.01 * np.sin(t)), {}), ["time", "uniformly spaced"]),
    (lambda z, t: (z[:100], t[:100], {}), ["heights", "one window needs 300 frames"]),
    (lambda z, t: (z, t, {"period": 1}), ["period", "integer >= 2", "period 1"]),
    (lambda z, t: (z, t, {"window_cycles": 4}), ["window_cycles", "multiple", "Use 6"]),
    (lambda z, t: (z, t, {"window_cycles": 3}), ["window_cycles", "q >= 2"]),
    (lambda z, t: (z, t, {"drive_frequency": -70.0}), ["drive_frequency", "> 0"]),
    (lambda z, t: (z, t, {"width": 0.0}), ["width", "> 0"]),
    (lambda z, t: (z, t, {"min_snr": float("nan")}), ["min_snr"]),
])
def test_bad_input_names_the_parameter_and_the_fix(change, words):
    z, t = layer(0.5, half_and_half)
    z2, t2, options = change(z, t)
    with pytest.raises(ConfigError) as info:
        an.detect_kinks(z2, t2, **options)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert message.startswith("detect_kinks: ")
    for word in words:
        assert word in message, message


# ------------------------------------------------------------------------------ from a Trajectory


def fake_trajectory(duration=1.0, per_compartment=4):
    """Particles spread over each compartment whose mean height follows half_and_half."""
    config = tg.SimulationConfig(n_particles=NC * per_compartment, duration=duration)
    t = np.arange(config.n_frames) * config.frame_interval
    z, _ = layer(duration, half_and_half)
    assert z.shape[0] == t.size
    offsets = np.linspace(-0.4, 0.4, per_compartment) * DX
    lift = np.linspace(-1e-3, 1e-3, per_compartment)  # zero mean: c.m. stays z_j
    position = np.empty((t.size, config.n_particles, 2))
    position[..., 0] = (XC[:, None] + offsets[None, :]).ravel()
    position[..., 1] = (z[:, :, None] + lift[None, None, :]).reshape(t.size, -1)
    zc = config.amplitude * np.sin(config.angular_frequency * t)
    return tg.Trajectory(t, position, np.zeros_like(position), zc, config, {"backend": "fake"})


def test_detect_kinks_of_a_trajectory():
    traj = fake_trajectory()
    k = an.detect_kinks_of(traj, period=3)
    assert k.drive_frequency == traj.config.frequency and k.width == traj.config.width
    assert np.all(k.count == 2)
    for p in k.positions:
        assert ring_distance(p, 0.0).min() <= DX and ring_distance(p, 0.08).min() <= DX
    late = an.detect_kinks_of(traj, period=3, transient=0.3)
    assert late.window_time[0] >= 0.3 and np.all(late.count == 2)


# ------------------------------------------------------------------------------ rendering


def test_render_kink_map_writes_a_png_with_provenance(tmp_path):
    amp = np.full(NC, A)
    amp[40] = 0.0  # one grey (no phase) strip
    z, t = layer(3.0, expanding, amplitude=amp, noise=5e-4)
    k = an.detect_kinks(z, t)
    config = tg.SimulationConfig(duration=3.0)
    path = rd.render_kink_map(k, tmp_path / "kinks.png", sources=config, figsize=(8.0, 5.0),
                              dpi=100, show_candidates=True)
    assert str(path) == str(tmp_path / "kinks.png")
    image = np.asarray(imageio.imread(path))[..., :3]
    assert image.shape == (500, 800, 3)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 100  # a colour map, not blank
    grey = np.all(image == (0x9a, 0x9a, 0x9a), axis=-1)
    assert grey.sum() > 200  # the strip with no phase
    meta = rd.read_png_metadata(path)
    assert meta["figure"]["kind"] == "kink_map" and meta["figure"]["period"] == 3
    assert meta["figure"]["n_fronts"] == k.n_fronts
    assert tg.SimulationConfig.from_dict(meta["configs"][0]["config"]) == config
    assert (tmp_path / "kinks.json").exists()


def test_render_kink_map_of_a_layer_with_no_period(tmp_path):
    rng = np.random.default_rng(0)
    t = np.arange(int(1.0 * M * F_D) + 1) / (M * F_D)
    k = an.detect_kinks(rng.normal(0, 1e-3, (t.size, NC)), t)
    path = rd.render_kink_map(k, tmp_path / "none.png", figsize=(6.0, 4.0), dpi=80,
                              show_count=False, units="compartment")
    assert np.asarray(imageio.imread(path)).shape[:2] == (320, 480)
    assert rd.read_png_metadata(path)["figure"]["has_period"] is False


def test_draw_fronts_and_region_labels_on_other_axes():
    z, t = layer(2.0, half_and_half)
    k = an.detect_kinks(z, t)
    fig = rd.new_figure(figsize=(6.0, 3.0), dpi=80)
    ax = fig.add_subplot()
    lines = rd.draw_fronts(ax, k, units="mm")
    # Each front is one line (no wrap) plus its detection dots.
    assert len(lines) == 4
    ys = sorted(float(np.median(line.get_ydata())) for line in lines[::2])
    assert ys[0] == pytest.approx(0.0, abs=DX * 1e3) and ys[1] == pytest.approx(80.0, abs=3.2)
    snap = fig.add_subplot()
    texts = rd.draw_region_labels(snap, k, 1.0)
    names = sorted((t.get_text(), round(t.get_position()[0])) for t in texts)
    # Two equal halves: one is I, the other II or III, centred at 40 and 120 mm.
    assert {n for n, _ in names} in ({"I", "II"}, {"I", "III"})
    assert sorted(x for _, x in names) == [40, 120]
    with pytest.raises(TypeError, match="KinkResult"):
        rd.draw_fronts(ax, {"fronts": []})


def test_region_labels_ignore_a_one_compartment_flicker():
    # 0-29 region I (with compartment 10 off by a cycle), 30-49 one drive cycle later (II).
    j = np.arange(NC)
    delay = np.where(j >= 30, 1, 0)
    delay[10] = 2
    t = np.arange(int(1.0 * M * F_D) + 1) / (M * F_D)
    z = A * np.cos(2 * np.pi * F_D * (t[:, None] - delay[None, :] / F_D) / 3)
    k = an.detect_kinks(z, t)
    assert an.region_labels(k, 0.5)[10] == 2
    fig = rd.new_figure(figsize=(6.0, 2.0), dpi=80)
    ax = fig.add_subplot()
    ax.set_xlim(0, 160)
    texts = rd.draw_region_labels(ax, k, 0.5)
    found = sorted((t.get_text(), round(t.get_position()[0], 1)) for t in texts)
    assert found == [("I", 48.0), ("II", 128.0)]


def test_time_space_plot_and_snapshot_carry_the_fronts_and_region_labels(tmp_path):
    """Fig. 5 draws the tracked fronts on the compartment-height panels, Fig. 1 labels the
    regions I and II; without kinks the same figures carry neither."""
    from matplotlib.testing.compare import compare_images

    z, t = layer(2.0, half_and_half)
    k = an.detect_kinks(z, t, F_D, WIDTH, period=3)
    assert k.n_fronts == 2
    plain = rd.render_time_space([z], t, tmp_path / "plain.png", labels=["wet"], width=WIDTH,
                                 drive_frequency=F_D)
    marked = rd.render_time_space([z], t, tmp_path / "marked.png", labels=["wet"],
                                  width=WIDTH, drive_frequency=F_D, kinks=[k])
    assert compare_images(plain, marked, tol=0.1) is not None  # the fronts changed pixels
    with pytest.raises(ValueError, match="kinks need width"):
        rd.render_time_space([z], t, tmp_path / "x.png", labels=["wet"], kinks=[k])
    pos = np.column_stack([np.linspace(0, WIDTH, 40, endpoint=False), np.full(40, 1e-3)])
    cfg = tg.SimulationConfig(n_particles=40)
    args = dict(container_z=[0.0], config=cfg, labels=["wet"])
    a = rd.render_snapshots_stack([pos], 0, tmp_path / "a.png", **args)
    b = rd.render_snapshots_stack([pos], 0, tmp_path / "b.png", kinks=[k], kink_time=1.0,
                                  **args)
    assert compare_images(a, b, tol=0.1) is not None  # the labels I, II changed pixels


def test_sweep_kink_columns_keep_frames_with_an_empty_compartment():
    """A dense cluster beside a gas leaves compartments empty (NaN) in some frames; the sweep's
    kink columns must still analyse those frames (dropping them left nothing to analyse)."""
    from taichi_grains.studies.reduce import kink_columns

    z, t = layer(2.0, half_and_half)
    z[::3, 7] = np.nan  # compartment 7 empty in every third frame
    z[:, 30] = np.nan   # compartment 30 always empty
    cfg = tg.SimulationConfig(frames_per_cycle=M, frequency=F_D)
    frames = np.arange(len(t))
    cols = kink_columns(cfg, z, frames, start=0)
    assert cols["kink_has_period"] and cols["kink_fronts"] == 2
    assert cols["kink_fraction"] == pytest.approx(1.0, abs=0.05)
