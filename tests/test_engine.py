"""The Taichi engine against closed forms, conservation laws and the exact references of
``taichi_grains.reference`` (two-body collision, contact time, event-driven ball)."""

import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import D, gas_config, periodic_distances
from scipy.spatial import cKDTree

import taichi_grains as tg


@pytest.mark.parametrize("e,e_t", [(1.0, 1.0), (0.6, 0.8), (0.0, 0.5)])
def test_binary_collision_matches_the_exact_two_body_solution(e, e_t):
    """Two free disks (no gravity, no wall reached) collide once. Independent references, none
    a replay of the kernel: the exact contact time t_c (``reference.contact_time``) and the line
    of centres at the first overlapping step (straight paths r0 + v0 k dt). On the recorded
    velocities: momentum is conserved exactly, u_n' = -e u_n and g_t' = e_t g_t along that
    line, the kinetic energy changes by the closed form -(m/4)[(1 - e^2) u_n^2 + (1 - e_t^2)
    |g_t|^2] (and the engine's ``pair_energy`` ledger agrees), and the result is
    ``reference.binary_collision`` there; it is within its derived bound of the exact
    event-driven result at the contact normal. The back-off puts the disks where event-driven
    motion would: straight to contact at t_c, then straight on with the new velocities."""
    from taichi_grains.reference import binary_collision, contact_time

    c = gas_config(restitution=tg.ConstantRestitution(e), tangential_restitution=e_t)
    pos = np.array([[5 * D, 7 * D], [5 * D + 1.0005 * D * 0.8, 7 * D + 1.0005 * D * 0.6]])
    vel = np.array([[0.3, 0.1], [-0.2, 0.25]])
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    assert traj.metadata["counters"]["pair_collisions"] == 1
    dt, t_end = c.time_step, traj.metadata["steps"] * c.time_step
    dr0, g0 = pos[0] - pos[1], vel[0] - vel[1]
    t_c = float(contact_time(dr0, g0, D))
    assert 0 < t_c < t_end - dt
    # The engine finds the pair overlapping at the end of the first step after t_c.
    k_hit = math.floor(t_c / dt) + 1
    dr_hit = dr0 + g0 * k_hit * dt
    assert np.hypot(*dr_hit) < D < np.hypot(*(dr0 + g0 * (k_hit - 1) * dt))
    n = dr_hit / np.hypot(*dr_hit)
    after = traj.final_velocity
    g1 = after[0] - after[1]
    scale = np.hypot(*g0)
    np.testing.assert_allclose(after.sum(0), vel.sum(0), rtol=0, atol=1e-15 * scale)
    un0, un1 = g0 @ n, g1 @ n
    gt0, gt1 = g0 - un0 * n, g1 - un1 * n
    assert un0 < 0
    assert un1 == pytest.approx(-e * un0, abs=1e-14 * scale)
    np.testing.assert_allclose(gt1, e_t * gt0, rtol=0, atol=1e-14 * scale)
    ref = np.array(binary_collision(dr_hit, 0.0 * dr_hit, vel[0], vel[1], e_n=e, e_t=e_t))
    np.testing.assert_allclose(after, ref, rtol=0, atol=1e-14 * scale)
    # Energy per unit mass: measured change, closed form, ledger.
    de = 0.5 * (np.sum(after**2) - np.sum(vel**2))
    closed = -0.25 * ((1 - e * e) * un0**2 + (1 - e_t * e_t) * (gt0 @ gt0))
    assert de == pytest.approx(closed, rel=1e-12, abs=1e-15 * scale**2)
    assert traj.metadata["counters"]["pair_energy"] == pytest.approx(de, rel=1e-12,
                                                                     abs=1e-15 * scale**2)
    # The exact event-driven collision uses the normal at contact; the engine's, one overlap
    # later, is off by theta, which moves each post-impact velocity by <= (e + e_t) |g| theta.
    n_c = (dr0 + g0 * t_c) / D
    theta = math.acos(min(1.0, float(n @ n_c)))
    assert theta < 0.01
    exact = np.array(binary_collision(pos[0] + vel[0] * t_c, pos[1] + vel[1] * t_c, vel[0],
                                      vel[1], e_n=e, e_t=e_t))
    assert np.abs(after - exact).max() <= (e + e_t) * scale * theta * 1.01 + 1e-15
    # Positions: straight to contact at t_c, then straight on with the new velocities, to
    # round-off (measured 1e-13 d) where the pair separates. At e = 0 the pair keeps touching,
    # and the line of centres at contact is theta off the engine's normal, so it still closes at
    # <= |g| theta for a step and gets a residual push of up to |g| theta dt (measured 2e-6 d).
    expected = pos + vel * t_c + after * (t_end - t_c)
    slack = scale * theta * dt if e == 0 else 0.0
    np.testing.assert_allclose(traj.final_position, expected, rtol=0, atol=1e-12 * D + slack)
    assert np.hypot(*(expected[0] - expected[1])) > D


def test_collision_across_periodic_seam():
    c = gas_config()
    pos = np.array([[0.2 * D, 7 * D], [c.width - 0.81 * D, 7 * D]])
    vel = np.array([[-0.5, 0.0], [0.5, 0.0]])
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    # Head-on elastic impact of equal masses across x = 0: the velocities swap.
    np.testing.assert_allclose(traj.final_velocity, vel[::-1], atol=1e-14)
    assert traj.metadata["counters"]["pair_collisions"] == 1
    assert np.all((traj.position[..., 0] >= 0) & (traj.position[..., 0] < c.width))


@pytest.mark.parametrize("vz0", [0.0, 0.4], ids=["bottom", "lid-and-bottom"])
def test_moving_wall_impacts_match_the_exact_event_driven_ball(vz0):
    """A ball bouncing with e = 0.5, e_t = 0.7 in a box vibrating at Gamma = 5 (dropped from
    rest: four bottom impacts in 0.1 s; thrown up at 0.4 m/s: a lid impact, then the bottom).
    Independent references: ``reference.simulate_ball``, the exact event-driven ball (parabolas
    between impacts, impact roots by Brent's method), and the closed forms u_n' = -e u_n
    relative to the moving wall and v_x' = e_t v_x. One frame per step; each impact is located
    from the recorded state before it with the exact wall motion A sin(omega t), not the
    kernel's in-step parabola (which is good to ~1e-5 of u_n here)."""
    from scipy.optimize import brentq

    from taichi_grains.reference import simulate_ball

    f, e, e_t, vx0 = 70.0, 0.5, 0.7, 0.05
    c = tg.SimulationConfig(n_particles=1, width=20 * D, height=14 * D, gamma=5.0, frequency=f,
                            restitution=tg.ConstantRestitution(e), tangential_restitution=e_t,
                            frames_per_cycle=1500, duration=0.1, rest_velocity=0.0)
    assert c.steps_per_frame == 1
    x0, z0 = 7 * D, 4 * D
    start = tg.InitialState(np.array([[x0, z0]]), np.array([[vx0, vz0]]))
    traj = tg.simulate(c, initial_state=start, record_dtype=np.float64)
    ref = simulate_ball(f, c.gamma, law=tg.ConstantRestitution(e), diameter=D,
                        height=c.height, z0=z0, v0=vz0, t_end=c.duration, v_rest=1e-9)
    walls = ["lid", "bottom"] if vz0 > 0 else ["bottom"] * 4
    assert ref.impact_wall.tolist() == walls and np.all(ref.restitution == e)
    assert traj.metadata["counters"]["wall_collisions"] == len(walls)
    t, dt, g = traj.time, c.time_step, c.gravity
    z, vz, vx = (traj.position[:, 0, 1], traj.velocity[:, 0, 1], traj.velocity[:, 0, 0])
    # The whole vertical trajectory, frame by frame, against the exact ball.
    assert np.abs(z - ref.position(t)).max() < 2e-4 * D
    assert np.abs(vz - ref.velocity(t)).max() < 1e-5 * c.peak_velocity
    # Each impact: the steps whose velocity change is not free fall.
    hits = np.nonzero(np.abs(np.diff(vz) + g * dt) > 1e-9)[0]
    assert len(hits) == len(walls)
    A, w = c.amplitude, c.angular_frequency
    for k, wall, t_ref, speed_ref in zip(hits, walls, ref.impact_time, ref.impact_speed):
        sign, contact = (1.0, c.radius) if wall == "bottom" else (-1.0, c.height - c.radius)

        def gap(s, k=k, sign=sign, contact=contact):
            return sign * (z[k] + vz[k] * s - 0.5 * g * s * s - A * math.sin(w * (t[k] + s))
                           - contact)

        s = brentq(gap, 0.0, dt, xtol=1e-18)
        t_c = t[k] + s
        v_wall = A * w * math.cos(w * t_c)
        u_in = sign * (vz[k] - g * s - v_wall)
        u_out = sign * (vz[k + 1] + g * (dt - s) - v_wall)
        assert abs(t_c - t_ref) < 0.02 * dt  # measured <= 0.005 dt
        assert -u_in == pytest.approx(speed_ref, rel=1e-4)
        assert u_out == pytest.approx(-e * u_in, rel=1e-4)
        assert vx[k + 1] == pytest.approx(e_t * vx[k], rel=1e-14)
    # Horizontal: v_x = e_t^k v_x0 after k impacts, and x follows it between the exact impacts.
    assert traj.final_velocity[0, 0] == pytest.approx(vx0 * e_t ** len(walls), rel=1e-13)
    legs = np.diff(np.concatenate([[0.0], ref.impact_time, [t[-1]]]))
    x_ref = x0 + vx0 * np.sum(legs * e_t ** np.arange(len(legs)))
    assert traj.final_position[0, 0] == pytest.approx(x_ref, abs=1e-5 * D)


def test_neighbour_list_matches_brute_force():
    from taichi_grains.placement import initial_state

    from taichi_grains import driver
    from taichi_grains.engine import BatchEngine
    from taichi_grains.engine.batch import SKIN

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


# The dry layer (faster grains, more rebuilds) behind the validation marker; the wet one here.
@pytest.mark.parametrize("law", [tg.WetRestitution(),
                                 pytest.param(tg.DryRestitution(),
                                              marks=pytest.mark.validation)])
def test_verlet_list_between_builds_misses_no_contact(law):
    """Frame by frame through a fall and a plate impact: every pair closer than d is listed.

    Between builds the list is only as good as the rebuild criterion (two largest deviations
    from the predicted mean displacement, docs/model.md#collision-order-and-sweeps); a missed
    contact would show as an
    unlisted pair closer than d.
    """
    from taichi_grains.placement import initial_state

    from taichi_grains import driver
    from taichi_grains.engine import BatchEngine

    tg.init()
    c = tg.SimulationConfig(duration=0.06, restitution=law)
    pos, vel = initial_state(c)
    eng = BatchEngine(1, c.n_particles, diameter=c.diameter, width=c.width, height=c.height,
                      periodic_z=False, precision="f64", chunk_frames=1)
    eng.load([driver._system_parameters(c, pos, vel)])
    for _ in range(c.n_frames):
        eng.advance(1)
        state, _, _ = eng.state()
        # Pairs as codes i * N + j, i < j; a KD-tree periodic in x finds the contacts (z
        # shifted to be positive, in a box far taller than the cell).
        listed = np.sort(eng.current_pairs(0), axis=1) @ [c.n_particles, 1]
        tree = cKDTree(state[0] + [0.0, 1.0], boxsize=[c.width, 1e9])
        close = tree.query_pairs((1 - 1e-9) * c.diameter, output_type="ndarray")
        missing = np.setdiff1d(close @ [c.n_particles, 1], listed)
        assert missing.size == 0, ("unlisted contacts:",
                                   [divmod(int(k), c.n_particles) for k in missing[:5]])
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
    # O(omega dt) accuracy: 0.25 deg at dt = 1e-5 s (docs/model.md#wall-impact); the frames add 0.1
    # deg.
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
    # round-off (docs/validation.md V13: <= 1e-12 per 1e5 steps).
    assert abs(ke[-1] / ke[0] - 1) < 1e-12
    px = traj.velocity[:, :, 0].sum(axis=1)
    assert np.max(np.abs(px - px[0])) < 1e-12 * np.abs(vel[:, 0]).sum()


def test_elastic_layer_under_gravity_keeps_total_energy():
    """Back-off along the exact parabolic path: an elastic gas bouncing on still walls under
    gravity keeps KE + m g z to round-off (a wall clamp gains O(dt) per bounce, docs/model.md)."""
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


@pytest.mark.validation  # 1.5 s of a 700-grain bed (V8); V9's dry bed stays in the default suite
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


def test_rest_rule_puts_resting_dry_grains_at_rest():
    """The rest rule (e = 0 for impacts slower than v_rest, default 2 g dt) against closed
    forms, dry law (e -> 1 as v -> 0), for a wall contact and a pair contact.

    One grain riding a plate vibrated at Gamma = 0.5 (below take-off): relative to the plate it
    accelerates at most (1 + Gamma) g, so it meets the plate at most (1 + Gamma) g dt < 2 g dt
    per step. With the rule every such impact is plastic and it rides the plate exactly (gap and
    relative velocity 0 to round-off); without it (v_rest = 0) it rebounds with
    e_dry((1 + Gamma) g dt) >= 0.98 and chatters at a fraction of g dt (measured rms 0.11 g dt,
    gaps of 2e-7 d).

    Two grains stacked on a still plate: with e = 0 at the wall and in the pair, one step maps
    the upper grain's speed u to u/2 + g dt and its overlap delta to delta/2 + u dt/2 +
    g dt^2/2, so it settles at the fixed point u = 2 g dt, delta = 3 g dt^2, the lower grain at
    rest on the plate. Its pair impacts approach u = 2 g dt from below, exactly the default
    threshold, so this part uses v_rest = 3 g dt. Without the rule the stack settles elsewhere
    (measured: the upper grain at 1.016 g dt)."""
    base = dict(width=20 * D, height=14 * D, frequency=50.0, restitution=tg.DryRestitution(),
                frames_per_cycle=200)
    c1 = tg.SimulationConfig(n_particles=1, gamma=0.5, duration=0.2, **base)
    g_dt = c1.gravity * c1.time_step
    assert c1.resolved_rest_velocity == pytest.approx(2 * g_dt)
    riding = tg.InitialState(np.array([[5 * D, c1.radius]]), np.array([[0.0, c1.peak_velocity]]))
    late = slice(c1.n_frames // 2, None)
    for rule in (True, False):
        traj = tg.simulate(c1 if rule else c1.replace(rest_velocity=0.0), initial_state=riding,
                           record_dtype=np.float64)
        w = c1.angular_frequency
        relative = traj.velocity[late, 0, 1] - c1.amplitude * w * np.cos(w * traj.time[late])
        gap = traj.position[late, 0, 1] - traj.container_z[late] - c1.radius
        rms = np.sqrt(np.mean(relative**2))
        if rule:
            assert rms < 1e-9 * g_dt and np.abs(gap).max() < 1e-12 * D
        else:
            assert 0.02 * g_dt < rms < 2 * g_dt and gap.max() > 1e-9 * D

    c2 = tg.SimulationConfig(n_particles=2, gamma=0.0, duration=0.1, rest_velocity=3 * g_dt,
                             **base)
    stack = tg.InitialState(np.array([[5 * D, c2.radius], [5 * D, c2.radius + D]]))
    late = slice(-10, None)  # the fixed point is reached geometrically (ratio 1/2 per step)
    traj = tg.simulate(c2, initial_state=stack, record_dtype=np.float64)
    lower, upper = traj.velocity[late, 0, 1], traj.velocity[late, 1, 1]
    np.testing.assert_allclose(lower, 0.0, rtol=0, atol=1e-12 * g_dt)
    np.testing.assert_allclose(upper, -2 * g_dt, rtol=1e-9)
    np.testing.assert_allclose(traj.position[late, 0, 1], c2.radius, rtol=0, atol=1e-12 * D)
    overlap = D - (traj.position[late, 1, 1] - traj.position[late, 0, 1])
    np.testing.assert_allclose(overlap, 3 * g_dt * c2.time_step, rtol=1e-6)
    without = tg.simulate(c2.replace(rest_velocity=0.0), initial_state=stack,
                          record_dtype=np.float64)
    assert np.abs(without.velocity[late, 1, 1] + 2 * g_dt).min() > 0.5 * g_dt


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
