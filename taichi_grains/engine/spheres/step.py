"""The fused step of a sphere system and the kernels that run it: composes the modules.

One time step of one system (docs/model.md#spheres-in-three-dimensions):

1. the time advances by dt, the container moves (engine/geometry.py) and every sphere drifts
   on its parabola (drift.py), which also lists the spheres now inside a wall and tells
   whether the contact list must be rebuilt; if so, the cell list is built
   (engine/cell_list.py), and an overflow stops the system;
2. ``n_sweeps`` times: a Gauss-Seidel sweep over the listed pairs (pair_sweep.py; a sphere it
   moves into a wall joins the wall list), then the impacts of the listed spheres on bottom
   and lid (moving with the container) and on the front and back walls (walls.py);
3. the checks (checks.py) every ``CHECK_EVERY`` steps and before every recorded frame.

As in two dimensions the systems loop is the only parallel loop and each system runs serially,
so results are bitwise reproducible whatever the thread count.
"""


import taichi as ti

from ..checks import CHECK_EVERY, STATUS_PAIR_OVERFLOW
from ..geometry import container_v, container_z
from ..state import Counter
from ..step import FrameLoop


@ti.data_oriented
class SphereStepper(FrameLoop):
    """The kernels of one sphere engine: ``advance`` (frames, engine/step.FrameLoop) and
    ``rebuild_lists``."""

    def __init__(self, *, state, geometry, drift, pair_sweep, walls, checks, record):
        self.s = state
        self.g = geometry
        self.drift = drift
        self.pair_sweep = pair_sweep
        self.walls = walls
        self.checks = checks
        self.rec = record

    @ti.func
    def build(self, b, n):
        """Build system ``b``'s contact list at the present positions, binned in the frame of
        the container (its bottom at z = 0)."""
        s = self.s
        origin = ti.Vector([0.0, 0.0, s.bottom_now(self.g, b)])
        overflow = s.cells.build_system(b, n, s.pos, origin)
        self.drift.mark_built(b, n)
        s.built[b] = 1
        s.bump(b, Counter.LIST_REBUILDS, 1.0)
        if overflow > 0:
            self.checks.fail(b, STATUS_PAIR_OVERFLOW, -1, ti.cast(overflow, ti.f64))

    @ti.func
    def step(self, b):
        """One time step of system ``b``."""
        s = self.s
        prm = s.params[b]
        n = prm.n
        dt = prm.dt
        s.step_count[b] = s.step_count[b] + 1
        t = ti.cast(s.step_count[b], ti.f64) * dt
        zw = 0.0
        vw = 0.0
        if ti.static(not self.g.periodic_z):
            zw = container_z(prm.amplitude, prm.omega, t)
            vw = container_v(prm.amplitude, prm.omega, t)
        stale = self.drift.advance(b, n, dt, prm.gravity, zw)
        if s.built[b] == 0 or stale:
            self.build(b, n)
        for _ in range(prm.n_sweeps):
            self.pair_sweep.sweep(b, dt, zw)
            if ti.static(not (self.g.periodic_z and self.g.periodic_y)):
                self.walls.sweep(b, dt, zw, vw)
        if s.step_count[b] % CHECK_EVERY == 0:
            self.checks.all(b)

    @ti.func
    def _record(self, b, k, out: ti.template(), spin_out: ti.template()):
        s = self.s
        for i in range(s.params[b].n):
            for a in ti.static(range(3)):
                out[b, k, 0, i, a] = ti.cast(s.pos[b, i][a], self.rec)
                out[b, k, 1, i, a] = ti.cast(s.vel[b, i][a], self.rec)
                if ti.static(s.rough):
                    spin_out[b, k, i, a] = ti.cast(s.spin[b, i][a], self.rec)

    @ti.kernel
    def rebuild_lists(self):
        """Build every system's contact list now."""
        s = self.s
        for b in range(s.B):
            self.build(b, s.params[b].n)
