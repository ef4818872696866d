"""Exact binary and wall collision operators for smooth disks without rotation (docs/model.md).

Pair operator (docs/model.md#smooth-binary-collision): with n = (r_i - r_j)/``|r_i - r_j|``,
g = v_i - v_j, u_n = g.n (< 0 when approaching), g_t = g - u_n n and mu = m_i m_j / (m_i + m_j),

    v_i' = v_i - (mu/m_i) [(1 + e_n) u_n n + (1 - e_t) g_t]
    v_j' = v_j + (mu/m_j) [(1 + e_n) u_n n + (1 - e_t) g_t]

so u_n' = -e_n u_n, g_t' = e_t g_t, momentum is conserved exactly and
Delta E = -(mu/2) [(1 - e_n^2) u_n^2 + (1 - e_t^2) ``|g_t|^2``].

Wall operator (docs/model.md#wall-impact): the container is infinitely massive; with u = v - w and
the
normal n pointing into the domain, v' = v - (1 + e_n) u_n n - (1 - e_t) u_t.

Contact time (docs/model.md#overlap-correction): under uniform gravity the relative motion is
linear,
dr(t) = dr + dv t, so the contact ``|dr(t)| = d`` is a quadratic in t.

All functions broadcast over leading axes; vectors are the last axis (2 components in x-z, any
dimension works). ``e_n`` may be a number, an array, or a restitution law object with
``coefficient(v_n, diameter=, density=, pair=)`` (``taichi_grains.laws``) evaluated at
``|u_n|``.
"""

from __future__ import annotations

import numpy as np


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _restitution(e_n, v_n, diameter, density, pair):
    if hasattr(e_n, "coefficient"):
        if diameter is None or density is None:
            raise ValueError("a restitution law needs diameter [m] and density [kg/m^3].")
        return np.asarray(e_n.coefficient(v_n, diameter=diameter, density=density, pair=pair),
                          dtype=float)
    return np.asarray(e_n, dtype=float)


def contact_frame(r_i, r_j, v_i, v_j):
    """(n, u_n, g_t) of a pair: unit normal from j to i, normal and tangential relative velocity.

    Parameters
    ----------
    r_i, r_j : array (..., D)
        Centre positions [m].
    v_i, v_j : array (..., D)
        Velocities [m/s].

    Returns
    -------
    n : array (..., D) [-]; u_n : array (...) [m/s]; g_t : array (..., D) [m/s].
    """
    dr = np.asarray(r_i, dtype=float) - np.asarray(r_j, dtype=float)
    n = dr / np.linalg.norm(dr, axis=-1, keepdims=True)
    g = np.asarray(v_i, dtype=float) - np.asarray(v_j, dtype=float)
    u_n = _dot(g, n)
    return n, u_n, g - u_n[..., None] * n


def binary_collision(r_i, r_j, v_i, v_j, m_i=1.0, m_j=1.0, e_n=1.0, e_t=1.0, *,
                     only_approaching: bool = True, diameter: float | None = None,
                     density: float | None = None):
    """Post-collision velocities of two smooth disks (docs/model.md#smooth-binary-collision).

    Parameters
    ----------
    r_i, r_j : array (..., D)
        Centre positions at contact [m]; only the direction of r_i - r_j is used.
    v_i, v_j : array (..., D)
        Pre-collision velocities [m/s].
    m_i, m_j : float or array (...)
        Masses [kg] (any units: only mu/m enters).
    e_n : float, array or restitution law
        Normal coefficient of restitution [-], or a law evaluated at ``|u_n|`` with ``pair=True``.
    e_t : float or array
        Tangential coefficient of restitution [-]; 1 is smooth.
    only_approaching : bool
        Apply the operator only to pairs with u_n < 0 (docs/model.md#smooth-binary-collision);
        others are returned
        unchanged.
    diameter, density : float
        Passed to a law [m], [kg/m^3].

    Returns
    -------
    (v_i', v_j') : arrays (..., D) [m/s].
    """
    v_i = np.asarray(v_i, dtype=float)
    v_j = np.asarray(v_j, dtype=float)
    n, u_n, g_t = contact_frame(r_i, r_j, v_i, v_j)
    en = _restitution(e_n, np.abs(u_n), diameter, density, pair=True)
    et = np.asarray(e_t, dtype=float)
    m_i = np.asarray(m_i, dtype=float)
    m_j = np.asarray(m_j, dtype=float)
    mu = m_i * m_j / (m_i + m_j)
    jump = (1.0 + en)[..., None] * u_n[..., None] * n + (1.0 - et)[..., None] * g_t
    if only_approaching:
        jump = np.where((u_n < 0.0)[..., None], jump, 0.0)
    return (v_i - (mu / m_i)[..., None] * jump, v_j + (mu / m_j)[..., None] * jump)


def collision_energy_change(m_i, m_j, u_n, g_t, e_n, e_t=1.0):
    """Kinetic-energy change of a pair collision [J],
    -(mu/2)[(1-e_n^2) u_n^2 + (1-e_t^2) ``|g_t|^2``].

    Parameters
    ----------
    m_i, m_j : float or array
        Masses [kg].
    u_n : float or array
        Pre-collision normal relative velocity [m/s].
    g_t : array (..., D)
        Pre-collision tangential relative velocity [m/s].
    e_n, e_t : float or array
        Normal and tangential coefficients of restitution [-].
    """
    m_i = np.asarray(m_i, dtype=float)
    m_j = np.asarray(m_j, dtype=float)
    mu = m_i * m_j / (m_i + m_j)
    e_n = np.asarray(e_n, dtype=float)
    e_t = np.asarray(e_t, dtype=float)
    u_n = np.asarray(u_n, dtype=float)
    gt2 = _dot(np.asarray(g_t, dtype=float), np.asarray(g_t, dtype=float))
    return -0.5 * mu * ((1.0 - e_n**2) * u_n**2 + (1.0 - e_t**2) * gt2)


def wall_collision(v, wall_velocity, normal, e_n=1.0, e_t=1.0, *, only_approaching: bool = True,
                   diameter: float | None = None, density: float | None = None):
    """Post-impact velocity against an infinitely massive wall (docs/model.md#wall-impact).

    v' = v - (1 + e_n) u_n n - (1 - e_t) u_t with u = v - w, u_n = u.n, u_t = u - u_n n.

    Parameters
    ----------
    v : array (..., D)
        Particle velocity [m/s].
    wall_velocity : array (..., D)
        Wall velocity w [m/s]; for the container (0, A omega cos omega t), see
        :func:`container_motion`.
    normal : array (..., D)
        Unit normal into the domain [-]: (0, 1) at the bottom, (0, -1) at the lid.
    e_n : float, array or restitution law
        Normal coefficient [-], or a law evaluated at ``|u_n|`` with ``pair=False``.
    e_t : float or array
        Tangential coefficient [-].
    only_approaching : bool
        Leave particles with u_n >= 0 unchanged.
    diameter, density : float
        Passed to a law [m], [kg/m^3].
    """
    v = np.asarray(v, dtype=float)
    n = np.broadcast_to(np.asarray(normal, dtype=float), v.shape)
    u = v - np.asarray(wall_velocity, dtype=float)
    u_n = _dot(u, n)
    u_t = u - u_n[..., None] * n
    en = _restitution(e_n, np.abs(u_n), diameter, density, pair=False)
    et = np.asarray(e_t, dtype=float)
    jump = (1.0 + en)[..., None] * u_n[..., None] * n + (1.0 - et)[..., None] * u_t
    if only_approaching:
        jump = np.where((u_n < 0.0)[..., None], jump, 0.0)
    return v - jump


def container_motion(t, frequency: float, gamma: float, gravity: float = 9.81):
    """Container displacement and velocity, z_w = A sin(omega t), dz_w/dt
    (docs/model.md#geometry-and-driving).

    Parameters
    ----------
    t : float or array
        Time [s].
    frequency : float
        f [Hz].
    gamma : float
        Gamma = A omega^2 / g [-].
    gravity : float
        g [m/s^2].

    Returns
    -------
    (z_w [m], w [m/s]).
    """
    omega = 2.0 * np.pi * frequency
    amplitude = gamma * gravity / omega**2
    phase = omega * np.asarray(t, dtype=float)
    return amplitude * np.sin(phase), amplitude * omega * np.cos(phase)


def contact_time(dr, dv, d):
    """Time t at which ``|dr + dv t| = d`` along straight relative paths
    (docs/model.md#overlap-correction) [s].

    ``t_c = (-b - sqrt(b^2 - |dv|^2 (|dr|^2 - d^2))) / |dv|^2`` with b = dr.dv, evaluated in the
    cancellation-free form c / (-b + sqrt(D)) when b < 0 (docs/model.md#overlap-correction).

    Parameters
    ----------
    dr : array (..., D)
        Relative position r_i - r_j now [m].
    dv : array (..., D)
        Relative velocity v_i - v_j [m/s] (uniform gravity cancels in it).
    d : float or array
        Contact distance (sum of radii) [m].

    Returns
    -------
    array (...) [s]: the first contact time if the pair is apart and will touch (> 0; 0 if just
    touching and approaching); for an overlapping pair, the (negative) time at which it touched
    along the same paths, for backing off; ``inf`` if the pair never touches.
    """
    dr = np.asarray(dr, dtype=float)
    dv = np.asarray(dv, dtype=float)
    a = _dot(dv, dv)
    b = _dot(dr, dv)
    c = _dot(dr, dr) - np.asarray(d, dtype=float) ** 2
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.maximum(disc, 0.0))
        # Earlier root of a t^2 + 2 b t + c = 0, without cancellation in either sign of b.
        t_neg_b = c / (-b + root)           # b < 0
        t_pos_b = (-b - root) / a           # b >= 0
        t = np.where(b < 0.0, t_neg_b, t_pos_b)
    apart = c >= 0.0
    never = (apart & ((b >= 0.0) | (disc < 0.0))) | (a == 0.0)
    # An overlapping pair has disc >= b^2 >= 0 and a real earlier root <= 0.
    t = np.where(never, np.inf, t)
    t = np.where(apart & (c == 0.0) & (b < 0.0), 0.0, t)
    return t[()] if np.ndim(t) == 0 else t
