"""Status checks of sphere systems: a NaN, a sphere outside the cell, a sphere too fast.

The codes and limits are those of two dimensions (engine/checks.py); an overflow of the cell
list's pairs (a full pair list) stops the system with ``STATUS_PAIR_OVERFLOW``.
"""


import taichi as ti

from ..checks import (
    BIG,
    STATUS_ESCAPED,
    STATUS_NAN,
    STATUS_OK,
    STATUS_TOO_FAST,
    TOO_FAST_FRACTION,
)


@ti.data_oriented
class SphereChecks:
    """The checks of one engine's systems (``state``: ``SphereState``; ``geometry``)."""

    def __init__(self, state, geometry):
        self.s = state
        self.g = geometry
        self.fast2 = (TOO_FAST_FRACTION * geometry.d) ** 2  # [m^2]
        self.escape_slack = 0.5 * geometry.d  # [m]

    @ti.func
    def fail(self, b, code, i, value):
        """Stop system ``b`` with ``code`` (particle ``i``, ``value``) unless it already
        stopped."""
        s = self.s
        if s.status[b] == STATUS_OK:
            s.status[b] = code
            s.status_particle[b] = i
            s.status_value[b] = value

    @ti.func
    def all(self, b):
        """Every check on every sphere of system ``b``; the first failure is kept.

        A branch-free pass (no stores, so the compiler vectorises it; engine/checks.py does the
        same in 2D) finds whether any sphere fails; only then does the ordered pass name the
        first one, so the status, sphere and value reported are those of the ordered pass."""
        s = self.s
        prm = s.params[b]
        zw = s.bottom_now(self.g, b)
        dt = prm.dt
        bad = 0
        for i in range(prm.n):
            r = ti.cast(s.pos[b, i], ti.f64)
            v = ti.cast(s.vel[b, i], ti.f64)
            ok = (ti.abs(r) < BIG).all() & (ti.abs(v) < BIG).all() & (
                v.dot(v) * dt * dt <= self.fast2)
            if ti.static(s.rough):
                ok = ok & (ti.abs(ti.cast(s.spin[b, i], ti.f64)) < BIG).all()
            if ti.static(not self.g.periodic_z):
                height = r[2] - zw
                ok = ok & (height >= -self.escape_slack) & (
                    height <= self.g.Lz + self.escape_slack)
            if ti.static(not self.g.periodic_y):
                ok = ok & (r[1] >= -self.escape_slack) & (r[1] <= self.g.Ly + self.escape_slack)
            bad = bad | ti.select(ok, 0, 1)
        if bad != 0:
            self._ordered(b, zw, dt)

    @ti.func
    def _ordered(self, b, zw, dt):
        """The checks sphere by sphere, in index order; the first failure is kept."""
        s = self.s
        prm = s.params[b]
        for i in range(prm.n):
            r = ti.cast(s.pos[b, i], ti.f64)
            v = ti.cast(s.vel[b, i], ti.f64)
            finite = (ti.abs(r) < BIG).all() & (ti.abs(v) < BIG).all()
            if ti.static(s.rough):
                finite = finite & (ti.abs(ti.cast(s.spin[b, i], ti.f64)) < BIG).all()
            outside = False
            height = r[2] - zw
            if ti.static(not self.g.periodic_z):
                outside = outside | (height < -self.escape_slack) | (
                    height > self.g.Lz + self.escape_slack)
            if ti.static(not self.g.periodic_y):
                outside = outside | (r[1] < -self.escape_slack) | (
                    r[1] > self.g.Ly + self.escape_slack)
            v2 = v.dot(v)
            if not finite:
                self.fail(b, STATUS_NAN, i, 0.0)
            elif outside:
                self.fail(b, STATUS_ESCAPED, i, height)
            elif v2 * dt * dt > self.fast2:
                self.fail(b, STATUS_TOO_FAST, i, ti.sqrt(v2))
