"""Spheres in three dimensions (``SimulationConfig(depth=...)``, engine/spheres/), checked against
closed forms and independent references: the exact driven ball, the exact reflections off the
front and back walls, a layer one diameter deep that stays in its plane, energy and momentum of
elastic systems to round-off, the rolling limit 5/7 of a sphere sliding in any direction, and
equipartition of a perfectly rough elastic gas; plus restart, batches and bad input."""

import math

import numpy as np
import pytest
from conftest import D

import taichi_grains as tg
from taichi_grains.errors import ConfigError

Q = 0.4
A = 0.5 * D


def cell(**changes):
    """A still 20 d x 6 d x 14 d cell (one compile shared by the small tests)."""
    base = dict(n_particles=1, width=20 * D, depth=6 * D, height=14 * D, gamma=0.0,
                restitution=tg.ConstantRestitution(1.0), rest_velocity=0.0, duration=0.02,
                frames_per_cycle=100)
    base.update(changes)
    return tg.SimulationConfig(**base)


def test_a_ball_in_the_cell_follows_the_exact_driven_orbit():
    """The 2D test's ball (e = 0.5, e_t = 0.7, Gamma = 5, dropped from rest) in a cell 6 d deep,
    moving along x and not along y: the vertical orbit is that of ``reference.simulate_ball``
    (an exact event-driven ball), y never changes, and v_x = e_t^k v_x0 after k impacts."""
    from taichi_grains.reference import simulate_ball

    f, e, e_t, vx0 = 70.0, 0.5, 0.7, 0.05
    c = cell(gamma=5.0, frequency=f, restitution=tg.ConstantRestitution(e),
             tangential_restitution=e_t, frames_per_cycle=1500, duration=0.1)
    assert c.steps_per_frame == 1
    x0, y0, z0 = 7 * D, 2.5 * D, 4 * D
    traj = tg.simulate(c, initial_state=tg.InitialState(np.array([[x0, y0, z0]]),
                                                        np.array([[vx0, 0.0, 0.0]])),
                       record_dtype=np.float64)
    ref = simulate_ball(f, c.gamma, law=tg.ConstantRestitution(e), diameter=D, height=c.height,
                        z0=z0, v0=0.0, t_end=c.duration, v_rest=1e-9)
    assert ref.impact_wall.tolist() == ["bottom"] * 4
    assert traj.metadata["counters"]["wall_collisions"] == 4
    z, vz = traj.position[:, 0, 2], traj.velocity[:, 0, 2]
    assert np.abs(z - ref.position(traj.time)).max() < 2e-4 * D
    assert np.abs(vz - ref.velocity(traj.time)).max() < 1e-5 * c.peak_velocity
    assert np.all(traj.position[:, 0, 1] == y0) and np.all(traj.velocity[:, 0, 1] == 0.0)
    hits = np.nonzero(np.abs(np.diff(traj.velocity[:, 0, 0])) > 0)[0]
    assert len(hits) == 4
    np.testing.assert_allclose(traj.velocity[-1, 0, 0], vx0 * e_t**4, rtol=1e-14)


def reflect(y0, vy, t, lo, hi, e):
    """Exact y(t), v_y(t) of a point between walls at lo and hi with restitution e (no
    acceleration): an independent event loop."""
    y, v, now = y0, vy, 0.0
    ys, vs, hits = [], [], 0
    for t_end in t:
        while True:
            wall = hi if v > 0 else lo
            t_hit = now + (wall - y) / v if v != 0 else math.inf
            if t_hit > t_end:
                break
            y, v, now, hits = wall, -e * v, t_hit, hits + 1
        y, now = y + v * (t_end - now), t_end
        ys.append(y)
        vs.append(v)
    return np.array(ys), np.array(vs), hits


def test_front_and_back_walls_reflect_with_the_wall_law():
    """No gravity: a sphere crossing the cell diagonally rebounds off the front and back walls
    with v_y' = -e v_y and v_x, v_z scaled by e_t (the wall law of bottom and lid), on the
    exact straight paths between impacts (the back-off)."""
    e, e_t = 0.8, 0.9
    c = cell(gravity=0.0, restitution=tg.ConstantRestitution(e), tangential_restitution=e_t,
             duration=0.05, frames_per_cycle=50)
    v0 = np.array([0.03, 0.6, 0.0])
    traj = tg.simulate(c, initial_state=tg.InitialState(np.array([[5 * D, 3 * D, 7 * D]]),
                                                        v0[None]), record_dtype=np.float64)
    y_ref, vy_ref, hits = reflect(3 * D, v0[1], traj.time, A, c.depth - A, e)
    assert hits >= 4 and traj.metadata["counters"]["wall_collisions"] == hits
    np.testing.assert_allclose(traj.position[:, 0, 1], y_ref, atol=1e-9 * D)
    np.testing.assert_allclose(traj.velocity[:, 0, 1], vy_ref, rtol=1e-13, atol=1e-15)
    # v_x after k impacts, and x as the integral of it (exact times of the impacts).
    k = np.array([reflect(3 * D, v0[1], [t], A, c.depth - A, e)[2] for t in traj.time])
    np.testing.assert_allclose(traj.velocity[:, 0, 0], v0[0] * e_t**k, rtol=1e-13)
    assert np.all(traj.position[:, 0, 2] == 7 * D)


def test_a_layer_one_diameter_deep_stays_in_its_plane():
    """depth = d, every v_y = 0: every normal lies in the x-z plane, so y stays d/2 and v_y
    stays 0 exactly, and rough spheres spin about y only; the driven layer is agitated."""
    for friction in (None, tg.CoulombFriction(0.5, 0.35)):
        c = tg.SimulationConfig.paper("dry", n_particles=150, width=60 * D, depth=D,
                                      duration=0.03, friction=friction,
                                      inertia_factor=Q)
        traj = tg.simulate(c, record_dtype=np.float64)
        assert np.all(traj.position[..., 1] == 0.5 * D)
        assert np.all(traj.velocity[..., 1] == 0.0)
        assert traj.metadata["counters"]["pair_collisions"] > 500
        if friction is not None:
            assert np.all(traj.angular_velocity[..., ::2] == 0.0)
            assert np.any(traj.angular_velocity[..., 1] != 0.0)


def elastic_gas(n, **changes):
    base = dict(n_particles=n, width=12 * D, depth=12 * D, height=12 * D, gamma=0.0,
                gravity=0.0, periodic_y=True, periodic_z=True,
                restitution=tg.ConstantRestitution(1.0), rest_velocity=0.0, duration=0.05,
                frames_per_cycle=50, dt=5e-6, frequency=1 / 0.05)
    base.update(changes)
    c = tg.SimulationConfig(**base)
    pos, _ = tg.placement.initial_state(c)
    vel = np.random.default_rng(4).normal(0.0, 0.1, (n, 3))
    vel -= vel.mean(axis=0)
    return c, tg.InitialState(pos, vel)


def test_elastic_gas_keeps_energy_and_momentum_to_round_off():
    c, start = elastic_gas(500)
    traj = tg.simulate(c, initial_state=start, record_dtype=np.float64)
    assert traj.metadata["counters"]["pair_collisions"] > 2000
    ke = traj.kinetic_energy()
    assert np.max(np.abs(ke / ke[0] - 1)) < 1e-12
    p = traj.velocity.sum(axis=1)
    assert np.max(np.abs(p)) < 1e-13 * np.abs(start.velocity).sum()


def test_elastic_layer_under_gravity_keeps_total_energy():
    """Still walls on all four sides of the cell, gravity, e = 1: KE + m g z to round-off."""
    c = cell(n_particles=40, duration=0.3, frames_per_cycle=10)
    pos, _ = tg.placement.initial_state(c)
    vel = np.random.default_rng(1).normal(0.0, 0.2, (c.n_particles, 3))
    traj = tg.simulate(c, initial_state=tg.InitialState(pos, vel), record_dtype=np.float64)
    energy = traj.kinetic_energy() / c.mass + c.gravity * (traj.z - A).sum(1)
    assert traj.metadata["counters"]["wall_collisions"] > 500
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-10


@pytest.mark.parametrize("direction", [0.0, 0.7, math.pi / 2])
def test_a_sphere_sliding_in_any_direction_ends_rolling_at_five_sevenths(direction):
    """On the still bottom, sliding at v0 along (cos phi, sin phi): it decelerates at mu g until
    the contact point stops, then rolls at v0 / (1 + q) = 5/7 v0 along the same direction with
    w = z x v / a, at t = q v0 / ((1 + q) mu g)."""
    mu, v0 = 0.1, 0.2
    c = cell(depth=40 * D, width=40 * D, gamma=0.0, restitution=tg.DryRestitution(),
             rest_velocity=None, friction=tg.CoulombFriction(mu, 0.0), duration=0.1,
             frames_per_cycle=100)
    u = np.array([math.cos(direction), math.sin(direction), 0.0])
    traj = tg.simulate(c, initial_state=tg.InitialState(np.array([[8 * D, 4 * D, A]]),
                                                        (v0 * u)[None]),
                       record_dtype=np.float64)
    v, w = traj.velocity[:, 0], traj.angular_velocity[:, 0]
    np.testing.assert_allclose(v[-1], v0 / (1 + Q) * u, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(A * w[-1], np.cross([0.0, 0.0, 1.0], v[-1]), rtol=1e-9,
                               atol=1e-12)
    speed = np.linalg.norm(v[:, :2], axis=1)
    t_roll = Q * v0 / ((1 + Q) * mu * c.gravity)
    rolling = np.abs(speed - v0 / (1 + Q)) < 1e-9 * v0
    assert abs(traj.time[np.argmax(rolling)] - t_roll) <= 2 * c.frame_interval
    sliding = traj.time < 0.9 * t_roll
    slope = np.polyfit(traj.time[sliding], speed[sliding], 1)[0]
    assert slope == pytest.approx(-mu * c.gravity, rel=1e-6)
    np.testing.assert_allclose(traj.z[:, 0], A, atol=1e-12)


def test_perfectly_rough_elastic_gas_reaches_equipartition():
    """beta = 1, e_n = 1: every impact keeps translation + spin energy, and the spins, initially
    zero, take their equal share: I <w_k^2> = m <v_k^2> for each of the three axes."""
    c, start = elastic_gas(500, friction=tg.CoulombFriction(1e6, 1.0), duration=0.2,
                           frequency=5.0)
    traj = tg.simulate(c, initial_state=start, record_dtype=np.float64)
    energy = traj.kinetic_energy() + traj.rotational_energy()
    assert traj.metadata["counters"]["pair_collisions"] > 5000
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-12
    late = traj.time > 0.5 * c.duration
    trans = c.mass * np.mean(traj.velocity[late] ** 2, axis=(0, 1))
    rot = c.moment_of_inertia * np.mean(traj.angular_velocity[late] ** 2, axis=(0, 1))
    mean = trans.mean()
    np.testing.assert_allclose(trans / mean, 1.0, atol=0.1)
    np.testing.assert_allclose(rot / mean, 1.0, atol=0.1)


def test_restart_is_exact_and_a_batch_equals_single_runs():
    c = tg.SimulationConfig.paper("wet", n_particles=120, width=40 * D, depth=1.25 * D,
                                  duration=0.02, friction=tg.CoulombFriction(0.5, 0.35))
    whole = tg.simulate(c, record_dtype=np.float64)
    first = tg.simulate(c.replace(duration=0.01), record_dtype=np.float64)
    rest = tg.simulate(c.replace(duration=0.01),
                       initial_state=tg.InitialState.from_trajectory(first),
                       record_dtype=np.float64)
    assert np.array_equal(rest.final_position, whole.final_position)
    assert np.array_equal(rest.final_angular_velocity, whole.final_angular_velocity)
    other = c.replace(gamma=20.0)
    both = tg.simulate_many([other, c], record_dtype=np.float64)
    assert np.array_equal(both[1].position, whole.position)
    assert np.array_equal(both[1].angular_velocity, whole.angular_velocity)
    assert not np.array_equal(both[0].position, whole.position)


def test_bad_depths_are_refused_with_the_rule():
    with pytest.raises(ConfigError, match=r"depth = 0.0004 m is invalid: .*at least one"
                                          r" diameter"):
        tg.SimulationConfig(depth=0.5 * D)
    with pytest.raises(ConfigError, match=r"periodic_y = True is invalid: .*needs a third"
                                          r" dimension.*Give a depth"):
        tg.SimulationConfig(periodic_y=True)
    with pytest.raises(ConfigError, match=r"depth = .* with periodic_y it must be at least 4.5"):
        tg.SimulationConfig(depth=2 * D, periodic_y=True)
    with pytest.raises(ConfigError, match=r"n_particles = 5000 is invalid for placement="
                                          r"'random': it fills a volume fraction"):
        tg.SimulationConfig(n_particles=5000, depth=1.25 * D)
    with pytest.raises(ConfigError, match=r"at most \d+ spheres fit in the lattice"):
        tg.SimulationConfig(n_particles=5000, depth=1.25 * D, placement="lattice")
    with pytest.raises(ConfigError, match=r"InitialState.position has shape \(1, 2\).*\(1, 3\)"):
        tg.simulate(cell(), initial_state=tg.InitialState(np.array([[5 * D, 7 * D]])))
    with pytest.raises(ConfigError, match=r"has y = .* outside the cell"):
        tg.simulate(cell(), initial_state=tg.InitialState(np.array([[5 * D, 0.2 * D, 7 * D]])))


def test_a_two_dimensional_config_writes_no_third_dimension_fields():
    """Sweep keys and files of 2D runs stay those of the versions before spheres."""
    c = tg.SimulationConfig()
    assert "depth" not in c.to_dict() and "periodic_y" not in c.to_dict()
    s = tg.SimulationConfig(depth=1.25 * D)
    assert s.to_dict()["depth"] == 1.25 * D
    assert tg.SimulationConfig.from_json(s.to_json()) == s


def test_the_placement_knows_the_engine_pair_capacity():
    from taichi_grains.engine.spheres import PAIRS_PER_SPHERE
    from taichi_grains.simulation import placement_3d

    assert placement_3d.PAIRS_PER_SPHERE == PAIRS_PER_SPHERE


@pytest.mark.parametrize("placement", ["random", "lattice"])
def test_placement_in_three_dimensions_has_no_overlap_and_stays_inside(placement):
    from scipy.spatial import cKDTree

    c = tg.SimulationConfig(n_particles=1500, width=60 * D, depth=10 * D, height=14 * D,
                            placement=placement)
    pos, vel = tg.placement.initial_state(c)
    assert pos.shape == (1500, 3) and not np.any(vel)
    assert pos[:, 1].min() >= A and pos[:, 1].max() <= c.depth - A
    assert pos[:, 2].min() >= A and pos[:, 2].max() <= c.height - A
    tree = cKDTree(pos + [0, c.depth, c.height], boxsize=[c.width, 4 * c.depth, 4 * c.height])
    assert not tree.query_pairs(D)


@pytest.mark.parametrize("name", ["run.npz", "run.h5"])
def test_files_keep_three_components_and_the_spins(tmp_path, name):
    c = cell(n_particles=3, duration=0.002, friction=tg.CoulombFriction(0.5, 0.35))
    t = np.arange(c.n_frames) * c.frame_interval
    rng = np.random.default_rng(1)
    pos = rng.uniform(0, 1e-3, (t.size, 3, 3)).astype(np.float32)
    spin = rng.normal(size=(t.size, 3, 3)).astype(np.float32)
    run = tg.Trajectory(t, pos, 2 * pos, np.zeros(t.size), c, {"note": 1},
                        pos[-1].astype(float), pos[-1].astype(float), spin,
                        spin[-1].astype(float))
    run.save(tmp_path / name)
    back = tg.Trajectory.load(tmp_path / name)
    assert back.config == c and back.dim == 3
    for field in ("position", "velocity", "angular_velocity"):
        assert np.array_equal(getattr(back, field), getattr(run, field))
    assert np.array_equal(back.final_angular_velocity, run.final_angular_velocity)
    part = tg.Trajectory.load(tmp_path / name, frames=slice(1, 3))
    assert part.position.shape == (2, 3, 3) and part.angular_velocity.shape == (2, 3, 3)


def test_the_command_line_simulates_spheres_into_hdf5(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "cell.h5"
    proc = subprocess.run([sys.executable, "-m", "taichi_grains", "simulate", "--n-particles",
                           "40", "--width", str(20 * D), "--depth", str(6 * D), "--height",
                           str(14 * D), "--gamma", "0", "--law", "constant", "--e", "1",
                           "--rest-velocity", "0", "--duration", "0.02",
                           "--frames-per-cycle", "100", "--out", str(out), "--no-progress"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    traj = tg.Trajectory.load(out)
    assert traj.position.shape == (traj.n_frames, 40, 3) and traj.config.depth == 6 * D
    assert traj.metadata["complete"]
    bad = subprocess.run([sys.executable, "-m", "taichi_grains", "simulate", "--periodic-y",
                          "--duration", "0.01", "--out", str(tmp_path / "x.h5")],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "periodic_y = True is invalid" in bad.stderr


@pytest.mark.validation  # two 3 s runs of the reference point
def test_a_cell_one_diameter_deep_gives_the_2d_engines_temperature_at_the_reference_point():
    """Smooth spheres in a cell d deep are disks (every normal in the plane): T~ of the sphere
    engine and of the 2D engine agree within their seed spread (0.001 dry, 0.02 wet over 7 s;
    the thin-cell study measured 1.972 and 1.488 against the 2D 1.971 and 1.504)."""
    from taichi_grains.analysis import rescaled_temperature_of

    for law, tolerance in (("dry", 0.01), ("wet", 0.05)):
        c = tg.SimulationConfig.paper(law, duration=3.0)
        temps = []
        for config in (c, c.replace(depth=D)):
            traj = tg.simulate(config)
            temps.append(float(np.nanmean(rescaled_temperature_of(traj)[traj.time > 0.5])))
        assert temps[1] == pytest.approx(temps[0], rel=tolerance), (law, temps)


def test_a_sphere_too_fast_stops_the_run_and_is_named():
    """The checks (a screen over all spheres, then the ordered pass) stop a sphere moving more
    than 0.25 d per step, name the first such sphere and its speed, and keep the frames
    before."""
    import re

    c = cell(n_particles=3)
    limit = 0.25 * D / c.time_step  # [m/s]
    # Along x on lines more than d apart in (y, z): the fast spheres meet nothing.
    pos = np.array([[3 * D, 3 * D, 7 * D], [10 * D, 1.5 * D, 7 * D], [16 * D, 4.5 * D, 10 * D]])
    vel = np.zeros((3, 3))
    vel[1, 0] = 1.5 * limit
    vel[2, 0] = -2.0 * limit  # faster, but later in index order
    with pytest.raises(tg.SimulationError) as info:
        tg.simulate(c, initial_state=tg.InitialState(pos, vel))
    message = str(info.value)
    assert "0.25 d in one step" in message and "particle 1," in message
    speed = float(re.search(r"speed ([0-9.e+-]+) m/s", message).group(1))
    assert speed == pytest.approx(1.5 * limit, rel=1e-3)
    assert info.value.trajectory.n_frames >= 1


def test_a_nan_stops_the_sphere_engine_and_names_the_sphere():
    """Engine level (the public API validates inputs): a NaN velocity in one sphere stops that
    system with STATUS_NAN naming it within CHECK_EVERY steps, and a healthy system in the same
    batch runs on."""
    from taichi_grains.engine.checks import CHECK_EVERY, STATUS_NAN
    from taichi_grains.engine.spheres import SphereEngine
    from taichi_grains.simulation import driver

    c = cell(n_particles=3)
    pos = np.array([[3 * D, 3 * D, 7 * D], [10 * D, 3 * D, 7 * D], [16 * D, 3 * D, 7 * D]])
    vel = np.full((3, 3), 0.01)
    bad = vel.copy()
    bad[2, 1] = np.nan
    eng = SphereEngine(2, 3, diameter=D, width=c.width, depth=c.depth, height=c.height,
                       periodic_y=False, periodic_z=False, precision="f64", chunk_frames=4)
    eng.load([driver._system_parameters(c, pos, bad), driver._system_parameters(c, pos, vel)])
    done = eng.advance(4)
    codes, particles, _, steps = eng.status_info()
    eng.free()
    assert done.tolist() == [0, 4]
    assert codes.tolist() == [STATUS_NAN, 0] and particles[0] == 2
    assert steps[0] <= CHECK_EVERY


@pytest.mark.parametrize("law", ["dry", "wet"])
def test_no_sphere_pair_outside_the_list_comes_closer_than_the_rebuild_test_allows(law):
    """Step by step through the thin cell at the reference point (sphere revision 2, no margin
    for the coming step's corrections): every pair closer than (1 + SKIN) d less the sum of
    the two largest |u_i - c| is listed, u_i the displacement since the build (the engine's
    ``build_pos``) and c their mean (any common vector is valid:
    docs/model.md#spheres-in-three-dimensions); and every contact (closer than d) is
    listed."""
    from scipy.spatial import cKDTree

    from taichi_grains.engine.neighbours import SKIN
    from taichi_grains.engine.spheres import SphereEngine
    from taichi_grains.simulation import driver

    base = tg.SimulationConfig.paper(law, duration=0.02)
    c = base.replace(depth=1.25 * base.diameter)
    start = tg.simulate(c)  # a layer in motion, hit by the bottom
    eng = SphereEngine(1, c.n_particles, diameter=c.diameter, width=c.width, depth=c.depth,
                       height=c.height, periodic_y=False, periodic_z=False,
                       precision=c.precision, chunk_frames=1)
    cp = start.metadata["checkpoint"]
    system = driver._system_parameters(c, start.final_position, start.final_velocity,
                                       checkpoint=cp, start=cp["step"])
    steps = 300
    system.update(steps_per_frame=1, frames=steps)
    eng.load([system])
    s = eng.state_fields
    n, reach = c.n_particles, (1 + SKIN) * c.diameter
    builds0 = eng.counter_values()[0]["list_rebuilds"]
    checked = contacts = 0
    for _ in range(steps):
        assert eng.advance(1)[0] == 1
        pos = eng.state()[0][0, :n]
        u = pos - s.build_pos.to_numpy()[0, :n]
        u[:, 0] -= c.width * np.round(u[:, 0] / c.width)
        # A pair is at most the sum of its two deviations apart: the two largest bound it.
        delta = np.sort(np.sqrt(((u - u.mean(axis=0)) ** 2).sum(axis=1)))[-2:].sum()
        listed = np.sort(s.cells.pairs(0), axis=1) @ [n, 1]
        tree = cKDTree(pos + [0.0, 1.0, 1.0], boxsize=[c.width, 1e9, 1e9])
        near = tree.query_pairs(reach - delta, output_type="ndarray") @ [n, 1]
        missing = np.setdiff1d(near, listed)
        assert missing.size == 0, ([divmod(int(k), n) for k in missing[:5]], delta / c.diameter)
        touching = tree.query_pairs((1 - 1e-9) * c.diameter, output_type="ndarray") @ [n, 1]
        missing = np.setdiff1d(touching, listed)
        assert missing.size == 0, ("unlisted contacts", [divmod(int(k), n) for k in missing])
        checked += len(near)
        contacts += len(touching)
    builds = eng.counter_values()[0]["list_rebuilds"] - builds0
    eng.free()
    # The scene tested the claim: many pairs, many builds, and contacts at the ends of steps
    # (few in the dry layer, whose impacts are resolved within their step).
    assert checked > 100 * steps and contacts >= 1 and 10 < builds < steps / 2, (
        checked, contacts, builds)
