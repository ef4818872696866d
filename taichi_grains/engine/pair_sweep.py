"""One Gauss-Seidel sweep over the listed pairs, with the overlap correction (step 3 of a step).

In list order (bottom row first, then x; engine/neighbours.py), the pair's separation at the
present step is evaluated from the two flights (engine/flight.py), and each pair that overlaps
and approaches gets the binary impulse of engine/pair_impulse.py, with e_n from the law at the
normal speed of the velocities at the moment the pair is processed, so earlier impacts of the
step count (docs/model.md#collision-order-and-sweeps).

Overlap correction (docs/model.md#overlap-correction). ``backoff``: the pair goes back along
its pre-impact relative path to the contact time tau and forward with the new velocities,
r += (v' - v) tau (the relative motion within a step is a line under uniform gravity); for
e = 1 this is the exact reflection, so no energy is created. ``push``: no back-off. In both
modes a residual overlap is removed by moving both partners apart by half the overlap along n
(centre of mass and potential energy unchanged); overlaps below 64 eps d^2 in r^2 (f64
round-off, e.g. right after a back-off) are left alone.
"""


import numpy as np
import taichi as ti

from .friction import spin_factors
from .laws import impact_restitution
from .pair_impulse import contact_time, normal_velocity, rough_impulse, smooth_impulse
from .skin_bound import relative_speed2

EPS64 = float(np.finfo(np.float64).eps)


@ti.data_oriented
class PairSweep:
    """The pair sweep of one engine's systems (``state``; ``geometry``; ``flight``: the
    ``Flight`` the positions are read from; ``bound``: the ``SkinBound`` told of every velocity
    change and correction)."""

    def __init__(self, state, geometry, flight, bound):
        self.s = state
        self.g = geometry
        self.flight = flight
        self.bound = bound
        self.d2 = geometry.d ** 2
        self.push_tol = 64.0 * EPS64 * self.d2  # [m^2], ~1e-14 d^2

    @ti.func
    def _move_apart(self, b, p, q, ux, uz):
        # p moves by +u, q by -u [m]. Returns the larger of the two particles' corrections
        # since the build, for the rebuild bound (which also keeps the wall candidates valid:
        # engine/wall_candidates.py).
        self.flight.shift(b, p, ux, uz)
        self.flight.shift(b, q, -ux, -uz)
        length = ti.abs(ux) + ti.abs(uz)  # >= |u|
        return ti.max(self.bound.add_jump(b, p, length), self.bound.add_jump(b, q, length))

    @ti.func
    def sweep(self, b, dt, tau):
        """One sweep over system ``b``'s listed pairs (step ``dt`` [s], ``tau`` [s] after the
        flights' origin)."""
        s = self.s
        q_ratio, q_mass, spin_pair = spin_factors(s.params[b].inertia_q, self.g.r)
        self._sweep(b, dt, tau, s.params[b].e_t, s.params[b].v_rest, s.params[b].pair_law,
                    s.params[b].backoff, s.params[b].pair_friction, q_ratio, q_mass, spin_pair)

    @ti.func
    def _sweep(self, b, dt, tau, e_t, v_rest, law, backoff, friction, q_ratio,
               q_mass, spin_pair):
        s = self.s
        real = s.real
        d = self.g.d
        d2 = self.d2
        # The sweep's counters stay in registers and go to the counter field once at the end:
        # read-modify-writes of the field per pair cost ~6% of a wet step (measured).
        max_ov = 0.0
        ov_sum = 0.0
        ov_count = 0.0
        n_coll = 0.0
        virial = 0.0
        energy = 0.0
        # The rebuild bound's running maxima, in registers (engine/skin_bound.py).
        cx = s.frame_v[b, 0]
        cz = s.frame_v[b, 1]
        speed2 = s.speed2[b]
        jump = s.jump_max[b]
        dt_margin = dt * (1.0 + 16.0 * EPS64)
        for k in range(s.n_pairs[b]):
            p = s.pair_p[b, k]
            q = s.pair_q[b, k]
            dx, dz = self.flight.separation(b, p, q, tau)
            r2 = dx * dx + dz * dz
            if r2 < d2:
                dist = ti.sqrt(r2)
                ov = d - dist
                max_ov = ti.max(max_ov, ov)
                ov_sum += ov
                ov_count += 1.0
                nx_ = 0.0
                nz_ = 1.0
                if dist > 0.0:
                    inv = 1.0 / dist
                    nx_ = dx * inv
                    nz_ = dz * inv
                # The relative velocity: that of the flights' intercepts (gravity cancels).
                g = ti.Vector([ti.cast(s.vx[b, p] - s.vx[b, q], ti.f64),
                               ti.cast(s.vz[b, p] - s.vz[b, q], ti.f64)])
                # Approaching iff g . dr < 0: the sign needs no square root, so the branch
                # resolves early (and a pair at dr = 0 is only pushed apart, below).
                gdr = g.dot(ti.Vector([dx, dz]))
                if gdr < 0.0:
                    n = ti.Vector([nx_, nz_])
                    un = normal_velocity(g, n)
                    vn = -un
                    e = impact_restitution(law, vn, v_rest)
                    j = ti.Vector([0.0, 0.0])
                    if ti.static(s.rough):
                        j, dw, loss = rough_impulse(g, n, un, e, s.w[b, p] + s.w[b, q],
                                                    self.g.r, friction.mu, friction.beta0,
                                                    q_ratio, q_mass, spin_pair)
                        s.w[b, p] = ti.cast(s.w[b, p] + dw, real)
                        s.w[b, q] = ti.cast(s.w[b, q] + dw, real)
                        energy -= loss
                    else:
                        j, loss = smooth_impulse(g, n, un, e, e_t)
                        energy -= loss
                    vpx, vpz = self.flight.kick(b, p, -j[0], -j[1], tau)
                    vqx, vqz = self.flight.kick(b, q, j[0], j[1], tau)
                    speed2 = ti.max(speed2, ti.max(relative_speed2(vpx, vpz, cx, cz),
                                                   relative_speed2(vqx, vqz, cx, cz)))
                    n_coll += 1.0
                    virial += d * 0.5 * (1.0 + e) * vn
                    if backoff != 0:
                        t_c = contact_time(gdr, g, r2, d2, dt, dt_margin)
                        jump = ti.max(jump, self._move_apart(b, q, p, j[0] * t_c, j[1] * t_c))
                        dx -= 2.0 * j[0] * t_c
                        dz -= 2.0 * j[1] * t_c
                        r2 = dx * dx + dz * dz
                # After a back-off the pair is at contact up to round-off; a push of that size
                # is noise, and testing for it exactly would be a coin flip for the branch
                # predictor.
                if r2 < d2 - self.push_tol:
                    dist = ti.sqrt(r2)
                    if dist > 0.0:
                        nx_ = dx / dist
                        nz_ = dz / dist
                    half = 0.5 * (d - dist)
                    jump = ti.max(jump, self._move_apart(b, p, q, half * nx_, half * nz_))
        s.speed2[b] = speed2
        s.jump_max[b] = jump
        s.add_sweep_counters(b, max_ov, ov_sum, ov_count, n_coll, virial, energy)
