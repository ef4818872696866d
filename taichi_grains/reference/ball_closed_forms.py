"""Closed forms for the completely inelastic ball on a vibrated plate (§4.2, §4.3).

The plate moves as z_w(t) = A sin(omega t) with Gamma = A omega^2 / g (docs/model.md#geometry-and-
driving). A ball resting on it takes off at phi_0 = arcsin(1/Gamma); the locked period-k orbits
(take-off at arcsin(1/Gamma), landing inside the next sticking window) and the non-locked ones
(flight of exactly k T) start, unlock and period-double at the thresholds below
(docs/single_particle.md#equations). ``lid_touch_estimate`` is the rule of thumb of §4.3 for the
first lid contact. The event-driven solver that checks them is ``single_particle.simulate_ball``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq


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

    ``|multiplier|`` < 1 means stable; it reaches -1 at Gamma = sqrt(k^2 pi^2 + 4).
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
    return 2.0 * math.pi * frequency * math.sqrt(2.0 * free_height / gravity)
