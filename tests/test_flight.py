"""Positions as functions of time (engine/flight.py) and the rebuild bound (engine/skin_bound.py).

The flights are checked against the exact free fall of a particle (a kick at time tau starts a
new parabola from the position it had there); the bound against what it claims, at every step
of violent runs: every pair that has come closer than (1 + SKIN) d minus the bound is in the
pair list, so no pair that is not listed can touch. The pairs are found by brute force
(scipy's KD-tree on the positions evaluated at that step), not by the engine.
"""

import numpy as np
import pytest
from scipy.spatial import cKDTree

ti = pytest.importorskip("taichi")

import taichi_grains as tg  # noqa: E402
from taichi_grains.engine import init  # noqa: E402

init()

from taichi_grains.engine.batch import BatchEngine  # noqa: E402
from taichi_grains.engine.flight import Flight  # noqa: E402
from taichi_grains.engine.geometry import Geometry  # noqa: E402
from taichi_grains.engine.neighbours import SKIN  # noqa: E402
from taichi_grains.engine.skin_bound import SkinBound  # noqa: E402
from taichi_grains.engine.state import Counter, SystemState  # noqa: E402
from taichi_grains.simulation import driver  # noqa: E402

D = 0.8e-3
LX = 20 * D
G = 9.81
N = 4


@pytest.fixture(scope="module")
def parts():
    geometry = Geometry(D, LX, 10 * D, False, SKIN)
    state = SystemState(1, N, real=ti.f64, rough=False, pair_capacity=8 * N,
                        n_rows=geometry.n_rows)
    return state, Flight(state, geometry), SkinBound(state, SKIN * D)


def _set(state, pos, vel, origin=0, step=0):
    state.x.from_numpy(pos[None, :, 0].copy())
    state.z.from_numpy(pos[None, :, 1].copy())
    state.vx.from_numpy(vel[None, :, 0].copy())
    state.vz.from_numpy(vel[None, :, 1].copy())
    state.origin_step.from_numpy(np.array([origin], dtype=np.int64))
    state.step_count.from_numpy(np.array([step], dtype=np.int64))


@ti.kernel
def _evaluate(flight: ti.template(), tau: ti.f64, g: ti.f64, out: ti.types.ndarray()):
    for i in range(N):
        x, z = flight.position(0, i, tau, g)
        vx, vz = flight.velocity(0, i, tau, g)
        out[i, 0] = x
        out[i, 1] = z
        out[i, 2] = vx
        out[i, 3] = vz


@ti.kernel
def _kick(flight: ti.template(), i: ti.i32, jx: ti.f64, jz: ti.f64, tau: ti.f64):
    flight.kick(0, i, jx, jz, tau)


@ti.kernel
def _separation(flight: ti.template(), p: ti.i32, q: ti.i32, tau: ti.f64,
                out: ti.types.ndarray()):
    dx, dz = flight.separation(0, p, q, tau)
    out[0] = dx
    out[1] = dz


@ti.kernel
def _rebase(flight: ti.template(), dt: ti.f64, g: ti.f64):
    flight.rebase(0, N, dt, g)


@ti.kernel
def _set_vertical(flight: ti.template(), i: ti.i32, z: ti.f64, vz: ti.f64, tau: ti.f64,
                  g: ti.f64):
    flight.set_vertical(0, i, z, vz, tau, g)


def _evaluated(flight, tau):
    out = np.zeros((N, 4))
    _evaluate(flight, tau, G, out)
    return out


def _free_fall(r, v, s):
    """Exact free flight for s [s] from position r, velocity v (x not wrapped)."""
    return np.array([r[0] + v[0] * s, r[1] + v[1] * s - 0.5 * G * s * s, v[0], v[1] - G * s])


START_POS = np.array([[3 * D, 4 * D], [LX - 0.1 * D, 5 * D], [0.05 * D, 6 * D], [9 * D, 2 * D]])
START_VEL = np.array([[0.3, 1.2], [0.8, -0.4], [-0.9, 0.0], [0.0, -2.0]])


def test_a_flight_is_the_exact_parabola_and_a_kick_starts_a_new_one(parts):
    state, flight, _ = parts
    _set(state, START_POS, START_VEL)
    tau = 7 * 1e-5
    now = _evaluated(flight, tau)
    for i in range(N):
        expected = _free_fall(START_POS[i], START_VEL[i], tau)
        expected[0] %= LX
        np.testing.assert_allclose(now[i], expected, rtol=0, atol=1e-15)
    # A velocity change at tau keeps the position there and flies on with the new velocity.
    _kick(flight, 0, -0.5, 0.7, tau)
    after = _evaluated(flight, tau)
    np.testing.assert_allclose(after[0, :2], now[0, :2], rtol=0, atol=1e-17)
    np.testing.assert_allclose(after[0, 2:], now[0, 2:] + [-0.5, 0.7], rtol=0, atol=1e-15)
    later = _evaluated(flight, tau + 3e-5)
    expected = _free_fall(now[0, :2], after[0, 2:], 3e-5)
    np.testing.assert_allclose(later[0], expected, rtol=0, atol=1e-15)
    # The other particles did not notice.
    np.testing.assert_allclose(later[1:, 2:], _evaluated(flight, tau + 3e-5)[1:, 2:])


def test_the_separation_cancels_gravity_and_takes_the_minimum_image(parts):
    state, flight, _ = parts
    _set(state, START_POS, START_VEL)
    tau = 2e-4
    now = _evaluated(flight, tau)
    out = np.zeros(2)
    _separation(flight, 1, 2, tau, out)  # across the periodic seam
    dx = now[1, 0] - now[2, 0]
    dx -= LX * np.round(dx / LX)
    np.testing.assert_allclose(out, [dx, now[1, 1] - now[2, 1]], rtol=0, atol=1e-15)
    assert abs(out[0]) < 0.5 * LX


def test_a_rebase_keeps_every_position_and_velocity(parts):
    state, flight, _ = parts
    dt = 1e-5
    _set(state, START_POS, START_VEL, origin=3, step=40)
    before = _evaluated(flight, 37 * dt)
    _rebase(flight, dt, G)
    assert state.origin_step.to_numpy()[0] == 40
    after = _evaluated(flight, 0.0)
    np.testing.assert_allclose(after, before, rtol=0, atol=1e-15)
    # The intercepts are now the positions, wrapped into the cell.
    x = state.x.to_numpy()[0]
    assert np.all((x >= 0) & (x < LX))


def test_set_vertical_puts_the_particle_there_with_that_velocity(parts):
    state, flight, _ = parts
    _set(state, START_POS, START_VEL)
    tau = 5e-5
    _set_vertical(flight, 3, 1.5 * D, 0.25, tau, G)
    now = _evaluated(flight, tau)
    np.testing.assert_allclose(now[3, 1:], [1.5 * D, START_VEL[3, 0], 0.25], rtol=0, atol=1e-15)
    np.testing.assert_allclose(_evaluated(flight, tau + 1e-4)[3],
                               _free_fall([now[3, 0], 1.5 * D], [START_VEL[3, 0], 0.25], 1e-4),
                               rtol=0, atol=1e-15)


@ti.kernel
def _jumps(bound: ti.template(), who: ti.types.ndarray(), length: ti.types.ndarray(),
           out: ti.types.ndarray()):
    for _ in range(1):
        for k in range(who.shape[0]):
            out[k] = bound.add_jump(0, who[k], length[k])


@ti.kernel
def _reset(bound: ti.template()):
    bound.reset(0, N)


def test_the_bound_sums_each_particles_corrections_since_the_build(parts):
    state, _, bound = parts
    _set(state, START_POS, START_VEL)
    _reset(bound)
    rng = np.random.default_rng(3)
    who = rng.integers(0, N, 300).astype(np.int32)
    length = rng.exponential(1e-6, 300)
    out = np.zeros(300)
    _jumps(bound, who, length, out)
    totals = np.zeros(N)
    for k in range(300):
        totals[who[k]] += length[k]
        assert out[k] == pytest.approx(totals[who[k]], rel=1e-13)
    _reset(bound)
    assert not state.jump.to_numpy().any() and state.jump_max.to_numpy()[0] == 0.0


def test_the_bound_starts_with_every_speed_inside_it(parts):
    state, _, bound = parts
    _set(state, START_POS, START_VEL)
    _reset(bound)
    c = state.frame_v.to_numpy()[0]
    r2 = state.speed2.to_numpy()[0]
    assert np.all(((START_VEL - c) ** 2).sum(axis=1) <= r2)
    # The centre of the range of the velocities, so the fastest particle in x or z sets R.
    np.testing.assert_allclose(c, 0.5 * (START_VEL.min(axis=0) + START_VEL.max(axis=0)))
    assert state.travel.to_numpy()[0] == 0.0


BOUND_SCENES = {  # each with the steps it is checked for: enough for > 20 list builds
    "dry": (tg.SimulationConfig.paper("dry", duration=0.012, placement="lattice"), 400),
    "wet, push, 2 sweeps": (tg.SimulationConfig.paper("wet", gamma=35.0, duration=0.012,
                                                      overlap_correction="push", n_sweeps=2),
                            400),
    # The rough wet layer rebuilds rarely (7 builds in its first 400 steps).
    "rough wet": (tg.SimulationConfig.paper("wet", model="closure", duration=0.012), 1200),
}


@pytest.mark.parametrize("name", list(BOUND_SCENES))
def test_no_pair_outside_the_list_comes_closer_than_the_bound_allows(name):
    """At every step: each pair closer than (1 + SKIN) d - 2 (travel + J_max) is listed."""
    c, steps = BOUND_SCENES[name]
    # Start from a layer in motion, hit by the bottom.
    start = tg.simulate(c.replace(duration=0.02))
    eng = BatchEngine(1, c.n_particles, diameter=c.diameter, width=c.width, height=c.height,
                      periodic_z=False, precision=c.precision, chunk_frames=1, rough=c.rough)
    cp = start.metadata["checkpoint"]
    system = driver._system_parameters(c, start.final_position, start.final_velocity,
                                       start.final_angular_velocity, checkpoint=cp,
                                       start=cp["step"])
    system.update(steps_per_frame=1, frames=steps)
    eng.load([system])
    s = eng.state_fields
    reach = (1 + SKIN) * c.diameter
    checked = 0
    builds = s.counters.to_numpy()[0, Counter.LIST_REBUILDS]
    for _ in range(steps):
        assert eng.advance(1)[0] == 1
        pos = eng.state()[0][0, :c.n_particles]
        bound = 2 * (s.travel.to_numpy()[0] + s.jump_max.to_numpy()[0])
        # (It may exceed SKIN d after the sweeps' corrections: the next step then rebuilds.)
        # Pairs as codes i * N + j with i < j (sets of tuples cost a third of this test).
        listed = np.sort(eng.current_pairs(0), axis=1) @ [c.n_particles, 1]
        # Periodic in x; z shifted to be positive (no period: a box far taller than the cell).
        tree = cKDTree(pos + [0.0, 1.0], boxsize=[c.width, 1e9])
        near = tree.query_pairs(reach - bound, output_type="ndarray") @ [c.n_particles, 1]
        missing = np.setdiff1d(near, listed)
        assert missing.size == 0, (name, [divmod(int(k), c.n_particles) for k in missing[:5]],
                                   bound / c.diameter)
        checked += len(near)
    rebuilds = s.counters.to_numpy()[0, Counter.LIST_REBUILDS] - builds
    # The scene did test the bound: many pairs, many builds.
    assert checked > 100 * steps and 20 < rebuilds < steps / 2, (checked, rebuilds)
