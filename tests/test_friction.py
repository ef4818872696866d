"""Rough spheres (Coulomb friction with rotation) against laws that hold whatever the code:
momentum, the torque of a contact impulse, the Coulomb bound, closed-form energy changes, the
rolling of a sliding sphere, energy conservation and equipartition of a perfectly rough gas,
and the smooth limit mu = 0 (docs/model.md#rough-spheres)."""

import math

import numpy as np
import pytest
from conftest import D, gas_config

import taichi_grains as tg
from taichi_grains.errors import ConfigError

Q = 0.4  # solid sphere
A = 0.5 * D
ONE_STEP = dict(frames_per_cycle=1000, dt=2e-5)  # frame interval 14.3 us = one time step


def rough_pair_run(mu, beta0, e, v, w, theta=0.3, frames=12):
    """Two spheres meeting at an oblique normal, no gravity; frames of one step each."""
    c = gas_config(restitution=tg.ConstantRestitution(e), friction=tg.CoulombFriction(mu, beta0),
                   duration=frames / (70.0 * 1000), **ONE_STEP)
    r0 = np.array([8 * D, 7 * D])
    pos = np.array([r0, r0 + 1.004 * D * np.array([math.cos(theta), math.sin(theta)])])
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, np.array(v, float),
                                                        np.array(w, float)),
                       record_dtype=np.float64)
    return c, pos, traj


def impact_frame(traj):
    """Index of the first frame whose velocities differ from the initial ones."""
    changed = np.any(traj.velocity != traj.velocity[0], axis=(1, 2))
    k = int(np.argmax(changed))
    assert changed[k], "no impact happened"
    assert not np.any(traj.velocity[k + 1:] != traj.velocity[k]), "more than one impact"
    return k


@pytest.mark.parametrize("mu,beta0,e,sliding", [
    (1e6, 0.35, 0.7, False),   # sticks: s' = -beta0 s
    (1e6, 0.0, 1.0, False),    # sticks and stops the contact points
    (0.1, 0.35, 0.7, True),    # slides: the Coulomb bound
    (0.3, -0.2, 0.4, True),
])
def test_pair_impact_obeys_momentum_torque_coulomb_and_energy(mu, beta0, e, sliding):
    v = [[0.25, 0.08], [-0.1, 0.02]]
    w = [400.0, -150.0] if not sliding else [2500.0, 2000.0]
    c, pos, traj = rough_pair_run(mu, beta0, e, v, w)
    k = impact_frame(traj)
    v0, w0 = np.array(v), np.array(w)
    v1, w1 = traj.velocity[k], traj.angular_velocity[k]
    # The engine meets the overlap at the end of step k, after a straight free flight.
    dr = (pos[0] + v0[0] * k * c.time_step) - (pos[1] + v0[1] * k * c.time_step)
    assert np.linalg.norm(dr) < D
    n = dr / np.linalg.norm(dr)
    t = np.array([n[1], -n[0]])

    def normal_and_slip(vel, spin):
        g = vel[0] - vel[1]
        return g @ n, g @ t - A * (spin[0] + spin[1])

    g_n, s = normal_and_slip(v0, w0)
    g_n1, s1 = normal_and_slip(v1, w1)
    # Momentum is conserved; spins change alike, as the torque of an impulse at the contact.
    np.testing.assert_allclose(v1.sum(axis=0), v0.sum(axis=0), atol=1e-15)
    dp_t = (v1[0] - v0[0]) @ t
    dp_n = (v1[0] - v0[0]) @ n
    assert w1[0] - w0[0] == pytest.approx(w1[1] - w0[1], rel=1e-12)
    assert Q * A * A * (w1[0] - w0[0]) == pytest.approx(-A * dp_t, rel=1e-12)
    assert g_n1 == pytest.approx(-e * g_n, rel=1e-12, abs=1e-15)
    # Coulomb: |P_t| <= mu |P_n|, with equality while sliding; a sticking contact reverses its
    # slip by beta0.
    if sliding:
        assert abs(dp_t) == pytest.approx(mu * abs(dp_n), rel=1e-12)
        beta = -s1 / s
        assert -1.0 < beta < beta0
    else:
        assert abs(dp_t) < mu * abs(dp_n)
        assert s1 == pytest.approx(-beta0 * s, rel=1e-12, abs=1e-15)
        beta = beta0
    # Energy: Delta E = -(m/4) [(1 - e^2) g_n^2 + (q/(1+q)) (1 - beta^2) s^2] (closed form).
    m, inertia = c.mass, c.moment_of_inertia
    energy = [0.5 * m * np.sum(vel**2) + 0.5 * inertia * np.sum(sp**2)
              for vel, sp in ((v0, w0), (v1, w1))]
    expected = -0.25 * m * ((1 - e * e) * g_n**2 + Q / (1 + Q) * (1 - beta * beta) * s**2)
    assert energy[1] - energy[0] == pytest.approx(expected, rel=1e-9, abs=1e-22)


@pytest.mark.parametrize("wall,mu,beta0,e", [
    ("bottom", 0.1, 0.35, 0.8), ("bottom", 1e6, 0.35, 0.8), ("lid", 0.2, 0.0, 0.5),
    ("lid", 1e6, 0.0, 1.0),
])
def test_wall_impact_keeps_contact_angular_momentum_and_energy_law(wall, mu, beta0, e):
    """Still walls, no gravity: v_n' = -e v_n, angular momentum about the contact point
    m a v_t + I omega is kept, Coulomb's bound, and the closed-form energy change."""
    c = gas_config(n_particles=1, restitution=tg.ConstantRestitution(e),
                   friction=tg.CoulombFriction(mu, beta0), duration=12 / 70000.0, **ONE_STEP)
    sign = 1.0 if wall == "bottom" else -1.0
    z0 = A * 1.002 if wall == "bottom" else c.height - A * 1.002
    v0 = np.array([0.12, -0.3 * sign])
    w0 = -1500.0
    traj = tg.simulate(c, initial_state=tg.InitialState(np.array([[8 * D, z0]]), v0[None],
                                                        np.array([w0])),
                       record_dtype=np.float64)
    k = impact_frame(traj)
    v1, w1 = traj.velocity[k, 0], traj.angular_velocity[k, 0]
    tx = sign  # t = (1, 0) at the bottom, (-1, 0) at the lid
    s, s1 = tx * v0[0] - A * w0, tx * v1[0] - A * w1
    assert v1[1] == pytest.approx(-e * v0[1], rel=1e-12)
    m, inertia = c.mass, c.moment_of_inertia
    # Angular momentum about the contact point (the wall's impulse has no lever arm there).
    assert m * A * tx * v1[0] + inertia * w1 == pytest.approx(m * A * tx * v0[0] + inertia * w0,
                                                              rel=1e-12)
    dv_t, dv_n = abs(v1[0] - v0[0]), abs(v1[1] - v0[1])
    if mu < 1:
        assert dv_t == pytest.approx(mu * dv_n, rel=1e-12)
        beta = -s1 / s
    else:
        assert s1 == pytest.approx(-beta0 * s, rel=1e-12, abs=1e-15)
        beta = beta0
    energy = [0.5 * m * vel @ vel + 0.5 * inertia * sp**2 for vel, sp in ((v0, w0), (v1, w1))]
    expected = -0.5 * m * ((1 - e * e) * v0[1] ** 2 + Q / (1 + Q) * (1 - beta * beta) * s**2)
    assert energy[1] - energy[0] == pytest.approx(expected, rel=1e-9, abs=1e-22)


@pytest.mark.parametrize("law", [tg.DryRestitution(), tg.WetRestitution()])
def test_zero_friction_gives_the_smooth_trajectory_bit_for_bit(law):
    """mu = 0 makes beta = -1: no tangential impulse, so the rough kernel must reproduce the
    smooth one exactly (the paper's scene, dense wet clusters and walls included)."""
    smooth = tg.SimulationConfig(restitution=law, duration=0.06, seed=3)
    rough = smooth.replace(friction=tg.CoulombFriction(mu=0.0, beta0=0.35))
    a, b = tg.simulate(smooth), tg.simulate(rough)
    assert np.array_equal(a.position, b.position)
    assert np.array_equal(a.final_velocity, b.final_velocity)
    assert not np.any(b.angular_velocity)
    assert a.metadata["counters"]["pair_collisions"] > 1000


@pytest.mark.parametrize("beta0", [0.0, 0.35])
def test_sliding_sphere_ends_rolling_at_five_sevenths(beta0):
    """A sphere sliding on the still bottom decelerates at mu g until it rolls: then
    v_x = v0 / (1 + q) = 5/7 v0 with a omega = v_x, reached at t = q v0 / ((1 + q) mu g)."""
    mu, v0 = 0.1, 0.2
    c = tg.SimulationConfig(n_particles=1, gamma=0.0, restitution=tg.DryRestitution(),
                            friction=tg.CoulombFriction(mu, beta0), duration=0.1)
    traj = tg.simulate(c, initial_state=tg.InitialState(np.array([[8 * D, A]]),
                                                        np.array([[v0, 0.0]])),
                       record_dtype=np.float64)
    vx, w, t = traj.velocity[:, 0, 0], traj.angular_velocity[:, 0], traj.time
    t_roll = Q * v0 / ((1 + Q) * mu * c.gravity)
    assert vx[-1] == pytest.approx(v0 / (1 + Q), rel=1e-9)
    assert A * w[-1] == pytest.approx(vx[-1], rel=1e-9)
    rolling = np.abs(vx - A * w) < 1e-9 * v0
    t_first = t[np.argmax(rolling)]
    assert np.all(rolling[t >= t_first])
    assert abs(t_first - t_roll) <= 2 * c.frame_interval
    sliding = t < 0.9 * t_roll
    slope = np.polyfit(t[sliding], vx[sliding], 1)[0]
    assert slope == pytest.approx(-mu * c.gravity, rel=1e-6)
    np.testing.assert_allclose(traj.position[:, 0, 1], A, atol=1e-12)


def rough_gas(n=400, side=40 * D, duration=0.2, beta0=1.0, e=1.0, seed=2):
    c = tg.SimulationConfig(n_particles=n, width=side, height=side, gamma=0.0, gravity=0.0,
                            periodic_z=True, restitution=tg.ConstantRestitution(e),
                            rest_velocity=0.0, friction=tg.CoulombFriction(1e6, beta0),
                            frequency=1.0 / duration, frames_per_cycle=40, duration=duration,
                            dt=5e-6, seed=seed)
    pos, _ = tg.placement.initial_state(c)
    vel = np.random.default_rng(seed).normal(0.0, 0.1, (n, 2))
    vel -= vel.mean(axis=0)
    return c, tg.InitialState(pos, vel)


def test_perfectly_rough_elastic_gas_keeps_energy_and_reaches_equipartition():
    """beta = 1, e_n = 1, no contact slides: every impact keeps translation + spin energy, and
    spin, initially zero, takes its equal share: I <w^2> = m <v_x^2> = m <v_z^2>."""
    c, start = rough_gas()
    traj = tg.simulate(c, initial_state=start, record_dtype=np.float64)
    energy = traj.kinetic_energy() + traj.rotational_energy()
    assert traj.metadata["counters"]["pair_collisions"] > 5000
    # Round-off only: ~1e4 impacts of relative error ~1e-16 each.
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-12
    late = traj.time > 0.5 * c.duration
    m, inertia = c.mass, c.moment_of_inertia
    t_x = m * np.mean(traj.velocity[late, :, 0] ** 2)
    t_z = m * np.mean(traj.velocity[late, :, 1] ** 2)
    t_rot = inertia * np.mean(traj.angular_velocity[late] ** 2)
    # ~1e4 impacts, 400 spheres, correlated frames: a few per cent of statistical spread.
    assert t_rot / t_x == pytest.approx(1.0, abs=0.08)
    assert t_z / t_x == pytest.approx(1.0, abs=0.08)
    assert t_rot / (0.5 * (t_x + t_z)) > 0.9  # started at zero spin


def test_rough_trajectory_saves_and_loads_its_spins(tmp_path):
    c, start = rough_gas(n=50, side=20 * D, duration=0.01, beta0=0.35)
    traj = tg.simulate(c, initial_state=start)
    assert np.any(traj.angular_velocity[-1] != 0)
    path = tmp_path / "rough.npz"
    traj.save(path)
    back = tg.Trajectory.load(path)
    assert back.config == c and back.config.friction == tg.CoulombFriction(1e6, 0.35)
    assert np.array_equal(back.angular_velocity, traj.angular_velocity)
    assert np.array_equal(back.final_angular_velocity, traj.final_angular_velocity)
    assert tg.SimulationConfig.from_json(c.to_json()) == c


def test_smooth_trajectory_has_zero_spins_without_memory():
    c = gas_config(duration=1e-3)
    traj = tg.simulate(c, initial_state=tg.InitialState(np.array([[5 * D, 7 * D],
                                                                  [9 * D, 7 * D]])))
    assert traj.angular_velocity.shape == (traj.n_frames, 2)
    assert not np.any(traj.angular_velocity) and traj.angular_velocity.strides == (0, 0)


def test_friction_config_errors_name_the_rule_and_the_fix():
    with pytest.raises(ConfigError, match=r"tangential_restitution = 0.5 .*must be 1 when"
                                          r" friction is set.*Drop tangential_restitution"):
        tg.SimulationConfig(friction=tg.CoulombFriction(), tangential_restitution=0.5)
    with pytest.raises(ConfigError, match=r"tangential_restitution .*must be 1 when friction"):
        tg.SimulationConfig(wall_friction=tg.CoulombFriction(), tangential_restitution=0.9)
    with pytest.raises(ConfigError, match=r"CoulombFriction.mu = -0.1 is invalid: .*>= 0"):
        tg.CoulombFriction(mu=-0.1)
    with pytest.raises(ConfigError, match=r"CoulombFriction.beta0 = 1.5 is invalid"):
        tg.CoulombFriction(beta0=1.5)
    with pytest.raises(ConfigError, match=r"inertia_factor = 0 is invalid: .*\(0, 1\]"):
        tg.SimulationConfig(friction=tg.CoulombFriction(), inertia_factor=0)
    with pytest.raises(ConfigError, match=r"friction = 0.5 is invalid: it must be None or a"
                                          r" CoulombFriction"):
        tg.SimulationConfig(friction=0.5)
    smooth = gas_config()
    two = np.array([[5 * D, 7 * D], [9 * D, 7 * D]])
    with pytest.raises(ConfigError, match=r"angular_velocity is non-zero, but smooth spheres"):
        tg.simulate(smooth, initial_state=tg.InitialState(two, None, np.array([1.0, 0.0])))
    with pytest.raises(ConfigError, match=r"angular_velocity has shape \(3,\).*\(2,\)"):
        tg.simulate(smooth.replace(friction=tg.CoulombFriction()),
                    initial_state=tg.InitialState(two, None, np.zeros(3)))


def test_wall_friction_alone_spins_grains_at_the_walls_only():
    """friction=None with wall_friction set: smooth pairs, rough walls (spins change only at
    walls, so a grain hitting no wall keeps its spin)."""
    c = gas_config(n_particles=2, wall_friction=tg.CoulombFriction(1e6, 0.0),
                   duration=40 / 70000.0, **ONE_STEP)
    pos = np.array([[5 * D, A * 1.01], [12 * D, 7 * D]])
    vel = np.array([[0.2, -0.2], [0.0, 0.0]])
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel, np.array([0.0, 50.0])),
                       record_dtype=np.float64)
    assert traj.angular_velocity[-1, 0] == pytest.approx(traj.velocity[-1, 0, 0] / A, rel=1e-9)
    assert traj.angular_velocity[-1, 1] == 50.0
