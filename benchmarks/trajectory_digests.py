"""Digests of a fixed set of runs: does a change of the engine keep every trajectory bit for bit?

Prints one line per run: a sha256 over every recorded frame (position, velocity, spin, float64
record), the final engine-precision state, the counters and the restart checkpoint. Run it in
two checkouts and compare the output (``diff``); identical lines mean identical trajectories on
this backend, for every kind of system the engine compiles: dry and wet, smooth and rough,
f64 and f32 storage, back-off and push, one and two sweeps, periodic z, several systems of
different N in one batch, and a restart from a checkpoint.

    PYTHONPATH=/tmp/old python benchmarks/trajectory_digests.py > old.txt
    PYTHONPATH=. python benchmarks/trajectory_digests.py > new.txt && diff old.txt new.txt

Only public API is used, so any checkout back to engine revision 5 runs it. ``--spheres`` runs
the sphere engine's cases instead (checkouts with ``SimulationConfig(depth=...)``): the thin
cell dry and smooth, wet and rough, push with two sweeps, and a wide layer periodic in y in
f32.
"""

from __future__ import annotations

import hashlib
import json
import sys

import numpy as np


def digest(traj) -> str:
    h = hashlib.sha256()
    for a in (traj.position, traj.velocity, traj.angular_velocity, traj.final_position,
              traj.final_velocity, traj.final_angular_velocity):
        if a is not None:
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    meta = traj.metadata
    h.update(json.dumps(meta["counters"], sort_keys=True).encode())
    h.update(json.dumps(meta.get("checkpoint"), sort_keys=True).encode())
    return h.hexdigest()


def runs(tg):
    paper = tg.SimulationConfig.paper
    single = {
        "dry": paper("dry", duration=0.15),
        "wet": paper("wet", duration=0.15),
        "wet, push, 2 sweeps": paper("wet", duration=0.1, overlap_correction="push",
                                     n_sweeps=2),
        "closure wet (rough)": paper("wet", model="closure", duration=0.15),
        "closure dry, f32": paper("dry", model="closure", duration=0.15, precision="f32"),
        "dry, f32": paper("dry", duration=0.1, precision="f32"),
        "wet, N = 701": paper("wet", n_particles=701, seed=3, duration=0.1),
        "constant e, e_t 0.9": tg.SimulationConfig(
            restitution=tg.ConstantRestitution(0.9), tangential_restitution=0.9,
            duration=0.1),
        "periodic z gas": tg.SimulationConfig(
            restitution=tg.ConstantRestitution(0.95), gamma=0.0, gravity=0.0, periodic_z=True,
            n_particles=300, duration=0.05),
        "rough, wall friction only": tg.SimulationConfig(
            restitution=tg.DryRestitution(), wall_friction=tg.CoulombFriction(0.3, 0.2),
            duration=0.1),
    }
    for name, c in single.items():
        yield name, tg.simulate(c, record_dtype=np.float64)
    batch = [paper("dry", n_particles=500, duration=0.1), paper("wet", duration=0.1, seed=2),
             paper("dry", gamma=20.0, duration=0.1, seed=4)]
    for k, traj in enumerate(tg.simulate_many(batch, record_dtype=np.float64)):
        yield f"batch[{k}]", traj
    c = paper("wet", model="closure", duration=0.1)
    first = tg.simulate(c, record_dtype=np.float64)
    state = tg.InitialState.from_trajectory(first)
    yield "restart (rough)", tg.simulate(c, initial_state=state, record_dtype=np.float64)


def sphere_runs(tg):
    paper = tg.SimulationConfig.paper
    d = 0.8e-3  # [m]
    cases = {
        "cell 1.25 d, dry": paper("dry", n_particles=300, width=60 * d, depth=1.25 * d,
                                  duration=0.15),
        "cell 1.1 d, closure wet (rough)": paper("wet", "closure", n_particles=300,
                                                 width=60 * d, depth=1.1 * d, duration=0.15,
                                                 inertia_factor=0.4),
        "cell 2 d, dry, push, 2 sweeps": paper("dry", n_particles=300, width=60 * d,
                                               depth=2 * d, duration=0.1,
                                               overlap_correction="push", n_sweeps=2),
        "layer periodic y, rough, f32": paper("dry", "closure", n_particles=400, width=20 * d,
                                              depth=8 * d, periodic_y=True, duration=0.1,
                                              inertia_factor=0.4, precision="f32"),
    }
    for name, c in cases.items():
        yield name, tg.simulate(c, record_dtype=np.float64)


def main() -> None:
    import taichi_grains as tg

    spheres = "--spheres" in sys.argv[1:]
    tg.init(threads=1)
    for name, traj in (sphere_runs(tg) if spheres else runs(tg)):
        print(f"{name:28s} {digest(traj)}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
