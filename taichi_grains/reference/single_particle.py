"""Exact event-driven single particle in the vibrated container (docs/single_particle.md).

One point-like particle of diameter d moves in x-z under gravity between the container bottom and
(optionally) the lid, which move together, z_w(t) = A sin(omega t), A = Gamma g / omega^2
(docs/model.md#geometry-and-driving). The centre touches the bottom at z_w + d/2 and the lid at z_w
+ L_z - d/2
(docs/model.md#wall-impact). Between impacts the motion is an exact parabola, so the only numerical
step is
the root of "gap = 0": bracketed on a fine grid and refined by Brent's method
(docs/single_particle.md).

Internally the solver uses the dimensionless units of docs/single_particle.md: tau = omega t,
lengths in
g/omega^2, velocities in g/omega, so that the bottom is Z_b = Gamma sin tau and the lid
Z_b + H with H = h omega^2 / g (h = L_z - d, the free height). Time is kept as an integer cycle
count plus a phase in [0, 2 pi), so phases stay accurate to ~1e-15 rad over long runs.

Impact rules (docs/model.md#wall-impact, §4.1), with e = law.coefficient(|u_n|) and u_n the velocity
relative to the moving wall:

* e > 0 and |u_n| >= v_rest: rebound, u_n' = -e u_n.
* otherwise (e = 0, or the rest cut-off): the particle takes the wall's velocity and
  - at the bottom sticks while the wall acceleration is >= -g (sin tau <= 1/Gamma), taking off
    when sin tau rises through 1/Gamma (phase arcsin(1/Gamma)); it leaves at once if it lands
    where sin tau > 1/Gamma;
  - under the lid rides it while the lid accelerates downwards faster than g (sin tau >= 1/Gamma)
    and leaves when sin tau drops below 1/Gamma (phase pi - arcsin(1/Gamma)); it leaves at once
    if it lands where sin tau < 1/Gamma.

The rest cut-off ``v_rest`` ends the infinite sequence of ever smaller bounces that any law with
e -> e_0 > 0 as v -> 0 produces in finite time (inelastic collapse;
docs/model.md#inelastic-collapse).

Public functions: :func:`simulate_ball`, :func:`orbit_period` and the closed forms of §4.2
(:func:`takeoff_phase`, :func:`locked_onset`, :func:`unlock_threshold`,
:func:`period_doubling_threshold`, :func:`nonlocked_takeoff_phase`, :func:`nonlocked_multiplier`,
:func:`open_plate_thresholds`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..laws import ConstantRestitution

TWO_PI = 2.0 * math.pi

FLIGHT, BOTTOM, LID = 0, 1, 2
WALL_NAMES = {BOTTOM: "bottom", LID: "lid"}

# Departure kinds: released from a sticking contact, left at once after a plastic landing outside
# the sticking window, rebounded (e > 0), or started in mid-air by the initial condition.
DEPART_RELEASE, DEPART_IMMEDIATE, DEPART_BOUNCE = "release", "immediate", "bounce"

# Flight-root bracketing grid in tau (docs/single_particle.md uses 1e-3).
DEFAULT_GRID_STEP = 1.0e-3
# brentq absolute tolerance in tau; its default relative tolerance (4 eps) dominates for s > 1e-3.
_XTOL = 1.0e-15


# ----------------------------------------------------------------------------- closed forms (§4.2)
def takeoff_phase(gamma: float) -> float:
    """Take-off phase phi_0 = arcsin(1/Gamma) of a particle resting on the plate [rad].

    docs/single_particle.md: the plate's acceleration -Gamma g sin(omega t) falls below -g there.

    Parameters
    ----------
    gamma : float
        Dimensionless acceleration Gamma = A omega^2 / g, must be >= 1 [-].
    """
    if not gamma >= 1.0:
        raise ValueError(f"gamma = {gamma!r} is invalid: a resting particle takes off only for "
                         "Gamma >= 1. Use a larger gamma.")
    return math.asin(1.0 / gamma)


def locked_onset(k: int) -> float:
    """Gamma_k^lo, where the locked period-k orbit starts (docs/single_particle.md) [-].

    Root of 2 sqrt(Gamma^2 - 1) = (2k - 1) pi - 2 arcsin(1/Gamma): the flight from take-off at
    arcsin(1/Gamma) then lands exactly at the end of the sticking window, pi - arcsin(1/Gamma),
    k - 1 cycles later. Gamma_1^lo = 1.

    Parameters
    ----------
    k : int
        Period in driving cycles, >= 1 [-].
    """
    if k < 1:
        raise ValueError(f"k = {k!r} is invalid: the period must be an integer >= 1.")
    if k == 1:
        return 1.0

    def residual(gamma):
        return 2.0 * math.sqrt(gamma * gamma - 1.0) - (2 * k - 1) * math.pi + 2.0 * math.asin(
            1.0 / gamma)

    return brentq(residual, 1.0, (2 * k) * math.pi, xtol=1e-15, rtol=1e-15)


def unlock_threshold(k: int) -> float:
    """sqrt(k^2 pi^2 + 1): the locked period-k orbit unlocks (docs/single_particle.md) [-]."""
    return math.sqrt(k * k * math.pi**2 + 1.0)


def period_doubling_threshold(k: int) -> float:
    """sqrt(k^2 pi^2 + 4): the non-locked period-k orbit period-doubles (docs/single_particle.md)
    [-]."""
    return math.sqrt(k * k * math.pi**2 + 4.0)


def nonlocked_takeoff_phase(gamma: float, k: int) -> float:
    """Take-off phase arccos(k pi / Gamma) of the non-locked period-k orbit (flight k T) [rad]."""
    if not gamma >= k * math.pi:
        raise ValueError(f"gamma = {gamma!r} is invalid: the non-locked period-{k} orbit needs "
                         f"Gamma >= k pi = {k * math.pi:.6g}.")
    return math.acos(k * math.pi / gamma)


def nonlocked_multiplier(gamma: float, k: int) -> float:
    """Floquet multiplier 1 - Gamma sin(phi*) of the non-locked period-k orbit (§4.2) [-].

    |multiplier| < 1 means stable; it reaches -1 at Gamma = sqrt(k^2 pi^2 + 4).
    """
    return 1.0 - gamma * math.sin(nonlocked_takeoff_phase(gamma, k))


def open_plate_thresholds(k_max: int = 3) -> np.ndarray:
    """Sorted open-plate bifurcation values for k = 1..k_max (docs/model.md, §4.2) [-].

    The union of sqrt(k^2 pi^2 + 1), sqrt(k^2 pi^2 + 4) for k <= k_max and Gamma_k^lo for
    2 <= k <= k_max + 1: 3.2969, 3.7242, 4.6033, 6.3623, 6.5938, 7.7897, 9.4777, 9.6346, ...
    """
    values = [unlock_threshold(k) for k in range(1, k_max + 1)]
    values += [period_doubling_threshold(k) for k in range(1, k_max + 1)]
    values += [locked_onset(k) for k in range(2, k_max + 2)]
    return np.sort(np.array(values))


def lid_touch_estimate(frequency: float, free_height: float, gravity: float = 9.81) -> float:
    """Gamma at which the plate's peak velocity v0 equals sqrt(2 g h) (docs/single_particle.md) [-].

    The rule of thumb of §4.3 puts the first lid contact about 1 below this value.

    Parameters
    ----------
    frequency : float
        Driving frequency f [Hz].
    free_height : float
        Free height h above the particle's bottom contact position [m].
    gravity : float
        g [m/s^2].
    """
    return TWO_PI * frequency * math.sqrt(2.0 * free_height / gravity)


# ----------------------------------------------------------------------------- results
@dataclass
class BallResult:
    """Events and trajectory of :func:`simulate_ball` (SI units, lab frame).

    Impact arrays (one entry per wall impact, in time order):
    ``impact_time`` [s], ``impact_phase`` (omega t mod 360) [deg], ``impact_wall``
    ('bottom' or 'lid'), ``impact_speed`` (normal approach speed relative to the wall, >= 0)
    [m/s], ``velocity_before`` and ``velocity_after`` (lab frame) [m/s], ``restitution`` (the e
    applied, 0 for sticking or the rest cut-off) [-], ``stuck`` (plastic landing inside the
    sticking window).

    Departure arrays (one entry per start of a free flight from a wall): ``takeoff_time`` [s],
    ``takeoff_phase`` [deg], ``takeoff_wall``, ``takeoff_kind`` ('release' from sticking,
    'immediate' after a plastic landing outside the sticking window, 'bounce'),
    ``takeoff_velocity`` (lab frame) [m/s], ``flight_time`` (to the next impact; NaN if the run
    ended first) [s].

    ``position(t)`` and ``velocity(t)`` sample the exact trajectory of the particle centre [m],
    [m/s]; ``final_mode`` is 'flight', 'bottom' or 'lid'.
    """

    frequency: float
    gamma: float
    diameter: float
    height: float | None
    gravity: float
    t_end: float
    impact_time: np.ndarray
    impact_phase: np.ndarray
    impact_wall: np.ndarray
    impact_speed: np.ndarray
    velocity_before: np.ndarray
    velocity_after: np.ndarray
    restitution: np.ndarray
    stuck: np.ndarray
    takeoff_time: np.ndarray
    takeoff_phase: np.ndarray
    takeoff_wall: np.ndarray
    takeoff_kind: np.ndarray
    takeoff_velocity: np.ndarray
    flight_time: np.ndarray
    final_mode: str
    _seg_tau: np.ndarray = field(repr=False)
    _seg_kind: np.ndarray = field(repr=False)
    _seg_z0: np.ndarray = field(repr=False)
    _seg_u0: np.ndarray = field(repr=False)
    _free_z: float = field(repr=False)

    @property
    def angular_frequency(self) -> float:
        """omega = 2 pi f [rad/s]."""
        return TWO_PI * self.frequency

    @property
    def amplitude(self) -> float:
        """A = Gamma g / omega^2 [m]."""
        return self.gamma * self.gravity / self.angular_frequency**2

    @property
    def peak_velocity(self) -> float:
        """v0 = A omega [m/s]."""
        return self.amplitude * self.angular_frequency

    def _dimensionless(self, t):
        omega = self.angular_frequency
        tau = omega * np.asarray(t, dtype=float)
        if np.any(tau < -1e-12) or np.any(tau > omega * self.t_end * (1 + 1e-12) + 1e-12):
            raise ValueError(f"sample times must lie in [0, t_end = {self.t_end:g} s].")
        idx = np.clip(np.searchsorted(self._seg_tau, tau, side="right") - 1, 0, None)
        s = tau - self._seg_tau[idx]
        kind = self._seg_kind[idx]
        z_f = self._seg_z0[idx] + self._seg_u0[idx] * s - 0.5 * s * s
        u_f = self._seg_u0[idx] - s
        offset = np.where(kind == LID, self._free_z, 0.0)
        z = np.where(kind == FLIGHT, z_f, self.gamma * np.sin(tau) + offset)
        u = np.where(kind == FLIGHT, u_f, self.gamma * np.cos(tau))
        return z, u

    def position(self, t) -> np.ndarray:
        """Height z of the particle centre at times ``t`` [s], lab frame [m]."""
        z, _ = self._dimensionless(t)
        return 0.5 * self.diameter + z * self.gravity / self.angular_frequency**2

    def velocity(self, t) -> np.ndarray:
        """Vertical velocity at times ``t`` [s], lab frame [m/s] (post-impact at an impact)."""
        _, u = self._dimensionless(t)
        return u * self.gravity / self.angular_frequency


@dataclass
class OrbitResult:
    """Attractor of :func:`orbit_period` in the V5b/V6 notation (P, k).

    ``period`` P in driving cycles (None if no period <= max_period was found) [-];
    ``takeoffs`` k, bottom take-offs per period [-]; ``lid_contact``: the lid was hit during the
    measurement window; ``first_lid_time``: first lid impact of the whole run [s] or None.
    Per period (the last one measured): ``takeoff_phases`` [deg], ``flight_times`` [T],
    ``landing_phases`` [deg] of the impacts ending those flights, ``impact_speeds`` relative to
    the wall in units of v0 [-]. ``result`` is the full :class:`BallResult`.
    """

    period: int | None
    takeoffs: int | None
    lid_contact: bool
    first_lid_time: float | None
    takeoff_phases: np.ndarray
    flight_times: np.ndarray
    landing_phases: np.ndarray
    impact_speeds: np.ndarray
    result: BallResult = field(repr=False)

    @property
    def pk(self) -> tuple[int | None, int | None]:
        """(P, k) [-]."""
        return (self.period, self.takeoffs)


# ----------------------------------------------------------------------------- solver
def _q(s, sp, cp, u0, gamma):
    """Secant slope of the particle's height relative to the bottom, (Z(s) - Z_b(s) - gap0)/s.

    Written with sinc so that it is exact and smooth at s = 0, where it equals the relative
    velocity U0 - Gamma cos(phi): a contact at s = 0 then needs no special case.
    """
    return u0 - 0.5 * s - gamma * (cp * np.sinc(s / math.pi)
                                   - sp * np.sin(0.5 * s) * np.sinc(s / TWO_PI))


class _Flight:
    """Gap functions of one free flight starting at phase ``phi`` (Z0, U0 dimensionless)."""

    def __init__(self, phi, z0, u0, gamma, free_z, start_wall):
        self.sp, self.cp = math.sin(phi), math.cos(phi)
        self.u0, self.gamma, self.start = u0, gamma, start_wall
        # Gaps at s = 0; a flight starting on a wall has exactly zero gap there.
        self.gap_b = 0.0 if start_wall == BOTTOM else z0 - gamma * self.sp
        self.gap_l = None if free_z is None else (
            0.0 if start_wall == LID else free_z + gamma * self.sp - z0)

    def bottom(self, s):
        q = _q(s, self.sp, self.cp, self.u0, self.gamma)
        # From the bottom the trivial root s = 0 is divided out.
        return q if self.start == BOTTOM else self.gap_b + s * q

    def lid(self, s):
        q = _q(s, self.sp, self.cp, self.u0, self.gamma)
        return -q if self.start == LID else self.gap_l - s * q


def _first_root(func, s_left, f_left, s_grid, f_grid, threshold):
    """First root of ``func`` on [s_left, s_grid[-1]] from sampled values, or None."""
    s_all = np.concatenate(([s_left], s_grid))
    f_all = np.concatenate(([f_left], f_grid))
    neg = np.nonzero(f_all[1:] <= 0.0)[0]
    i_neg = neg[0] + 1 if neg.size else len(f_all)
    # Grazing contacts: a dip below zero between two positive samples. Its depth is bounded by
    # the curvature (<~ (1 + Gamma) ds^2), so only shallow discrete minima need a closer look.
    interior = np.arange(1, min(i_neg, len(f_all) - 1))
    if interior.size:
        f_mid = f_all[interior]
        cand = interior[(f_mid <= f_all[interior - 1]) & (f_mid <= f_all[interior + 1])
                        & (f_mid < threshold)]
        for i in cand:
            res = minimize_scalar(func, bounds=(s_all[i - 1], s_all[i + 1]), method="bounded",
                                  options={"xatol": 1e-14})
            if res.fun <= 0.0:
                return brentq(func, s_all[i - 1], res.x, xtol=_XTOL)
    if not neg.size:
        return None
    a, b = s_all[i_neg - 1], s_all[i_neg]
    if f_all[i_neg - 1] <= 0.0:
        # Only possible in the first cell of a flight that starts on a wall with zero relative
        # velocity (e.g. leaving at once): halve towards the start until the particle is off it.
        c = b
        for _ in range(60):
            prev, c = c, a + 0.5 * (c - a)
            if func(c) > 0.0:
                return brentq(func, c, prev, xtol=_XTOL)
        return a
    return brentq(func, a, b, xtol=_XTOL)


def _next_impact(flight: _Flight, grid_step, s_max):
    """(s, wall) of the first impact of ``flight``, s > 0 in tau units."""
    threshold = 2.0 * (1.0 + flight.gamma) * grid_step**2
    funcs = [(BOTTOM, flight.bottom)]
    if flight.gap_l is not None:
        funcs.append((LID, flight.lid))
    s_left = 0.0
    f_left = {wall: float(func(0.0)) for wall, func in funcs}
    n = 256
    while s_left < s_max:
        s_grid = s_left + grid_step * np.arange(1, n + 1)
        best = None
        for wall, func in funcs:
            f_grid = func(s_grid)
            root = _first_root(func, s_left, f_left[wall], s_grid, f_grid, threshold)
            if root is not None and (best is None or root < best[0]):
                best = (root, wall)
            # Overlap chunks by one cell so that a grazing minimum at a chunk edge is seen.
            f_left[wall] = float(f_grid[-2])
        if best is not None:
            return best
        s_left = float(s_grid[-2])
        n = min(4 * n, 16384)
    raise RuntimeError(f"no impact found within {s_max:g} rad of flight; the particle escapes.")


def _resolve_height(diameter, height, free_height, lid):
    if not lid:
        return None
    if height is not None and free_height is not None:
        raise ValueError("give either height (container height L_z [m]) or free_height "
                         "(L_z - d [m]), not both.")
    if height is None and free_height is None:
        height = 14.0 * diameter  # the paper's container, L_z = 14 d
    if height is None:
        height = free_height + diameter
    if not height > diameter:
        raise ValueError(f"height = {height!r} m is invalid: the container must be taller than "
                         f"the particle (d = {diameter:g} m).")
    return float(height)


def simulate_ball(
    frequency: float,
    gamma: float,
    *,
    law=None,
    diameter: float = 0.8e-3,
    density: float = 2500.0,
    height: float | None = None,
    free_height: float | None = None,
    lid: bool = True,
    t_end: float | None = None,
    n_cycles: float | None = None,
    z0: float | None = None,
    v0: float | None = None,
    gravity: float = 9.81,
    v_rest: float = 1.0e-6,
    grid_step: float = DEFAULT_GRID_STEP,
    max_events: int = 2_000_000,
) -> BallResult:
    """Event-driven trajectory of one particle in the vibrated container (docs/single_particle.md).

    Parameters
    ----------
    frequency : float
        Driving frequency f [Hz].
    gamma : float
        Gamma = A omega^2 / g, >= 0 [-]; gamma = 0 is a static floor.
    law : restitution law or None
        Any object with ``coefficient(v_n, diameter=, density=, pair=)`` (``taichi_grains.laws``),
        evaluated at the normal speed relative to the wall, for both walls. None means
        ``ConstantRestitution(0.0)``, the completely inelastic ball.
    diameter : float
        Particle diameter d [m]; sets the contact positions z_w + d/2 and z_w + L_z - d/2.
    density : float
        Particle density [kg/m^3] (only passed to the law).
    height, free_height : float or None
        Container height L_z [m], or the free height h = L_z - d [m]. Neither: the paper's
        L_z = 14 d. Ignored without a lid.
    lid : bool
        True: closed container; False: open plate.
    t_end, n_cycles : float
        Run length, as a time [s] or in driving cycles [-]; give exactly one.
    z0, v0 : float or None
        Initial height of the centre [m] and vertical velocity [m/s] at t = 0, lab frame.
        z0 = None: resting on the bottom (z = d/2, moving with the plate).
    gravity : float
        g > 0 [m/s^2].
    v_rest : float
        Rest cut-off: impacts slower than this (relative to the wall) are plastic [m/s].
    grid_step : float
        Root-bracketing grid in omega t [rad] (docs/single_particle.md: 1e-3).
    max_events : int
        Safety limit on the number of impacts [-].
    """
    if law is None:
        law = ConstantRestitution(0.0)
    if not (frequency > 0 and math.isfinite(frequency)):
        raise ValueError(f"frequency = {frequency!r} Hz is invalid: it must be > 0.")
    if not (gamma >= 0 and math.isfinite(gamma)):
        raise ValueError(f"gamma = {gamma!r} is invalid: it must be a finite number >= 0.")
    if not gravity > 0:
        raise ValueError(f"gravity = {gravity!r} m/s^2 is invalid: the solver needs g > 0.")
    if (t_end is None) == (n_cycles is None):
        raise ValueError("give exactly one of t_end [s] or n_cycles [-].")
    if t_end is None:
        t_end = n_cycles / frequency
    height = _resolve_height(diameter, height, free_height, lid)

    omega = TWO_PI * frequency
    length = gravity / omega**2      # unit of length [m]
    speed = gravity / omega          # unit of velocity [m/s]
    free_z = None if height is None else (height - diameter) / length
    tau_end = omega * t_end
    sin_stick = 1.0 / gamma if gamma > 0 else math.inf
    phi_up = math.asin(1.0 / gamma) if gamma >= 1 else None  # bottom take-off phase
    phi_down = math.pi - phi_up if phi_up is not None else None  # lid release phase

    def law_e(u_rel):
        v = u_rel * speed
        if v < v_rest:
            return 0.0
        return float(np.asarray(law.coefficient(v, diameter=diameter, density=density,
                                                pair=False)).reshape(()))

    # State: integer cycle + phase in [0, 2 pi).
    cycle, phi = 0, 0.0
    seg_tau, seg_kind, seg_z0, seg_u0 = [], [], [], []
    imp = {k: [] for k in ("t", "ph", "wall", "spd", "vb", "va", "e", "stuck")}
    dep = {k: [] for k in ("t", "ph", "wall", "kind", "v")}

    def tau_abs():
        return cycle * TWO_PI + phi

    def start_flight(z, u, wall, kind):
        seg_tau.append(tau_abs())
        seg_kind.append(FLIGHT)
        seg_z0.append(z)
        seg_u0.append(u)
        if wall is not None:
            dep["t"].append(tau_abs() / omega)
            dep["ph"].append(math.degrees(phi))
            dep["wall"].append(WALL_NAMES[wall])
            dep["kind"].append(kind)
            dep["v"].append(u * speed)

    def start_contact(wall):
        seg_tau.append(tau_abs())
        seg_kind.append(wall)
        seg_z0.append(0.0)
        seg_u0.append(0.0)

    def advance(ds):
        nonlocal cycle, phi
        phi += ds
        k = math.floor(phi / TWO_PI)
        cycle += k
        phi -= k * TWO_PI
        if phi >= TWO_PI:
            phi -= TWO_PI
            cycle += 1
        phi = max(phi, 0.0)  # rounding just below a cycle boundary (~1e-16 rad)

    def land(wall, u_ball):
        """Apply the impact rule; returns the new mode and, for a flight, (Z0, U0)."""
        w = gamma * math.cos(phi)
        u_rel = u_ball - w                   # < 0 at the bottom, > 0 at the lid
        u_n = abs(u_rel)
        e = law_e(u_n)
        sp = math.sin(phi)
        z_wall = gamma * sp + (free_z if wall == LID else 0.0)
        stuck = False
        if e > 0.0:
            u_new = w - e * u_rel
            mode = FLIGHT
            kind = DEPART_BOUNCE
        else:
            u_new = w
            stuck = (sp <= sin_stick) if wall == BOTTOM else (sp >= sin_stick)
            mode = wall if stuck else FLIGHT
            kind = DEPART_IMMEDIATE
        imp["t"].append(tau_abs() / omega)
        imp["ph"].append(math.degrees(phi))
        imp["wall"].append(WALL_NAMES[wall])
        imp["spd"].append(u_n * speed)
        imp["vb"].append(u_ball * speed)
        imp["va"].append(u_new * speed)
        imp["e"].append(e)
        imp["stuck"].append(stuck)
        if mode == FLIGHT:
            start_flight(z_wall, u_new, wall, kind)
        else:
            start_contact(wall)
        return mode, z_wall, u_new

    # Initial condition.
    if z0 is None and v0 is not None:
        raise ValueError("v0 needs z0: without z0 the particle starts at rest on the bottom.")
    if z0 is None:
        mode = BOTTOM
        start_contact(BOTTOM)
        z_cur, u_cur, from_wall = 0.0, gamma, BOTTOM
    else:
        z_cur = (z0 - 0.5 * diameter) / length
        u_cur = (0.0 if v0 is None else v0) / speed
        if z_cur < -1e-12 or (free_z is not None and z_cur > free_z + 1e-12):
            raise ValueError(f"z0 = {z0!r} m is outside the container at t = 0 "
                             f"([{0.5 * diameter:g},"
                             f" {height - 0.5 * diameter if height else 'inf'}]"
                             " m).")
        if z_cur <= 0.0 and u_cur <= gamma:
            # On the bottom and not moving away from it: an impact at t = 0.
            mode, z_cur, u_cur = land(BOTTOM, u_cur)
            from_wall = BOTTOM
        elif free_z is not None and z_cur >= free_z and u_cur >= gamma:
            mode, z_cur, u_cur = land(LID, u_cur)
            from_wall = LID
        else:
            mode, from_wall = FLIGHT, None
            start_flight(z_cur, u_cur, None, None)

    n_events = 0
    while tau_abs() < tau_end:
        if mode == FLIGHT:
            flight = _Flight(phi, z_cur, u_cur, gamma, free_z, from_wall)
            s_max = max(8.0 * (abs(u_cur) + gamma + 1.0) + 8.0 * math.sqrt(
                2.0 * (abs(z_cur) + gamma + 1.0)), 100.0)
            s, wall = _next_impact(flight, grid_step, s_max)
            if tau_abs() + s > tau_end:
                break
            u_ball = u_cur - s
            if s == 0.0 and wall == from_wall:
                # The particle cannot separate from the wall it is on (rounding at the edge of
                # the sticking window): keep it in contact.
                mode = from_wall
                seg_kind[-1] = from_wall
                n_events += 1
                if n_events > max_events:
                    raise RuntimeError("the particle cannot leave the wall at phase "
                                       f"{math.degrees(phi):.6f} deg (Gamma = {gamma:g}).")
                continue
            advance(s)
            mode, z_cur, u_cur = land(wall, u_ball)
            from_wall = wall
            n_events += 1
            if n_events > max_events:
                raise RuntimeError(f"more than max_events = {max_events} impacts; raise v_rest "
                                   f"(now {v_rest:g} m/s) or max_events.")
        elif mode == BOTTOM:
            if phi_up is None:
                break  # Gamma < 1: resting for ever
            wait = (phi_up - phi) % TWO_PI
            if wait > TWO_PI - 1e-9:  # already at the take-off phase, up to rounding
                wait = 0.0
            if tau_abs() + wait > tau_end:
                break
            advance(wait)
            phi = phi_up if abs(phi - phi_up) < 1e-9 else phi
            mode, from_wall = FLIGHT, BOTTOM
            z_cur, u_cur = gamma * math.sin(phi), gamma * math.cos(phi)
            start_flight(z_cur, u_cur, BOTTOM, DEPART_RELEASE)
        else:  # riding the lid
            wait = (phi_down - phi) % TWO_PI
            if wait > TWO_PI - 1e-9:
                wait = 0.0
            if tau_abs() + wait > tau_end:
                break
            advance(wait)
            phi = phi_down if abs(phi - phi_down) < 1e-9 else phi
            mode, from_wall = FLIGHT, LID
            z_cur, u_cur = gamma * math.sin(phi) + free_z, gamma * math.cos(phi)
            start_flight(z_cur, u_cur, LID, DEPART_RELEASE)

    imp_t = np.array(imp["t"], dtype=float)
    dep_t = np.array(dep["t"], dtype=float)
    nxt = np.searchsorted(imp_t, dep_t, side="right")
    flight_time = np.full(dep_t.shape, np.nan)
    ok = nxt < len(imp_t)
    flight_time[ok] = imp_t[nxt[ok]] - dep_t[ok]
    return BallResult(
        frequency=float(frequency), gamma=float(gamma), diameter=float(diameter),
        height=height, gravity=float(gravity), t_end=float(t_end),
        impact_time=imp_t,
        impact_phase=np.array(imp["ph"], dtype=float),
        impact_wall=np.array(imp["wall"], dtype="<U6"),
        impact_speed=np.array(imp["spd"], dtype=float),
        velocity_before=np.array(imp["vb"], dtype=float),
        velocity_after=np.array(imp["va"], dtype=float),
        restitution=np.array(imp["e"], dtype=float),
        stuck=np.array(imp["stuck"], dtype=bool),
        takeoff_time=dep_t,
        takeoff_phase=np.array(dep["ph"], dtype=float),
        takeoff_wall=np.array(dep["wall"], dtype="<U6"),
        takeoff_kind=np.array(dep["kind"], dtype="<U9"),
        takeoff_velocity=np.array(dep["v"], dtype=float),
        flight_time=flight_time,
        final_mode={FLIGHT: "flight", BOTTOM: "bottom", LID: "lid"}[mode],
        _seg_tau=np.array(seg_tau, dtype=float),
        _seg_kind=np.array(seg_kind, dtype=int),
        _seg_z0=np.array(seg_z0, dtype=float),
        _seg_u0=np.array(seg_u0, dtype=float),
        _free_z=0.0 if free_z is None else float(free_z),
    )


def orbit_period(
    frequency: float,
    gamma: float,
    *,
    law=None,
    diameter: float = 0.8e-3,
    density: float = 2500.0,
    height: float | None = None,
    free_height: float | None = None,
    lid: bool = True,
    n_transient: int = 100,
    n_measure: int = 48,
    max_period: int = 12,
    z0: float | None = None,
    v0: float | None = None,
    gravity: float = 9.81,
    v_rest: float = 1.0e-6,
    tolerance: float = 1.0e-7,
    grid_step: float = DEFAULT_GRID_STEP,
) -> OrbitResult:
    """Period P and bottom take-offs per period k of the attractor (docs/single_particle.md, V5b,
    V6).

    Runs ``n_transient`` cycles, then samples the state (z, v) stroboscopically at the start of
    each of the next ``n_measure`` cycles; P is the smallest shift with state(m + P) = state(m)
    for every sample (relative tolerance ``tolerance`` in the units g/omega^2 and g/omega, scaled
    by 1 + Gamma). k counts bottom departures (releases, immediate leaves and rebounds) per
    period over the whole periods in the window.

    Parameters are those of :func:`simulate_ball`; ``n_transient``, ``n_measure`` and
    ``max_period`` are in driving cycles [-]. The run continues ``max_period + 1`` cycles past the
    window so that the flights of the last period end inside it.
    """
    if n_measure < 2 * max_period:
        raise ValueError(f"n_measure = {n_measure} must be >= 2 max_period = {2 * max_period} to "
                         "confirm a period.")
    res = simulate_ball(frequency, gamma, law=law, diameter=diameter, density=density,
                        height=height, free_height=free_height, lid=lid,
                        n_cycles=n_transient + n_measure + max_period + 1, z0=z0, v0=v0,
                        gravity=gravity, v_rest=v_rest, grid_step=grid_step)
    omega = TWO_PI * frequency
    t_cyc = (n_transient + np.arange(n_measure + 1)) / frequency
    z, u = res._dimensionless(t_cyc)
    scale = tolerance * (1.0 + gamma)
    period = None
    for p in range(1, max_period + 1):
        if np.all(np.abs(z[p:] - z[:-p]) < scale) and np.all(np.abs(u[p:] - u[:-p]) < scale):
            period = p
            break
    t0 = n_transient / frequency
    in_window = (res.impact_time >= t0) & (res.impact_time < t_cyc[-1])
    lid_hits = res.impact_wall == "lid"
    first_lid = float(res.impact_time[lid_hits][0]) if lid_hits.any() else None
    empty = np.array([], dtype=float)
    if period is None:
        return OrbitResult(None, None, bool((lid_hits & in_window).any()), first_lid,
                           empty, empty, empty, empty, res)
    n_per = n_measure // period
    t1 = t0 + n_per * period / frequency
    bottom_dep = (res.takeoff_wall == "bottom") & (res.takeoff_time >= t0 - 1e-9 / omega) & (
        res.takeoff_time < t1 - 1e-9 / omega)
    count = int(np.count_nonzero(bottom_dep))
    takeoffs = count // n_per if count % n_per == 0 else None
    last = (res.takeoff_wall == "bottom") & (res.takeoff_time >= t1 - period / frequency
                                             - 1e-9 / omega) & (res.takeoff_time < t1
                                                                - 1e-9 / omega)
    tk_t = res.takeoff_time[last]
    nxt = np.searchsorted(res.impact_time, tk_t, side="right")
    nxt = nxt[nxt < len(res.impact_time)]
    return OrbitResult(
        period=period,
        takeoffs=takeoffs,
        lid_contact=bool((lid_hits & in_window).any()),
        first_lid_time=first_lid,
        takeoff_phases=res.takeoff_phase[last],
        flight_times=res.flight_time[last] * frequency,
        landing_phases=res.impact_phase[nxt],
        impact_speeds=res.impact_speed[nxt] / res.peak_velocity if gamma > 0 else empty,
        result=res,
    )
