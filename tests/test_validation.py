"""Statistical validation against hard-disk kinetic theory
(docs/validation.md#where-the-expected-numbers-come-from, V12 and V14).

Minutes of CPU, so behind the ``validation`` marker: run with ``python -m pytest -m validation``.
"""

import numpy as np
import pytest
from conftest import D

import taichi_grains as tg
from taichi_grains.reference import enskog_frequency, haff_temperature, square_box_side

pytestmark = pytest.mark.validation

T_PER_MASS = 0.01  # per-component temperature T/m [m^2/s^2] (0.1 m/s per component)


def gas_box(n, eta, law, duration, seed=1, frames=1):
    side = square_box_side(n, D, eta)
    return tg.SimulationConfig(n_particles=n, width=side, height=side, gamma=0.0, gravity=0.0,
                               periodic_z=True, restitution=law, rest_velocity=0.0,
                               frequency=1.0 / duration, frames_per_cycle=frames,
                               duration=duration, dt=5e-6, seed=seed)


def equilibrated(n, eta, seed=1):
    """An elastic gas at T/m = T_PER_MASS, run 0.2 s from random placement (structure relaxes)."""
    c = gas_box(n, eta, tg.ConstantRestitution(1.0), 0.2, seed)
    pos, _ = tg.placement.initial_state(c)
    vel = np.random.default_rng(seed).normal(0.0, np.sqrt(T_PER_MASS), (n, 2))
    vel -= vel.mean(axis=0)
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    return traj.final_position, traj.final_velocity


@pytest.mark.parametrize("eta", [0.1, 0.3])
def test_elastic_collision_frequency_matches_enskog(eta):
    """V12: collisions per particle per second against Enskog with Henderson's g(sigma)."""
    n, duration = 256, 0.5
    pos, vel = equilibrated(n, eta)
    c = gas_box(n, eta, tg.ConstantRestitution(1.0), duration)
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    t_per_mass = np.mean(vel**2)
    rate = 2 * traj.metadata["counters"]["pair_collisions"] / (n * duration)
    expected = enskog_frequency(n / (c.width * c.height), D, t_per_mass)
    # Event-driven MD gives 0.995-0.999 of Enskog here
    # (docs/validation.md#where-the-expected-numbers-come-from); allow 3 % for the
    # time step and ~2e4 collisions of statistics.
    assert rate / expected == pytest.approx(1.0, abs=0.03)


@pytest.mark.parametrize("e,tolerance", [(0.95, 0.03), (0.9, 0.06)])
def test_haff_cooling_law(e, tolerance):
    """V14: a homogeneously cooling gas at eta = 0.1, T(t) = T0 / (1 + t/tau0)^2 up to 1.5 tau0.

    Event-driven MD gives T/T_Haff = 0.99-1.01 at e = 0.95 but 1.036-1.046 at e = 0.9 (docs/model.md
    §5, velocity correlations), so e = 0.9 gets 6 %. One run of 400 disks is not enough: the
    maximum of T/T_Haff over single runs spreads over 1.01-1.075 at e = 0.9 (4 initial states,
    engine revisions 3 and 4), so the ratio is averaged over 4 initial states."""
    n, eta = 400, 0.1
    ratios = []
    for seed in (1, 2, 3, 4):
        pos, vel = equilibrated(n, eta, seed=seed)
        t0 = np.mean(vel**2)
        nd = n / square_box_side(n, D, eta) ** 2
        tau0 = 4.0 / ((1 - e * e) * enskog_frequency(nd, D, t0))
        c = gas_box(n, eta, tg.ConstantRestitution(e), 1.5 * tau0, frames=30)
        traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
        v = traj.velocity - traj.velocity.mean(axis=1, keepdims=True)
        temperature = np.mean(v**2, axis=(1, 2))
        ratios.append(temperature / haff_temperature(traj.time, t0, tau0))
    np.testing.assert_allclose(np.mean(ratios, axis=0), 1.0, atol=tolerance)


@pytest.mark.parametrize("beta0", [0.0, 0.35])
def test_cooling_rough_gas_spin_ratio_matches_binary_collision_sampling(beta0):
    """A normally elastic rough gas with constant beta (mu = 1e6: no contact slides) cools by
    its tangential losses alone; R = I<w^2>/(m<v_x^2>) relaxes to a constant set by beta and q
    (docs/model.md#rough-spheres), computed independently by sampling binary collisions of
    Maxwellian pairs (``reference.cooling_spin_ratio``: 0.291 at beta = 0, 0.479 at 0.35).

    Measured here (4 initial states of 1000 spheres at eta = 0.1, t > 0.25 s, ~15-35
    collisions per sphere): 0.279 and 0.472, i.e. -4 % and -1.4 %; at eta = 0.2 the deficit
    grows to -7 %, the velocity correlations of a denser gas that molecular chaos ignores. So
    6 % at eta = 0.1."""
    from taichi_grains.reference import cooling_spin_ratio

    n, eta, duration = 1000, 0.1, 0.6
    side = square_box_side(n, D, eta)
    ratios = []
    for seed in (1, 2, 3, 4):
        c = tg.SimulationConfig(
            n_particles=n, width=side, height=side, gamma=0.0, gravity=0.0, periodic_z=True,
            restitution=tg.ConstantRestitution(1.0), rest_velocity=0.0,
            friction=tg.CoulombFriction(1e6, beta0), frequency=1.0 / duration,
            frames_per_cycle=60, duration=duration, dt=5e-6, seed=seed)
        pos, _ = tg.placement.initial_state(c)
        vel = np.random.default_rng(seed).normal(0.0, np.sqrt(T_PER_MASS), (n, 2))
        vel -= vel.mean(axis=0)
        traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
        late = traj.time > 0.25
        v = traj.velocity[late] - traj.velocity[late].mean(axis=1, keepdims=True)
        ratios.append(c.moment_of_inertia * np.mean(traj.angular_velocity[late] ** 2)
                      / (c.mass * np.mean(v**2)))
    expected = cooling_spin_ratio(beta0, q=0.4)
    assert np.mean(ratios) == pytest.approx(expected, rel=0.06)


@pytest.mark.parametrize("beta0", [0.0, 0.35])
def test_cooling_rough_sphere_gas_in_3d_reaches_the_kinetic_theory_spin_ratio(beta0):
    """The 3D twin of the test above: spheres in a periodic cube at volume fraction 0.1, normally
    elastic, constant beta (mu = 1e6); R = I<w_k^2>/(m<v_k^2>) relaxes to the homogeneous
    cooling state's value (``reference.rough_gas_spin_ratio_3d``: 0.400 at beta = 0, 0.615 at
    0.35; sampled binary collisions give the same to 0.3 %)."""
    from taichi_grains.reference import rough_gas_spin_ratio_3d

    n, phi, duration = 1000, 0.1, 0.6
    side = (n * np.pi * D**3 / 6 / phi) ** (1 / 3)
    ratios = []
    for seed in (1, 2):
        c = tg.SimulationConfig(
            n_particles=n, width=side, depth=side, height=side, periodic_y=True,
            periodic_z=True, gamma=0.0, gravity=0.0, restitution=tg.ConstantRestitution(1.0),
            rest_velocity=0.0, friction=tg.CoulombFriction(1e6, beta0),
            frequency=1.0 / duration, frames_per_cycle=60, duration=duration, dt=5e-6,
            seed=seed)
        pos, _ = tg.placement.initial_state(c)
        vel = np.random.default_rng(seed).normal(0.0, np.sqrt(T_PER_MASS), (n, 3))
        vel -= vel.mean(axis=0)
        traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
        late = traj.time > 0.25
        v = traj.velocity[late] - traj.velocity[late].mean(axis=1, keepdims=True)
        ratios.append(c.moment_of_inertia * np.mean(traj.angular_velocity[late] ** 2)
                      / (c.mass * np.mean(v**2)))
    assert np.mean(ratios) == pytest.approx(rough_gas_spin_ratio_3d(beta0), rel=0.06)
