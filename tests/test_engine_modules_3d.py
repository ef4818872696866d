"""The rough impact rule in three dimensions (engine/pair_impulse.py, engine/walls.py), through
tiny kernels on hand-made inputs, checked from the outputs alone against the laws the rule must
keep (docs/model.md#rough-spheres-in-three-dimensions): momentum, angular momentum about the
contact point, the normal rebound -e u_n, the slip reversed by beta (or Coulomb's bound where the
contact slides), the kinetic energy lost, the rolling limit 5/7 on a wall; and, with the normal
in the x-z plane and the spins about y, the engine's 2D rule (a separate code path)."""

import math

import numpy as np
import pytest

ti = pytest.importorskip("taichi")

from taichi_grains.engine import init  # noqa: E402

init()

from test_engine_modules import _wall_rough, rough  # noqa: E402  (the 2D code path's kernels)

from taichi_grains.engine.friction import spin_factors  # noqa: E402
from taichi_grains.engine.pair_impulse import normal_velocity, rough_impulse  # noqa: E402
from taichi_grains.engine.walls import rough_wall_impulse  # noqa: E402

RADIUS = 0.4e-3  # a [m]
Q = 0.4  # solid sphere, I = q m a^2


@ti.kernel
def _rough3(g: ti.types.ndarray(), n: ti.types.ndarray(), w: ti.types.ndarray(), e: ti.f64,
            mu: ti.f64, beta0: ti.f64, q: ti.f64, out: ti.types.ndarray()):
    gv = ti.Vector([g[0], g[1], g[2]])
    nv = ti.Vector([n[0], n[1], n[2]])
    wv = ti.Vector([w[0], w[1], w[2]])
    q_ratio, q_mass, spin_pair = spin_factors(q, RADIUS)
    j, dw, loss = rough_impulse(gv, nv, normal_velocity(gv, nv), e, wv, RADIUS, mu, beta0,
                                q_ratio, q_mass, spin_pair)
    for k in ti.static(range(3)):
        out[k] = j[k]
        out[3 + k] = dw[k]
    out[6] = loss


def rough3(g, n, spin_sum, e, mu, beta0, q=Q):
    out = np.zeros(7)
    _rough3(np.asarray(g, float), np.asarray(n, float), np.asarray(spin_sum, float), e, mu,
            beta0, q, out)
    return out[:3], out[3:6], out[6]


def contact_slip(v_i, v_j, w_i, w_j, n):
    """Tangential relative velocity of the contact points (i at +a n from the contact, j at
    -a n; velocity of a point at lever l: v + w x l)."""
    c_i = v_i + np.cross(w_i, -RADIUS * n)
    c_j = v_j + np.cross(w_j, RADIUS * n)
    rel = c_i - c_j
    return rel - (rel @ n) * n


def angular_momentum(v_i, v_j, w_i, w_j, n, q=Q):
    """About the contact point, per unit mass (centres at +a n and -a n)."""
    return (np.cross(RADIUS * n, v_i) + np.cross(-RADIUS * n, v_j)
            + q * RADIUS**2 * (w_i + w_j))


def kinetic(v_i, v_j, w_i, w_j, q=Q):
    return 0.5 * (v_i @ v_i + v_j @ v_j) + 0.5 * q * RADIUS**2 * (w_i @ w_i + w_j @ w_j)


RNG = np.random.default_rng(11)


def random_pair():
    v_i, v_j = RNG.normal(0, 0.3, 3), RNG.normal(0, 0.3, 3)
    w_i, w_j = RNG.normal(0, 300.0, 3), RNG.normal(0, 300.0, 3)
    n = RNG.normal(size=3)
    n /= np.linalg.norm(n)
    if (v_i - v_j) @ n > 0:
        n = -n
    return v_i, v_j, w_i, w_j, n


@pytest.mark.parametrize("mu, beta0", [(1e6, 0.35), (1e6, 0.0), (1e6, 1.0), (0.05, 0.35),
                                       (0.3, -0.5), (0.002, 1.0)])
@pytest.mark.parametrize("e", [1.0, 0.7, 0.0])
def test_a_3d_rough_pair_impact_keeps_momenta_and_reverses_the_slip(mu, beta0, e):
    for _ in range(5):
        v_i, v_j, w_i, w_j, n = random_pair()
        g = v_i - v_j
        j, dw, loss = rough3(g, n, w_i + w_j, e, mu, beta0)
        vi2, vj2, wi2, wj2 = v_i - j, v_j + j, w_i + dw, w_j + dw
        np.testing.assert_allclose(vi2 + vj2, v_i + v_j, atol=1e-15)
        np.testing.assert_allclose(angular_momentum(vi2, vj2, wi2, wj2, n),
                                   angular_momentum(v_i, v_j, w_i, w_j, n), atol=1e-16)
        np.testing.assert_allclose((vi2 - vj2) @ n, -e * (g @ n), atol=1e-14)
        s, s2 = contact_slip(v_i, v_j, w_i, w_j, n), contact_slip(vi2, vj2, wi2, wj2, n)
        jn = abs(j @ n)
        jt = np.linalg.norm(j - (j @ n) * n)
        sticks = mu * (1 + e) * (1 + 1 / Q) * abs(g @ n) >= (1 + beta0) * np.linalg.norm(s)
        if sticks:
            np.testing.assert_allclose(s2, -beta0 * s, atol=1e-12 * np.linalg.norm(s))
            assert jt <= mu * jn * (1 + 1e-12)
        else:  # slides: the slip keeps its direction, the impulse is exactly mu times normal
            np.testing.assert_allclose(jt, mu * jn, rtol=1e-11)
            ratio = s2 @ s / (s @ s)
            np.testing.assert_allclose(s2, ratio * s, atol=1e-12 * np.linalg.norm(s))
            assert -1.0 <= -ratio < beta0
        before = kinetic(v_i, v_j, w_i, w_j)
        # (Round-off of the kinetic energy itself where nothing is lost: e = 1, beta = 1.)
        np.testing.assert_allclose(loss, before - kinetic(vi2, vj2, wi2, wj2), rtol=1e-9,
                                   atol=1e-14 * before)
        assert loss >= 0.0


@pytest.mark.parametrize("mu, beta0", [(1e6, 0.35), (0.05, 0.35), (0.3, -0.5)])
def test_in_the_x_z_plane_the_3d_rule_is_the_engines_2d_rule(mu, beta0):
    v_i, v_j = np.array([0.3, -0.4]), np.array([-0.2, 0.1])
    n2 = np.array([math.cos(2.2), math.sin(2.2)])
    if (v_i - v_j) @ n2 > 0:
        n2 = -n2
    w_sum = 80.0
    j2, dw2, loss2 = rough(v_i - v_j, n2, 0.7, w_sum, mu, beta0)
    # (x, z) -> (x, 0, z); a spin w about +y.
    j3, dw3, loss3 = rough3(np.array([0.5, 0.0, -0.5]), np.array([n2[0], 0.0, n2[1]]),
                            np.array([0.0, w_sum, 0.0]), 0.7, mu, beta0)
    np.testing.assert_allclose(j3[[0, 2]], j2, rtol=1e-13)
    assert abs(j3[1]) < 1e-18 and abs(dw3[0]) < 1e-12 and abs(dw3[2]) < 1e-12
    np.testing.assert_allclose(dw3[1], dw2, rtol=1e-13)
    np.testing.assert_allclose(loss3, loss2, rtol=1e-13)


@ti.kernel
def _wall3(v: ti.types.ndarray(), w: ti.types.ndarray(), n_w: ti.types.ndarray(), dvn: ti.f64,
           mu: ti.f64, beta0: ti.f64, q: ti.f64, out: ti.types.ndarray()):
    vv = ti.Vector([v[0], v[1], v[2]])
    wv = ti.Vector([w[0], w[1], w[2]])
    nv = ti.Vector([n_w[0], n_w[1], n_w[2]])
    q_ratio, q_mass, spin_pair = spin_factors(q, RADIUS)
    v2, w2 = rough_wall_impulse(vv, wv, nv, dvn, RADIUS, mu, beta0, q_ratio, q_mass,
                                2.0 * spin_pair)
    for k in ti.static(range(3)):
        out[k] = v2[k]
        out[3 + k] = w2[k]


def wall3(v, w, n_w, dvn, mu, beta0, q=Q):
    out = np.zeros(6)
    _wall3(np.asarray(v, float), np.asarray(w, float), np.asarray(n_w, float), dvn, mu, beta0,
           q, out)
    return out[:3], out[3:]


WALLS = {"bottom": [0.0, 0.0, 1.0], "lid": [0.0, 0.0, -1.0], "front": [0.0, 1.0, 0.0],
         "back": [0.0, -1.0, 0.0]}


@pytest.mark.parametrize("wall", list(WALLS))
def test_a_sphere_sliding_on_any_wall_ends_rolling_at_five_sevenths(wall):
    n_w = np.array(WALLS[wall])
    rng = np.random.default_rng(len(wall))
    v = rng.normal(size=3)
    v -= (v @ n_w) * n_w  # sliding along the wall, no spin
    v2, w2 = wall3(v, np.zeros(3), n_w, 1.0, 1e6, 0.0)
    np.testing.assert_allclose(v2, v / (1 + Q), rtol=1e-13)
    np.testing.assert_allclose(v2, 5 / 7 * v, rtol=1e-13)
    # Rolling: the contact point (at -a n_w) is at rest, and angular momentum about it is kept.
    np.testing.assert_allclose(v2 + np.cross(w2, -RADIUS * n_w), 0.0, atol=1e-15)
    about = [np.cross(RADIUS * n_w, u) + Q * RADIUS**2 * s for u, s in ((v, 0 * v), (v2, w2))]
    np.testing.assert_allclose(about[1], about[0], atol=1e-16)


def test_a_wall_slide_changes_the_tangential_velocity_by_mu_times_the_normal_change():
    n_w = np.array([0.0, 1.0, 0.0])
    v = np.array([0.8, 0.0, -0.6])
    w = np.array([30.0, 0.0, 10.0])
    dvn, mu = 0.4, 0.1
    v2, w2 = wall3(v, w, n_w, dvn, mu, 0.35)
    slip = v - RADIUS * np.cross(w, n_w)
    change = v - v2
    np.testing.assert_allclose(np.linalg.norm(change), mu * dvn, rtol=1e-13)
    np.testing.assert_allclose(change / np.linalg.norm(change), slip / np.linalg.norm(slip),
                               rtol=1e-12)


@pytest.mark.parametrize("wall, t_x", [("bottom", 1.0), ("lid", -1.0)])
@pytest.mark.parametrize("mu", [1e6, 0.1])
def test_the_2d_wall_rule_is_the_3d_one_in_the_x_z_plane(wall, t_x, mu):
    vx, w = 0.4, -200.0
    out = np.zeros(2)
    _wall_rough(vx, w, t_x, t_x * 0.5, mu, 0.35, Q, out)  # the normal change, along z
    v3, w3 = wall3([vx, 0.0, 0.0], [0.0, w, 0.0], WALLS[wall], 0.5, mu, 0.35)
    np.testing.assert_allclose([v3[0], w3[1]], out, rtol=1e-13)
    assert v3[1] == 0.0 and v3[2] == 0.0 and w3[0] == 0.0 and w3[2] == 0.0
