"""The tangential part of the rough-sphere impact rule: Coulomb's bound and the spin factors.

The three-parameter rule (normal e_n, Coulomb mu, sticking restitution beta0; Walton & Braun;
docs/model.md#rough-spheres) reverses the contact points' slip s by s' = -beta s with

    beta = min(beta0, -1 + mu (1 + e_n) (1 + 1/q) |g_n| / |s|)            (pair)

where beta0 holds while the contact sticks and the second term is the Coulomb bound
|P_t| <= mu |P_n| where it slides. I = q m a^2 is the moment of inertia (q = 2/5 for a solid
sphere). The same ``sliding_beta`` serves pairs and walls: only the bound differs.
"""


import taichi as ti


@ti.func
def sliding_beta(beta0, bound, slip):
    """beta = min(beta0, -1 + bound / |slip|) [-]: ``bound`` [m/s] is mu times the normal
    velocity change the impact implies (times (1 + 1/q)), ``slip`` [m/s] the contact points'
    tangential relative velocity."""
    beta = beta0
    if bound < (1.0 + beta0) * ti.abs(slip):  # slides: Coulomb
        beta = -1.0 + bound / ti.abs(slip)
    return beta


@ti.func
def spin_factors(q, radius):
    """For the inertia factor ``q`` = I/(m a^2) [-] and radius a [m]: (1 + 1/q) [-] for the
    Coulomb bound, q/(1 + q) [-] for the tangential impulse, and the spin change of a pair per
    unit (1 + beta) s, 1/(2 a (1 + q)) [1/m] (twice that at a wall)."""
    return 1.0 + 1.0 / q, q / (1.0 + q), 1.0 / (2.0 * radius * (1.0 + q))
