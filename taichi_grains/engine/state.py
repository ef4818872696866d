"""The per-system state of a batch: its fields, and how it is loaded, read and restored.

``SystemState`` owns every Taichi field of ``n_systems`` systems of up to ``max_particles``
particles: positions x, z [m], velocities vx, vz [m/s], the spin w [rad/s] (rough engines
only), the parameters (``params.SystemParams``), the counters, the status, and the
bookkeeping of the neighbour list and the wall candidates. The physics modules read and write
these fields; only this module moves them to and from NumPy.
"""


import numpy as np
import taichi as ti

from . import params as params_module
from .checks import STATUS_OK
from .geometry import container_z


class Counter:
    """Per-system counters, accumulated over the whole run: the column of each in
    ``SystemState.counters`` (compile-time integers)."""

    PAIR_COLLISIONS = 0       # binary impulses applied [-]
    WALL_COLLISIONS = 1       # wall impulses applied [-]
    PAIR_VIRIAL = 2           # sum of d |J|/m over pair impulses [m^2/s]
    PAIR_ENERGY = 3           # kinetic energy change per mass from pair impulses [m^2/s^2]
    WALL_ENERGY = 4           # kinetic energy change per mass from wall impulses [m^2/s^2]
    CORRECTION_ENERGY = 5     # potential energy per mass added by wall clamps [m^2/s^2]
    MAX_OVERLAP = 6           # largest pair overlap found before correction [m]
    OVERLAP_SUM = 7           # sum of pair overlaps found [m]
    OVERLAP_COUNT = 8         # number of overlapping pairs found [-]
    MAX_WALL_PENETRATION = 9  # largest wall penetration found before correction [m]
    LIST_REBUILDS = 10        # neighbour-list builds [-]


# Their names in the run metadata, in column order.
COUNTER_NAMES = tuple(name.lower() for name, _ in sorted(
    ((k, v) for k, v in vars(Counter).items() if k.isupper()), key=lambda item: item[1]))

# The bookkeeping besides positions and velocities that the next step depends on, restored bit
# for bit: the step count (time, drive phase), the flights' origin and intercepts
# (engine/flight.py), the Verlet list, the x order of the last build, and the rebuild bound
# (engine/skin_bound.py). Per particle, per pair, per system: (checkpoint key, field name).
PARTICLE_KEYS = (("flight_x", "x"), ("flight_z", "z"), ("flight_vz", "vz"),
                 ("x_order", "x_order"), ("jump", "jump"))
PAIR_KEYS = (("pair_p", "pair_p"), ("pair_q", "pair_q"))
SYSTEM_KEYS = (("origin_step", "origin_step"), ("frame_v", "frame_v"), ("speed2", "speed2"),
               ("travel", "travel"), ("jump_max", "jump_max"))
CHECKPOINT_KEYS = ("step",) + tuple(k for k, _ in PARTICLE_KEYS + PAIR_KEYS + SYSTEM_KEYS)


@ti.data_oriented
class SystemFields:
    """What the per-system states of both engines share (``SystemState`` here, the spheres'
    ``engine/spheres/state.SphereState``): the counters, the container's bottom, the parameter
    store, loading, and freeing the fields. A subclass sets ``dim``, ``B``, ``NM``, ``rough``,
    ``params``, ``counters``, ``step_count``, the status fields and ``_snode_tree``, and
    provides ``_load_particles``, ``_start_system`` and ``restore``."""

    @ti.func
    def bump(self, b, k, v):
        """Add ``v`` to counter ``k`` of system ``b``."""
        # Plain read-modify-write: `field[...] += v` inside the parallel systems loop would
        # compile to an atomic (lock-prefixed) update, several times slower.
        self.counters[b, k] = self.counters[b, k] + v

    @ti.func
    def bottom_now(self, geometry, b):
        """The container bottom z_c [m] of system ``b`` at its last completed step (0 if z is
        periodic)."""
        zw = 0.0
        if ti.static(not geometry.periodic_z):
            t = ti.cast(self.step_count[b], ti.f64) * self.params[b].dt
            zw = container_z(self.params[b].amplitude, self.params[b].omega, t)
        return zw

    @ti.kernel
    def _store_params(self, floats: ti.types.ndarray(), ints: ti.types.ndarray()):
        # The packed columns of params.pack into the struct's members.
        for b in range(self.B):
            for k in ti.static(range(len(params_module.FLOAT_MEMBERS))):
                ti.static(params_module.member(self.params,
                                               params_module.FLOAT_MEMBERS[k][0]))[b] = floats[b, k]
            for k in ti.static(range(len(params_module.INT_MEMBERS))):
                ti.static(params_module.member(self.params,
                                               params_module.INT_MEMBERS[k][0]))[b] = ints[b, k]

    @ti.kernel
    def _start_systems(self, start: ti.types.ndarray(), frames: ti.types.ndarray()):
        # Every system's bookkeeping at a load, in one kernel: a field's own from_numpy or
        # fill is a kernel of its own that a new engine prepares first (~15 ms each, 14 of them
        # per engine; docs/performance.md, trap 14).
        for b in range(self.B):
            for k in range(ti.static(len(COUNTER_NAMES))):
                self.counters[b, k] = 0.0
            self.step_count[b] = start[b]
            self.status[b] = STATUS_OK
            self.status_particle[b] = -1
            self.status_value[b] = 0.0
            self.frames_left[b] = frames[b]
            self.frames_done[b] = 0
            self._start_system(b, start[b])

    def load(self, systems: list[dict]):
        """Set per-system state and parameters from host dicts (the engines' ``load``):
        ``n``, ``position`` and ``velocity`` (n, dim), ``angular_velocity`` ((n,) in 2D, (n, 3)
        in 3D, or None), ``frames``, ``start_step``, ``checkpoint`` and the parameters. Systems
        past ``len(systems)`` get no frames to run."""
        B, NM = self.B, self.NM
        pos = np.zeros((B, NM, self.dim))
        vel = np.zeros((B, NM, self.dim))
        spin = np.zeros((B, NM) + ((3,) if self.dim == 3 else ()))
        for b, s in enumerate(systems):
            n = s["n"]
            pos[b, :n] = s["position"]
            vel[b, :n] = s["velocity"]
            if s.get("angular_velocity") is not None:
                if not self.rough:
                    raise ValueError("a smooth engine (rough=False) cannot take spins")
                spin[b, :n] = s["angular_velocity"]
        self._load_particles(pos, vel, spin)
        self._store_params(*params_module.pack(systems, B))
        start = np.array([s.get("start_step", 0) for s in systems] + [0] * (B - len(systems)),
                         dtype=np.int64)
        frames = np.array([s["frames"] for s in systems] + [0] * (B - len(systems)),
                          dtype=np.int32)
        self._start_systems(start, frames)
        self.restore([s.get("checkpoint") for s in systems])

    @ti.func
    def add_sweep_counters(self, b, max_overlap, overlap_sum, overlap_count, collisions, virial,
                           energy):
        """Add one pair sweep's totals, kept in registers during the sweep, to system ``b``'s
        counters (largest overlap [m], their sum [m] and count, impulses, virial [m^2/s],
        energy change per mass [m^2/s^2])."""
        self.counters[b, Counter.MAX_OVERLAP] = ti.max(self.counters[b, Counter.MAX_OVERLAP],
                                                       max_overlap)
        self.bump(b, Counter.OVERLAP_SUM, overlap_sum)
        self.bump(b, Counter.OVERLAP_COUNT, overlap_count)
        self.bump(b, Counter.PAIR_COLLISIONS, collisions)
        self.bump(b, Counter.PAIR_VIRIAL, virial)
        self.bump(b, Counter.PAIR_ENERGY, energy)

    def n_particles(self) -> np.ndarray:
        """Particles per system (B,)."""
        return self.params.n.to_numpy()

    def counter_values(self) -> list[dict]:
        """Per system, every counter by name (``COUNTER_NAMES``)."""
        c = self.counters.to_numpy()
        return [{name: float(c[b, k]) for k, name in enumerate(COUNTER_NAMES)}
                for b in range(self.B)]

    def free(self):
        """Release the fields (kernels that use them become unusable)."""
        if self._snode_tree is not None:
            self._snode_tree.destroy()
            self._snode_tree = None


@ti.data_oriented
class SystemState(SystemFields):
    """Fields of ``n_systems`` systems with up to ``max_particles`` particles each.

    ``real`` is the storage precision of positions, velocities and spins (``ti.f64`` or
    ``ti.f32``); all arithmetic is in f64. ``pair_capacity`` is the length of the pair list.
    """

    dim = 2

    def __init__(self, n_systems: int, max_particles: int, *, real, rough: bool,
                 pair_capacity: int, n_rows: int):
        self.B = int(n_systems)
        self.NM = int(max_particles)
        self.PM = int(pair_capacity)
        self.real = real
        self.rough = bool(rough)
        self._fb = ti.FieldsBuilder()
        self._allocate(n_rows)
        self._snode_tree = self._fb.finalize()

    def _allocate(self, n_rows: int):
        B, NM, PM = self.B, self.NM, self.PM
        fb = self._fb

        def field(dtype, shape):
            f = ti.field(dtype)
            fb.dense(ti.ij if len(shape) == 2 else ti.ijk, shape).place(f)
            return f

        def vector(dtype, n):
            f = ti.field(dtype)
            fb.dense(ti.i, n).place(f)
            return f

        # Each particle's flight (engine/flight.py): position [m] and velocity [m/s] it would
        # have had at its system's origin step on its present parabola.
        self.x = field(self.real, (B, NM))
        self.z = field(self.real, (B, NM))
        self.vx = field(self.real, (B, NM))
        self.vz = field(self.real, (B, NM))
        self.origin_step = vector(ti.i64, B)
        # Angular velocity about +y [rad/s]; only rough engines allocate and use it.
        self.w = field(self.real, (B, NM)) if self.rough else None
        # The rebuild bound (engine/skin_bound.py): the frame's velocity c [m/s], the running
        # maximum of |V - c|^2 [m^2/s^2], the travel [m], each particle's corrections [m] and
        # the largest of those.
        self.frame_v = field(ti.f64, (B, 2))
        self.speed2 = vector(ti.f64, B)
        self.travel = vector(ti.f64, B)
        self.jump = field(ti.f64, (B, NM))
        self.jump_max = vector(ti.f64, B)
        self.pair_p = field(ti.i32, (B, PM))
        self.pair_q = field(ti.i32, (B, PM))
        self.n_pairs = vector(ti.i32, B)  # < 0: build on the next step
        # x order and x, z in that order, refreshed at each build; after the n sorted entries
        # come ghost copies of the first ones shifted by L_x (the scan then needs no wrap test).
        self.x_order = field(ti.i32, (B, 2 * NM + 1))
        self.xs = field(ti.f64, (B, 2 * NM + 1))
        self.zs = field(ti.f64, (B, 2 * NM + 1))
        # Counting sort of the pairs by row: counts, then cursors, of the first and the second
        # half of the candidate list (two independent chains of memory updates instead of one).
        self.row_cursor1 = field(ti.i32, (B, n_rows))
        self.row_cursor2 = field(ti.i32, (B, n_rows))
        self.row_of = field(ti.i32, (B, NM))  # row of each particle at the last build
        # Wall candidates (engine/wall_candidates.py): the particles the wall sweep visits,
        # each once (wall_flag); n_wall < 0 means "make it on the next step". wall_ref: the
        # predicted common z shift [m] and the container bottom [m] when it was made.
        self.wall_list = field(ti.i32, (B, NM))
        self.wall_flag = field(ti.i32, (B, NM))
        self.n_wall = vector(ti.i32, B)
        self.wall_ref = field(ti.f64, (B, 2))
        # One slot more than the list: the branch-free compaction parks rejected candidates
        # (and any overflow) there. Rows are filled only for the kept pairs.
        self.scratch_p = field(ti.i32, (B, PM + 1))
        self.scratch_q = field(ti.i32, (B, PM + 1))
        self.scratch_row = field(ti.i32, (B, PM))
        self.params = params_module.SystemParams.field()
        fb.dense(ti.i, B).place(self.params)
        self.counters = field(ti.f64, (B, len(COUNTER_NAMES)))
        self.step_count = vector(ti.i64, B)
        self.status = vector(ti.i32, B)
        self.status_particle = vector(ti.i32, B)
        self.status_value = vector(ti.f64, B)
        self.frames_left = vector(ti.i32, B)
        self.frames_done = vector(ti.i32, B)

    # ------------------------------------------------------------------ host side
    @ti.kernel
    def _load_particles(self, pos: ti.types.ndarray(), vel: ti.types.ndarray(),
                        spin: ti.types.ndarray()):
        # float64 in, the storage precision out (round to nearest, as NumPy's astype).
        for b, i in ti.ndrange(self.B, self.NM):
            self.x[b, i] = ti.cast(pos[b, i, 0], self.real)
            self.z[b, i] = ti.cast(pos[b, i, 1], self.real)
            self.vx[b, i] = ti.cast(vel[b, i, 0], self.real)
            self.vz[b, i] = ti.cast(vel[b, i, 1], self.real)
            if ti.static(self.rough):
                self.w[b, i] = ti.cast(spin[b, i], self.real)

    @ti.func
    def _start_system(self, b, start):
        self.origin_step[b] = start  # the loaded state is the flight at this step
        self.n_pairs[b] = -1  # forces a neighbour-list build on the first step
        self.n_wall[b] = -1  # and a wall-candidate list

    def checkpoint(self) -> list[dict]:
        """Per system, the bookkeeping that continues a run exactly (plain lists, JSON-ready)."""
        n = self.n_particles()
        m = self.n_pairs.to_numpy()
        step = self.step_count.to_numpy()
        arrays = {name: getattr(self, name).to_numpy()
                  for _, name in PARTICLE_KEYS + PAIR_KEYS + SYSTEM_KEYS}
        out = []
        for b in range(self.B):
            k = max(int(m[b]), 0)
            cp = {"step": int(step[b]), "built": int(m[b]) >= 0}
            for key, name in PARTICLE_KEYS:
                cp[key] = arrays[name][b, :n[b]].tolist()
            for key, name in PAIR_KEYS:
                cp[key] = arrays[name][b, :k].tolist()
            for key, name in SYSTEM_KEYS:
                cp[key] = arrays[name][b].tolist()
            out.append(cp)
        return out

    def restore(self, checkpoints: list) -> None:
        """Put back the bookkeeping of ``checkpoint()`` (None entries: a fresh start)."""
        if not any(cp is not None for cp in checkpoints):
            return
        keys = PARTICLE_KEYS + PAIR_KEYS + SYSTEM_KEYS
        arrays = {name: getattr(self, name).to_numpy() for _, name in keys}
        step = self.step_count.to_numpy()
        n_pairs = self.n_pairs.to_numpy()
        for b, cp in enumerate(checkpoints):
            if cp is None:
                continue
            missing = [k for k in CHECKPOINT_KEYS if k not in cp]
            if missing:
                raise ValueError(f"checkpoint of system {b} lacks {missing}: it was written by"
                                 " another engine revision; start the run afresh")
            step[b] = cp["step"]
            for key, name in keys:
                values = np.asarray(cp[key])
                if values.ndim == 0 or name in dict(SYSTEM_KEYS).values():
                    arrays[name][b] = values
                else:
                    arrays[name][b, :len(values)] = values
            n_pairs[b] = len(cp["pair_p"]) if cp.get("built", True) else -1
        for _, name in keys:
            getattr(self, name).from_numpy(arrays[name])
        self.step_count.from_numpy(step)
        self.n_pairs.from_numpy(n_pairs)

    def spin(self) -> np.ndarray:
        """Angular velocity (B, NM) [rad/s], float64 (zeros for a smooth engine). Positions and
        velocities are the flights' (``Stepper.present_state`` evaluates them)."""
        if self.rough:
            return self.w.to_numpy().astype(np.float64)
        return np.zeros((self.B, self.NM))

    def pairs(self, b: int) -> np.ndarray:
        """System ``b``'s pair list as the last step used it, (P, 2) int."""
        m = max(int(self.n_pairs.to_numpy()[b]), 0)
        return np.column_stack([self.pair_p.to_numpy()[b, :m], self.pair_q.to_numpy()[b, :m]])
