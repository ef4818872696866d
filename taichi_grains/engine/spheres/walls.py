"""Impacts of spheres on the bottom and lid (moving with v_c(t)) and on the front and back walls.

The same rule as in two dimensions (engine/walls.py; docs/model.md#wall-impact) for a flat wall
with unit normal n into the box along an axis (z for bottom and lid, y for front and back), with
u = v - v_wall the velocity relative to the wall and u_n = u . n < 0:

    u_n' = -e_n(|u_n|) u_n,    smooth: u_t' = e_t u_t,    rough: engine/walls.rough_wall_impulse.

Back-off: relative to the wall a sphere moves on a parabola with normal acceleration acc, the
component of gravity less the wall's acceleration along n (bottom and lid: n_z (-g - z_c''),
z_c'' = -omega^2 z_c; front and back walls: 0). The impact is found at its contact time tau
(``wall_contact_time``), e is taken at the relative speed there, and the last tau is replayed
with the rebound velocity (``wall_replay``: a sphere that would land again rests on the wall);
the tangential velocity change is replayed too. A sphere left inside a wall is clamped to it.
"""


import taichi as ti

from ..friction import spin_factors
from ..laws import impact_restitution
from ..state import Counter
from ..walls import rough_wall_impulse, wall_contact_time, wall_replay


@ti.data_oriented
class SphereWalls:
    """Wall impacts of one engine's systems (``state``: ``SphereState``; ``geometry``)."""

    def __init__(self, state, geometry):
        self.s = state
        self.g = geometry

    @ti.func
    def _impact(self, b, i, axis: ti.template(), low, v_wall, a_axis, dt, q_ratio, q_mass,
                spin_wall):
        """Sphere ``i`` against the two walls across ``axis`` (1: y, 2: z): centres allowed in
        [low + a, low + L - a] [m], the walls moving with ``v_wall`` [m/s] along the axis, with
        ``a_axis`` [m/s^2] the sphere's acceleration along +axis relative to them."""
        s = self.s
        prm = s.params[b]
        real = s.real
        r = self.g.r
        length = ti.static(self.g.lengths[axis])
        lo = low + r
        hi = low + length - r
        pos = ti.cast(s.pos[b, i], ti.f64)
        v = ti.cast(s.vel[b, i], ti.f64)
        pen = lo - pos[axis]
        sign = 1.0  # the wall normal, into the box
        at = lo
        if pos[axis] - hi > pen:
            pen = pos[axis] - hi
            sign = -1.0
            at = hi
        if pen > 0.0:
            s.counters[b, Counter.MAX_WALL_PENETRATION] = ti.max(
                s.counters[b, Counter.MAX_WALL_PENETRATION], pen)
            new_pos = pos
            new_v = v
            un = sign * (v[axis] - v_wall)
            if un < 0.0:
                u_c = un
                t_c = 0.0
                acc = sign * a_axis
                if prm.backoff != 0:
                    t_c = wall_contact_time(un, acc, pen, dt)
                    u_c = ti.min(un - acc * t_c, 0.0)
                e = impact_restitution(prm.wall_law, -u_c, prm.v_rest)
                new_v[axis] = v[axis] - (1.0 + e) * un * sign
                if prm.backoff != 0:
                    u_end, gap = wall_replay(e, u_c, acc, t_c)
                    new_v[axis] = v_wall + sign * u_end
                    new_pos[axis] = at + sign * gap
                n_w = ti.Vector([0.0, 0.0, 0.0])
                n_w[axis] = sign
                spin_energy = 0.0
                if ti.static(s.rough):
                    w = ti.cast(s.spin[b, i], ti.f64)
                    u = new_v
                    u[axis] -= v_wall
                    friction = prm.wall_friction
                    u_new, w_new = rough_wall_impulse(u, w, n_w, sign * (new_v[axis] - v[axis]),
                                                      r, friction.mu, friction.beta0, q_ratio,
                                                      q_mass, spin_wall)
                    for a in ti.static(range(3)):
                        if ti.static(a != axis):
                            new_v[a] = u_new[a]
                    s.spin[b, i] = ti.cast(w_new, real)
                    spin_energy = 0.5 * prm.inertia_q * r * r * (w_new.dot(w_new) - w.dot(w))
                else:
                    for a in ti.static(range(3)):
                        if ti.static(a != axis):
                            new_v[a] = prm.e_t * v[a]
                if prm.backoff != 0:
                    # The tangential change replayed over the last t_c too.
                    for a in ti.static(range(3)):
                        if ti.static(a != axis):
                            new_pos[a] += (new_v[a] - v[a]) * t_c
                s.bump(b, Counter.WALL_COLLISIONS, 1.0)
                s.bump(b, Counter.WALL_ENERGY,
                       0.5 * (new_v.dot(new_v) - v.dot(v)) + spin_energy)
            if sign * (new_pos[axis] - at) < 0.0:
                if ti.static(axis == 2):
                    s.bump(b, Counter.CORRECTION_ENERGY, prm.gravity * (at - new_pos[axis]))
                new_pos[axis] = at
            s.pos[b, i] = ti.cast(self.g.wrap(new_pos), real)
            s.vel[b, i] = ti.cast(new_v, real)

    @ti.func
    def sweep(self, b, dt, zw, vw):
        """The spheres of system ``b`` inside a wall (the wall list of this step) against the
        walls (bottom at ``zw`` [m] moving with ``vw`` [m/s])."""
        s = self.s
        prm = s.params[b]
        q_ratio, q_mass, spin_pair = spin_factors(prm.inertia_q, self.g.r)
        # Relative to the bottom and lid a sphere accelerates by -g - z_c'' = -g + omega^2 z_c.
        a_z = -prm.gravity + prm.omega * prm.omega * zw
        for k in range(s.n_wall[b]):
            # The drift listed the spheres inside a wall, and the pair sweep those it moved
            # into one (``note_moved``): any other sphere would pass the test below untouched.
            # Impacts of different spheres are independent, so visiting the list is the sweep
            # over all spheres, bit for bit (the wall counters sum in another order).
            i = s.wall_list[b, k]
            if self.inside_a_wall(ti.cast(s.pos[b, i], ti.f64), zw):
                if ti.static(not self.g.periodic_z):
                    self._impact(b, i, 2, zw, vw, a_z, dt, q_ratio, q_mass, 2.0 * spin_pair)
                if ti.static(not self.g.periodic_y):
                    self._impact(b, i, 1, 0.0, 0.0, 0.0, dt, q_ratio, q_mass, 2.0 * spin_pair)

    @ti.func
    def note_moved(self, b, i, zw):
        """The pair sweep moved sphere ``i`` (a back-off or a push): list it if it is now
        inside a wall (bottom at ``zw`` [m]) and not listed yet."""
        s = self.s
        if s.wall_flag[b, i] == 0 and self.inside_a_wall(ti.cast(s.pos[b, i], ti.f64), zw):
            s.wall_flag[b, i] = 1
            s.wall_list[b, s.n_wall[b]] = i
            s.n_wall[b] = s.n_wall[b] + 1

    @ti.func
    def inside_a_wall(self, pos, zw):
        """Whether a centre at ``pos`` [m] (f64) lies outside [low + a, low + L - a] across a
        wall axis (the ``pen > 0`` of ``_impact``: lo - p > 0 exactly when p < lo)."""
        r = self.g.r
        inside = False
        if ti.static(not self.g.periodic_z):
            inside = (pos[2] < zw + r) | (pos[2] > zw + self.g.Lz - r)
        if ti.static(not self.g.periodic_y):
            inside = inside | (pos[1] < 0.0 + r) | (pos[1] > 0.0 + self.g.Ly - r)
        return inside
