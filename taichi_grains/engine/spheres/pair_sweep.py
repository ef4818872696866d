"""One Gauss-Seidel sweep over the listed pairs of spheres, with the overlap correction.

The same resolution as in two dimensions (engine/pair_sweep.py; docs/model.md#collision-order-
and-sweeps and #overlap-correction), on 3-vectors: in list order (the cell list's,
engine/cell_list.py), each pair that overlaps and approaches gets the binary impulse of
engine/pair_impulse.py (smooth, or rough with vector spins), e_n from the law at the normal
speed when the pair is processed; ``backoff`` replays the last tau of the step with the new
velocities, r += (v' - v) tau, and a residual overlap is pushed apart by half each along n.
"""


import taichi as ti

from ..friction import spin_factors
from ..laws import impact_restitution
from ..pair_impulse import contact_time, normal_velocity, rough_impulse, smooth_impulse
from ..pair_sweep import EPS64


@ti.data_oriented
class SpherePairSweep:
    """The pair sweep of one engine's systems (``state``: ``SphereState``; ``geometry``)."""

    def __init__(self, state, geometry, walls=None):
        self.s = state
        self.g = geometry
        self.walls = walls  # SphereWalls (moved spheres are noted), None without walls
        self.has_walls = walls is not None
        self.d2 = geometry.d ** 2
        self.push_tol = 64.0 * EPS64 * self.d2  # [m^2]

    @ti.func
    def _move(self, b, i, u, zw):
        s = self.s
        s.pos[b, i] = ti.cast(self.g.wrap(ti.cast(s.pos[b, i], ti.f64) + u), s.real)
        if ti.static(self.has_walls):
            self.walls.note_moved(b, i, zw)

    @ti.func
    def sweep(self, b, dt, zw):
        """One sweep over system ``b``'s listed pairs at the end of a step of ``dt`` [s]
        (the bottom at ``zw`` [m])."""
        s = self.s
        real = s.real
        prm = s.params[b]
        q_ratio, q_mass, spin_pair = spin_factors(prm.inertia_q, self.g.r)
        law = prm.pair_law
        friction = prm.pair_friction
        d = self.g.d
        d2 = self.d2
        max_ov = 0.0
        ov_sum = 0.0
        ov_count = 0.0
        n_coll = 0.0
        virial = 0.0
        energy = 0.0
        dt_margin = dt * (1.0 + 16.0 * EPS64)
        for k in range(s.cells.n_pairs[b]):
            p = s.cells.pair_p[b, k]
            q = s.cells.pair_q[b, k]
            dr = self.g.min_image(ti.cast(s.pos[b, p], ti.f64) - ti.cast(s.pos[b, q], ti.f64))
            r2 = dr.dot(dr)
            if r2 < d2:
                dist = ti.sqrt(r2)
                ov = d - dist
                max_ov = ti.max(max_ov, ov)
                ov_sum += ov
                ov_count += 1.0
                n = ti.Vector([0.0, 0.0, 1.0])
                if dist > 0.0:
                    n = dr / dist
                g = ti.cast(s.vel[b, p], ti.f64) - ti.cast(s.vel[b, q], ti.f64)
                gdr = g.dot(dr)
                if gdr < 0.0:
                    un = normal_velocity(g, n)
                    vn = -un
                    e = impact_restitution(law, vn, prm.v_rest)
                    j = ti.Vector([0.0, 0.0, 0.0])
                    if ti.static(s.rough):
                        wsum = ti.cast(s.spin[b, p], ti.f64) + ti.cast(s.spin[b, q], ti.f64)
                        j, dw, loss = rough_impulse(g, n, un, e, wsum, self.g.r, friction.mu,
                                                    friction.beta0, q_ratio, q_mass, spin_pair)
                        s.spin[b, p] = ti.cast(ti.cast(s.spin[b, p], ti.f64) + dw, real)
                        s.spin[b, q] = ti.cast(ti.cast(s.spin[b, q], ti.f64) + dw, real)
                        energy -= loss
                    else:
                        j, loss = smooth_impulse(g, n, un, e, prm.e_t)
                        energy -= loss
                    s.vel[b, p] = ti.cast(ti.cast(s.vel[b, p], ti.f64) - j, real)
                    s.vel[b, q] = ti.cast(ti.cast(s.vel[b, q], ti.f64) + j, real)
                    n_coll += 1.0
                    virial += d * 0.5 * (1.0 + e) * vn
                    if prm.backoff != 0:
                        t_c = contact_time(gdr, g, r2, d2, dt, dt_margin)
                        self._move(b, p, -j * t_c, zw)
                        self._move(b, q, j * t_c, zw)
                        dr -= 2.0 * j * t_c
                        r2 = dr.dot(dr)
                if r2 < d2 - self.push_tol:
                    dist = ti.sqrt(r2)
                    if dist > 0.0:
                        n = dr / dist
                    half = 0.5 * (d - dist)
                    self._move(b, p, half * n, zw)
                    self._move(b, q, -half * n, zw)
        s.add_sweep_counters(b, max_ov, ov_sum, ov_count, n_coll, virial, energy)
