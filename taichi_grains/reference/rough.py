"""Rough spheres: the three-parameter impact rule in NumPy, and the cooling spin ratio of a
homogeneous rough gas from sampled binary collisions (docs/model.md#rough-spheres).

Spheres of radius a move in the x-z plane and spin about +y (right-handed x, y, z, z up), with
moment of inertia I = q m a^2. For a pair, n = (r_i - r_j)/``|r_i - r_j|``, t = y x n = (n_z, -n_x),
the contact points' relative velocity is g = (v_i - v_j) - a (omega_i + omega_j) t with normal
part g_n = g . n < 0 (approaching) and slip s = g . t. The impact rule (Walton 1993; Luding et
al., PRE 58, 3416 (1998)):

    g_n' = -e_n g_n,  s' = -beta s,
    beta = min(beta0, -1 + mu (1 + e_n) (1 + 1/q) ``|g_n| / |s|``),
    P/m on i = -(1/2)(1 + e_n) g_n n - (1/2)(q/(1+q))(1 + beta) s t   (-P on j),
    Delta omega_i = Delta omega_j = (1 + beta) s / (2 a (1 + q)).

Energy change, exactly: Delta E = -(m/4) [(1 - e_n^2) g_n^2 + (q/(1+q)) (1 - beta^2) s^2].

The cooling ratio. In a homogeneous gas under molecular chaos, the ratio
R = I <omega^2> / (m <v_x^2>) (rotational over translational temperature per degree of freedom)
relaxes to a constant set by the rule alone. ``cooling_spin_ratio`` finds it by sampling binary
collisions of Maxwellian pairs (collision rate proportional to ``|g_n|`` for a 2D gas with a uniform
impact parameter) and solving for the R at which translational and rotational energy decay at
the same relative rate. Nothing here calls the engine.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq


def rough_beta(g_n, slip, e_n, mu, beta0, q):
    """Tangential restitution beta of an impact: beta0 if it sticks, else the Coulomb bound [-].

    ``g_n`` [m/s] (normal relative velocity, < 0), ``slip`` [m/s], ``e_n``, ``mu``, ``beta0``,
    ``q`` [-]; arrays broadcast.
    """
    g_n, slip = np.asarray(g_n, float), np.asarray(slip, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        coulomb = -1.0 + mu * (1.0 + e_n) * (1.0 + 1.0 / q) * np.abs(g_n) / np.abs(slip)
    return np.where(np.abs(slip) > 0, np.minimum(beta0, coulomb), beta0)


def rough_pair_collision(n, v_i, v_j, w_i, w_j, radius, e_n, mu, beta0, q):
    """Post-impact (v_i', v_j', w_i', w_j') of two equal rough spheres; broadcasts.

    ``n`` (..., 2) unit normal from j to i, ``v`` (..., 2) [m/s], ``w`` (...) [rad/s], ``radius``
    a [m]. The impact is applied whatever the sign of g_n (callers select approaching pairs).
    """
    n = np.asarray(n, float)
    t = np.stack([n[..., 1], -n[..., 0]], axis=-1)
    g = np.asarray(v_i, float) - np.asarray(v_j, float)
    w_sum = np.asarray(w_i, float) + np.asarray(w_j, float)
    g_n = np.sum(g * n, axis=-1)
    slip = np.sum(g * t, axis=-1) - radius * w_sum
    beta = rough_beta(g_n, slip, e_n, mu, beta0, q)
    p = (-0.5 * (1.0 + e_n) * g_n)[..., None] * n - (
        0.5 * q / (1.0 + q) * (1.0 + beta) * slip)[..., None] * t
    dw = (1.0 + beta) * slip / (2.0 * radius * (1.0 + q))
    return v_i + p, v_j - p, w_i + dw, w_j + dw


def rough_energy_change(g_n, slip, e_n, beta, q, mass=1.0):
    """Delta E = -(m/4) [(1 - e_n^2) g_n^2 + (q/(1+q)) (1 - beta^2) s^2] of a pair [J]."""
    return -0.25 * mass * ((1.0 - e_n**2) * np.square(g_n)
                           + q / (1.0 + q) * (1.0 - np.square(beta)) * np.square(slip))


def rough_wall_energy_change(g_n, slip, e_n, beta, q, mass=1.0):
    """Delta E = -(m/2) [(1 - e_n^2) g_n^2 + (q/(1+q)) (1 - beta^2) s^2] at a wall [J]."""
    return 2.0 * rough_energy_change(g_n, slip, e_n, beta, q, mass)


def cooling_spin_ratio(beta0: float, q: float = 0.4, e_n: float = 1.0, mu: float = 1e6,
                       n_samples: int = 400_000, seed: int = 1) -> float:
    """The steady R = I<omega^2> / (m<v_x^2>) of a homogeneously cooling rough gas in 2D [-].

    Samples ``n_samples`` collisions of pairs with Maxwellian velocities (per component
    T_tr/m = 1) and spins (I<omega^2>/m = R), each weighted by its rate ``|g_n|``, and solves
    <w dE_tr> / E_tr = <w dE_rot> / E_rot for R (2 translational and 1 rotational degree of
    freedom per sphere). ``mu`` large means no contact slides (constant beta = beta0).
    Common random numbers make the result a smooth function of R, so the root is well defined.
    """
    rng = np.random.default_rng(seed)
    a = 1.0  # units: lengths in a, velocities in sqrt(T_tr/m); R is dimensionless
    v = rng.normal(size=(2, n_samples, 2))
    z = rng.normal(size=(2, n_samples))
    phi = rng.uniform(0.0, 2.0 * np.pi, n_samples)
    n = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    g_n = np.sum((v[0] - v[1]) * n, axis=-1)
    hit = g_n < 0  # approaching; the rate of such a collision is |g_n|
    v, z, n, weight = v[:, hit], z[:, hit], n[hit], -g_n[hit]
    inertia = q * a * a  # I/m

    def imbalance(ratio):
        w = z * np.sqrt(ratio / inertia)  # I <w^2> / m = ratio
        vi, vj, wi, wj = rough_pair_collision(n, v[0], v[1], w[0], w[1], a, e_n, mu, beta0, q)
        de_tr = 0.5 * (np.sum(vi**2 + vj**2, axis=-1) - np.sum(v[0] ** 2 + v[1] ** 2, axis=-1))
        de_rot = 0.5 * inertia * (wi**2 + wj**2 - w[0] ** 2 - w[1] ** 2)
        # Energies per pair: translation 2 x (2 T_tr / 2) = 2, rotation 2 x (ratio / 2).
        return np.mean(weight * de_tr) / 2.0 - np.mean(weight * de_rot) / ratio

    return float(brentq(imbalance, 1e-4, 1e2, xtol=1e-10))


def rough_pair_collision_3d(n, v_i, v_j, w_i, w_j, radius, e_n, mu, beta0, q):
    """Post-impact (v_i', v_j', w_i', w_j') of two equal rough spheres in three dimensions;
    broadcasts over leading axes (docs/model.md#rough-spheres-in-three-dimensions).

    ``n`` (..., 3) unit normal from j to i, ``v`` and ``w`` (..., 3) [m/s], [rad/s]. The
    contact points' slip is s = g_t - a (w_i + w_j) x n; g_n' = -e_n g_n and s' = -beta s,
    with beta = min(beta0, -1 + mu (1 + e_n)(1 + 1/q) ``|g_n| / |s|``); each sphere's spin
    changes by the torque of the tangential impulse about its centre.
    """
    n = np.asarray(n, float)
    g = np.asarray(v_i, float) - np.asarray(v_j, float)
    w_sum = np.asarray(w_i, float) + np.asarray(w_j, float)
    g_n = np.sum(g * n, axis=-1)
    slip = g - g_n[..., None] * n - radius * np.cross(w_sum, n)
    s_len = np.linalg.norm(slip, axis=-1)
    beta = rough_beta(g_n, s_len, e_n, mu, beta0, q)
    # Impulse per mass on i, from g_n' = -e g_n and s' = -beta s (equal masses: 1/2 each).
    p = (-0.5 * (1.0 + e_n) * g_n)[..., None] * n - (
        0.5 * q / (1.0 + q) * (1.0 + beta))[..., None] * slip
    # Torque of P at the contact point -a n of i: I dw_i = (-a n) x (m p).
    dw = np.cross(-radius * n, p) / (q * radius * radius)
    return v_i + p, v_j - p, w_i + dw, w_j + dw


def cooling_spin_ratio_3d(beta0: float, q: float = 0.4, e_n: float = 1.0, mu: float = 1e6,
                          n_samples: int = 400_000, seed: int = 1) -> float:
    """The steady R = I<w_k^2> / (m<v_k^2>) of a homogeneously cooling rough gas of spheres
    in three dimensions [-], by sampling binary collisions as ``cooling_spin_ratio`` does in
    2D: Maxwellian pairs, the normal uniform on the sphere, each collision weighted by its rate
    ``|g_n|`` (3 translational and 3 rotational degrees of freedom per sphere)."""
    rng = np.random.default_rng(seed)
    a = 1.0
    v = rng.normal(size=(2, n_samples, 3))
    z = rng.normal(size=(2, n_samples, 3))
    n = rng.normal(size=(n_samples, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    g_n = np.sum((v[0] - v[1]) * n, axis=-1)
    hit = g_n < 0
    v, z, n, weight = v[:, hit], z[:, hit], n[hit], -g_n[hit]
    inertia = q * a * a

    def imbalance(ratio):
        w = z * np.sqrt(ratio / inertia)
        vi, vj, wi, wj = rough_pair_collision_3d(n, v[0], v[1], w[0], w[1], a, e_n, mu, beta0,
                                                 q)
        de_tr = 0.5 * np.sum(vi**2 + vj**2 - v[0] ** 2 - v[1] ** 2, axis=-1)
        de_rot = 0.5 * inertia * np.sum(wi**2 + wj**2 - w[0] ** 2 - w[1] ** 2, axis=-1)
        # Energies per pair: translation 2 x 3/2, rotation 2 x 3 ratio / 2.
        return np.mean(weight * de_tr) / 3.0 - np.mean(weight * de_rot) / (3.0 * ratio)

    return float(brentq(imbalance, 1e-4, 1e2, xtol=1e-10))


def rough_gas_spin_ratio_3d(beta: float, q: float = 0.4, e_n: float = 1.0) -> float:
    """The same steady ratio R = T_rot / T_tr (temperatures per degree of freedom) of a gas of
    rough spheres with constant beta, in closed form: the kinetic theory of the homogeneous
    cooling state (Huthmann & Zippelius, PRE 56, R6275 (1997); Luding, Huthmann, McNamara &
    Zippelius, PRE 58, 3416 (1998)) gives, with eta_t = q (1 + beta) / (2 (1 + q)),

        dT_tr/dt = G T_tr^(1/2) (-A T_tr + B T_rot),  dT_rot/dt = G T_tr^(1/2) (B T_tr - C T_rot),
        A = (1 - e_n^2)/4 + eta_t (1 - eta_t),  B = eta_t^2 / q,  C = (eta_t/q)(1 - eta_t/q),

    written here per degree of freedom (3 and 3 for spheres), and R is steady where both decay
    at the same rate: B R^2 + (C - A) R - B = 0. ``cooling_spin_ratio_3d`` samples the same
    ratio from binary collisions; the two agree to 0.3 % (tests/test_reference.py), and
    beta = 1, e_n = 1 gives R = 1 (equipartition)."""
    eta = q * (1.0 + beta) / (2.0 * (1.0 + q))
    big_a = 0.25 * (1.0 - e_n**2) + eta * (1.0 - eta)
    big_b = eta * eta / q
    big_c = eta / q * (1.0 - eta / q)
    k = big_c - big_a
    return float((-k + np.sqrt(k * k + 4.0 * big_b * big_b)) / (2.0 * big_b))
