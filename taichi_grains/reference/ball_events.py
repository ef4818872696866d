"""The event loop of the exact single particle: impacts, sticking and release (§4.1).

``BallRun`` advances one particle from event to event in the dimensionless units of
docs/single_particle.md (tau = omega t, lengths in g/omega^2, velocities in g/omega), so that the
bottom is Z_b = Gamma sin tau and the lid Z_b + H. Time is kept as an integer cycle count plus a
phase in [0, 2 pi), so phases stay accurate to ~1e-15 rad over long runs.

Impact rules (docs/model.md#wall-impact), with e = law.coefficient(``|u_n|``) and u_n the
velocity relative to the moving wall:

* e > 0 and ``|u_n| >= v_rest``: rebound, u_n' = -e u_n.
* otherwise (e = 0, or the rest cut-off): the particle takes the wall's velocity and

  - at the bottom sticks while the wall acceleration is >= -g (sin tau <= 1/Gamma), taking off
    when sin tau rises through 1/Gamma (phase arcsin(1/Gamma)); it leaves at once if it lands
    where sin tau > 1/Gamma;
  - under the lid rides it while the lid accelerates downwards faster than g (sin tau >= 1/Gamma)
    and leaves when sin tau drops below 1/Gamma (phase pi - arcsin(1/Gamma)); it leaves at once
    if it lands where sin tau < 1/Gamma.

The rest cut-off ``v_rest`` [m/s] ends the infinite sequence of ever smaller bounces that any law
with e -> e_0 > 0 as v -> 0 produces in finite time (inelastic collapse;
docs/model.md#inelastic-collapse).
"""

from __future__ import annotations

import math

import numpy as np

from .ball_flight import BOTTOM, FLIGHT, LID, TWO_PI, Flight, next_impact
from .ball_result import BallResult, EventLog

# Departure kinds: released from a sticking contact, left at once after a plastic landing outside
# the sticking window, rebounded (e > 0), or started in mid-air by the initial condition.
DEPART_RELEASE, DEPART_IMMEDIATE, DEPART_BOUNCE = "release", "immediate", "bounce"


class BallRun:
    """One run of ``simulate_ball``; the arguments are its checked parameters (SI units).

    ``height`` is the container height L_z [m], or None for an open plate.
    """

    def __init__(self, *, frequency, gamma, law, diameter, density, height, gravity, t_end,
                 v_rest, grid_step, max_events):
        self.frequency, self.gamma, self.law = frequency, gamma, law
        self.diameter, self.density, self.height, self.gravity = diameter, density, height, gravity
        self.t_end, self.v_rest = t_end, v_rest
        self.grid_step, self.max_events = grid_step, max_events
        self.omega = TWO_PI * frequency
        self.length = gravity / self.omega**2      # unit of length [m]
        self.speed = gravity / self.omega          # unit of velocity [m/s]
        self.free_z = None if height is None else (height - diameter) / self.length
        self.tau_end = self.omega * t_end
        self.sin_stick = 1.0 / gamma if gamma > 0 else math.inf
        self.phi_up = math.asin(1.0 / gamma) if gamma >= 1 else None  # bottom take-off phase
        self.phi_down = math.pi - self.phi_up if self.phi_up is not None else None  # lid release
        # State: integer cycle + phase in [0, 2 pi); the mode and, in flight, its start (Z0, U0).
        self.cycle, self.phi = 0, 0.0
        self.mode, self.z, self.u, self.from_wall = BOTTOM, 0.0, 0.0, BOTTOM
        self.n_events = 0
        self.log = EventLog()

    # ------------------------------------------------------------------ clock and records
    def tau_abs(self):
        return self.cycle * TWO_PI + self.phi

    def advance(self, ds):
        self.phi += ds
        k = math.floor(self.phi / TWO_PI)
        self.cycle += k
        self.phi -= k * TWO_PI
        if self.phi >= TWO_PI:
            self.phi -= TWO_PI
            self.cycle += 1
        self.phi = max(self.phi, 0.0)  # rounding just below a cycle boundary (~1e-16 rad)

    def start_flight(self, z, u, wall, kind):
        self.log.segment(self.tau_abs(), FLIGHT, z, u)
        if wall is not None:
            self.log.departure(self.tau_abs() / self.omega, math.degrees(self.phi), wall, kind,
                               u * self.speed)

    def start_contact(self, wall):
        self.log.segment(self.tau_abs(), wall, 0.0, 0.0)

    # ------------------------------------------------------------------ impact rule
    def restitution(self, u_rel):
        """e of the law at the relative speed ``u_rel`` (g/omega); 0 below the rest cut-off."""
        v = u_rel * self.speed
        if v < self.v_rest:
            return 0.0
        return float(np.asarray(self.law.coefficient(v, diameter=self.diameter,
                                                     density=self.density,
                                                     pair=False)).reshape(()))

    def land(self, wall, u_ball):
        """Apply the impact rule; returns the new mode and, for a flight, (Z0, U0)."""
        gamma, phi = self.gamma, self.phi
        w = gamma * math.cos(phi)
        u_rel = u_ball - w                   # < 0 at the bottom, > 0 at the lid
        u_n = abs(u_rel)
        e = self.restitution(u_n)
        sp = math.sin(phi)
        z_wall = gamma * sp + (self.free_z if wall == LID else 0.0)
        stuck = False
        if e > 0.0:
            u_new = w - e * u_rel
            mode = FLIGHT
            kind = DEPART_BOUNCE
        else:
            u_new = w
            stuck = (sp <= self.sin_stick) if wall == BOTTOM else (sp >= self.sin_stick)
            mode = wall if stuck else FLIGHT
            kind = DEPART_IMMEDIATE
        speed = self.speed
        self.log.impact(self.tau_abs() / self.omega, math.degrees(phi), wall, u_n * speed,
                        u_ball * speed, u_new * speed, e, stuck)
        if mode == FLIGHT:
            self.start_flight(z_wall, u_new, wall, kind)
        else:
            self.start_contact(wall)
        return mode, z_wall, u_new

    # ------------------------------------------------------------------ the run
    def start(self, z0, v0):
        """Initial condition: at rest on the bottom (z0 None), or at z0 [m] with v0 [m/s]."""
        if z0 is None and v0 is not None:
            raise ValueError("v0 needs z0: without z0 the particle starts at rest on the bottom.")
        gamma, free_z = self.gamma, self.free_z
        if z0 is None:
            self.mode = BOTTOM
            self.start_contact(BOTTOM)
            self.z, self.u, self.from_wall = 0.0, gamma, BOTTOM
            return
        z_cur = (z0 - 0.5 * self.diameter) / self.length
        u_cur = (0.0 if v0 is None else v0) / self.speed
        if z_cur < -1e-12 or (free_z is not None and z_cur > free_z + 1e-12):
            raise ValueError(f"z0 = {z0!r} m is outside the container at t = 0 "
                             f"([{0.5 * self.diameter:g},"
                             f" {self.height - 0.5 * self.diameter if self.height else 'inf'}]"
                             " m).")
        if z_cur <= 0.0 and u_cur <= gamma:
            # On the bottom and not moving away from it: an impact at t = 0.
            self.mode, self.z, self.u = self.land(BOTTOM, u_cur)
            self.from_wall = BOTTOM
        elif free_z is not None and z_cur >= free_z and u_cur >= gamma:
            self.mode, self.z, self.u = self.land(LID, u_cur)
            self.from_wall = LID
        else:
            self.mode, self.from_wall = FLIGHT, None
            self.z, self.u = z_cur, u_cur
            self.start_flight(z_cur, u_cur, None, None)

    def _count_event(self, message):
        self.n_events += 1
        if self.n_events > self.max_events:
            raise RuntimeError(message())

    def fly(self) -> bool:
        """Fly to the next impact and apply it; False if the run ends first."""
        z_cur, u_cur, from_wall = self.z, self.u, self.from_wall
        flight = Flight(self.phi, z_cur, u_cur, self.gamma, self.free_z, from_wall)
        s_max = max(8.0 * (abs(u_cur) + self.gamma + 1.0) + 8.0 * math.sqrt(
            2.0 * (abs(z_cur) + self.gamma + 1.0)), 100.0)
        s, wall = next_impact(flight, self.grid_step, s_max)
        if self.tau_abs() + s > self.tau_end:
            return False
        u_ball = u_cur - s
        if s == 0.0 and wall == from_wall:
            # The particle cannot separate from the wall it is on (rounding at the edge of
            # the sticking window): keep it in contact.
            self.mode = from_wall
            self.log.stay_on(from_wall)
            self._count_event(lambda: "the particle cannot leave the wall at phase "
                              f"{math.degrees(self.phi):.6f} deg (Gamma = {self.gamma:g}).")
            return True
        self.advance(s)
        self.mode, self.z, self.u = self.land(wall, u_ball)
        self.from_wall = wall
        self._count_event(lambda: f"more than max_events = {self.max_events} impacts; raise"
                          f" v_rest (now {self.v_rest:g} m/s) or max_events.")
        return True

    def release(self, wall) -> bool:
        """Ride ``wall`` to its release phase and take off; False if the run ends first."""
        phase = self.phi_up if wall == BOTTOM else self.phi_down
        if phase is None:
            return False  # Gamma < 1: resting for ever
        wait = (phase - self.phi) % TWO_PI
        if wait > TWO_PI - 1e-9:  # already at the release phase, up to rounding
            wait = 0.0
        if self.tau_abs() + wait > self.tau_end:
            return False
        self.advance(wait)
        self.phi = phase if abs(self.phi - phase) < 1e-9 else self.phi
        self.mode, self.from_wall = FLIGHT, wall
        self.z, self.u = self.gamma * math.sin(self.phi), self.gamma * math.cos(self.phi)
        if wall == LID:
            self.z = self.z + self.free_z
        self.start_flight(self.z, self.u, wall, DEPART_RELEASE)
        return True

    def run(self):
        """Events until t_end."""
        while self.tau_abs() < self.tau_end:
            if not (self.fly() if self.mode == FLIGHT else self.release(self.mode)):
                break

    def result(self) -> BallResult:
        return self.log.result(frequency=self.frequency, gamma=self.gamma,
                               diameter=self.diameter, height=self.height,
                               gravity=self.gravity, t_end=self.t_end, mode=self.mode,
                               free_z=self.free_z)
