"""The ballistic drift of every sphere over one step, the contact list's rebuild test, and the
list of spheres inside a wall.

Between impacts a sphere flies on its exact parabola (docs/model.md#time-step):

    r(t + dt) = r(t) + v dt - g dt^2 / 2 z,     v_z(t + dt) = v_z(t) - g dt,

wrapped into the box along the periodic axes. The pass also measures how far each sphere has
come since the last build of the contact list (minimum image), for the rebuild test
(docs/model.md#contact-list-in-three-dimensions): the list holds every pair closer than
(1 + SKIN) d at its build, so a pair not listed can touch only after the distance of the two
spheres shrank by SKIN d. A displacement common to all spheres changes no distance, so with
u_i = r_i - r_i(build) and any common vector c, |Delta(r_p - r_q)| <= |u_p - c| + |u_q - c|.
The layer moves with the container, so c is the mean of the u_i (taken from the step before:
any common c is exact). With delta_1 >= delta_2 the two largest |u_i - c| (of two different
spheres, which a pair is), the list is rebuilt once

    delta_1 + delta_2 > SKIN d.

The positions the test measures include every correction made so far (back-offs, pushes,
clamps), as the 2D bound counts them once they are made (engine/skin_bound.py). A correction in
the coming step's sweep can bring an unlisted pair into contact only when the bound is nearly
spent; the contact is then at most that correction deep, and the next step's test, which
measures it, rebuilds the list and resolves it (sphere revision 2; revision 1 kept a 0.1 d
margin for those corrections, which cost one build in three: docs/model.md).

The same pass lists the spheres whose centre now lies inside a wall, for the wall impacts
(walls.py), so no other pass over the spheres is needed in a step without a build.
"""


import taichi as ti

from ..neighbours import SKIN


@ti.data_oriented
class Drift:
    """The drift of one engine's systems (``state``: ``SphereState``; ``geometry``:
    ``CellGeometry``)."""

    def __init__(self, state, geometry, walls=None):
        self.s = state
        self.g = geometry
        self.walls = walls  # SphereWalls, None in a box without walls
        self.has_walls = walls is not None
        self.skin_length = SKIN * geometry.d  # [m]

    @ti.func
    def advance(self, b, n, dt, g, zw):
        """Drift system ``b``'s ``n`` spheres by ``dt`` [s] under gravity ``g`` [m/s^2], list
        those now inside a wall (bottom at ``zw`` [m]; ``walls.SphereWalls``); returns whether
        the contact list must be rebuilt."""
        s = self.s
        m = 0
        real = s.real
        fall = 0.5 * g * dt * dt
        # The two largest squared deviations: a pair is at most the sum of its two apart.
        first2 = 0.0
        second2 = 0.0
        common = s.mean_shift[b]
        total = ti.Vector([0.0, 0.0, 0.0])
        for i in range(n):
            r = ti.cast(s.pos[b, i], ti.f64)
            v = ti.cast(s.vel[b, i], ti.f64)
            r += v * dt
            r[2] -= fall
            v[2] -= g * dt
            r = self.g.wrap(r)
            stored = ti.cast(r, real)
            s.pos[b, i] = stored
            s.vel[b, i][2] = ti.cast(v[2], real)
            if ti.static(self.has_walls):
                # Branch-free compaction: few spheres touch a wall in a step.
                inside = ti.select(self.walls.inside_a_wall(ti.cast(stored, ti.f64), zw), 1, 0)
                s.wall_flag[b, i] = inside
                s.wall_list[b, m] = i
                m += inside
            u = self.g.min_image(r - s.build_pos[b, i])
            total += u
            dev = u - common
            dev2 = dev.dot(dev)
            # Selects, not ti.max / ti.min: those carry NaN handling (a blend per call) that
            # made this the costliest part of the pass; a NaN stops the system in the checks.
            second2 = ti.select(dev2 > second2, ti.select(dev2 > first2, first2, dev2),
                                second2)
            first2 = ti.select(dev2 > first2, dev2, first2)
        s.mean_shift[b] = total / ti.max(n, 1)
        s.n_wall[b] = m
        return ti.sqrt(first2) + ti.sqrt(second2) > self.skin_length

    @ti.func
    def mark_built(self, b, n):
        """The positions of a build, from which the next displacements are measured."""
        s = self.s
        for i in range(n):
            s.build_pos[b, i] = ti.cast(s.pos[b, i], ti.f64)
        s.mean_shift[b] = ti.Vector([0.0, 0.0, 0.0])
