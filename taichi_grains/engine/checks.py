"""Status checks: a NaN, a particle outside the container, a particle too fast for the step.

A system whose state fails a check stops with a status code (and the first failing particle and
a value), while the other systems of the batch run on; the driver turns the code into a
``SimulationError`` message. The pair-list overflow is reported by the list's build
(engine/neighbours.py) with the same mechanism.
"""


import taichi as ti

STATUS_OK = 0
STATUS_NAN = 1
STATUS_ESCAPED = 2
STATUS_TOO_FAST = 3
STATUS_PAIR_OVERFLOW = 4
STATUS_MESSAGES = {
    STATUS_NAN: "a particle position or velocity became NaN",
    STATUS_ESCAPED: "a particle left the container",
    STATUS_TOO_FAST: "a particle moved more than 0.25 d in one step (collisions could be missed)",
    STATUS_PAIR_OVERFLOW: "the neighbour-pair list overflowed its capacity",
}
TOO_FAST_FRACTION = 0.25  # largest move per step [diameters]
BIG = 1e300  # |value| below this, else NaN or infinite
# Steps between checks of the state (NaN, escape, speed); every recorded frame is checked too.
# A check every step cost ~6% of a wet step (measured); a particle faster than
# TOO_FAST_FRACTION d per step for fewer steps than this can go unreported.
CHECK_EVERY = 8


@ti.data_oriented
class Checks:
    """The checks of one engine's systems (``state``: ``SystemState``; ``geometry``)."""

    def __init__(self, state, geometry, flight):
        self.s = state
        self.g = geometry
        self.flight = flight
        self.fast2 = (TOO_FAST_FRACTION * geometry.d) ** 2  # [m^2]
        # Slack for the "left the container" check [m]; walls clamp every particle back each
        # step.
        self.escape_slack = 0.5 * geometry.d

    @ti.func
    def particle(self, b, i, zw, dt, tau, g):
        """Check particle ``i`` of system ``b`` (bottom ``zw`` [m], step ``dt`` [s], ``tau``
        [s] after the flights' origin, gravity ``g``); the first failure of the system is kept
        with the particle and a value."""
        s = self.s
        xi, zi = self.flight.position(b, i, tau, g)
        vxi, vzi = self.flight.velocity(b, i, tau, g)
        code = STATUS_OK
        value = 0.0
        outside = False
        if ti.static(not self.g.periodic_z):
            outside = (zi - zw < -self.escape_slack
                       or zi - zw > self.g.Lz + self.escape_slack)
        # A NaN fails every comparison. (Not "v == v": Taichi folds that to true.)
        finite = (ti.abs(xi) < BIG) & (ti.abs(zi) < BIG) & (ti.abs(vxi) < BIG) & (
            ti.abs(vzi) < BIG)
        if ti.static(s.rough):
            finite = finite & (ti.abs(ti.cast(s.w[b, i], ti.f64)) < BIG)
        if not finite:
            code = STATUS_NAN
        elif outside:
            code = STATUS_ESCAPED
            value = zi - zw
        elif (vxi * vxi + vzi * vzi) * dt * dt > self.fast2:
            code = STATUS_TOO_FAST
            value = ti.sqrt(vxi * vxi + vzi * vzi)
        if code != STATUS_OK and s.status[b] == STATUS_OK:
            s.status[b] = code
            s.status_particle[b] = i
            s.status_value[b] = value

    @ti.func
    def all(self, b):
        """Every check on every particle of system ``b`` (every CHECK_EVERY steps and before
        each frame)."""
        # A branch-free pass finds whether any particle fails (the same conditions as
        # particle()); only then does the ordered pass name the first one (1.9 -> 0.5 us).
        s = self.s
        zw = s.bottom_now(self.g, b)
        dt = s.params[b].dt
        n = s.params[b].n
        g = s.params[b].gravity
        tau = self.flight.elapsed(b, dt)
        bad = 0
        for i in range(n):
            xi, zi = self.flight.position(b, i, tau, g)
            vxi, vzi = self.flight.velocity(b, i, tau, g)
            ok = (ti.abs(xi) < BIG) & (ti.abs(zi) < BIG) & (ti.abs(vxi) < BIG) & (
                ti.abs(vzi) < BIG) & ((vxi * vxi + vzi * vzi) * dt * dt <= self.fast2)
            if ti.static(s.rough):
                ok = ok & (ti.abs(ti.cast(s.w[b, i], ti.f64)) < BIG)
            if ti.static(not self.g.periodic_z):
                ok = ok & (zi - zw >= -self.escape_slack) & (
                    zi - zw <= self.g.Lz + self.escape_slack)
            bad = bad | ti.select(ok, 0, 1)
        if bad != 0:
            for i in range(n):
                self.particle(b, i, zw, dt, tau, g)
