"""Tests of taichi_grains.reference against docs/model.md (§2, §4, §5; V3-V6, V12-V14 closed forms).

Expected numbers are quoted from docs/model.md with the digits given there; tolerances are half a
unit
of the last quoted digit unless a comment says otherwise.
"""

import math

import numpy as np
import pytest

from taichi_grains.laws import ConstantRestitution, DryRestitution, WetRestitution
from taichi_grains.reference import (
    binary_collision,
    collision_energy_change,
    contact_frame,
    contact_time,
    contact_value,
    container_motion,
    enskog_frequency,
    haff_temperature,
    haff_temperature_collisions,
    haff_time,
    henderson_z,
    locked_onset,
    nonlocked_multiplier,
    nonlocked_takeoff_phase,
    open_plate_thresholds,
    orbit_period,
    period_doubling_threshold,
    simulate_ball,
    sonine_a2,
    square_box_side,
    takeoff_phase,
    unlock_threshold,
    wall_collision,
)

D = 0.8e-3          # paper diameter [m]
G = 9.81            # [m/s^2]
F = 70.0            # [Hz]
H_FREE = 13 * D     # one particle in the paper's L_z = 14 d container [m]


# ----------------------------------------------------------------------------- §4.2 closed forms
def test_open_plate_thresholds_match_physics_md():
    # docs/model.md and the §4.2 table, 4 decimals.
    expected = [3.2969, 3.7242, 4.6033, 6.3623, 6.5938, 7.7897, 9.4777, 9.6346]
    np.testing.assert_allclose(open_plate_thresholds(3)[:8], expected, atol=5e-5)
    table = {  # k: (Gamma_k^lo, unlock, period doubling)
        1: (1.0, 3.2969, 3.7242), 2: (4.6033, 6.3623, 6.5938), 3: (7.7897, 9.4777, 9.6346),
        4: (10.9499, 12.6061, 12.7245), 5: (14.1017, 15.7398, 15.8348)}
    for k, (lo, unlock, pd) in table.items():
        assert locked_onset(k) == pytest.approx(lo, abs=5e-5)
        assert unlock_threshold(k) == pytest.approx(unlock, abs=5e-5)
        assert period_doubling_threshold(k) == pytest.approx(pd, abs=5e-5)
        # The onset solves its defining equation to round-off.
        g_lo = locked_onset(k)
        assert 2 * math.sqrt(g_lo**2 - 1) == pytest.approx(
            (2 * k - 1) * math.pi - 2 * math.asin(1 / g_lo), abs=1e-12)


def test_nonlocked_orbit_multiplier_is_minus_one_at_period_doubling():
    for k in (1, 2, 3):
        assert nonlocked_multiplier(period_doubling_threshold(k), k) == pytest.approx(-1, abs=1e-12)
    assert math.degrees(nonlocked_takeoff_phase(3.5, 1)) == pytest.approx(26.156, abs=5e-4)


def test_takeoff_phase_closed_form_and_error():
    assert math.degrees(takeoff_phase(1.5)) == pytest.approx(41.810, abs=5e-4)
    assert takeoff_phase(1.0) == pytest.approx(math.pi / 2)
    with pytest.raises(ValueError, match="gamma"):
        takeoff_phase(0.5)


# ------------------------------------------------------------------------ V5: take-off, flights
V5_TABLE = [  # Gamma, take-off [deg], flight [T], landing [deg], impact speed [v0]  (§4.2)
    (1.5, 41.810, 0.56758, 246.139, 1.228),
    (2.5, 23.578, 0.85731, 332.210, 2.123),
    (5.5, 10.476, 1.85149, 317.014, 1.863),
    (8.5, 6.756, 2.82909, 305.228, 1.675),
    (11.8, 4.861, 3.86360, 315.759, 1.777),
]


@pytest.mark.parametrize("gamma, phase, flight, landing, speed", V5_TABLE)
def test_v5_locked_orbits_open_plate(gamma, phase, flight, landing, speed):
    res = simulate_ball(F, gamma, lid=False, n_cycles=10)
    bottom = res.takeoff_wall == "bottom"
    assert np.all(res.takeoff_kind[bottom] == "release")
    assert res.takeoff_phase[0] == pytest.approx(phase, abs=5e-4)
    assert res.takeoff_phase[0] == pytest.approx(math.degrees(math.asin(1 / gamma)), abs=1e-12)
    ft = res.flight_time[np.isfinite(res.flight_time)] * F
    np.testing.assert_allclose(ft, flight, atol=5e-6)
    assert res.impact_phase[0] == pytest.approx(landing, abs=5e-4)
    assert res.impact_speed[0] / res.peak_velocity == pytest.approx(speed, abs=5e-4)
    # Locked: every flight is identical (the orbit restarts from rest each period).
    assert np.ptp(ft) < 1e-9
    assert np.all(res.stuck)


@pytest.mark.parametrize("gamma", [1.5, 5.5, 11.8])
def test_flight_root_accuracy_against_long_double_newton(gamma):
    """The impact time is the landing root to ~1e-13 rad (independent 80-bit Newton solve)."""
    if np.finfo(np.longdouble).eps > 1e-18:
        pytest.skip("no extended precision long double on this platform")
    res = simulate_ball(F, gamma, lid=False, n_cycles=5)
    omega = 2 * math.pi * F
    s_ours = (res.impact_time[0] - res.takeoff_time[0]) * omega
    ld = np.longdouble
    g = ld(gamma)
    phi0 = np.arcsin(ld(1) / g)
    u0 = g * np.cos(phi0)
    s = ld(s_ours)
    for _ in range(6):  # 1 + U0 s - s^2/2 = Gamma sin(phi0 + s)
        f = ld(1) + u0 * s - s * s / 2 - g * np.sin(phi0 + s)
        s -= f / (u0 - s - g * np.cos(phi0 + s))
    assert abs(float(s) - s_ours) < 1e-12
    # The impact velocity relative to the plate then follows to the same order.
    u_rel = float((u0 - s) - g * np.cos(phi0 + s)) * G / omega
    assert res.impact_speed[0] == pytest.approx(abs(u_rel), abs=1e-13)


# ----------------------------------------------------------------------------- V5b: periodicities
V5B_TABLE = [(2.5, (1, 1)), (3.5, (1, 1)), (4.2, (2, 2)), (5.5, (2, 1)), (7.0, (4, 2)),
             (8.5, (3, 1)), (9.55, (3, 1)), (11.8, (4, 1))]


@pytest.mark.parametrize("gamma, pk", V5B_TABLE)
def test_v5b_open_plate_periodicity(gamma, pk):
    orbit = orbit_period(F, gamma, lid=False, n_transient=100)
    assert orbit.pk == pk
    assert not orbit.lid_contact


@pytest.mark.parametrize("gamma, pk", [(3.70, (1, 1)), (3.75, (2, 2))])
def test_v5b_period_doubling_edge_at_sqrt_pi2_plus_4(gamma, pk):
    # Either side of sqrt(pi^2 + 4) = 3.7242 the multiplier is near -1, so convergence to 1e-7
    # needs ~1000 cycles rather than the 100 used above (docs/single_particle.md scan: 3.70 -> 1(1),
    # 3.75 -> 2(2)).
    assert orbit_period(F, gamma, lid=False, n_transient=1500).pk == pk


@pytest.mark.parametrize("gamma, k", [(3.5, 1), (9.55, 3)])
def test_v5b_nonlocked_orbits_take_off_at_arccos(gamma, k):
    orbit = orbit_period(F, gamma, lid=False, n_transient=100)
    expected = math.degrees(math.acos(k * math.pi / gamma))   # 26.156 and 9.289 deg
    assert orbit.takeoff_phases[0] == pytest.approx({3.5: 26.156, 9.55: 9.289}[gamma], abs=5e-4)
    # Converged to the orbit (multiplier ~ -0.54 per period) and its flight is exactly k T.
    assert orbit.takeoff_phases[0] == pytest.approx(expected, abs=1e-6)
    np.testing.assert_allclose(orbit.flight_times, k, atol=1e-8)


def test_v5b_gamma_4p2_two_flights():
    orbit = orbit_period(F, 4.2, lid=False, n_transient=100)
    phases = np.sort(orbit.takeoff_phases)
    np.testing.assert_allclose(phases, [13.774, 73.803], atol=5e-4)
    # docs/model.md lists 1.1667 T and 0.8333 T: these are take-off-to-take-off intervals. The
    # second flight lands at ~341 deg after 0.7420 T and sticks until arcsin(1/Gamma) = 13.774.
    res = orbit.result
    bottom = res.takeoff_wall == "bottom"
    intervals = np.diff(res.takeoff_time[bottom])[-2:] * F
    np.testing.assert_allclose(np.sort(intervals), [0.8333, 1.1667], atol=5e-5)
    assert np.min(orbit.flight_times) == pytest.approx(0.7420, abs=5e-5)


@pytest.mark.parametrize("gamma", [4.2, 8.5])
def test_v5b_attractor_independent_of_initial_condition(gamma):
    expected = orbit_period(F, gamma, lid=False).pk
    rng = np.random.default_rng(7)
    for _ in range(2):
        z0 = 0.5 * D + rng.uniform(0.0, 5e-3)
        v0 = rng.uniform(-0.3, 0.3)
        assert orbit_period(F, gamma, lid=False, z0=z0, v0=v0).pk == expected


# ----------------------------------------------------------------------------- V6: with the lid
@pytest.mark.parametrize("frequency, gamma, pk", [(70.0, 21.0, (4, 1)), (70.0, 26.0, (3, 1)),
                                                  (70.0, 30.0, (3, 2)), (70.0, 42.0, (2, 1)),
                                                  (50.0, 35.0, (1, 1))])
def test_v6_lid_periodicity(frequency, gamma, pk):
    orbit = orbit_period(frequency, gamma, free_height=H_FREE)
    assert orbit.pk == pk
    assert orbit.lid_contact  # every listed orbit touches the lid (4L, 3L, 2L, 1L bands)


@pytest.mark.parametrize("frequency, below, above", [(70.0, 19.25, 19.5), (50.0, 13.5, 13.75),
                                                     (100.0, 27.75, 28.0)])
def test_v6_first_lid_contact(frequency, below, above):
    # docs/single_particle.md (N = 1, h = 13 d): first lid contact in (below, above].
    lo = orbit_period(frequency, below, free_height=H_FREE)
    hi = orbit_period(frequency, above, free_height=H_FREE)
    assert not lo.lid_contact and lo.first_lid_time is None
    assert hi.lid_contact


def test_v6_riding_the_lid_until_sin_drops_below_one_over_gamma():
    # At Gamma = 30 the particle lands on the lid inside the riding window and is released at
    # pi - arcsin(1/Gamma) (docs/single_particle.md).
    res = orbit_period(F, 30.0, free_height=H_FREE).result
    lid_stuck = (res.impact_wall == "lid") & res.stuck
    assert lid_stuck.any()
    assert np.all(np.sin(np.radians(res.impact_phase[lid_stuck])) >= 1 / 30)
    released = (res.takeoff_wall == "lid") & (res.takeoff_kind == "release")
    np.testing.assert_allclose(res.takeoff_phase[released],
                               180.0 - math.degrees(math.asin(1 / 30)), atol=1e-9)
    # The lid contact position is L_z - d/2 above the plate.
    t = res.impact_time[lid_stuck][:3]
    z_w, _ = container_motion(t, F, 30.0)
    np.testing.assert_allclose(res.position(t), z_w + 14 * D - 0.5 * D, atol=1e-15)


# ----------------------------------------------------------------------------- V4: static floor
@pytest.mark.parametrize("e", [0.8, 1.0])
def test_v4_static_floor_apex_heights(e):
    h0 = 10 * D
    res = simulate_ball(F, 0.0, lid=False, law=ConstantRestitution(e), z0=0.5 * D + h0, v0=0.0,
                        t_end=0.5)
    n = min(8, len(res.impact_time))
    k = np.arange(1, n + 1)
    v = res.velocity_after[:n]
    apex_t = res.impact_time[:n] + v / G
    heights = res.position(apex_t) - 0.5 * D
    np.testing.assert_allclose(heights, e ** (2 * k) * h0, rtol=1e-12)
    # Exact impact times: first fall sqrt(2 h0/g), then flights 2 v_k/g.
    v1 = math.sqrt(2 * G * h0)
    t_exact = math.sqrt(2 * h0 / G) + np.concatenate(([0.0], np.cumsum(2 * v1 * e ** k[:-1] / G)))
    np.testing.assert_allclose(res.impact_time[:n], t_exact, rtol=1e-13)
    if e == 1.0:
        energy = 0.5 * res.velocity_after**2   # per unit mass, at the floor
        np.testing.assert_allclose(energy, G * h0, rtol=1e-13)


def test_dry_ball_comes_to_rest_with_rest_cutoff_converging():
    """e = 1 - kappa v^(1/5): infinitely many bounces in finite time, cut off at v_rest."""
    law = DryRestitution(0.1)
    rest_times = []
    for v_rest in (1e-5, 1e-6, 1e-7):
        res = simulate_ball(F, 0.0, lid=False, law=law, z0=0.5 * D + 10 * D, v0=0.0, t_end=3.0,
                            v_rest=v_rest)
        assert res.final_mode == "bottom"
        assert res.restitution[-1] == 0.0 and res.impact_speed[-1] < v_rest
        rebounds = res.restitution > 0
        np.testing.assert_allclose(res.restitution[rebounds],
                                   law.coefficient(res.impact_speed[rebounds], diameter=D,
                                                   density=2500.0), rtol=1e-14)
        rest_times.append(res.impact_time[-1])
    # The flight times are summable, so the rest time converges as v_rest -> 0 (measured:
    # 1.166080, 1.166291, 1.166325 s).
    assert abs(rest_times[2] - rest_times[1]) < 1e-4
    assert abs(rest_times[2] - rest_times[1]) < abs(rest_times[1] - rest_times[0])


@pytest.mark.parametrize("law", [WetRestitution(), DryRestitution()])
def test_any_law_on_vibrated_container(law):
    res = simulate_ball(F, 30.0, law=law, n_cycles=20)
    assert len(res.impact_time) > 10
    e_law = law.coefficient(res.impact_speed, diameter=D, density=2500.0)
    expected = np.where(res.impact_speed < 1e-6, 0.0, e_law)
    np.testing.assert_allclose(res.restitution, expected, rtol=1e-14)
    # u_n' = -e u_n relative to the moving wall.
    _, w = container_motion(res.impact_time, F, 30.0)
    np.testing.assert_allclose(res.velocity_after - w, -res.restitution * (res.velocity_before - w),
                               atol=1e-12)
    # The trajectory stays inside the container and is continuous.
    t = np.linspace(0.0, res.t_end, 20001)
    z_w, _ = container_motion(t, F, 30.0)
    rel = res.position(t) - z_w
    assert rel.min() >= 0.5 * D - 1e-12 and rel.max() <= 13.5 * D + 1e-12


def test_period_three_orbit_gives_f_over_3_spectral_peak():
    # Sampled 50 times per cycle, like the engine's frames (paper, Methods).
    n_cycles, m = 60, 50
    res = simulate_ball(F, 8.5, lid=False, n_cycles=n_cycles)
    t = np.arange(n_cycles * m) / (m * F)
    z = res.position(t)
    power = np.abs(np.fft.rfft(z - z.mean())) ** 2
    freqs = np.fft.rfftfreq(len(z), d=1 / (m * F))
    assert freqs[np.argmax(power)] == pytest.approx(F / 3, abs=1e-9)
    # A period-3 signal has power only at multiples of f/3.
    off = np.abs(freqs / (F / 3) - np.round(freqs / (F / 3))) > 1e-6
    assert power[off].max() < 1e-20 * power.max()


def test_simulate_ball_input_errors():
    with pytest.raises(ValueError, match="exactly one"):
        simulate_ball(F, 2.0)
    with pytest.raises(ValueError, match="outside"):
        simulate_ball(F, 2.0, n_cycles=1, z0=1.0)
    with pytest.raises(ValueError, match="height"):
        simulate_ball(F, 2.0, n_cycles=1, height=0.5 * D)


# ----------------------------------------------------------------------------- V3: binary operator
def _random_pairs(rng, n):
    r_i = rng.normal(size=(n, 2))
    r_j = rng.normal(size=(n, 2))
    v_i = rng.normal(size=(n, 2))
    v_j = rng.normal(size=(n, 2))
    m_i = rng.uniform(0.1, 10.0, n)
    m_j = rng.uniform(0.1, 10.0, n)
    e_n = rng.uniform(0.0, 1.0, n)
    e_t = rng.uniform(0.0, 1.0, n)
    return r_i, r_j, v_i, v_j, m_i, m_j, e_n, e_t


def test_v3_binary_operator_identities():
    rng = np.random.default_rng(2024)
    r_i, r_j, v_i, v_j, m_i, m_j, e_n, e_t = _random_pairs(rng, 2000)
    _, u_n, g_t = contact_frame(r_i, r_j, v_i, v_j)
    vi2, vj2 = binary_collision(r_i, r_j, v_i, v_j, m_i, m_j, e_n, e_t, only_approaching=False)
    p0 = m_i[:, None] * v_i + m_j[:, None] * v_j
    p1 = m_i[:, None] * vi2 + m_j[:, None] * vj2
    scale = np.abs(m_i[:, None] * v_i) + np.abs(m_j[:, None] * v_j)
    assert np.max(np.abs(p1 - p0) / scale) < 1e-12
    _, u_n2, g_t2 = contact_frame(r_i, r_j, vi2, vj2)
    np.testing.assert_allclose(u_n2, -e_n * u_n, atol=1e-12 * np.abs(u_n).max())
    np.testing.assert_allclose(g_t2, e_t[:, None] * g_t, atol=1e-12 * np.abs(g_t).max())
    ke = 0.5 * (m_i * np.sum(v_i**2, 1) + m_j * np.sum(v_j**2, 1))
    ke2 = 0.5 * (m_i * np.sum(vi2**2, 1) + m_j * np.sum(vj2**2, 1))
    de = collision_energy_change(m_i, m_j, u_n, g_t, e_n, e_t)
    assert np.max(np.abs((ke2 - ke) - de) / ke) < 1e-12


def test_v3_only_approaching_pairs_change_and_special_cases():
    rng = np.random.default_rng(5)
    r_i, r_j, v_i, v_j, m_i, m_j, e_n, e_t = _random_pairs(rng, 500)
    _, u_n, _ = contact_frame(r_i, r_j, v_i, v_j)
    vi2, vj2 = binary_collision(r_i, r_j, v_i, v_j, m_i, m_j, e_n, e_t)
    receding = u_n >= 0
    assert receding.any() and (~receding).any()
    np.testing.assert_array_equal(vi2[receding], v_i[receding])
    np.testing.assert_array_equal(vj2[receding], v_j[receding])
    # Equal masses, head-on, elastic: the velocities are exchanged.
    a, b = binary_collision([0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [-0.5, 0.0])
    np.testing.assert_allclose(a, [-0.5, 0.0], atol=1e-15)
    np.testing.assert_allclose(b, [1.0, 0.0], atol=1e-15)


def test_v3_law_evaluated_at_normal_speed():
    law = WetRestitution()
    # |u_n| = 0.5 m/s along x plus a tangential 0.3 m/s that must not enter e_n.
    vi2, vj2 = binary_collision([0.0, 0.0], [D, 0.0], [0.5, 0.3], [0.0, 0.0], e_n=law,
                                diameter=D, density=2500.0)
    assert vi2[0] - vj2[0] == pytest.approx(-0.5 * 0.5824, abs=5e-5)  # e_wet(0.5) = 0.5824
    assert vi2[1] - vj2[1] == pytest.approx(0.3, abs=1e-15)


def test_wall_operator_moving_bottom_and_lid():
    rng = np.random.default_rng(11)
    v = rng.normal(size=(300, 2))
    w = np.column_stack([np.zeros(300), rng.normal(size=300)])
    e_n = rng.uniform(0, 1, 300)
    e_t = rng.uniform(0, 1, 300)
    for normal in ([0.0, 1.0], [0.0, -1.0]):
        nz = normal[1]
        v2 = wall_collision(v, w, normal, e_n, e_t)
        u_n = (v[:, 1] - w[:, 1]) * nz
        hit = u_n < 0
        np.testing.assert_allclose(((v2[:, 1] - w[:, 1]) * nz)[hit], -e_n[hit] * u_n[hit],
                                   atol=1e-14)
        np.testing.assert_allclose(v2[hit, 0], e_t[hit] * v[hit, 0], atol=1e-15)
        np.testing.assert_array_equal(v2[~hit], v[~hit])


def test_contact_time_quadratic():
    rng = np.random.default_rng(3)
    n, d = 5000, 1.0
    dr = rng.uniform(-3, 3, size=(n, 2))
    dv = rng.normal(size=(n, 2))
    t = contact_time(dr, dv, d)
    finite = np.isfinite(t)
    dist = np.linalg.norm(dr + dv * t[:, None], axis=1)
    np.testing.assert_allclose(dist[finite], d, rtol=1e-12)
    apart = np.linalg.norm(dr, axis=1) > d
    assert np.all(t[finite & apart] >= 0) and np.all(t[finite & ~apart] <= 0)
    # Receding pairs and misses never touch.
    approaching = np.sum(dr * dv, 1) < 0
    assert np.all(np.isinf(t[apart & ~approaching]))
    # Consistency with a brute-force scan of the straight paths.
    i = np.nonzero(apart & approaching)[0][:50]
    ts = np.linspace(0, 20, 200001)
    for j in i:
        path = np.linalg.norm(dr[j] + dv[j] * ts[:, None], axis=1)
        touched = np.nonzero(path <= d)[0]
        if touched.size:
            assert t[j] == pytest.approx(ts[touched[0]], abs=2e-4)
        else:
            assert np.isinf(t[j]) or t[j] > 20
    # A grazing miss, and a tiny gap that would cancel in the textbook formula.
    assert np.isinf(contact_time([0.0, 2.0], [1.0, 0.0], 1.0))
    gap = 1e-10
    assert contact_time([-(1 + gap), 0.0], [1.0, 0.0], 1.0) == pytest.approx(gap, rel=1e-5)


# ----------------------------------------------------------------------------- §5 kinetic theory
@pytest.mark.parametrize("eta, g, z", [(0.1, 1.1806, 1.2361), (0.3, 1.7730, 2.0638),
                                       (0.5, 3.1250, 4.1250), (0.6, 4.6094, 6.5312)])
def test_henderson_contact_value(eta, g, z):
    assert contact_value(eta) == pytest.approx(g, abs=5e-5)
    assert henderson_z(eta) == pytest.approx(z, abs=5e-5)
    assert henderson_z(eta) == pytest.approx(1 + 2 * eta * contact_value(eta), rel=1e-14)


def test_worked_si_example():
    side = square_box_side(1024, D, 0.2)
    assert side == pytest.approx(50.73e-3, abs=5e-6)
    assert side / D == pytest.approx(63.4, abs=0.05)
    n = 1024 / side**2
    assert n == pytest.approx(3.979e5, rel=2e-4)
    assert contact_value(0.2) == pytest.approx(1.4258, abs=5e-5)
    assert henderson_z(0.2) == pytest.approx(1.5703, abs=5e-5)
    assert enskog_frequency(n, D, 0.01) == pytest.approx(160.9, abs=0.05)
    assert haff_time(0.9, n, D, 0.01) == pytest.approx(0.1309, abs=5e-5)
    assert haff_time(0.95, n, D, 0.01) == pytest.approx(0.2550, abs=5e-5)


def test_haff_forms_are_consistent():
    # C(t) = int omega_E(T(t)) dt = omega_E0 tau0 ln(1 + t/tau0), so the collision-count form
    # exp(-(1 - e^2) C/2) equals (1 + t/tau0)^-2 exactly.
    n, e, t0 = 3.979e5, 0.9, 0.01
    tau0 = haff_time(e, n, D, t0)
    t = np.linspace(0, 5 * tau0, 11)
    c = enskog_frequency(n, D, t0) * tau0 * np.log1p(t / tau0)
    np.testing.assert_allclose(haff_temperature_collisions(c, t0, e), haff_temperature(t, t0, tau0),
                               rtol=1e-13)
    assert haff_temperature(tau0, t0, tau0) == pytest.approx(t0 / 4)
    assert sonine_a2(0.9) == pytest.approx(-0.027, abs=5e-4)
    assert sonine_a2(0.95) == pytest.approx(-0.019, abs=5e-4)


def test_rough_sphere_collision_in_3d_keeps_momentum_and_the_contact_angular_momentum():
    from taichi_grains.reference import rough_pair_collision_3d

    rng = np.random.default_rng(5)
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    v_i, v_j, w_i, w_j = (rng.normal(size=(200, 3)) for _ in range(4))
    q, a = 0.4, 1.0
    out = rough_pair_collision_3d(n, v_i, v_j, w_i, w_j, a, 1.0, 1e6, 1.0, q)
    np.testing.assert_allclose(out[0] + out[1], v_i + v_j, atol=1e-12)

    def ang(vi, vj, wi, wj):  # about the contact point, per mass
        return np.cross(a * n, vi) + np.cross(-a * n, vj) + q * a * a * (wi + wj)

    np.testing.assert_allclose(ang(*out), ang(v_i, v_j, w_i, w_j), atol=1e-12)

    def energy(vi, vj, wi, wj):
        return 0.5 * np.sum(vi**2 + vj**2, 1) + 0.5 * q * a * a * np.sum(wi**2 + wj**2, 1)

    # beta = 1, e_n = 1: every impact keeps the energy.
    np.testing.assert_allclose(energy(*out), energy(v_i, v_j, w_i, w_j), rtol=1e-12)


@pytest.mark.parametrize("beta0", [0.0, 1.0])
def test_3d_spin_ratio_by_sampling_equals_the_kinetic_theory_closed_form(beta0):
    """Two independent references for the rough 3D gas: binary collisions sampled (NumPy) and
    the closed form of the homogeneous cooling state; beta = 1 is equipartition, R = 1."""
    from taichi_grains.reference import cooling_spin_ratio_3d, rough_gas_spin_ratio_3d

    closed = rough_gas_spin_ratio_3d(beta0)
    assert cooling_spin_ratio_3d(beta0, n_samples=1_000_000) == pytest.approx(closed, rel=0.006)
    if beta0 == 1.0:
        assert closed == pytest.approx(1.0, rel=1e-12)
