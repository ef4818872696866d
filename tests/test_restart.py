"""Continuing a run from a saved trajectory: its time, drive phase and engine bookkeeping."""

import numpy as np
import pytest

import taichi_grains as tg
from taichi_grains.errors import ConfigError

D = 0.8e-3


@pytest.mark.parametrize("suffix", [".npz", ".h5"])
@pytest.mark.parametrize("rough", [False, True])
def test_a_run_continued_from_its_file_equals_the_whole_run_bit_for_bit(tmp_path, suffix, rough):
    """The engine checkpoint (step count, Verlet list and its reference positions, x order,
    predicted shift) travels in the file's metadata, so the second half repeats exactly what
    the uninterrupted run did (the paper's scene: walls, dense wet clusters, and spins)."""
    cfg = (tg.SimulationConfig.paper("wet", "closure", duration=0.12, seed=4) if rough
           else tg.SimulationConfig(duration=0.12, seed=4))
    whole = tg.simulate(cfg, record_dtype=np.float64)
    first = tg.simulate(cfg.replace(duration=0.06), record_dtype=np.float64)
    path = tmp_path / f"first{suffix}"
    first.save(path)
    start = tg.InitialState.from_trajectory(tg.Trajectory.load(path))
    assert start.time == pytest.approx(0.06) and start.checkpoint is not None
    second = tg.simulate(cfg.replace(duration=0.06), initial_state=start,
                         record_dtype=np.float64)
    k = first.n_frames - 1
    np.testing.assert_allclose(second.time, whole.time[k:], rtol=0, atol=1e-12)
    assert np.array_equal(second.position, whole.position[k:])
    assert np.array_equal(second.velocity, whole.velocity[k:])
    assert np.array_equal(second.angular_velocity, whole.angular_velocity[k:])
    assert np.array_equal(second.final_position, whole.final_position)
    np.testing.assert_allclose(second.container_z, whole.container_z[k:], atol=1e-15)


def test_continuing_without_checkpoint_keeps_time_and_drive_phase():
    """A state given at t > 0 without bookkeeping: the container is at z_c(t), frames carry
    their true times, and the state is checked against the container at that time."""
    lone = tg.SimulationConfig(n_particles=1, duration=0.02)
    z_c = lone.amplitude * np.sin(lone.angular_frequency * 0.1)
    run = tg.simulate(lone, initial_state=tg.InitialState(np.array([[5 * D, z_c + 6 * D]]),
                                                          time=0.1))
    assert run.time[0] == pytest.approx(0.1) and run.time[-1] == pytest.approx(0.12)
    np.testing.assert_allclose(run.container_z, lone.amplitude * np.sin(
        lone.angular_frequency * run.time), atol=1e-15)
    with pytest.raises(ConfigError, match=r"outside the container: .* at t = 0.1 s"):
        tg.simulate(lone, initial_state=tg.InitialState(np.array([[5 * D, z_c - D]]),
                                                        time=0.1))


def test_continuation_time_must_be_a_whole_number_of_steps():
    cfg = tg.SimulationConfig(n_particles=1, duration=0.01)
    bad = tg.InitialState(np.array([[5 * D, 6 * D]]), time=0.3 * cfg.time_step)
    with pytest.raises(ConfigError, match=r"InitialState.time = .* must be a whole number of"
                                          r" time steps"):
        tg.simulate(cfg, initial_state=bad)
    first = tg.simulate(cfg)
    moved = tg.InitialState.from_trajectory(first)
    other = cfg.replace(frames_per_cycle=60)  # another dt: the checkpoint does not belong
    with pytest.raises(ConfigError, match=r"checkpoint is at step .* another time step|whole"
                                          r" number of time steps"):
        tg.simulate(other, initial_state=moved)


def test_the_checkpoint_check_knows_every_key_the_engine_writes():
    """placement.check_checkpoint (no Taichi) lists the keys of engine/state.py's checkpoint."""
    from taichi_grains.engine.state import CHECKPOINT_KEYS
    from taichi_grains.simulation.placement import CHECKPOINT_FIELDS

    assert set(CHECKPOINT_FIELDS) == set(CHECKPOINT_KEYS)
