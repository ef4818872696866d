"""Hard cases for the engine (GitHub issue 5): e = 0 at high Gamma, a container packed to the
lid, f32 against f64, energy of an elastic system under gravity, error paths, and a wet bed
vibrated below take-off. Small systems and short runs (the whole file runs in well under a
minute of one core on top of the Taichi compiles)."""

import math

import numpy as np
import pytest
from conftest import D
from scipy.spatial import cKDTree
from taichi_grains.placement import PLACEMENT_GAP

import taichi_grains as tg
from taichi_grains import driver
from taichi_grains.engine.batch import (
    PAIRS_PER_PARTICLE,
    STATUS_ESCAPED,
    STATUS_NAN,
    STATUS_PAIR_OVERFLOW,
)

# Stated tolerances, in diameters.
E0_OVERLAP_TOL = 0.10        # recorded frames, e = 0 at Gamma = 60, default dt
PACKED_OVERLAP_TOL = 5e-3    # the squeezed lattice (measured 2.9e-3 d dry at Gamma = 30)
WALL_TOL = 1e-9 * D          # container-frame bounds, beyond the wall clamp's round-off


def container_frame(traj):
    return traj.position[..., 1].astype(np.float64) - traj.container_z[:, None]


def assert_invariants(traj, overlap_tol):
    """Finite, inside the container, x in [0, L_x), no pair overlap > overlap_tol d in any frame.
    Returns the largest recorded overlap [d]."""
    c = traj.config
    assert np.all(np.isfinite(traj.position)) and np.all(np.isfinite(traj.velocity))
    zc = container_frame(traj)
    assert zc.min() >= c.radius - WALL_TOL, zc.min() / D
    assert zc.max() <= c.height - c.radius + WALL_TOL, zc.max() / D
    x = traj.position[..., 0].astype(np.float64)
    assert np.all((x >= 0) & (x < c.width))
    worst = 0.0
    for k in range(traj.n_frames):
        pts = np.column_stack([x[k], zc[k]])
        tree = cKDTree(pts, boxsize=[c.width, 10 * c.height])  # periodic in x only
        pairs = tree.query_pairs(c.diameter * (1 - 1e-12), output_type="ndarray")
        if len(pairs):
            dxy = pts[pairs[:, 0]] - pts[pairs[:, 1]]
            dxy[:, 0] -= c.width * np.round(dxy[:, 0] / c.width)
            worst = max(worst, float((c.diameter - np.hypot(*dxy.T)).max()) / c.diameter)
    assert worst <= overlap_tol, f"largest recorded overlap {worst:.3g} d > {overlap_tol} d"
    return worst


# ----------------------------------------------------------------------------- e = 0, Gamma = 60
@pytest.mark.parametrize("law", [tg.ConstantRestitution(0.0), tg.DryRestitution(),
                                 tg.WetRestitution()], ids=["e0", "dry", "wet"])
def test_plastic_walls_high_gamma_keep_invariants(law):
    """Gamma = 60 with e = 0 walls (and e = 0 pairs, or the dry/wet law): nothing leaves the
    container, nothing is NaN, and no recorded pair overlaps by more than 0.1 d (the default dt
    keeps 0.025 d per step at the fastest expected impact, 3.1 m/s here)."""
    c = tg.SimulationConfig(n_particles=60, width=30 * D, height=14 * D, gamma=60.0,
                            restitution=law, wall_restitution=tg.ConstantRestitution(0.0),
                            duration=0.06, frames_per_cycle=50, seed=2)
    traj = tg.simulate(c, record_dtype=np.float64)
    assert_invariants(traj, E0_OVERLAP_TOL)
    k = traj.metadata["counters"]
    assert k["max_overlap"] / D <= 0.25  # before correction, inside a step
    # The layer was thrown against the lid (Gamma = 60 >> the lid onset ~19).
    assert container_frame(traj).max() > c.height - c.radius - 1e-6
    assert k["wall_collisions"] > 100 and k["pair_collisions"] > 100


# ----------------------------------------------------------------------------- packed to the lid
def packed_config(rows, **changes):
    gap = PLACEMENT_GAP * D
    row_h = (D + gap) * math.sqrt(3.0) / 2.0
    # Bottom row at d/2 + gap, top row exactly fitting below the lid with 0.002 d to spare.
    height = D + 2 * gap + (rows - 1) * row_h + 0.002 * D
    width = 20 * D
    per_row = int(width // (D + gap))
    base = dict(n_particles=per_row * rows, width=width, height=height, placement="lattice",
                restitution=tg.DryRestitution(), duration=0.1, frames_per_cycle=50)
    base.update(changes)
    return tg.SimulationConfig(**base)


@pytest.mark.parametrize("law,gamma", [(tg.DryRestitution(), 30.0),
                                       (tg.WetRestitution(), 0.0)], ids=["dry-G30", "wet-G0"])
def test_layer_squeezed_between_bottom_and_lid(law, gamma):
    """Four triangular rows filling the container to 0.002 d below the lid: no room to move
    vertically. Shaken at Gamma = 30 (the container moves rigidly, so the block follows) or at
    rest, the invariants must hold: inside, finite, overlaps <= 5e-3 d. (The rows have 5 %
    horizontal slack, so the lattice may rearrange: measured, single grains drop by up to
    0.87 d within 0.1 s; that is not asserted on.)"""
    c = packed_config(4, restitution=law, gamma=gamma)
    with pytest.raises(tg.ConfigError, match="fit in triangular rows"):
        tg.placement.initial_state(packed_config(4, n_particles=c.n_particles + 1))
    traj = tg.simulate(c, record_dtype=np.float64)
    assert_invariants(traj, PACKED_OVERLAP_TOL)
    assert traj.metadata["counters"]["max_wall_penetration"] < 0.05 * D


# ----------------------------------------------------------------------------- f32 vs f64
@pytest.mark.validation  # statistics of two long runs
def test_f32_and_f64_agree_on_statistics():
    """A chaotic driven scene: trajectories decorrelate, so compare statistics. f32 must match
    f64 early on (first 2 ms, before the chaos amplifies round-off; at 10 ms they differ by
    ~0.01 d already) to 1e-3 d, and time-averaged c.m. height
    and kinetic energy within 15 % (statistical noise of a short run; measured: a few %)."""
    base = dict(n_particles=120, width=40 * D, height=14 * D, gamma=20.0,
                restitution=tg.DryRestitution(), duration=0.6, frames_per_cycle=25, seed=4)
    runs = tg.simulate_many([tg.SimulationConfig(precision=p, **base) for p in ("f64", "f32")],
                            record_dtype=np.float64)
    a, b = runs
    early = a.time <= 0.002
    diff = np.abs(a.position[early] - b.position[early])
    diff[..., 0] = np.minimum(diff[..., 0], a.config.width - diff[..., 0])
    assert diff.max() < 1e-3 * D
    late = a.time > 0.2
    for stat in (lambda t: container_frame(t)[late].mean(),
                 lambda t: t.kinetic_energy()[late].mean()):
        sa, sb = stat(a), stat(b)
        assert abs(sb / sa - 1) < 0.15, (sa, sb)
    assert_invariants(b, E0_OVERLAP_TOL)


# ----------------------------------------------------------------------------- elastic energy
def elastic_energy_drift(dt):
    c = tg.SimulationConfig(n_particles=40, width=20 * D, height=14 * D, gamma=0.0,
                            restitution=tg.ConstantRestitution(1.0), rest_velocity=0.0,
                            frequency=50.0, frames_per_cycle=20, duration=0.3, dt=dt, seed=5)
    pos, _ = tg.placement.initial_state(c)
    vel = np.random.default_rng(8).normal(0.0, 0.2, (c.n_particles, 2))
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    energy = traj.kinetic_energy() + c.mass * c.gravity * traj.position[..., 1].sum(axis=1)
    # Scale: the energy above the ground state (all particles resting on the bottom).
    scale = energy[0] - c.n_particles * c.mass * c.gravity * c.radius
    return (energy - energy[0]) / scale, traj


def test_elastic_system_under_gravity_gains_no_energy():
    """e = 1 everywhere, gravity, still walls: E = KE + m g z is conserved to round-off at two
    time steps. Wall impacts back off along the exact parabolic relative path (a linear back-off
    gained +2.4e-3 of the free energy in 0.5 s at dt = 1e-5, first order in dt)."""
    for dt in (1e-5, 5e-6):
        drift, traj = elastic_energy_drift(dt)
        assert traj.metadata["counters"]["wall_collisions"] > 50
        assert traj.metadata["counters"]["pair_collisions"] > 50
        assert np.abs(drift).max() < 1e-10, (dt, np.abs(drift).max())


# ----------------------------------------------------------------------------- error paths
@pytest.mark.parametrize("field", ["gamma", "gravity", "frequency", "width", "height", "dt",
                                   "rest_velocity", "tangential_restitution"])
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_parameters_are_refused(field, value):
    with pytest.raises(tg.ConfigError) as info:
        tg.SimulationConfig(**{field: value})
    message = str(info.value)
    assert f"SimulationConfig.{field} = {value!r}" in message and "invalid" in message


def test_non_finite_initial_state_is_refused():
    c = tg.SimulationConfig(n_particles=2, width=20 * D, height=14 * D, gamma=0.0)
    pos = np.array([[5 * D, 3 * D], [9 * D, 3 * D]])
    with pytest.raises(tg.ConfigError, match=r"velocity\[1\].*not finite"):
        tg.simulate(c, initial_state=tg.InitialState(pos, np.array([[0, 0], [np.nan, 0.0]])))
    with pytest.raises(tg.ConfigError, match=r"position\[0\].*not finite"):
        tg.simulate(c, initial_state=tg.InitialState(np.array([[np.inf, 3 * D], [9 * D, 3 * D]])))


def test_too_many_particles_for_a_small_lattice_box():
    c = packed_config(2)
    with pytest.raises(tg.ConfigError, match=f"at most {c.n_particles} particles fit"):
        tg.simulate(packed_config(2, n_particles=c.n_particles + 1))
    with pytest.raises(tg.ConfigError, match="random placement"):
        tg.simulate(packed_config(2, placement="random"))


@pytest.mark.parametrize("code,needle", [(STATUS_ESCAPED, "left the container"),
                                         (STATUS_NAN, "became NaN")])
def test_escape_and_nan_messages_name_the_fix(code, needle):
    """The message each stop gives, for any particle, value and time (the NaN stop cannot be
    provoked through the public API, inputs are validated; the escape and the pair-list overflow
    are provoked in the two tests below)."""
    c = tg.SimulationConfig()
    msg = driver._status_error(c, code, 17, 0.02, 1.25)
    assert needle in msg and "particle 17" in msg and "t = 1.25 s" in msg
    assert "dt" in msg and "error.trajectory" in msg
    if code == STATUS_ESCAPED:
        assert "n_sweeps" in msg and "0.02 m" in msg


def _fail_beside_a_healthy_run(config, bad_start):
    """Run ``config`` twice in one batch, from its own placement and from ``bad_start``: the
    bad system must raise, the healthy one finish. Returns the SimulationError."""
    with pytest.raises(tg.SimulationError) as info:
        tg.simulate_many([config, config], initial_states=[None, bad_start],
                         record_dtype=np.float64)
    err = info.value
    assert err.system == 1
    healthy = err.trajectories[0]
    assert healthy.n_frames == config.n_frames and healthy.metadata["status"] == 0
    # Checks run every few steps and before every recorded frame, and the engine cannot make a
    # particle this fast (the config checks dt against the fastest expected impact), so the
    # breakdown can only come from the initial state and trips within the first frame: the
    # trajectory keeps frame 0, the initial state itself.
    partial = err.trajectory
    assert partial.n_frames == 1 and partial.metadata["status"] != 0
    np.testing.assert_array_equal(partial.position[0], bad_start.position)
    np.testing.assert_array_equal(partial.velocity[0], bad_start.velocity)
    return err


def test_a_particle_crossing_the_container_in_one_step_escapes():
    """STATUS_ESCAPED for real: the walls put every particle back each step by reflecting its
    overshoot, so a particle gets out only if it overshoots the lid by more than the container
    height in one step, i.e. moves faster than ~L_z/dt. The config refuses such a dt for the
    expected speeds, but an InitialState velocity is not limited: 3 L_z/dt upwards (e = 1
    walls) lands the particle below the bottom after one reflection."""
    c = tg.SimulationConfig(n_particles=2, width=20 * D, height=14 * D, gamma=0.0,
                            frequency=50.0, restitution=tg.ConstantRestitution(1.0),
                            frames_per_cycle=100, duration=0.01)
    crossing = c.height / c.time_step
    pos = np.array([[5 * D, 7 * D], [12 * D, 3 * D]])
    vel = np.array([[0.0, 3 * crossing], [0.1, 0.0]])
    err = _fail_beside_a_healthy_run(c, tg.InitialState(pos, vel))
    assert err.trajectory.metadata["status"] == STATUS_ESCAPED
    message = str(err)
    assert message.startswith("system 1: simulation stopped at t = ")
    # The cause (left the container, by crossing it in one step) and the fix (the initial
    # velocity or dt), with the numbers that apply.
    assert "a particle left the container (particle 0" in message
    assert f"L_z/dt = {crossing:.3g} m/s" in message
    assert "InitialState.velocity below" in message and "SimulationConfig.dt" in message
    assert "error.trajectory" in message


def test_particles_crossing_each_other_in_one_step_overflow_the_pair_list():
    """STATUS_PAIR_OVERFLOW for real. The list holds PAIRS_PER_PARTICLE = 8 pairs per particle,
    and equal disks that do not overlap have at most 9 neighbours within (1 + SKIN) d = 1.5 d
    (two centres at <= 1.5 d from a third and >= d apart subtend >= arccos(1 - 1/4.5) = 38.9
    deg, so 4.5 pairs per particle at most): no legal packing overflows it. 24 disks on a ring
    of radius 4 d (1.04 d apart), each launched at the centre so fast that one step lands them
    all within 0.12 d of it, give 24 * 23 / 2 = 276 pairs > 8 * 24 = 192; the build in the
    first step reports it."""
    c = tg.SimulationConfig(n_particles=24, width=20 * D, height=14 * D, gamma=0.0,
                            gravity=0.0, frequency=50.0,
                            restitution=tg.ConstantRestitution(1.0), frames_per_cycle=100,
                            duration=0.01)
    n = c.n_particles
    assert n * (n - 1) // 2 > PAIRS_PER_PARTICLE * n
    ring = 4 * D
    angle = 2 * np.pi * np.arange(n) / n
    radial = np.column_stack([np.cos(angle), np.sin(angle)])
    pos = np.array([10 * D, 7 * D]) + ring * radial
    vel = -(0.97 * ring / c.time_step) * radial
    err = _fail_beside_a_healthy_run(c, tg.InitialState(pos, vel))
    assert err.trajectory.metadata["status"] == STATUS_PAIR_OVERFLOW
    message = str(err)
    assert message.startswith(f"system 1: simulation stopped at t = {c.time_step:.6g} s")
    assert "(276 pairs closer than (1 + SKIN) d = 1.5 d" in message
    # It names the cause (massive overlap: the state broke down) and a fix that exists (the
    # initial velocities or dt), and says the capacity is a constant, not a setting.
    assert f"PAIRS_PER_PARTICLE = {PAIRS_PER_PARTICLE}" in message and "not a setting" in message
    assert "state broke down" in message
    assert "InitialState.velocity below" in message and "SimulationConfig.dt" in message
    assert "particle -1" not in message


def test_a_nan_stops_the_engine_before_the_frame_is_recorded():
    """Engine level (the public API validates inputs): a NaN velocity put into one particle
    stops that system with STATUS_NAN naming the particle within CHECK_EVERY steps; the frame
    is not recorded, and a healthy system in the same batch runs on."""
    from taichi_grains.placement import initial_state

    from taichi_grains.engine import BatchEngine
    from taichi_grains.engine.batch import CHECK_EVERY

    tg.init()
    c = tg.SimulationConfig(n_particles=50, width=40 * D, duration=0.01)
    pos, vel = initial_state(c)
    bad = vel.copy()
    bad[17, 1] = np.nan
    eng = BatchEngine(2, c.n_particles, diameter=c.diameter, width=c.width, height=c.height,
                      periodic_z=False, precision="f64", chunk_frames=4)
    eng.load([driver._system_parameters(c, pos, bad), driver._system_parameters(c, pos, vel)])
    done = eng.advance(4)
    codes, particles, _, steps = eng.status_info()
    eng.free()
    assert done.tolist() == [0, 4]
    assert codes.tolist() == [STATUS_NAN, 0] and particles[0] == 17
    assert steps[0] <= CHECK_EVERY


# ----------------------------------------------------------------------------- wet bed, Gamma < 1
def test_wet_bed_vibrated_below_takeoff_does_not_sink():
    """3.5 rows of wet grains on a plate at Gamma = 0.8 (no take-off: the plate never
    accelerates down faster than g) for 2 s: the bed rides the plate. Container-frame c.m. height
    settles by < 0.1 d at first (the lattice has 3 % horizontal slack, so rows sink into each
    other by ~0.02 d each; measured 0.04 d) and then moves < 1e-3 d over the last second,
    overlaps <= 1e-3 d, and the
    bottom row never leaves the plate by more than 1e-3 d."""
    c = tg.SimulationConfig(n_particles=100, width=30 * D, height=14 * D, gamma=0.8,
                            restitution=tg.WetRestitution(), placement="lattice", duration=2.0,
                            frames_per_cycle=5)
    traj = tg.simulate(c, record_dtype=np.float64)
    zc = container_frame(traj)
    zcm = zc.mean(axis=1)
    assert abs(zcm[0] - zcm[-1]) < 0.1 * D
    late = traj.time > 1.0
    assert np.ptp(zcm[late]) <= 1e-3 * D, np.ptp(zcm[late]) / D
    bottom = zc[:, zc[0] < c.radius + 0.1 * D]
    assert bottom[1:].max() - c.radius < 1e-3 * D  # frame 0: the placement gap 1e-3 d
    assert_invariants(traj, 1e-3)
