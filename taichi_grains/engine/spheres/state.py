"""The per-system state of a batch of sphere systems: fields, load, checkpoint, restore.

``SphereState`` owns every Taichi field of ``n_systems`` systems of up to ``max_particles``
spheres: positions r = (x, y, z) [m], velocities v [m/s], spins w [rad/s] (3-vectors; rough
engines only), the positions at the last contact-list build (for the rebuild test), the
parameters (the same ``params.SystemParams`` as in two dimensions), the counters (the same
``Counter`` columns) and the status. The cell list (engine/cell_list.py) lives in the same
tree of fields. Only this module moves fields to and from NumPy.
"""


import numpy as np
import taichi as ti

from .. import params as params_module
from ..cell_list import CellList
from ..state import COUNTER_NAMES, SystemFields

# The bookkeeping besides r, v, w that the next step depends on, restored bit for bit: the
# step count, the positions at the last build and the pair list in its order.
CHECKPOINT_KEYS = ("step", "built", "build_position", "mean_shift", "pair_p", "pair_q")


@ti.data_oriented
class SphereState(SystemFields):
    """Fields of ``n_systems`` systems with up to ``max_particles`` spheres each in
    ``geometry`` (``CellGeometry``); ``real`` is the storage precision of r, v and w (all
    arithmetic is f64); ``reach`` [m] the cell list's pair distance."""

    dim = 3

    def __init__(self, n_systems: int, max_particles: int, geometry, *, real, rough: bool,
                 reach: float, pairs_per_particle: int):
        self.B = int(n_systems)
        self.NM = int(max_particles)
        self.real = real
        self.rough = bool(rough)
        self._fb = ti.FieldsBuilder()
        B, NM, fb = self.B, self.NM, self._fb

        def vectors(dtype):
            f = ti.Vector.field(3, dtype)
            fb.dense(ti.ij, (B, NM)).place(f)
            return f

        def per_system(dtype, width=None):
            f = ti.field(dtype)
            fb.dense(ti.i if width is None else ti.ij, B if width is None else (B, width)).place(f)
            return f

        self.pos = vectors(real)
        self.vel = vectors(real)
        self.spin = vectors(real) if self.rough else None
        self.build_pos = vectors(ti.f64)  # r at the last build [m], for the rebuild test
        # The mean displacement since the build at the last step [m] (drift.py).
        self.mean_shift = ti.Vector.field(3, ti.f64)
        fb.dense(ti.i, B).place(self.mean_shift)
        # The spheres inside a wall after this step's drift, and those the pair sweep moved
        # into one (walls.py): the wall sweep visits these, each once (wall_flag).
        self.wall_list = per_system(ti.i32, NM)
        self.wall_flag = per_system(ti.i32, NM)
        self.n_wall = per_system(ti.i32)
        self.cells = CellList(NM, geometry.lengths, geometry.periodic, reach,
                              max_pairs=pairs_per_particle * NM, n_systems=B, builder=fb)
        self.params = params_module.SystemParams.field()
        fb.dense(ti.i, B).place(self.params)
        self.counters = per_system(ti.f64, len(COUNTER_NAMES))
        self.step_count = per_system(ti.i64)
        self.built = per_system(ti.i32)  # 0: build on the next step
        self.status = per_system(ti.i32)
        self.status_particle = per_system(ti.i32)
        self.status_value = per_system(ti.f64)
        self.frames_left = per_system(ti.i32)
        self.frames_done = per_system(ti.i32)
        self._snode_tree = fb.finalize()
        self.cells.load_table()

    # ------------------------------------------------------------------ host side
    @ti.kernel
    def _load_particles(self, pos: ti.types.ndarray(), vel: ti.types.ndarray(),
                        spin: ti.types.ndarray()):
        # float64 in, the storage precision out (round to nearest, as NumPy's astype).
        for b, i in ti.ndrange(self.B, self.NM):
            for a in ti.static(range(3)):
                self.pos[b, i][a] = ti.cast(pos[b, i, a], self.real)
                self.vel[b, i][a] = ti.cast(vel[b, i, a], self.real)
                if ti.static(self.rough):
                    self.spin[b, i][a] = ti.cast(spin[b, i, a], self.real)

    @ti.func
    def _start_system(self, b, start):
        self.built[b] = 0  # build the contact list on the first step

    def checkpoint(self) -> list[dict]:
        """Per system, the bookkeeping that continues a run exactly (plain lists)."""
        n = self.n_particles()
        step = self.step_count.to_numpy()
        built = self.built.to_numpy()
        build_pos = self.build_pos.to_numpy()
        shift = self.mean_shift.to_numpy()
        m = self.cells.n_pairs.to_numpy()
        pp, pq = self.cells.pair_p.to_numpy(), self.cells.pair_q.to_numpy()
        out = []
        for b in range(self.B):
            k = int(m[b]) if built[b] else 0
            out.append({"step": int(step[b]), "built": bool(built[b]),
                        "build_position": build_pos[b, :n[b]].tolist(),
                        "mean_shift": shift[b].tolist(),
                        "pair_p": pp[b, :k].tolist(), "pair_q": pq[b, :k].tolist()})
        return out

    def restore(self, checkpoints: list) -> None:
        """Put back the bookkeeping of ``checkpoint()`` (None entries: a fresh start)."""
        if not any(cp is not None for cp in checkpoints):
            return
        step = self.step_count.to_numpy()
        built = self.built.to_numpy()
        build_pos = self.build_pos.to_numpy()
        shift = self.mean_shift.to_numpy()
        m = self.cells.n_pairs.to_numpy()
        pp, pq = self.cells.pair_p.to_numpy(), self.cells.pair_q.to_numpy()
        for b, cp in enumerate(checkpoints):
            if cp is None:
                continue
            missing = [k for k in CHECKPOINT_KEYS if k not in cp]
            if missing:
                raise ValueError(f"checkpoint of system {b} lacks {missing}: it was written by"
                                 " another engine (two-dimensional, or another revision); start"
                                 " the run afresh")
            step[b] = cp["step"]
            built[b] = int(bool(cp["built"]))
            values = np.asarray(cp["build_position"], dtype=np.float64).reshape(-1, 3)
            build_pos[b, :len(values)] = values
            shift[b] = cp["mean_shift"]
            k = len(cp["pair_p"])
            m[b] = k
            pp[b, :k] = cp["pair_p"]
            pq[b, :k] = cp["pair_q"]
        self.step_count.from_numpy(step)
        self.built.from_numpy(built)
        self.build_pos.from_numpy(build_pos)
        self.mean_shift.from_numpy(shift)
        self.cells.n_pairs.from_numpy(m)
        self.cells.pair_p.from_numpy(pp)
        self.cells.pair_q.from_numpy(pq)

    def present(self):
        """Position (B, NM, 3) [m], velocity (B, NM, 3) [m/s], spin (B, NM, 3) [rad/s]
        (zeros for a smooth engine), float64."""
        spin = (self.spin.to_numpy().astype(np.float64) if self.rough
                else np.zeros((self.B, self.NM, 3)))
        return (self.pos.to_numpy().astype(np.float64), self.vel.to_numpy().astype(np.float64),
                spin)
