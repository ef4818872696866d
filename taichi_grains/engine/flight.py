"""Free flight as a function of time: positions are evaluated where they are read, not drifted.

Between impacts a particle moves on its exact parabola under gravity (docs/model.md#time-step).
The engine keeps, per particle, the flight it is on, written relative to a common origin t_0 of
its system (the time of the last pair-list build):

    x(t) = X + V_x tau  (wrapped into [0, L_x)),   z(t) = Z + V_z tau - g tau^2 / 2,
    v_x(t) = V_x,   v_z(t) = V_z - g tau,           tau = t - t_0,

so (X, Z, V_x, V_z) are the position and velocity the particle would have had at t_0 on its
present flight. Nothing is stored while a particle flies; an impact changes its flight
(``kick``: a velocity change at time t keeps x(t) and changes the intercept), a position
correction moves it (``shift``). Every step used to load and store every particle's position
and velocity; a loop that stores is scalar code on Taichi's CPU backend
(docs/performance.md#traps-of-taichi-on-a-cpu, trap 9), while the loops that only evaluate
positions vectorise.

Two flights differ by a straight line: gravity cancels in x_p(t) - x_q(t) and v_p - v_q, so the
pair sweep needs no tau^2 term. The origin moves to the present at every pair-list build
(``rebase``), so tau stays below the time between builds and the round-off of X + V tau stays
that of one step's drift.

The stored fields are ``state.x``, ``z``, ``vx``, ``vz`` (the intercepts X, Z, V_x, V_z) and
``state.origin_step`` (t_0 in steps); with ``periodic_z`` there is no container and z wraps too.
"""


import taichi as ti


@ti.data_oriented
class Flight:
    """The flights of one engine's systems (``state``: ``SystemState``; ``geometry``)."""

    def __init__(self, state, geometry):
        self.s = state
        self.g = geometry

    @ti.func
    def elapsed(self, b, dt):
        """tau = t - t_0 [s] of system ``b`` at its present step (``dt`` [s])."""
        s = self.s
        return ti.cast(s.step_count[b] - s.origin_step[b], ti.f64) * dt

    @ti.func
    def position(self, b, i, tau, g):
        """Position (x, z) [m] of particle ``i`` at ``tau`` [s] after the origin (gravity
        ``g`` [m/s^2])."""
        s = self.s
        x = self.g.wrap_x(ti.cast(s.x[b, i], ti.f64) + ti.cast(s.vx[b, i], ti.f64) * tau)
        z = (ti.cast(s.z[b, i], ti.f64) + ti.cast(s.vz[b, i], ti.f64) * tau
             - 0.5 * g * tau * tau)
        if ti.static(self.g.periodic_z):
            z = self.g.wrap_z(z)
        return x, z

    @ti.func
    def velocity(self, b, i, tau, g):
        """Velocity (v_x, v_z) [m/s] of particle ``i`` at ``tau`` [s] after the origin."""
        s = self.s
        return ti.cast(s.vx[b, i], ti.f64), ti.cast(s.vz[b, i], ti.f64) - g * tau

    @ti.func
    def separation(self, b, p, q, tau):
        """x_p - x_q, z_p - z_q [m] at ``tau`` [s] (minimum image): gravity cancels."""
        s = self.s
        dx = self.g.min_image_x(ti.cast(s.x[b, p] - s.x[b, q], ti.f64)
                                + ti.cast(s.vx[b, p] - s.vx[b, q], ti.f64) * tau)
        dz = self.g.min_image_z(ti.cast(s.z[b, p] - s.z[b, q], ti.f64)
                                + ti.cast(s.vz[b, p] - s.vz[b, q], ti.f64) * tau)
        return dx, dz

    @ti.func
    def kick(self, b, i, jx, jz, tau):
        """Change particle ``i``'s velocity by (jx, jz) [m/s] at ``tau`` [s] after the origin,
        keeping its position there; returns the new intercept velocity (V_x, V_z) [m/s] as
        stored, so the caller needs no reload."""
        s = self.s
        real = s.real
        vx = ti.cast(s.vx[b, i] + jx, real)
        vz = ti.cast(s.vz[b, i] + jz, real)
        s.vx[b, i] = vx
        s.vz[b, i] = vz
        s.x[b, i] = ti.cast(s.x[b, i] - jx * tau, real)
        s.z[b, i] = ti.cast(s.z[b, i] - jz * tau, real)
        return ti.cast(vx, ti.f64), ti.cast(vz, ti.f64)

    @ti.func
    def shift(self, b, i, ux, uz):
        """Move particle ``i`` by (ux, uz) [m] (a position correction), keeping its velocity."""
        s = self.s
        s.x[b, i] = ti.cast(s.x[b, i] + ux, s.real)
        s.z[b, i] = ti.cast(s.z[b, i] + uz, s.real)

    @ti.func
    def set_vertical(self, b, i, z, vz, tau, g):
        """Put particle ``i`` at height ``z`` [m] with vertical velocity ``vz`` [m/s] at ``tau``
        [s] after the origin (a wall impact)."""
        s = self.s
        s.vz[b, i] = ti.cast(vz + g * tau, s.real)
        s.z[b, i] = ti.cast(z - vz * tau - 0.5 * g * tau * tau, s.real)

    @ti.func
    def rebase(self, b, n, dt, g):
        """Move system ``b``'s origin to its present step: every intercept becomes the present
        position and velocity (x wrapped)."""
        s = self.s
        real = s.real
        tau = self.elapsed(b, dt)
        for i in range(n):
            x, z = self.position(b, i, tau, g)
            _, vz = self.velocity(b, i, tau, g)
            s.x[b, i] = ti.cast(x, real)
            s.z[b, i] = ti.cast(z, real)
            s.vz[b, i] = ti.cast(vz, real)
        s.origin_step[b] = s.step_count[b]
