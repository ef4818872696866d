"""The fused step and the kernels that run it: composes the physics modules, nothing else.

One time step of one system (docs/model.md#time-step):

1. the time advances by dt; particles fly on their parabolas, which are evaluated where they
   are read, so nothing is stored (engine/flight.py); the rebuild bound adds this step's flight
   (engine/skin_bound.py);
2. the container's position and velocity at the new time (engine/geometry.py); if the bound
   says a contact could be missed, the flights are rebased to the present and the pair list is
   built (engine/neighbours.py); the wall candidates are remade if the pair list was, or if the
   frame and the container moved too far (engine/wall_candidates.py);
3. ``n_sweeps`` times: a Gauss-Seidel sweep over the pairs (engine/pair_sweep.py), then the
   bottom and lid impacts (engine/walls.py), on wall candidates made again first if the
   sweep's corrections have outgrown them; each impact gives new flights and tells the bound;
4. the checks (engine/checks.py) every ``CHECK_EVERY`` steps and before every recorded frame.

The systems loop is the only parallel loop; everything inside a system is serial (the sequential
resolution needs it, and ~35 KB of state stays in L1/L2), so the result is bitwise reproducible
for a given backend whatever the thread count. Many steps and frames run per launch (a launch,
~12 us, would cost more than a ~16 us step; docs/performance.md#traps-of-taichi-on-a-cpu).
"""


import taichi as ti

from .checks import CHECK_EVERY, STATUS_OK
from .geometry import container_v, container_z

# The parts of a step that ``Stepper.profile_part`` times one at a time, in kernel order.
PROFILE_PARTS = ("rebase", "build", "pair sweep", "walls", "checks", "step")


@ti.data_oriented
class FrameLoop:
    """The kernel both engines run (this module's ``Stepper``, the spheres' ``SphereStepper``):
    frames of ``steps_per_frame`` steps, each checked and recorded. A subclass provides ``s``
    (the state), ``checks``, ``step(b)`` and ``_record(b, k, out, spin_out)``."""

    @ti.kernel
    def advance(self, n_frames: ti.i32, out: ti.types.ndarray(ndim=5),
                spin_out: ti.types.ndarray()):
        """Advance every system by up to ``n_frames`` frames, recorded into ``out`` (B, K, 2,
        NM, dim) and, for rough engines, ``spin_out`` (B, K, NM) in 2D, (B, K, NM, 3) in 3D."""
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


@ti.data_oriented
class Stepper(FrameLoop):
    """The kernels of one engine: ``advance`` (frames), ``rebuild_lists``, ``profile_part``.

    ``parts`` holds the physics modules: ``state``, ``geometry``, ``flight``, ``bound``
    (``SkinBound``), ``pairs`` (``PairList``), ``wall_candidates``, ``pair_sweep``, ``walls``
    (``WallSweep``), ``checks``; ``record`` is the precision of the recorded frames
    (``ti.f32`` or ``ti.f64``).
    """

    def __init__(self, *, state, geometry, flight, bound, pairs, wall_candidates, pair_sweep,
                 walls, checks, record):
        self.s = state
        self.g = geometry
        self.flight = flight
        self.bound = bound
        self.pairs = pairs
        self.wall_candidates = wall_candidates
        self.pair_sweep = pair_sweep
        self.walls = walls
        self.checks = checks
        self.rec = record

    @ti.func
    def build(self, b, n, zw):
        """Rebase system ``b``'s flights to the present step, build its pair list there
        (bottom ``zw`` [m]) and start the rebuild bound."""
        s = self.s
        self.flight.rebase(b, n, s.params[b].dt, s.params[b].gravity)
        self.pairs.build(b, n, zw)
        self.bound.reset(b, n)

    @ti.func
    def step(self, b):
        """One time step of system ``b``."""
        s = self.s
        n = s.params[b].n
        dt = s.params[b].dt
        g = s.params[b].gravity
        s.step_count[b] = s.step_count[b] + 1
        t = ti.cast(s.step_count[b], ti.f64) * dt
        self.bound.advance(b, dt)
        zw = 0.0
        vw = 0.0
        if ti.static(not self.g.periodic_z):
            zw = container_z(s.params[b].amplitude, s.params[b].omega, t)
            vw = container_v(s.params[b].amplitude, s.params[b].omega, t)
        rebuilt = False
        if s.n_pairs[b] < 0 or self.bound.exceeded(b):
            self.build(b, n, zw)
            rebuilt = True
        tau = self.flight.elapsed(b, dt)
        s_z = 0.0
        if ti.static(not self.g.periodic_z):
            s_z = self.bound.frame_shift_z(b, tau, g)
            if rebuilt or self.wall_candidates.expired(b, s_z, zw):
                self.wall_candidates.make(b, n, zw, s_z, tau, g)
        for _ in range(s.params[b].n_sweeps):
            self.pair_sweep.sweep(b, dt, tau)
            if ti.static(not self.g.periodic_z):
                if self.wall_candidates.outgrown(b, self.bound.deviation(b)):
                    self.wall_candidates.make(b, n, zw, s_z, tau, g)
                self.walls.sweep(b, dt, zw, vw, tau)
        if s.step_count[b] % CHECK_EVERY == 0:
            self.checks.all(b)

    @ti.func
    def _record(self, b, k, out: ti.template(), spin_out: ti.template()):
        s = self.s
        g = s.params[b].gravity
        tau = self.flight.elapsed(b, s.params[b].dt)
        for i in range(s.params[b].n):
            x, z = self.flight.position(b, i, tau, g)
            vx, vz = self.flight.velocity(b, i, tau, g)
            out[b, k, 0, i, 0] = ti.cast(x, self.rec)
            out[b, k, 0, i, 1] = ti.cast(z, self.rec)
            out[b, k, 1, i, 0] = ti.cast(vx, self.rec)
            out[b, k, 1, i, 1] = ti.cast(vz, self.rec)
            if ti.static(s.rough):
                spin_out[b, k, i] = ti.cast(s.w[b, i], self.rec)

    @ti.kernel
    def rebuild_lists(self):
        """Build every system's pair list now; the wall candidates follow on the next step."""
        s = self.s
        for b in range(s.B):
            self.build(b, s.params[b].n, s.bottom_now(self.g, b))
            s.n_wall[b] = -1  # the wall list's bound starts from a build: make it anew

    @ti.kernel
    def present_state(self, pos: ti.types.ndarray(ndim=3), vel: ti.types.ndarray(ndim=3)):
        """Every particle's position (B, NM, 2) [m] and velocity (B, NM, 2) [m/s] at its
        system's present step, evaluated from the flights (f64)."""
        s = self.s
        for b in range(s.B):
            g = s.params[b].gravity
            tau = self.flight.elapsed(b, s.params[b].dt)
            for i in range(s.params[b].n):
                x, z = self.flight.position(b, i, tau, g)
                vx, vz = self.flight.velocity(b, i, tau, g)
                pos[b, i, 0] = ti.cast(x, s.real)
                pos[b, i, 1] = ti.cast(z, s.real)
                vel[b, i, 0] = vx
                vel[b, i, 1] = ti.cast(vz, s.real)

    @ti.kernel
    def profile_part(self, part: ti.i32, reps: ti.i32):
        """One part of a step (``PROFILE_PARTS`` index ``part``), ``reps`` times on system 0's
        current state (benchmarks/step_profile.py)."""
        s = self.s
        for b in range(1):
            n = s.params[b].n
            dt = s.params[b].dt
            g = s.params[b].gravity
            tau = self.flight.elapsed(b, dt)
            if ti.static(not self.g.periodic_z):
                # The walls visit the wall candidates.
                if s.n_wall[b] < 0:
                    self.wall_candidates.make(b, n, s.bottom_now(self.g, b), 0.0, tau, g)
            for _ in range(reps):
                if part == 0:
                    self.flight.rebase(b, n, dt, g)
                elif part == 1:
                    self.pairs.build(b, n, s.bottom_now(self.g, b))
                elif part == 2:
                    self.pair_sweep.sweep(b, dt, tau)
                elif part == 3:
                    if ti.static(not self.g.periodic_z):
                        t = ti.cast(s.step_count[b], ti.f64) * dt
                        amplitude = s.params[b].amplitude
                        omega = s.params[b].omega
                        self.walls.sweep(b, dt, container_z(amplitude, omega, t),
                                         container_v(amplitude, omega, t), tau)
                elif part == 4:
                    self.checks.all(b)
                else:
                    self.step(b)
