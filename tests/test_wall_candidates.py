"""The wall sweep visits only the wall candidates (engine/batch.py, "Wall candidates").

A particle left off the list would keep its penetration after the step, so the invariant
"after every step no particle is below the bottom or above the lid" (the wall impact ends with
the particle on or inside the wall's plane, and one sweep ends every step) is checked at every
step of violent scenes. The digests pin the trajectories to those of engine revision 5 before the
list existed (recorded with the sweep over all particles); the list must not move them by a bit.
"""

import hashlib
import platform

import numpy as np
import pytest

import taichi_grains as tg
from taichi_grains.config import ENGINE_REVISION


def _every_step(config):
    # One step per recorded frame: frame_interval = dt.
    fpc = 2000
    return config.replace(frames_per_cycle=fpc, dt=1.0 / (config.frequency * fpc))


SCENES = {
    # A dense wet layer hit hard by the bottom and thrown against the lid.
    "wet, Gamma 40": tg.SimulationConfig.paper("wet", gamma=40.0, duration=0.06),
    # A dry gas: fast particles, many wall impacts, the layer spread over the height.
    "dry, Gamma 30": tg.SimulationConfig.paper("dry", duration=0.06),
    # Two sweeps and no back-off: pushes move particles between the wall sweeps.
    "wet, push, 2 sweeps": tg.SimulationConfig.paper("wet", gamma=35.0, duration=0.04,
                                                     overlap_correction="push", n_sweeps=2),
    # A thick plastic layer in a low box (8 d) that flies to the lid as a block: the pair list
    # then lasts ~60 steps, so the wall list must be remade as the layer and the container
    # move (without that, a particle crosses the lid).
    "closure wet, thick layer, low lid": tg.SimulationConfig.paper(
        "wet", model="closure", gamma=20.0, height=8 * 0.8e-3, n_particles=1000,
        placement="lattice", duration=0.03),
    # The rough closure, stored in f32.
    "closure wet, f32": tg.SimulationConfig.paper("wet", model="closure", gamma=35.0,
                                                  duration=0.04, precision="f32"),
}


@pytest.mark.parametrize("name", list(SCENES))
def test_no_particle_ends_a_step_inside_a_wall(name):
    c = _every_step(SCENES[name])
    assert c.steps_per_frame == 1
    traj = tg.simulate(c, record_dtype=np.float64)
    z = traj.position[:, :, 1] - traj.container_z[:, None]
    r = 0.5 * c.diameter
    # Round-off only: z_w is recomputed in NumPy for the frames (a missed impact leaves a
    # penetration of order v dt ~ 1e-6 m).
    tol = 1e-12 if c.precision == "f64" else 1e-9
    assert z.min() >= r - tol, (name, z.min() - r)
    assert z.max() <= c.height - r + tol, (name, z.max() - (c.height - r))
    # The scenes do hit the walls, often.
    assert traj.metadata["counters"]["wall_collisions"] > 1000


# sha256 of final position, velocity and spin (float64 bytes) after the runs below, recorded
# with engine revision 5 before the wall-candidate list (its wall sweep visited every particle).
REVISION_5 = {
    "dry":
        "a2ee33c041a7d9790e692fd6e1faeb826703e77ef01c102be96f8fcc711c8655",
    "wet":
        "2c6cb3b0e5a3388cbc1a0c45f63b9551addd44c32ac96d73e6d47cf219064e57",
    "wet, push, 2 sweeps":
        "ad3298aab61557a8c96fa7e715b36c334e9d9b551b9f406a7ac087f9b3ac4e18",
    "closure wet":
        "4e8d926d75c53dd3df65ab3e571dc9f29efe7e5b94fe8d27e62c67ae57e01418",
    "closure dry, f32":
        "9735289477c1a49a742389f0c515a21c72330433ceed7f0408cfc717184da70a",
    "wet, N = 701":
        "86ca02240c69a1c8c6400040d1ba9db044f0c50c7e693ea6f5bd9584cf438569",
}
RUNS = {
    "dry": tg.SimulationConfig.paper("dry", duration=0.2),
    "wet": tg.SimulationConfig.paper("wet", duration=0.2),
    "wet, push, 2 sweeps": tg.SimulationConfig.paper("wet", duration=0.15,
                                                     overlap_correction="push", n_sweeps=2),
    "closure wet": tg.SimulationConfig.paper("wet", model="closure", duration=0.2),
    "closure dry, f32": tg.SimulationConfig.paper("dry", model="closure", duration=0.2,
                                                  precision="f32"),
    "wet, N = 701": tg.SimulationConfig.paper("wet", n_particles=701, seed=3, duration=0.15),
}


def final_digest(traj) -> str:
    h = hashlib.sha256()
    for a in (traj.final_position, traj.final_velocity, traj.final_angular_velocity):
        if a is not None:
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"),
                    reason="digests recorded on x86-64 (bitwise results are per platform)")
@pytest.mark.parametrize("name", list(RUNS))
def test_trajectories_are_those_of_revision_5(name):
    # If this fails after an intended change of the trajectories, bump ENGINE_REVISION and
    # record new digests; if not, the change broke bitwise reproducibility.
    assert ENGINE_REVISION == 5
    assert final_digest(tg.simulate(RUNS[name])) == REVISION_5[name]
