"""Bottom and lid impacts: the rebound off a moving wall, smooth or rough (step 3 of a step).

The walls are infinitely massive and move with v_c(t) (engine/geometry.py). The particle's
height and velocity are evaluated from its flight (engine/flight.py), and an impact gives it a
new flight. With the wall
normal n into the domain (+z at the bottom, -z under the lid) and the velocity u = v - v_c z
relative to the wall, an impact with u_n < 0 gives (docs/model.md#wall-impact)

    v' = v - (1 + e_n) u_n n - (1 - e_t) u_t,       e_n = e(|u_n|) of the wall law.

Back-off (docs/model.md#overlap-correction): relative to the wall a particle moves on a
parabola within the step, with relative normal acceleration acc = n_z (-g - z_c'') and
z_c'' = -omega^2 z_c. The impact is found at its contact time tau, e is taken at the relative
speed there, and the last tau is replayed with the rebound velocity (a particle that would land
again within the step rests on the wall), so e = 1 creates no energy. In both modes a particle
left inside a wall is clamped to it.

Rough walls (docs/model.md#rough-wall-impact): slip s = t_x v_x - a w with t_x = +1 at the
bottom, -1 at the lid; the wall's infinite mass drops the factors 1/2 of the pair rule, and the
Coulomb bound uses the normal velocity change the impact actually applied (so a grain resting
on the bottom feels mu g per unit time, as in the continuum).
"""


import taichi as ti

from .friction import sliding_beta, spin_factors
from .laws import impact_restitution
from .state import Counter


@ti.func
def wall_contact_time(un, acc, pen, dt):
    """Time since contact tau [s] (at most ``dt``) of a particle ``pen`` [m] inside a wall,
    with normal velocity ``un`` < 0 [m/s] and relative normal acceleration ``acc`` [m/s^2]
    relative to it: the root of acc tau^2 / 2 - un tau - pen = 0 (in its stable form)."""
    disc = un * un + 2.0 * acc * pen
    tau = pen / -un
    if disc >= 0.0:
        tau = 2.0 * pen / (-un + ti.sqrt(disc))
    return ti.min(tau, dt)


@ti.func
def wall_replay(e, u_c, acc, tau):
    """After a rebound at normal velocity ``u_c`` < 0 [m/s] with restitution ``e``, the normal
    velocity [m/s] and the gap to the wall [m] after ``tau`` [s] of flight with ``acc``
    [m/s^2]; a particle that would land again rests on the wall (gap 0, u >= 0)."""
    u_end = -e * u_c + acc * tau
    gap = -e * u_c * tau + 0.5 * acc * tau * tau
    if gap < 0.0:
        gap = 0.0
        u_end = ti.max(u_end, 0.0)
    return u_end, gap


@ti.func
def rough_wall_tangential(vx, w, t_x, dvz, radius, mu, beta0, q_ratio, q_mass, spin_wall):
    """Tangential velocity [m/s] and spin [rad/s] after a rough wall impact of a sphere with
    ``vx``, ``w``, tangent ``t_x`` (+1 bottom, -1 lid) and the normal velocity change ``dvz``
    [m/s] the impact applied (``spin_wall`` = 1/(a(1+q)) [1/m])."""
    slip = t_x * vx - radius * w
    beta = sliding_beta(beta0, mu * q_ratio * t_x * dvz, slip)
    bs = (1.0 + beta) * slip
    return vx - q_mass * bs * t_x, w + bs * spin_wall


@ti.func
def rough_wall_impulse(v, w, n_w, dvn, radius, mu, beta0, q_ratio, q_mass, spin_wall):
    """Velocity [m/s] and spin [rad/s] 3-vectors after the tangential part of a rough impact on
    a flat wall with unit normal ``n_w`` into the domain, for a sphere with velocity ``v``
    relative to the wall (its normal part already changed by ``dvn`` [m/s] >= 0 along n_w) and
    spin ``w`` (docs/model.md#rough-spheres-in-three-dimensions): the contact point's slip
    s = v_t - a w x n_w becomes -beta s, with

        v' = v - (q/(1+q)) (1 + beta) s,    w' = w + (1 + beta) (n_w x s) / (a (1 + q)),

    ``spin_wall`` = 1/(a(1+q)) [1/m]. ``rough_wall_tangential`` is its projection on the x-z
    plane, for the bottom and the lid."""
    slip = v - v.dot(n_w) * n_w - radius * w.cross(n_w)
    beta = sliding_beta(beta0, mu * q_ratio * dvn, ti.sqrt(slip.dot(slip)))
    bs = (1.0 + beta) * slip
    return v - q_mass * bs, w + spin_wall * n_w.cross(bs)


@ti.data_oriented
class WallSweep:
    """Bottom and lid impacts of one engine's systems (``state``; ``geometry``; ``flight``:
    the ``Flight`` the positions are read from; ``bound``: the ``SkinBound`` told of each
    impact; ``candidates``: the ``WallCandidates`` the sweep visits)."""

    def __init__(self, state, geometry, flight, bound, candidates):
        self.s = state
        self.g = geometry
        self.flight = flight
        self.bound = bound
        self.candidates = candidates

    @ti.func
    def impact(self, b, i, zw, vw, omega, dt, tau, e_t, v_rest, g, law, backoff, friction,
               q_ratio, q_mass, spin_wall):
        """Bottom or lid impact of particle ``i`` (bottom at ``zw`` [m] moving with ``vw``
        [m/s]; drive ``omega`` [rad/s], step ``dt`` [s], ``tau`` [s] after the flights'
        origin, gravity ``g`` [m/s^2], the wall ``law`` and ``friction``), then the clamp.
        Returns |V - c|^2 [m^2/s^2] and the particle's corrections since the build J_i [m]
        for the rebuild bound (frame velocity c: ``SkinBound``; zeros if it did not touch)."""
        s = self.s
        real = s.real
        r = self.g.r
        z_bottom = zw + r
        z_lid = zw + self.g.Lz - r
        _, zi = self.flight.position(b, i, tau, g)
        vxi, vzi = self.flight.velocity(b, i, tau, g)
        pen = z_bottom - zi
        sign = 1.0  # wall normal, into the domain
        z_wall = z_bottom
        if zi - z_lid > pen:
            pen = zi - z_lid
            sign = -1.0
            z_wall = z_lid
        speed2 = 0.0
        jump = 0.0
        if pen > 0.0:
            s.counters[b, Counter.MAX_WALL_PENETRATION] = ti.max(
                s.counters[b, Counter.MAX_WALL_PENETRATION], pen)
            z_new = zi
            vz_new = vzi
            x_shift = 0.0
            un = sign * (vzi - vw)
            if un < 0.0:
                u_c = un  # normal velocity relative to the wall at the impact
                t_c = 0.0
                # Relative normal acceleration of particle and wall, -g - z_w'' with
                # z_w'' = -omega^2 z_w: under gravity and a vibrating wall the relative motion
                # within the step is a parabola, not a line.
                acc = sign * (-g + omega * omega * zw)
                if backoff != 0:
                    t_c = wall_contact_time(un, acc, pen, dt)
                    u_c = ti.min(un - acc * t_c, 0.0)
                vn = -u_c
                e = impact_restitution(law, vn, v_rest)
                vx_new = vxi
                if ti.static(not s.rough):
                    vx_new = e_t * vxi
                vz_new = vzi - (1.0 + e) * un * sign
                if backoff != 0:
                    u_end, gap = wall_replay(e, u_c, acc, t_c)
                    vz_new = vw + sign * u_end
                    z_new = z_wall + sign * gap
                spin_energy = 0.0
                if ti.static(s.rough):
                    wi = ti.cast(s.w[b, i], ti.f64)
                    vx_new, w_new = rough_wall_tangential(
                        vxi, wi, sign, vz_new - vzi, r, friction.mu, friction.beta0, q_ratio,
                        q_mass, spin_wall)
                    s.w[b, i] = ti.cast(w_new, real)
                    spin_energy = 0.5 * s.params[b].inertia_q * r * r * (w_new * w_new - wi * wi)
                # The new horizontal flight keeps x now; a back-off replays the last t_c with
                # it.
                if backoff != 0:
                    x_shift = (vx_new - vxi) * t_c
                s.x[b, i] = ti.cast(s.x[b, i] + x_shift - (vx_new - vxi) * tau, real)
                s.vx[b, i] = ti.cast(vx_new, real)
                x_shift = ti.abs(x_shift)
                s.bump(b, Counter.WALL_COLLISIONS, 1.0)
                s.bump(b, Counter.WALL_ENERGY, 0.5 * (
                    vx_new * vx_new + vz_new * vz_new - vxi * vxi - vzi * vzi) + spin_energy)
            if sign * (z_new - z_wall) < 0.0:
                s.bump(b, Counter.CORRECTION_ENERGY, g * (z_wall - z_new))
                z_new = z_wall
            self.flight.set_vertical(b, i, z_new, vz_new, tau, g)
            jump = self.bound.add_jump(b, i, ti.abs(z_new - zi) + x_shift)
            speed2 = self.bound.speed2_of(b, i, s.frame_v[b, 0], s.frame_v[b, 1])
        return speed2, jump

    @ti.func
    def sweep(self, b, dt, zw, vw, tau):
        """Bottom and lid impacts of system ``b``'s wall candidates."""
        # A particle not listed cannot touch a wall, and the wall impacts of different
        # particles are independent, so this is the sweep over every particle, but for the
        # order of the counter sums.
        s = self.s
        q_ratio, q_mass, spin_pair = spin_factors(s.params[b].inertia_q, self.g.r)
        speed2 = s.speed2[b]
        jump = s.jump_max[b]
        for k in range(s.n_wall[b]):
            v2, j = self.impact(b, s.wall_list[b, k], zw, vw, s.params[b].omega, dt, tau,
                                s.params[b].e_t, s.params[b].v_rest, s.params[b].gravity,
                                s.params[b].wall_law, s.params[b].backoff,
                                s.params[b].wall_friction, q_ratio, q_mass, 2.0 * spin_pair)
            speed2 = ti.max(speed2, v2)
            jump = ti.max(jump, j)
        s.speed2[b] = speed2
        s.jump_max[b] = jump
