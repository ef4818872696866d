"""BatchEngine.profile_part (benchmarks/step_profile.py): its "step" is the engine's step."""

import numpy as np
import pytest
from taichi_grains.placement import initial_state

import taichi_grains as tg
from taichi_grains import driver
from taichi_grains.engine import BatchEngine
from taichi_grains.engine.batch import PROFILE_PARTS


def _engine(config):
    pos, vel = initial_state(config)
    eng = BatchEngine(1, config.n_particles, diameter=config.diameter, width=config.width,
                      height=config.height, periodic_z=False, precision=config.precision,
                      chunk_frames=2, rough=config.rough)
    system = driver._system_parameters(config, pos, vel)
    system["frames"] = 2
    eng.load([system])
    return eng, system, pos, vel


@pytest.mark.validation  # a benchmark tool's check: two long profiled runs
@pytest.mark.parametrize("law", ["dry", "wet"])
def test_profiled_steps_continue_a_run_bit_for_bit(law):
    # Three frames of a run from the placed state, against 3 * steps_per_frame profiled steps.
    c = tg.SimulationConfig.paper(law).replace(n_particles=200, width=0.05)
    c = c.replace(duration=3 * c.frame_interval)
    traj = tg.simulate(c)
    eng, *_ = _engine(c)
    eng.profile_part("step", 3 * c.steps_per_frame)
    pos, vel, _ = eng.state()
    eng.free()
    assert traj.metadata["steps"] == 3 * c.steps_per_frame
    assert np.array_equal(pos[0], traj.final_position)
    assert np.array_equal(vel[0], traj.final_velocity)


def test_every_part_runs_and_a_rebase_keeps_the_present_state():
    c = tg.SimulationConfig.paper("dry").replace(n_particles=200, width=0.05)
    eng, system, pos0, vel0 = _engine(c)
    for part in PROFILE_PARTS:
        eng.load([system])
        eng.profile_part(part, 3)
    eng.load([system])
    eng.profile_part("step", 40)
    before = eng.state()
    eng.profile_part("rebase", 1)
    after = eng.state()
    eng.free()
    # 40 steps of flight moved the particles; the rebase only re-expresses where they are.
    assert np.abs(before[0][0, :200] - pos0).max() > 1e-6
    np.testing.assert_allclose(after[0], before[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(after[1], before[1], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="part = 'sweep' is invalid"):
        eng.profile_part("sweep", 1)
