"""Export a trajectory to GSD (HOOMD-blue's format) for OVITO, freud, HOOMD and other tools.

Needs the optional ``gsd`` package (``pip install taichi_grains[gsd]``). The mapping, one GSD frame
per trajectory frame, is:

* ``configuration.dimensions`` = 2 and ``box`` = [L_x, L_z, 0, 0, 0, 0]: a 2D box;
* GSD x = (x mod L_x) - L_x/2 and GSD y = z - z_c(t) - L_z/2. Positions are taken in the
  container frame and centred, so the container is exactly the box y in [-L_z/2, L_z/2]. GSD z = 0;
* ``particles.velocity`` = (v_x, v_z, 0), lab-frame velocities [m/s] (not shifted by the
  container velocity);
* ``particles.diameter`` = d, ``particles.mass`` = m, a single type ``"A"``;
* ``configuration.step`` = the frame index;
* per-frame logs: ``taichi_grains/time`` [s], ``taichi_grains/container_z`` [m] (z_c, to rebuild
  the lab frame: z = y + L_z/2 + z_c) and ``taichi_grains/container_velocity`` [m/s];
* on frame 0, ``taichi_grains/config_json`` holds the provenance JSON as uint8 bytes.

All lengths stay in SI (metres). GSD stores float32.
"""

from __future__ import annotations

import os

import numpy as np

from ..trajectory import Trajectory, atomic_path
from .metadata import provenance, provenance_json, write_sidecar


def export_gsd(traj: Trajectory, path: str | os.PathLike, every: int = 1) -> str:
    """Write ``traj`` (every ``every``-th frame) to a GSD file at ``path``; returns ``path``."""
    try:
        import gsd.hoomd
    except ImportError as exc:
        raise ImportError("export_gsd needs the optional 'gsd' package: install it with"
                          " `pip install taichi_grains[gsd]` (or `pip install gsd`).") from exc
    if int(every) < 1:
        raise ValueError(f"every = {every!r} is invalid: it must be an integer >= 1.")
    c = traj.config
    n = traj.n_particles
    doc = provenance(traj, extra={"kind": "gsd", "every": int(every),
                                  "mapping": "x - L_x/2, z - z_c - L_z/2, 0; 2D box"})
    blob = np.frombuffer(provenance_json(doc).encode(), dtype=np.uint8)
    container_v = traj.container_velocity
    path = os.fspath(path)
    with atomic_path(path, suffix=".gsd") as tmp:
        with gsd.hoomd.open(tmp, mode="w") as handle:
            for k in range(0, traj.n_frames, int(every)):
                frame = gsd.hoomd.Frame()
                frame.configuration.step = k
                frame.configuration.dimensions = 2
                frame.configuration.box = [c.width, c.height, 0.0, 0.0, 0.0, 0.0]
                p = traj.position[k].astype(np.float64)
                pos = np.zeros((n, 3), dtype=np.float32)
                pos[:, 0] = np.mod(p[:, 0], c.width) - 0.5 * c.width
                pos[:, 1] = p[:, 1] - traj.container_z[k] - 0.5 * c.height
                vel = np.zeros((n, 3), dtype=np.float32)
                vel[:, :2] = traj.velocity[k]
                frame.particles.N = n
                frame.particles.types = ["A"]
                frame.particles.typeid = np.zeros(n, dtype=np.uint32)
                frame.particles.position = pos
                frame.particles.velocity = vel
                frame.particles.diameter = np.full(n, c.diameter, dtype=np.float32)
                frame.particles.mass = np.full(n, c.mass, dtype=np.float32)
                frame.log["taichi_grains/time"] = np.array([traj.time[k]], dtype=np.float64)
                frame.log["taichi_grains/container_z"] = np.array([traj.container_z[k]],
                                                                  dtype=np.float64)
                frame.log["taichi_grains/container_velocity"] = np.array([container_v[k]],
                                                                         dtype=np.float64)
                if k == 0:
                    frame.log["taichi_grains/config_json"] = blob
                handle.append(frame)
    write_sidecar(path, doc)
    return path
