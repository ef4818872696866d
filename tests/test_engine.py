"""The Taichi engine against closed forms, conservation laws and an independent NumPy replay."""

import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import D, gas_config, periodic_distances
from scipy.spatial import cKDTree

import taichi_grains as tg


def numpy_pair_operator(v1, v2, n, e, e_t):
    """PHYSICS.md §2.1 for equal masses: returns the post-impact velocities."""
    g = v1 - v2
    un = g @ n
    gt = g - un * n
    j = 0.5 * ((1 + e) * un * n + (1 - e_t) * gt)
    return v1 - j, v2 + j


def replay_two_disks(c, pos, vel, n_steps):
    """Independent NumPy replay of the engine step for two free disks (no gravity, no walls)."""
    x, v = pos.copy(), vel.copy()
    dt, d = c.time_step, c.diameter
    e, e_t = c.restitution.e, c.tangential_restitution
    hits = []
    for _ in range(n_steps):
        x = x + v * dt
        x[:, 0] = np.mod(x[:, 0], c.width)
        dr = x[0] - x[1]
        dr[0] -= c.width * round(dr[0] / c.width)
        dist = math.hypot(*dr)
        if dist < d:
            n = dr / dist
            g = v[0] - v[1]
            if g @ n < 0:
                v0, v1 = numpy_pair_operator(v[0], v[1], n, e, e_t)
                hits.append((n, v.copy(), np.array([v0, v1])))
                # back-off to the time of contact along the pre-impact path (PHYSICS.md §6.2)
                a, b, cc = g @ g, dr @ g, dist**2 - d * d
                tau = min(max((b + math.sqrt(b * b - a * cc)) / a, 0.0), dt)
                jv = v[0] - v0
                x[0] -= jv * tau
                x[1] += jv * tau
                v = np.array([v0, v1])
                dr = dr - 2 * jv * tau
                dist = math.hypot(*dr)
            if dist < d:  # residual overlap: half each along the line of centres
                s = 0.5 * (d - dist) * dr / dist
                x[0] += s
                x[1] -= s
            x[:, 0] = np.mod(x[:, 0], c.width)
    return x, v, hits


@pytest.mark.parametrize("e,e_t", [(1.0, 1.0), (0.6, 0.8), (0.0, 0.5)])
def test_binary_collision_matches_numpy_and_algebra(e, e_t):
    c = gas_config(restitution=tg.ConstantRestitution(e), tangential_restitution=e_t)
    pos = np.array([[5 * D, 7 * D], [5 * D + 1.0005 * D * 0.8, 7 * D + 1.0005 * D * 0.6]])
    vel = np.array([[0.3, 0.1], [-0.2, 0.25]])
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    steps = traj.metadata["steps"]
    x_ref, v_ref, hits = replay_two_disks(c, pos, vel, steps)
    assert len(hits) == 1 and traj.metadata["counters"]["pair_collisions"] == 1
    # Same operations in the same order in f64: agreement to round-off.
    np.testing.assert_allclose(traj.final_velocity, v_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(traj.final_position, x_ref, rtol=1e-12, atol=1e-15)
    n, before, after = hits[0]
    np.testing.assert_allclose(after.sum(0), before.sum(0), atol=1e-15)  # momentum
    g0, g1 = before[0] - before[1], after[0] - after[1]
    assert g1 @ n == pytest.approx(-e * (g0 @ n), abs=1e-15)
    np.testing.assert_allclose(g1 - (g1 @ n) * n, e_t * (g0 - (g0 @ n) * n), atol=1e-15)
    # Energy loss (PHYSICS.md §2.1) matches the engine's ledger.
    gt0 = g0 - (g0 @ n) * n
    de = -0.25 * ((1 - e * e) * (g0 @ n) ** 2 + (1 - e_t * e_t) * (gt0 @ gt0))
    assert traj.metadata["counters"]["pair_energy"] == pytest.approx(de, rel=1e-12, abs=1e-18)


def test_collision_across_periodic_seam():
    c = gas_config()
    pos = np.array([[0.2 * D, 7 * D], [c.width - 0.81 * D, 7 * D]])
    vel = np.array([[-0.5, 0.0], [0.5, 0.0]])
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    # Head-on elastic impact of equal masses across x = 0: the velocities swap.
    np.testing.assert_allclose(traj.final_velocity, vel[::-1], atol=1e-14)
    assert traj.metadata["counters"]["pair_collisions"] == 1
    assert np.all((traj.position[..., 0] >= 0) & (traj.position[..., 0] < c.width))


def test_moving_wall_impact_matches_numpy_replay():
    """A ball dropped on a plate vibrating at Gamma = 5: impacts use the velocity relative to the
    wall (PHYSICS.md §2.2), replayed step by step in NumPy."""
    c = tg.SimulationConfig(n_particles=1, width=20 * D, height=14 * D, gamma=5.0, frequency=70.0,
                            restitution=tg.ConstantRestitution(0.5), tangential_restitution=0.7,
                            frames_per_cycle=100, duration=0.1, rest_velocity=0.0)
    pos, vel = np.array([[7 * D, 4 * D]]), np.array([[0.05, 0.0]])
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    dt, r, g, e, e_t = c.time_step, c.radius, c.gravity, 0.5, 0.7
    A, w = c.amplitude, c.angular_frequency
    x, z, vx, vz = pos[0, 0], pos[0, 1], vel[0, 0], vel[0, 1]
    impacts = 0
    for k in range(1, traj.metadata["steps"] + 1):
        x = (x + vx * dt) % c.width
        z = z + vz * dt - 0.5 * g * dt * dt
        vz = vz - g * dt
        t = k * dt
        zw, vw = A * math.sin(w * t), A * w * math.cos(w * t)
        for contact, sign in ((zw + r, 1.0), (zw + c.height - r, -1.0)):
            pen = sign * (contact - z)
            if pen > 0:
                un = sign * (vz - vw)
                if un < 0:
                    # back-off along the parabolic relative path (gravity and wall acceleration)
                    acc = sign * (-g + w * w * zw)
                    disc = un * un + 2 * acc * pen
                    tau = 2 * pen / (-un + math.sqrt(disc)) if disc >= 0 else pen / -un
                    tau = min(tau, dt)
                    u_c = min(un - acc * tau, 0.0)
                    u_end = -e * u_c + acc * tau
                    gap = -e * u_c * tau + 0.5 * acc * tau * tau
                    if gap < 0:
                        gap, u_end = 0.0, max(u_end, 0.0)
                    vz, z = vw + sign * u_end, contact + sign * gap
                    x = (x + (e_t * vx - vx) * tau) % c.width
                    vx = e_t * vx
                    impacts += 1
                    # the rebound is -e times the impact velocity relative to the moving wall
                    assert sign * (vz - vw) == pytest.approx(-e * u_c + acc * tau, rel=1e-12)
                if sign * (z - contact) < 0:
                    z = contact
    assert impacts >= 3
    assert traj.metadata["counters"]["wall_collisions"] == impacts
    np.testing.assert_allclose(traj.final_position[0], [x, z], rtol=1e-11)
    np.testing.assert_allclose(traj.final_velocity[0], [vx, vz], rtol=1e-11, atol=1e-14)


def test_neighbour_list_matches_brute_force():
    from taichi_grains import driver
    from taichi_grains.engine import BatchEngine
    from taichi_grains.engine.batch import SKIN
    from taichi_grains.placement import initial_state

    tg.init()
    c = tg.SimulationConfig(duration=0.02, restitution=tg.DryRestitution())
    pos, vel = initial_state(c)
    eng = BatchEngine(1, c.n_particles, diameter=c.diameter, width=c.width, height=c.height,
                      periodic_z=False, precision="f64", chunk_frames=8)
    eng.load([driver._system_parameters(c, pos, vel)])
    eng.advance(8)
    state, _, _ = eng.state()
    pairs = eng.neighbour_pairs(0)
    eng.free()
    dist = periodic_distances(state[0], c.width)
    i, j = np.nonzero(np.triu(dist < (1 + SKIN) * c.diameter, k=1))
    brute = {(a, b) for a, b in zip(i.tolist(), j.tolist())}
    listed = {tuple(sorted(p)) for p in pairs.tolist()}
    assert len(listed) == len(pairs)  # no pair listed twice
    assert listed == brute


@pytest.mark.parametrize("law", [tg.WetRestitution(), tg.DryRestitution()])
def test_verlet_list_between_builds_misses_no_contact(law):
    """Frame by frame through a fall and a plate impact: every pair closer than d is listed.

    Between builds the list is only as good as the rebuild criterion (two largest deviations
    from the predicted mean displacement, PHYSICS.md §6.3); a missed contact would show as an
    unlisted pair closer than d.
    """
    from taichi_grains import driver
    from taichi_grains.engine import BatchEngine
    from taichi_grains.placement import initial_state

    tg.init()
    c = tg.SimulationConfig(duration=0.06, restitution=law)
    pos, vel = initial_state(c)
    eng = BatchEngine(1, c.n_particles, diameter=c.diameter, width=c.width, height=c.height,
                      periodic_z=False, precision="f64", chunk_frames=1)
    eng.load([driver._system_parameters(c, pos, vel)])
    for _ in range(c.n_frames):
        eng.advance(1)
        state, _, _ = eng.state()
        listed = {tuple(sorted(p)) for p in eng.current_pairs(0).tolist()}
        dist = periodic_distances(state[0], c.width)
        i, j = np.nonzero(np.triu(dist < (1 - 1e-9) * c.diameter, k=1))
        close = set(zip(i.tolist(), j.tolist()))
        assert close <= listed, f"unlisted contacts: {sorted(close - listed)[:5]}"
    counters = eng.counter_values()[0]
    eng.free()
    # Enough impacts and rebuilds for the check to bite (a rebuild threshold of 3 x the skin
    # fails it, dry and wet).
    assert counters["pair_collisions"] > 1000 and counters["list_rebuilds"] > 10


@pytest.mark.parametrize("gamma,phase_deg", [(2.5, 23.578), (5.5, 10.476), (8.5, 6.756)])
def test_single_particle_takes_off_at_arcsin_inverse_gamma(gamma, phase_deg):
    """e = 0: the ball rides the plate and leaves when sin(wt) rises through 1/Gamma (V5)."""
    f = 70.0
    c = tg.SimulationConfig(n_particles=1, width=20 * D, height=0.5, gamma=gamma, frequency=f,
                            restitution=tg.ConstantRestitution(0.0), frames_per_cycle=3600,
                            duration=12 / f)
    assert math.degrees(math.asin(1 / gamma)) == pytest.approx(phase_deg, abs=1e-3)
    traj = tg.simulate(c, initial_state=tg.InitialState(np.array([[5 * D, c.radius]])),
                       record_dtype=np.float64)
    gap = traj.position[:, 0, 1] - traj.container_z - c.radius
    # On the plate the wall clamp sets z = z_w + r exactly; after take-off the gap grows only
    # like (t - t0)^3 (zero relative acceleration at take-off), ~1e-12 m one step later.
    on_plate = gap < 1e-14
    leave = np.nonzero(on_plate[:-1] & ~on_plate[1:])[0]
    phases = np.degrees(np.mod(2 * np.pi * f * traj.time[leave], 2 * np.pi))
    phases = phases[traj.time[leave] > 2 / f]  # skip the first landing
    assert len(phases) >= 2
    # O(omega dt) accuracy: 0.25 deg at dt = 1e-5 s (PHYSICS.md §6.6); the frames add 0.1 deg.
    np.testing.assert_allclose(phases, phase_deg, atol=0.5)


def test_elastic_gas_keeps_energy_and_momentum_to_round_off():
    rng = np.random.default_rng(3)
    c0 = gas_config(n_particles=150, duration=0.05, frames_per_cycle=50)
    pos, _ = tg.placement.initial_state(c0)
    vel = rng.normal(0.0, 0.5, (c0.n_particles, 2))
    traj = tg.simulate(c0, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    ke = traj.kinetic_energy()
    assert traj.metadata["counters"]["pair_collisions"] > 1000
    assert traj.metadata["counters"]["wall_collisions"] > 100
    # e = 1 impulses and the reflecting back-off conserve kinetic energy exactly up to f64
    # round-off (PHYSICS.md V13: <= 1e-12 per 1e5 steps).
    assert abs(ke[-1] / ke[0] - 1) < 1e-12
    px = traj.velocity[:, :, 0].sum(axis=1)
    assert np.max(np.abs(px - px[0])) < 1e-12 * np.abs(vel[:, 0]).sum()


def test_elastic_layer_under_gravity_keeps_total_energy():
    """Back-off along the exact parabolic path: an elastic gas bouncing on still walls under
    gravity keeps KE + m g z to round-off (a wall clamp gains O(dt) per bounce, PHYSICS.md §6)."""
    c = tg.SimulationConfig(n_particles=40, width=20 * D, height=14 * D, gamma=0.0,
                            restitution=tg.ConstantRestitution(1.0), rest_velocity=0.0,
                            duration=0.3, frames_per_cycle=10)
    pos, _ = tg.placement.initial_state(c)
    vel = np.random.default_rng(1).normal(0.0, 0.2, (c.n_particles, 2))
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    energy = traj.kinetic_energy() / c.mass + c.gravity * (traj.position[..., 1] - c.radius).sum(1)
    assert traj.metadata["counters"]["wall_collisions"] > 200
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-10


def test_horizontal_momentum_conserved_in_vibrated_layer():
    """V10: walls with e_t = 1 exert no horizontal impulse and x is periodic, so sum v_x stays."""
    c = tg.SimulationConfig(duration=0.05, restitution=tg.DryRestitution())
    traj = tg.simulate(c, record_dtype=np.float64)
    px = traj.velocity[:, :, 0].sum(axis=1)
    scale = np.abs(traj.velocity[:, :, 0]).sum(axis=1).max()
    assert scale > 1.0  # the layer is agitated
    assert np.max(np.abs(px)) < 1e-12 * scale


def _bed(law, **changes):
    base = dict(n_particles=700, gamma=0.0, restitution=law, placement="lattice", duration=0.6,
                frames_per_cycle=5)
    base.update(changes)
    return tg.SimulationConfig(**base)


def test_resting_wet_layer_does_not_sink():
    """V8: a 3.5-layer bed at rest; no progressive sinking, overlaps below 1e-3 d.

    The jittered lattice has horizontal gaps of ~0.005 d, so the rows close them and settle by
    ~0.006 d within the first second (measured); after that the bed must stay put.
    """
    traj = tg.simulate(_bed(tg.WetRestitution(), duration=1.5), record_dtype=np.float64)
    zcm = traj.position[:, :, 1].mean(axis=1)
    assert zcm[0] - zcm[-1] < 0.01 * D
    late = traj.time > 1.0
    assert np.ptp(zcm[late]) <= 5e-4 * D
    final = traj.final_position
    tree = cKDTree(np.column_stack([final[:, 0], final[:, 1]]), boxsize=[traj.config.width, 1.0])
    dist, _ = tree.query(final, k=2)
    assert (D - dist[:, 1].min()) <= 1e-3 * D
    assert traj.final_position[:, 1].min() >= traj.config.radius - 1e-12


def test_dry_bed_rests_with_and_without_rest_rule():
    """V9: a dry bed at rest. With one Gauss-Seidel sweep the post-step velocities of a resting
    stack keep a jitter of a few g dt (measured 3.3 g dt rms, the same with e = 0 below v_rest
    and with the plain dry law), set by the sequential resolution of gravity's g dt per step,
    not by the law; it must stay of order g dt and the bed must not sink."""
    runs = [tg.simulate(_bed(tg.DryRestitution(), rest_velocity=v), record_dtype=np.float64)
            for v in (None, 0.0)]
    g_dt = 9.81 * runs[0].config.time_step
    for traj in runs:
        rms = np.sqrt(np.mean(traj.final_velocity**2))
        assert rms < 6 * g_dt
        zcm = traj.position[:, :, 1].mean(axis=1)
        assert zcm[0] - zcm[-1] < 0.01 * D
        assert traj.final_position[:, 1].min() >= traj.config.radius - 1e-12


def test_chunking_does_not_change_the_trajectory(monkeypatch):
    """Launch boundaries (frames per chunk) must not change a single bit."""
    from taichi_grains import driver

    c = tg.SimulationConfig(duration=0.05, restitution=tg.WetRestitution(), seed=3)
    whole = tg.simulate(c)
    monkeypatch.setattr(driver, "CHUNK_BUFFER_BYTES", 7 * c.n_particles * 16)
    chunked = tg.simulate(c)
    assert np.array_equal(whole.position, chunked.position)
    assert np.array_equal(whole.final_velocity, chunked.final_velocity)


def test_a_reused_engine_runs_exactly_like_a_fresh_one(monkeypatch):
    """Engines are kept between runs; ``load`` must reset every bit of state they carry."""
    from taichi_grains import driver

    a = tg.SimulationConfig(duration=0.02, restitution=tg.WetRestitution(), seed=6)
    b = a.replace(gamma=22.0, restitution=tg.DryRestitution(), seed=7, n_sweeps=2)
    driver.clear_engines()
    fresh = tg.simulate(a)
    assert len(driver._engines) == 1
    tg.simulate(b)  # same geometry: runs on the same engine and leaves b's state in it
    assert len(driver._engines) == 1
    reused = tg.simulate(a)
    assert np.array_equal(fresh.position, reused.position)
    assert np.array_equal(fresh.final_velocity, reused.final_velocity)
    assert fresh.metadata["counters"] == reused.metadata["counters"]
    # A full cache drops (and frees) the least recently used engine.
    monkeypatch.setattr(driver, "ENGINE_CACHE_SIZE", 1)
    tg.simulate(a.replace(width=150 * D, n_particles=300))
    assert len(driver._engines) == 1
    again = tg.simulate(a)
    assert np.array_equal(fresh.position, again.position)


def test_a_run_inside_a_stream_consumer_gets_its_own_engine():
    """An engine in use is not handed out again: a run started from inside a consumer of a
    stream of the same geometry must not disturb the outer run, nor be disturbed by it."""
    a = tg.SimulationConfig(duration=0.02, restitution=tg.WetRestitution(), seed=8)
    plain = tg.simulate(a)
    inner, outer = [], np.empty_like(plain.position)

    def consume(k, first, pos, vel):
        outer[first:first + len(pos)] = pos
        if first > 0 and not inner:
            inner.append(tg.simulate(a))

    tg.stream([a], consume)
    assert inner and np.array_equal(inner[0].position, plain.position)
    assert np.array_equal(outer, plain.position)


def test_determinism_and_batching_are_bitwise():
    a = tg.SimulationConfig(duration=0.02, restitution=tg.DryRestitution(), seed=4)
    b = a.replace(gamma=20.0, restitution=tg.WetRestitution(), seed=5)
    one = tg.simulate(a)
    again = tg.simulate(a)
    both = tg.simulate_many([a, b])
    single_b = tg.simulate(b)
    assert np.array_equal(one.position, again.position)
    assert np.array_equal(one.velocity, again.velocity)
    assert np.array_equal(both[0].position, one.position)
    assert np.array_equal(both[1].velocity, single_b.velocity)
    assert not np.array_equal(both[0].position, both[1].position)


@pytest.mark.parametrize("law", [tg.DryRestitution(), tg.WetRestitution()])
def test_no_particle_ever_outside_the_container(law):
    c = tg.SimulationConfig(duration=0.15, restitution=law)
    traj = tg.simulate(c, record_dtype=np.float64)
    zc = traj.position[..., 1] - traj.container_z[:, None]
    assert zc.min() >= c.radius - 1e-12
    assert zc.max() <= c.height - c.radius + 1e-12
    assert np.all((traj.position[..., 0] >= 0) & (traj.position[..., 0] < c.width))
    assert np.all(np.isfinite(traj.velocity))
    # The layer was really driven: it reached the lid region at Gamma = 30.
    assert zc.max() > 0.5 * c.height


def test_overlapping_initial_positions_are_refused():
    c = gas_config()
    with pytest.raises(tg.ConfigError, match="particles 0 and 1 overlap"):
        tg.simulate(c, initial_state=tg.InitialState(np.array([[5 * D, 7 * D], [5.5 * D, 7 * D]])))
    with pytest.raises(tg.ConfigError, match=r"shape \(1, 2\)"):
        tg.simulate(c, initial_state=tg.InitialState(np.array([[5 * D, 7 * D]])))
    with pytest.raises(tg.ConfigError, match="outside the container"):
        tg.simulate(c, initial_state=tg.InitialState(np.array([[5 * D, 7 * D], [9 * D, 0.0]])))


def test_too_many_particles_are_refused():
    with pytest.raises(tg.ConfigError, match="random placement jams"):
        tg.simulate(tg.SimulationConfig(n_particles=2000))
    with pytest.raises(tg.ConfigError, match="at most 2985 particles fit in triangular rows"):
        tg.simulate(tg.SimulationConfig(n_particles=3500, placement="lattice"))


def test_too_fast_particle_stops_with_dt_advice_and_keeps_frames():
    """A particle accelerating past 0.25 d per step stops the run; frames so far are kept."""
    c = tg.SimulationConfig(n_particles=1, width=20 * D, height=2.0, gamma=0.0, frequency=10.0,
                            frames_per_cycle=100, duration=0.2, dt=1e-5,
                            restitution=tg.ConstantRestitution(1.0))
    start = tg.InitialState(np.array([[5 * D, 1.99]]), np.array([[0.0, -19.2]]))
    with pytest.raises(tg.SimulationError) as info:
        tg.simulate(c, initial_state=start)
    message = str(info.value)
    assert "0.25 d in one step" in message and "Use dt <=" in message
    partial = info.value.trajectory
    assert 20 < partial.n_frames < c.n_frames
    assert np.all(np.isfinite(partial.position))


def test_trajectory_save_load_round_trip(tmp_path):
    c = gas_config(n_particles=10, duration=1e-3)
    traj = tg.simulate(c)
    path = tmp_path / "run.npz"
    traj.save(path)
    back = tg.Trajectory.load(path)
    assert back.config == c
    assert np.array_equal(back.position, traj.position)
    assert back.metadata["resolved"]["time_step"] == c.time_step
    assert back.metadata["counters"] == traj.metadata["counters"]


def test_command_line_runs_and_saves(tmp_path):
    out = tmp_path / "cli.npz"
    res = subprocess.run([sys.executable, "-m", "taichi_grains", "simulate", "--n-particles",
                          "50", "--law", "dry", "--duration", "0.01", "--out", str(out),
                          "--no-progress"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "wrote" in res.stdout
    traj = tg.Trajectory.load(out)
    assert traj.n_particles == 50 and isinstance(traj.config.restitution, tg.DryRestitution)
    bad = subprocess.run([sys.executable, "-m", "taichi_grains", "simulate", "--gamma", "-1",
                          "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "SimulationConfig.gamma = -1.0" in bad.stderr
