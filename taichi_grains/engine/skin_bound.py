"""The neighbour list's rebuild test: a bound on how far particles stray, kept at impacts only.

The pair list (engine/neighbours.py) holds every pair closer than (1 + SKIN) d at its build,
at t_0. A common displacement of all particles changes no pair distance, so the distance of a
pair can since have shrunk by at most |delta_p| + |delta_q|, where delta_i is particle i's
displacement since t_0 less any common one. We take the common one to be the frame that falls
freely with velocity c from t_0, s(tau) = c tau - g tau^2 / 2 z (docs/model.md#neighbour-list).
In that frame a flying particle moves with its intercept velocity V_i (engine/flight.py), which
changes only at impacts, so

    |delta_i(t)| <= integral_0^tau max_k |V_k - c| dt' + J_i <= travel + J_max,

where J_i sums the lengths of the position corrections particle i received (back-offs, pushes,
wall clamps) and J_max is the largest J_i. The running maximum R of |V_k - c| can only grow
between builds and is updated at each impact; ``travel`` grows by R dt per step. The list is
rebuilt once

    2 (travel + J_max) > SKIN d:

until then no pair that was not listed can have come into contact. c is the centre of the
range of the V_k at the build, which makes R small. The test costs a few operations per step
and per impact, and no pass over the particles; the sweeps keep R^2 and J_max in registers
(``relative_speed2``, ``add_jump``) and store them once per sweep.
"""


import taichi as ti


@ti.func
def relative_speed2(vx, vz, cx, cz):
    """|V - c|^2 [m^2/s^2] of an intercept velocity (``vx``, ``vz``) in the frame moving with
    (``cx``, ``cz``) [m/s]."""
    ux = vx - cx
    uz = vz - cz
    return ux * ux + uz * uz


@ti.data_oriented
class SkinBound:
    """The rebuild bound of one engine's systems (``state``; the skin length SKIN d [m])."""

    def __init__(self, state, skin_length: float):
        self.s = state
        self.skin_length = float(skin_length)

    @ti.func
    def reset(self, b, n):
        """Start the bound at a build, right after the flights were rebased (tau = 0)."""
        s = self.s
        lo_x = ti.cast(s.vx[b, 0], ti.f64)
        hi_x = lo_x
        lo_z = ti.cast(s.vz[b, 0], ti.f64)
        hi_z = lo_z
        for i in range(n):
            vx = ti.cast(s.vx[b, i], ti.f64)
            vz = ti.cast(s.vz[b, i], ti.f64)
            lo_x = ti.min(lo_x, vx)
            hi_x = ti.max(hi_x, vx)
            lo_z = ti.min(lo_z, vz)
            hi_z = ti.max(hi_z, vz)
        cx = 0.5 * (lo_x + hi_x)
        cz = 0.5 * (lo_z + hi_z)
        r2 = 0.0
        for i in range(n):
            ux = ti.cast(s.vx[b, i], ti.f64) - cx
            uz = ti.cast(s.vz[b, i], ti.f64) - cz
            r2 = ti.max(r2, ux * ux + uz * uz)
        for i in range(n):
            s.jump[b, i] = 0.0
        s.frame_v[b, 0] = cx
        s.frame_v[b, 1] = cz
        s.speed2[b] = r2
        s.travel[b] = 0.0
        s.jump_max[b] = 0.0

    @ti.func
    def speed2_of(self, b, i, cx, cz):
        """|V_i - c|^2 [m^2/s^2] of particle ``i`` (frame velocity ``cx``, ``cz`` [m/s])."""
        s = self.s
        return relative_speed2(ti.cast(s.vx[b, i], ti.f64), ti.cast(s.vz[b, i], ti.f64), cx, cz)

    @ti.func
    def add_jump(self, b, i, length):
        """Particle ``i`` was moved by ``length`` [m] (at least the distance it was moved);
        returns its J_i [m]."""
        s = self.s
        j = s.jump[b, i] + length
        s.jump[b, i] = j
        return j

    @ti.func
    def advance(self, b, dt):
        """One step ``dt`` [s] of flight at the present running maximum speed."""
        s = self.s
        s.travel[b] = s.travel[b] + ti.sqrt(s.speed2[b]) * dt

    @ti.func
    def deviation(self, b):
        """T + J_max [m]: the bound on any particle's deviation from the frame now."""
        s = self.s
        return s.travel[b] + s.jump_max[b]

    @ti.func
    def exceeded(self, b):
        """True if a contact could now be missed: the list must be rebuilt."""
        s = self.s
        return 2.0 * (s.travel[b] + s.jump_max[b]) > self.skin_length

    @ti.func
    def frame_shift_z(self, b, tau, g):
        """The z displacement [m] of the freely falling frame ``tau`` [s] after the build."""
        return self.s.frame_v[b, 1] * tau - 0.5 * g * tau * tau
