"""Export a trajectory to GSD (HOOMD-blue's format) for OVITO, freud, HOOMD and other tools.

Needs the optional ``gsd`` package (``pip install taichi_grains[gsd]``). The mapping, one GSD frame
per trajectory frame, is:

* ``configuration.dimensions`` = 2 and ``box`` = [L_x, L_box, 0, 0, 0, 0]: a 2D box (HOOMD's
  convention: L_z = 0, every particle at GSD z = 0). Tools treat a GSD box as periodic in every
  direction. x is the container's real periodic direction; the vertical is not periodic, so the
  box is padded in y, L_box = L_z + 2 A + 2 δ with the margin δ = max(2 d, L_z / 20), so no
  neighbour query with a cutoff below 2 A + 2 δ + d (at least 5 d) finds a pair through the
  bottom and the lid: a particle at the bottom and one at the lid are that far apart across the
  box edge.
* GSD x = (x mod L_x) - L_x/2.
* ``frame="container"`` (default): GSD y = z - z_c(t) - L_z/2, the container frame, centred, so
  the container is fixed at y in [-L_z/2, L_z/2] and the lab frame is z = y + L_z/2 + z_c.
  ``frame="lab"``: GSD y = z - L_z/2, so the container moves, y in [-L_z/2 - A, L_z/2 + A], and
  z = y + L_z/2. Both frames use the same box, and every particle inside the container lies at
  least δ + r inside the box edges.
* ``particles.velocity`` = (v_x, v_z, 0), lab-frame velocities [m/s] in both frames (not
  shifted by the container velocity);
* ``particles.diameter`` = d, ``particles.mass`` = m, a single type ``"A"``;
* ``configuration.step`` = the frame index;
* per-frame logs: ``taichi_grains/time`` [s], ``taichi_grains/container_z`` [m] (z_c) and
  ``taichi_grains/container_velocity`` [m/s];
* on frame 0, ``taichi_grains/config_json`` holds the provenance JSON as uint8 bytes; its
  ``figure`` entry names the ``frame``, the ``mapping``, the ``box`` and the ``margin`` δ.

Spheres in three dimensions (a config with a ``depth``): ``configuration.dimensions`` = 3, box
[L_x, L_y', L_box, 0, 0, 0] with GSD (x, y, z) = (x - L_x/2, y - L_y/2, z - offset) and the
offset of the chosen frame as above; L_y' = L_y if y is periodic, else L_y + 2 δ (front and back
walls, padded like the vertical); ``particles.velocity`` = (v_x, v_y, v_z).

All lengths stay in SI (metres). GSD stores float32.
"""

from __future__ import annotations

import os

import numpy as np

from ..io.atomic import atomic_path
from ..io.trajectory import Trajectory
from .metadata import provenance, provenance_json, write_sidecar

FRAMES = ("container", "lab")


def box_height(config) -> float:
    """L_box, the padded vertical box edge of the GSD box [m] (see the module docstring)."""
    return config.height + 2.0 * config.amplitude + 2.0 * box_margin(config)


def box_margin(config) -> float:
    """δ, the empty band added above the highest and below the lowest lid/bottom position [m]."""
    return max(2.0 * config.diameter, 0.05 * config.height)


def export_gsd(traj: Trajectory, path: str | os.PathLike, every: int = 1,
               frame: str = "container") -> str:
    """Write ``traj`` (every ``every``-th frame) to a GSD file at ``path``; returns ``path``.

    ``frame`` is "container" (the container fixed, centred in the box) or "lab" (the container
    moves with the drive); see the module docstring for the mapping and the padded box.
    """
    try:
        import gsd.hoomd
    except ImportError as exc:
        raise ImportError("export_gsd needs the optional 'gsd' package: install it with"
                          " `pip install taichi_grains[gsd]` (or `pip install gsd`).") from exc
    if int(every) < 1:
        raise ValueError(f"every = {every!r} is invalid: it must be an integer >= 1.")
    if frame not in FRAMES:
        raise ValueError(f"frame = {frame!r} is invalid: use one of {list(FRAMES)}.")
    c = traj.config
    n = traj.n_particles
    l_box = box_height(c)
    three = traj.dim == 3
    vertical = "z - z_c - L_z/2" if frame == "container" else "z - L_z/2"
    if three:
        l_y = c.depth if c.periodic_y else c.depth + 2.0 * box_margin(c)
        box = [c.width, l_y, l_box]
        mapping = (f"x - L_x/2, y - L_y/2, {vertical}; 3D box [L_x, L_y', L_box] padded in z"
                   + ("" if c.periodic_y else " and y") + ", not periodic through the walls")
    else:
        box = [c.width, l_box, 0.0]
        mapping = (f"x - L_x/2, {vertical}, 0; 2D box [L_x, L_box, 0] padded in y, not periodic"
                   " through the bottom or lid")
    doc = provenance(traj, extra={"kind": "gsd", "every": int(every), "frame": frame,
                                  "mapping": mapping, "box": box, "margin": box_margin(c)})
    blob = np.frombuffer(provenance_json(doc).encode(), dtype=np.uint8)
    container_v = traj.container_velocity
    path = os.fspath(path)
    with atomic_path(path, suffix=".gsd") as tmp:
        with gsd.hoomd.open(tmp, mode="w") as handle:
            for k in range(0, traj.n_frames, int(every)):
                snap = gsd.hoomd.Frame()
                snap.configuration.step = k
                snap.configuration.dimensions = 3 if three else 2
                snap.configuration.box = [*box, 0.0, 0.0, 0.0]
                p = traj.position[k].astype(np.float64)
                pos = np.zeros((n, 3), dtype=np.float32)
                pos[:, 0] = np.mod(p[:, 0], c.width) - 0.5 * c.width
                # float32 rounding may land exactly on +L_x/2; the box is [-L_x/2, L_x/2).
                edge = pos[:, 0] >= np.float32(0.5 * c.width)
                pos[edge, 0] -= np.float32(c.width)
                offset = 0.5 * c.height + (traj.container_z[k] if frame == "container" else 0.0)
                vel = np.zeros((n, 3), dtype=np.float32)
                if three:
                    pos[:, 1] = p[:, 1] - 0.5 * c.depth
                    pos[:, 2] = p[:, 2] - offset
                    vel[:] = traj.velocity[k]
                else:
                    pos[:, 1] = p[:, 1] - offset
                    vel[:, :2] = traj.velocity[k]
                snap.particles.N = n
                snap.particles.types = ["A"]
                snap.particles.typeid = np.zeros(n, dtype=np.uint32)
                snap.particles.position = pos
                snap.particles.velocity = vel
                snap.particles.diameter = np.full(n, c.diameter, dtype=np.float32)
                snap.particles.mass = np.full(n, c.mass, dtype=np.float32)
                snap.log["taichi_grains/time"] = np.array([traj.time[k]], dtype=np.float64)
                snap.log["taichi_grains/container_z"] = np.array([traj.container_z[k]],
                                                                 dtype=np.float64)
                snap.log["taichi_grains/container_velocity"] = np.array([container_v[k]],
                                                                        dtype=np.float64)
                if k == 0:
                    snap.log["taichi_grains/config_json"] = blob
                handle.append(snap)
    write_sidecar(path, doc)
    return path
