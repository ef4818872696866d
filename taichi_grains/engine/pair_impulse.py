"""The binary impulse of two equal spheres: smooth, and rough with spin; its contact time.

Pure functions of the pair's relative velocity g = v_i - v_j [m/s] and unit normal n (from j
to i), vectors of ``Geometry.dim`` components. Each returns the velocity change per sphere,
j [m/s]: v_i' = v_i - j, v_j' = v_j + j, so the pair's momentum is unchanged. The sweep that
applies them in order is engine/pair_sweep.py.

Smooth (docs/model.md#smooth-binary-collision), with u_n = g . n < 0 and g_t = g - u_n n:

    j = (1/2) [(1 + e_n) u_n n + (1 - e_t) g_t],
    loss = (1/4) [(1 - e_n^2) u_n^2 + (1 - e_t^2) |g_t|^2]       (kinetic energy per mass).

Rough (docs/model.md#pair-impact), with the contact points' slip s, beta from
``friction.sliding_beta``:

    j = (1/2) [(1 + e_n) u_n n + (q/(1+q)) (1 + beta) s],
    loss = (1/4) [(1 - e_n^2) u_n^2 + (q/(1+q)) (1 - beta^2) |s|^2].

In three dimensions (spins w vectors [rad/s]) s = g_t - a (w_i + w_j) x n and
dw_i = dw_j = (1 + beta) (n x s) / (2 a (1 + q)) (docs/model.md#rough-spheres-in-three-dimensions).
In the x-z plane, with spins about +y, these are scalars along t = y x n = (n_z, -n_x):
s = g . t - a (w_i + w_j) and dw = (1 + beta) s / (2 a (1 + q)). One ``rough_impulse`` serves
both, chosen at compile time by the length of g.
"""


import taichi as ti

from .friction import sliding_beta


@ti.func
def normal_velocity(g, n):
    """u_n = min(g . n, 0) [m/s]: the normal relative velocity of an approaching pair."""
    return ti.min(g.dot(n), 0.0)


@ti.func
def smooth_impulse(g, n, un, e, e_t):
    """Smooth binary impulse: (j [m/s], energy loss per mass [m^2/s^2]) for the relative
    velocity ``g``, normal ``n``, u_n = ``un`` < 0, normal restitution ``e`` and tangential
    restitution ``e_t``."""
    gt = g - un * n
    # Equal masses: mu/m = 1/2.
    j = 0.5 * ((1.0 + e) * un * n + (1.0 - e_t) * gt)
    loss = 0.25 * ((1.0 - e * e) * un * un + (1.0 - e_t * e_t) * gt.dot(gt))
    return j, loss


@ti.func
def plane_tangent(n):
    """t = y x n = (n_z, -n_x) for a normal n = (n_x, n_z) in the x-z plane."""
    return ti.Vector([n[1], -n[0]])


@ti.func
def rough_impulse(g, n, un, e, spin_sum, radius, mu, beta0, q_ratio, q_mass, spin_pair):
    """Rough binary impulse: (j [m/s], dw [rad/s] of each sphere, energy loss per mass
    [m^2/s^2]).

    ``spin_sum`` = w_i + w_j [rad/s] (a scalar about +y in the x-z plane, a 3-vector in three
    dimensions, and dw likewise); ``radius`` a [m]; Coulomb ``mu`` and ``beta0``; the factors
    of ``friction.spin_factors``: ``q_ratio`` = 1 + 1/q, ``q_mass`` = q/(1+q),
    ``spin_pair`` = 1/(2a(1+q)). mu = 0 gives the smooth impulse with e_t = 1 bit for bit.
    """
    if ti.static(g.n == 2):
        t = plane_tangent(n)
        slip = g.dot(t) - radius * spin_sum
        beta = sliding_beta(beta0, mu * (1.0 + e) * q_ratio * -un, slip)
        bs = (1.0 + beta) * slip
        j = 0.5 * ((1.0 + e) * un * n + q_mass * bs * t)
        loss = 0.25 * ((1.0 - e * e) * un * un + q_mass * (1.0 - beta * beta) * slip * slip)
        return j, bs * spin_pair, loss
    else:
        slip = g - un * n - radius * spin_sum.cross(n)
        s2 = slip.dot(slip)
        beta = sliding_beta(beta0, mu * (1.0 + e) * q_ratio * -un, ti.sqrt(s2))
        bs = (1.0 + beta) * slip
        j = 0.5 * ((1.0 + e) * un * n + q_mass * bs)
        loss = 0.25 * ((1.0 - e * e) * un * un + q_mass * (1.0 - beta * beta) * s2)
        return j, spin_pair * n.cross(bs), loss


@ti.func
def contact_time(gdr, g, dist2, d2, dt, dt_margin):
    """Time since contact tau [s], 0 <= tau <= dt, of a pair at separation dr [m]
    (|dr|^2 = ``dist2`` < d^2 = ``d2``) approaching with ``g`` [m/s] (``gdr`` = g . dr < 0)
    along its straight pre-impact relative path: |dr - g tau| = d, the root
    tau = (g.dr + sqrt((g.dr)^2 - |g|^2 (|dr|^2 - d^2))) / |g|^2
    (docs/model.md#overlap-correction).

    ``dt_margin`` = dt (1 + 16 eps): where tau rounds to dt for sure, the division is skipped
    (in dense clusters most overlaps are older than a step), with the same result bit for bit.
    """
    a = g.dot(g)
    num = gdr + ti.sqrt(ti.max(gdr * gdr - a * (dist2 - d2), 0.0))
    tau = dt
    if num < a * dt_margin:
        tau = ti.min(ti.max(num / a, 0.0), dt)
    return tau
