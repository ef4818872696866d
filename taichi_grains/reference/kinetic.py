"""Hard-disk kinetic theory in 2D: closed forms used as validation targets
(docs/validation.md#where-the-expected-numbers-come-from).

Temperatures here are *per component*: ``t_per_mass`` = T/m = <v_x^2> [m^2/s^2]. The paper's
compartment temperature sums both components, T_paper = ``<|v - v_bar|^2>`` = 2 T/m in 2D
(docs/model.md); convert with :func:`per_component_temperature`.

* Henderson equation of state (Henderson, Mol. Phys. 30, 971 (1975)):
  Z = P A / (N T) = (1 + eta^2/8) / (1 - eta)^2.
* Contact value from Z = 1 + 2 eta g(sigma): g(sigma) = (1 - 7 eta/16) / (1 - eta)^2.
* Enskog collision frequency per particle: omega_E = 2 n d g(sigma) sqrt(pi T/m).
* Haff's law (homogeneous cooling, constant e): T(t) = T0 / (1 + t/tau0)^2 with
  1/tau0 = (1 - e^2) omega_E(T0) / 4; in collisions per particle C, T = T0 exp(-(1 - e^2) C/2).
"""

from __future__ import annotations

import math

import numpy as np


def area_fraction(n_particles: int, diameter: float, area: float) -> float:
    """eta = N pi d^2 / (4 A) [-]; ``diameter`` [m], ``area`` [m^2]."""
    return n_particles * math.pi * diameter**2 / (4.0 * area)


def number_density_from_fraction(eta, diameter: float):
    """n = 4 eta / (pi d^2) [1/m^2]; ``eta`` [-], ``diameter`` [m]."""
    return 4.0 * np.asarray(eta, dtype=float) / (math.pi * diameter**2)


def square_box_side(n_particles: int, diameter: float, eta: float) -> float:
    """Side L of a square box holding N disks at area fraction eta, sqrt(N pi d^2/(4 eta)) [m]."""
    return math.sqrt(n_particles * math.pi * diameter**2 / (4.0 * eta))


def henderson_z(eta):
    """Henderson compressibility factor Z = P A/(N T) = (1 + eta^2/8)/(1 - eta)^2 [-] (§5)."""
    eta = np.asarray(eta, dtype=float)
    return (1.0 + eta**2 / 8.0) / (1.0 - eta) ** 2


def contact_value(eta):
    """Pair correlation at contact g(sigma) = (1 - 7 eta/16)/(1 - eta)^2 [-] (§5, Henderson)."""
    eta = np.asarray(eta, dtype=float)
    return (1.0 - 7.0 * eta / 16.0) / (1.0 - eta) ** 2


def per_component_temperature(t_paper):
    """T/m per component from the paper's summed T_paper = ``<|v - v_bar|^2>`` in 2D
    [m^2/s^2]."""
    return 0.5 * np.asarray(t_paper, dtype=float)


def enskog_frequency(number_density, diameter: float, t_per_mass):
    """Enskog collision frequency per particle, omega_E = 2 n d g(sigma) sqrt(pi T/m) [1/s].

    Parameters
    ----------
    number_density : float or array
        n = N / A [1/m^2].
    diameter : float
        d [m].
    t_per_mass : float or array
        Per-component temperature T/m = <v_x^2> [m^2/s^2].
    """
    n = np.asarray(number_density, dtype=float)
    eta = n * math.pi * diameter**2 / 4.0
    return 2.0 * n * diameter * contact_value(eta) * np.sqrt(
        math.pi * np.asarray(t_per_mass, dtype=float))


def pair_collision_rate(number_density, diameter: float, t_per_mass):
    """Pair collisions per unit area and time, omega_E n / 2 [1/(m^2 s)]."""
    return 0.5 * np.asarray(number_density, dtype=float) * enskog_frequency(
        number_density, diameter, t_per_mass)


def haff_inverse_time(restitution: float, number_density, diameter: float, t0_per_mass):
    """1/tau0 = (1 - e^2) omega_E(T0) / 4 [1/s]
    (docs/validation.md#where-the-expected-numbers-come-from, 2D)."""
    return (1.0 - restitution**2) * enskog_frequency(number_density, diameter, t0_per_mass) / 4.0


def haff_time(restitution: float, number_density, diameter: float, t0_per_mass):
    """Haff time tau0 [s]; ``t0_per_mass`` is the initial per-component T/m [m^2/s^2]."""
    return 1.0 / haff_inverse_time(restitution, number_density, diameter, t0_per_mass)


def haff_temperature(t, t0, tau0):
    """T(t) = T0 / (1 + t/tau0)^2, in the units of ``t0``; ``t``, ``tau0`` [s]."""
    return np.asarray(t0, dtype=float) / (1.0 + np.asarray(t, dtype=float) / tau0) ** 2


def haff_temperature_collisions(collisions_per_particle, t0, restitution: float):
    """T(C) = T0 exp(-(1 - e^2) C / 2), C = 2 x pair collisions / N [-], in the units of ``t0``."""
    return np.asarray(t0, dtype=float) * np.exp(
        -(1.0 - restitution**2) * np.asarray(collisions_per_particle, dtype=float) / 2.0)


def sonine_a2(restitution: float, dimension: int = 2) -> float:
    """Sonine coefficient a2 of the homogeneous cooling state (van Noije & Ernst 1998) [-].

    a2 = 16 (1 - e)(1 - 2 e^2) / [9 + 24 d - e (41 - 8 d) + 30 e^2 (1 - e)]; it changes the
    cooling rate by (1 + 3 a2 / 16), about 0.5 % at e = 0.9
    (docs/validation.md#where-the-expected-numbers-come-from).
    """
    e, d = restitution, dimension
    return 16.0 * (1.0 - e) * (1.0 - 2.0 * e * e) / (
        9.0 + 24.0 * d - e * (41.0 - 8.0 * d) + 30.0 * e * e * (1.0 - e))


def virial_compressibility(n_particles: int, t_per_mass: float, mass: float, t_obs: float,
                           sum_distance_impulse: float) -> float:
    """Z = P A/(N T) from the collisional virial, PA = N T + (1/(2 t_obs)) sum d J (§5) [-].

    Parameters
    ----------
    n_particles : int
        N [-].
    t_per_mass : float
        Per-component T/m [m^2/s^2].
    mass : float
        Particle mass m [kg].
    t_obs : float
        Observation time [s].
    sum_distance_impulse : float
        Sum over collisions of d J, J the normal impulse magnitude [kg m^2/s].
    """
    thermal = n_particles * mass * t_per_mass
    return 1.0 + sum_distance_impulse / (2.0 * t_obs * thermal)
