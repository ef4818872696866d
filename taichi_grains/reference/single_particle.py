"""Exact event-driven single particle in the vibrated container (docs/single_particle.md).

One point-like particle of diameter d moves in x-z under gravity between the container bottom and
(optionally) the lid, which move together, z_w(t) = A sin(omega t), A = Gamma g / omega^2
(docs/model.md#geometry-and-driving). The centre touches the bottom at z_w + d/2 and the lid at
z_w + L_z - d/2 (docs/model.md#wall-impact). Between impacts the motion is an exact parabola, so
the only numerical step is the root of "gap = 0": bracketed on a fine grid and refined by Brent's
method (docs/single_particle.md).

Internally the solver uses the dimensionless units of docs/single_particle.md: tau = omega t,
lengths in g/omega^2, velocities in g/omega, so that the bottom is Z_b = Gamma sin tau and the lid
Z_b + H with H = h omega^2 / g (h = L_z - d, the free height). Time is kept as an integer cycle
count plus a phase in [0, 2 pi), so phases stay accurate to ~1e-15 rad over long runs.

Impacts (docs/model.md#wall-impact, §4.1) rebound with e = law.coefficient(``|u_n|``), u_n the
velocity relative to the moving wall; with e = 0, or below the rest cut-off, the particle sticks
to the bottom while sin tau <= 1/Gamma (take-off at arcsin(1/Gamma)) or rides the lid while
sin tau >= 1/Gamma (release at pi - arcsin(1/Gamma)). ``ball_events`` states the rules in full,
and why the cut-off ``v_rest`` is needed (inelastic collapse, docs/model.md#inelastic-collapse).

Public functions: :func:`simulate_ball`, :func:`orbit_period` and the closed forms of §4.2
(:func:`takeoff_phase`, :func:`locked_onset`, :func:`unlock_threshold`,
:func:`period_doubling_threshold`, :func:`nonlocked_takeoff_phase`, :func:`nonlocked_multiplier`,
:func:`open_plate_thresholds`). This module is the entry point; the closed forms are in
``ball_closed_forms``, the flight roots in ``ball_flight``, the event loop in ``ball_events`` and
the result classes in ``ball_result``.
"""

from __future__ import annotations

import math

import numpy as np

from ..laws import ConstantRestitution
from .ball_closed_forms import (
    lid_touch_estimate,
    locked_onset,
    nonlocked_multiplier,
    nonlocked_takeoff_phase,
    open_plate_thresholds,
    period_doubling_threshold,
    takeoff_phase,
    unlock_threshold,
)
from .ball_events import DEPART_BOUNCE, DEPART_IMMEDIATE, DEPART_RELEASE, BallRun
from .ball_flight import BOTTOM, DEFAULT_GRID_STEP, FLIGHT, LID, TWO_PI, WALL_NAMES
from .ball_result import BallResult, OrbitResult

__all__ = [
    "BOTTOM",
    "DEFAULT_GRID_STEP",
    "DEPART_BOUNCE",
    "DEPART_IMMEDIATE",
    "DEPART_RELEASE",
    "FLIGHT",
    "LID",
    "TWO_PI",
    "WALL_NAMES",
    "BallResult",
    "OrbitResult",
    "lid_touch_estimate",
    "locked_onset",
    "nonlocked_multiplier",
    "nonlocked_takeoff_phase",
    "open_plate_thresholds",
    "orbit_period",
    "period_doubling_threshold",
    "simulate_ball",
    "takeoff_phase",
    "unlock_threshold",
]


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
    run = BallRun(frequency=frequency, gamma=gamma, law=law, diameter=diameter, density=density,
                  height=height, gravity=gravity, t_end=t_end, v_rest=v_rest,
                  grid_step=grid_step, max_events=max_events)
    run.start(z0, v0)
    run.run()
    return run.result()


def _smallest_period(z, u, scale, max_period):
    """Smallest shift P <= max_period with state(m + P) = state(m) within ``scale``, or None."""
    for p in range(1, max_period + 1):
        if np.all(np.abs(z[p:] - z[:-p]) < scale) and np.all(np.abs(u[p:] - u[:-p]) < scale):
            return p
    return None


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
    z, u = res.dimensionless_state(t_cyc)
    scale = tolerance * (1.0 + gamma)
    period = _smallest_period(z, u, scale, max_period)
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
