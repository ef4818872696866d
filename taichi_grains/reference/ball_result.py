"""Results of the event-driven ball: ``BallResult`` (events and exact trajectory), ``OrbitResult``.

A run is recorded event by event in the dimensionless units of docs/single_particle.md (tau =
omega t, lengths in g/omega^2, velocities in g/omega) by ``EventLog``, which converts it to SI
units: impacts and departures in s, deg and m/s, and the trajectory as a list of segments (a
parabola in flight, or riding a wall), which ``BallResult.position`` and ``velocity`` sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import SinusoidalDrive
from .ball_flight import BOTTOM, FLIGHT, LID, WALL_NAMES


@dataclass
class BallResult(SinusoidalDrive):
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

    def dimensionless_state(self, t):
        """(Z, U) at times ``t`` [s]: height of the centre above d/2 in units g/omega^2 and
        velocity in g/omega (lab frame; post-impact at an impact)."""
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
        z, _ = self.dimensionless_state(t)
        return 0.5 * self.diameter + z * self.gravity / self.angular_frequency**2

    def velocity(self, t) -> np.ndarray:
        """Vertical velocity at times ``t`` [s], lab frame [m/s] (post-impact at an impact)."""
        _, u = self.dimensionless_state(t)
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


class EventLog:
    """The segments, impacts and departures of one run, recorded as they happen."""

    def __init__(self):
        self.seg_tau, self.seg_kind, self.seg_z0, self.seg_u0 = [], [], [], []
        self.imp = {k: [] for k in ("t", "ph", "wall", "spd", "vb", "va", "e", "stuck")}
        self.dep = {k: [] for k in ("t", "ph", "wall", "kind", "v")}

    def segment(self, tau, kind, z0, u0):
        """A new segment from ``tau``: FLIGHT from (Z0, U0), or riding the wall ``kind``."""
        self.seg_tau.append(tau)
        self.seg_kind.append(kind)
        self.seg_z0.append(z0)
        self.seg_u0.append(u0)

    def stay_on(self, wall):
        """The last segment was to be a flight but the particle stays on ``wall``."""
        self.seg_kind[-1] = wall

    def departure(self, t, phase, wall, kind, velocity):
        """A free flight leaves ``wall`` at ``t`` [s], ``phase`` [deg], ``velocity`` [m/s]."""
        self.dep["t"].append(t)
        self.dep["ph"].append(phase)
        self.dep["wall"].append(WALL_NAMES[wall])
        self.dep["kind"].append(kind)
        self.dep["v"].append(velocity)

    def impact(self, t, phase, wall, speed, before, after, restitution, stuck):
        """An impact on ``wall``: [s], [deg], relative speed and lab velocities [m/s], e [-]."""
        self.imp["t"].append(t)
        self.imp["ph"].append(phase)
        self.imp["wall"].append(WALL_NAMES[wall])
        self.imp["spd"].append(speed)
        self.imp["vb"].append(before)
        self.imp["va"].append(after)
        self.imp["e"].append(restitution)
        self.imp["stuck"].append(stuck)

    def result(self, *, frequency, gamma, diameter, height, gravity, t_end, mode,
               free_z) -> BallResult:
        """The ``BallResult`` of the run, which ended in ``mode`` (FLIGHT, BOTTOM or LID)."""
        imp, dep = self.imp, self.dep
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
            _seg_tau=np.array(self.seg_tau, dtype=float),
            _seg_kind=np.array(self.seg_kind, dtype=int),
            _seg_z0=np.array(self.seg_z0, dtype=float),
            _seg_u0=np.array(self.seg_u0, dtype=float),
            _free_z=0.0 if free_z is None else float(free_z),
        )
