"""The wall sweep visits only the wall candidates (engine/batch.py, "Wall candidates").

A particle left off the list would keep its penetration after the step, so the invariant
"after every step no particle is below the bottom or above the lid" (the wall impact ends with
the particle on or inside the wall's plane, and one sweep ends every step) is checked at every
step of violent scenes. The digests pin the trajectories of engine revision 6; a change that
keeps the trajectories must not move them by a bit.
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
# with engine revision 6 (flights and the rebuild bound). Revision 5's digests were recorded
# with its wall sweep visiting every particle and pinned the wall candidates to it; revision 6
# moves the floating-point path, so its own digests pin it from here on.
REVISION_6 = {
    "dry":
        "01d1f9fb83fac0af9afff06fe76d5836b2cd89216394befb563a35f2e54d1b48",
    "wet":
        "90f0e64eb77c6a98f03059002656b78a015bded0e73e69c539090da23973a8bd",
    "wet, push, 2 sweeps":
        "0fc4494502c48be0ea8d23336eaa6fefaaed8257e111990d3ee6f403d2684cb3",
    "closure wet":
        "3a4669c90c6a72ff030a0f93f17bb4a8ce54d4398d01d095aa31d6bcb2a42be2",
    "closure dry, f32":
        "24675d18c992eac4e4f208728cff6e7a3f6d02671b26c9522aa31a353eaa09f1",
    "wet, N = 701":
        "69543e5f9688f543852ac1310b634d81e64e613be0f45cab1890ccc9f17ad422",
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
def test_trajectories_are_those_of_revision_6(name):
    # If this fails after an intended change of the trajectories, bump ENGINE_REVISION and
    # record new digests; if not, the change broke bitwise reproducibility.
    assert ENGINE_REVISION == 6
    assert final_digest(tg.simulate(RUNS[name])) == REVISION_6[name]
