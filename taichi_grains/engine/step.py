"""The fused step and the kernels that run it: composes the physics modules, nothing else.

One time step of one system (docs/model.md#time-step):

1. ballistic drift, which also measures the rebuild test (engine/drift.py);
2. the container's position and velocity at the new time (engine/geometry.py); the pair list
   rebuilt if the test says so (engine/neighbours.py), the wall candidates remade if the pair
   list was, or if the layer and the container moved too far (engine/wall_candidates.py);
3. ``n_sweeps`` times: a Gauss-Seidel sweep over the pairs (engine/pair_sweep.py), then the
   bottom and lid impacts (engine/walls.py);
4. the mean velocity for the next step's rebuild test, and the checks (engine/checks.py)
   every ``CHECK_EVERY`` steps and before every recorded frame.

The systems loop is the only parallel loop; everything inside a system is serial (the sequential
resolution needs it, and ~35 KB of state stays in L1/L2), so the result is bitwise reproducible
for a given backend whatever the thread count. Many steps and frames run per launch (a launch,
~12 us, would cost more than a ~16 us step; docs/performance.md#traps-of-taichi-on-a-cpu).
"""


import taichi as ti

from .checks import CHECK_EVERY, STATUS_OK
from .geometry import container_v, container_z

# The parts of a step that ``Stepper.profile_part`` times one at a time, in kernel order.
PROFILE_PARTS = ("drift", "build", "pair sweep", "walls", "mean velocity", "checks", "step")


@ti.data_oriented
class Stepper:
    """The kernels of one engine: ``advance`` (frames), ``rebuild_lists``, ``profile_part``.

    ``parts`` holds the physics modules: ``state``, ``geometry``, ``drift``, ``pairs``
    (``PairList``), ``wall_candidates``, ``pair_sweep``, ``walls`` (``WallSweep``), ``checks``;
    ``record`` is the precision of the recorded frames (``ti.f32`` or ``ti.f64``).
    """

    def __init__(self, *, state, geometry, drift, pairs, wall_candidates, pair_sweep, walls,
                 checks, record):
        self.s = state
        self.g = geometry
        self.drift = drift
        self.pairs = pairs
        self.wall_candidates = wall_candidates
        self.pair_sweep = pair_sweep
        self.walls = walls
        self.checks = checks
        self.rec = record

    @ti.func
    def step(self, b):
        """One time step of system ``b``."""
        # Parameters are read where they are used, in this order: under fast math the order
        # of loads decides how LLVM regroups sums and products (docs/performance.md, trap 10),
        # so it is part of the bit-exact result.
        s = self.s
        n = s.params[b].n
        dt = s.params[b].dt
        g = s.params[b].gravity
        # The drift's predicted common z shift, for the wall candidates' bound.
        s_x, s_z = self.drift.predicted_shift(b, dt, g)
        rebuild = self.drift.all(b, n, dt, g)
        s.step_count[b] = s.step_count[b] + 1
        t = ti.cast(s.step_count[b], ti.f64) * dt
        zw = 0.0
        vw = 0.0
        if ti.static(not self.g.periodic_z):
            zw = container_z(s.params[b].amplitude, s.params[b].omega, t)
            vw = container_v(s.params[b].amplitude, s.params[b].omega, t)
        if rebuild != 0 or s.n_pairs[b] < 0:
            self.pairs.build(b, n, zw)
            s_z = 0.0  # z0 = z now: the deviations start from zero
        if ti.static(not self.g.periodic_z):
            if rebuild != 0 or self.wall_candidates.expired(b, s_z, zw):
                self.wall_candidates.make(b, n, zw, s_z)
        for _ in range(s.params[b].n_sweeps):
            self.pair_sweep.sweep(b, dt, zw)
            if ti.static(not self.g.periodic_z):
                self.walls.sweep(b, dt, zw, vw)
        self.drift.mean_velocity(b, n)
        if s.step_count[b] % CHECK_EVERY == 0:
            self.checks.all(b)

    @ti.func
    def _record(self, b, k, out: ti.template(), spin_out: ti.template()):
        s = self.s
        for i in range(s.params[b].n):
            out[b, k, 0, i, 0] = ti.cast(s.x[b, i], self.rec)
            out[b, k, 0, i, 1] = ti.cast(s.z[b, i], self.rec)
            out[b, k, 1, i, 0] = ti.cast(s.vx[b, i], self.rec)
            out[b, k, 1, i, 1] = ti.cast(s.vz[b, i], self.rec)
            if ti.static(s.rough):
                spin_out[b, k, i] = ti.cast(s.w[b, i], self.rec)

    @ti.kernel
    def advance(self, n_frames: ti.i32, out: ti.types.ndarray(ndim=5),
                spin_out: ti.types.ndarray(ndim=3)):
        """Advance every system by up to ``n_frames`` frames, recorded into ``out`` (B, K, 2,
        NM, 2) and, for rough engines, ``spin_out`` (B, K, NM)."""
        s = self.s
        # One thread per system, dynamically scheduled (block_dim=1): systems differ in cost.
        ti.loop_config(block_dim=1)
        for b in range(s.B):
            done = 0
            todo = ti.min(n_frames, s.frames_left[b])
            for k in range(todo):
                if s.status[b] == STATUS_OK:
                    for _ in range(s.params[b].steps_per_frame):
                        if s.status[b] == STATUS_OK:
                            self.step(b)
                    if s.status[b] == STATUS_OK:
                        self.checks.all(b)
                    if s.status[b] == STATUS_OK:
                        self._record(b, k, out, spin_out)
                        done += 1
            s.frames_done[b] = done
            s.frames_left[b] = s.frames_left[b] - done

    @ti.kernel
    def rebuild_lists(self):
        """Build every system's pair list now; the wall candidates follow on the next step."""
        s = self.s
        for b in range(s.B):
            self.pairs.build(b, s.params[b].n, s.bottom_now(self.g, b))
            s.n_wall[b] = -1  # the wall list's bound starts from a build: make it anew

    @ti.kernel
    def profile_part(self, part: ti.i32, reps: ti.i32):
        """One part of a step (``PROFILE_PARTS`` index ``part``), ``reps`` times on system 0's
        current state (benchmarks/step_profile.py)."""
        s = self.s
        for b in range(1):
            n = s.params[b].n
            dt = s.params[b].dt
            if ti.static(not self.g.periodic_z):
                # The pair sweep adds to the wall candidates, and the walls visit them.
                if s.n_wall[b] < 0:
                    self.wall_candidates.make(b, n, s.bottom_now(self.g, b), 0.0)
            for _ in range(reps):
                if part == 0:
                    # Kept, so that the rebuild test is not optimised away.
                    needed = self.drift.all(b, n, dt, s.params[b].gravity)
                    s.frames_done[b] = s.frames_done[b] + needed
                elif part == 1:
                    self.pairs.build(b, n, s.bottom_now(self.g, b))
                elif part == 2:
                    self.pair_sweep.sweep(b, dt, s.bottom_now(self.g, b))
                elif part == 3:
                    if ti.static(not self.g.periodic_z):
                        t = ti.cast(s.step_count[b], ti.f64) * dt
                        amplitude = s.params[b].amplitude
                        omega = s.params[b].omega
                        self.walls.sweep(b, dt, container_z(amplitude, omega, t),
                                         container_v(amplitude, omega, t))
                elif part == 4:
                    self.drift.mean_velocity(b, n)
                elif part == 5:
                    self.checks.all(b)
                else:
                    self.step(b)
