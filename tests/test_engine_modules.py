"""Each physics module of the engine on its own: tiny Taichi kernels on hand-made inputs.

The pure functions of taichi_grains/engine/ (pair_impulse, friction, walls, geometry,
neighbours) are called from small kernels and checked against closed forms and conservation
laws computed from their *outputs* (velocities, spins after the impact), never against the same
formula replayed in NumPy: momentum, the normal rebound u_n' = -e u_n, the kinetic-energy loss
that e_n, e_t and the rough rule imply, s' = -beta s, Coulomb's bound, the rolling limit
v' = v/(1 + q) = 5/7 v, the contact time of a straight or parabolic path, and the container's
motion (docs/model.md).
"""

import math

import numpy as np
import pytest

ti = pytest.importorskip("taichi")

from taichi_grains.engine import init  # noqa: E402

init()

from taichi_grains.engine.friction import sliding_beta, spin_factors  # noqa: E402
from taichi_grains.engine.geometry import (  # noqa: E402
    container_v,
    container_z,
    min_image,
    wrap,
)
from taichi_grains.engine.pair_impulse import (  # noqa: E402
    contact_time,
    normal_velocity,
    rough_impulse,
    smooth_impulse,
)
from taichi_grains.engine.walls import (  # noqa: E402
    rough_wall_tangential,
    wall_contact_time,
    wall_replay,
)

RADIUS = 0.4e-3  # a [m]
Q = 0.4  # solid sphere


def unit(angle):
    return np.array([math.cos(angle), math.sin(angle)])


@ti.kernel
def _smooth(g: ti.types.ndarray(), n: ti.types.ndarray(), e: ti.f64, e_t: ti.f64,
            out: ti.types.ndarray()):
    gv = ti.Vector([g[0], g[1]])
    nv = ti.Vector([n[0], n[1]])
    j, loss = smooth_impulse(gv, nv, normal_velocity(gv, nv), e, e_t)
    out[0] = j[0]
    out[1] = j[1]
    out[2] = loss


def smooth(g, n, e, e_t):
    out = np.zeros(3)
    _smooth(np.asarray(g, float), np.asarray(n, float), e, e_t, out)
    return out[:2], out[2]


@ti.kernel
def _rough(g: ti.types.ndarray(), n: ti.types.ndarray(), e: ti.f64, spin_sum: ti.f64,
           mu: ti.f64, beta0: ti.f64, q: ti.f64, out: ti.types.ndarray()):
    gv = ti.Vector([g[0], g[1]])
    nv = ti.Vector([n[0], n[1]])
    q_ratio, q_mass, spin_pair = spin_factors(q, RADIUS)
    j, dw, loss = rough_impulse(gv, nv, normal_velocity(gv, nv), e, spin_sum, RADIUS, mu, beta0,
                                q_ratio, q_mass, spin_pair)
    out[0] = j[0]
    out[1] = j[1]
    out[2] = dw
    out[3] = loss


def rough(g, n, e, spin_sum, mu, beta0, q=Q):
    out = np.zeros(4)
    _rough(np.asarray(g, float), np.asarray(n, float), e, spin_sum, mu, beta0, q, out)
    return out[:2], out[2], out[3]


def kinetic(v_i, v_j, w_i=0.0, w_j=0.0, q=Q):
    # Per unit mass m = 1: translation plus rotation with I = q a^2.
    return 0.5 * (v_i @ v_i + v_j @ v_j) + 0.5 * q * RADIUS**2 * (w_i**2 + w_j**2)


RNG = np.random.default_rng(7)
CASES = [(RNG.normal(size=2), RNG.normal(size=2), RNG.uniform(0, 2 * math.pi), e, e_t)
         for e, e_t in ((1.0, 1.0), (0.6, 1.0), (0.0, 1.0), (0.8, 0.5))]


@pytest.mark.parametrize("v_i, v_j, angle, e, e_t", CASES)
def test_smooth_pair_impulse_rebounds_conserves_momentum_and_loses_the_stated_energy(
        v_i, v_j, angle, e, e_t):
    n = unit(angle)
    g = v_i - v_j
    if g @ n > 0:  # make the pair approach
        n = -n
    j, loss = smooth(g, n, e, e_t)
    vi2, vj2 = v_i - j, v_j + j
    np.testing.assert_allclose(vi2 + vj2, v_i + v_j, rtol=0, atol=1e-15)
    g2 = vi2 - vj2
    un, un2 = g @ n, g2 @ n
    # u_n' = -e u_n and g_t' = e_t g_t (round-off of order 1e-16 of |g|).
    np.testing.assert_allclose(un2, -e * un, atol=1e-14)
    np.testing.assert_allclose(g2 - un2 * n, e_t * (g - un * n), atol=1e-14)
    # The energy lost, from the velocities: (1/4)[(1 - e^2) u_n^2 + (1 - e_t^2)|g_t|^2] per mass.
    lost = kinetic(v_i, v_j) - kinetic(vi2, vj2)
    np.testing.assert_allclose(loss, lost, rtol=1e-12, atol=1e-15)
    assert lost >= -1e-15


def test_smooth_impulse_of_a_receding_pair_is_zero():
    # normal_velocity clamps u_n at 0: a pair moving apart gets no normal impulse.
    j, loss = smooth([1.0, 0.0], [1.0, 0.0], 0.5, 1.0)
    assert np.all(j == 0.0) and loss == 0.0


def slip(g, n, spin_sum):
    t = np.array([n[1], -n[0]])
    return g @ t - RADIUS * spin_sum


@pytest.mark.parametrize("mu, beta0", [(1e6, 0.35), (1e6, 0.0), (0.05, 0.35), (0.01, 0.35),
                                       (0.3, -0.5), (0.002, 1.0)])
def test_rough_pair_impulse_reverses_the_slip_by_beta_and_obeys_coulomb(mu, beta0):
    v_i, v_j = np.array([0.3, -0.4]), np.array([-0.2, 0.1])
    w_i, w_j = 120.0, -40.0
    n = unit(2.2)
    g = v_i - v_j
    if g @ n > 0:
        n = -n
    e = 0.7
    j, dw, loss = rough(g, n, e, w_i + w_j, mu, beta0)
    vi2, vj2, wi2, wj2 = v_i - j, v_j + j, w_i + dw, w_j + dw
    np.testing.assert_allclose(vi2 + vj2, v_i + v_j, atol=1e-15)
    # Angular momentum about the contact point (centres at +a n and -a n; y component of
    # r x v is z v_x - x v_z) is conserved, spins included (I = q m a^2).
    def angular_momentum(vi, vj, wi, wj):
        r_i, r_j = RADIUS * n, -RADIUS * n
        orbit = sum(r[1] * v[0] - r[0] * v[1] for r, v in ((r_i, vi), (r_j, vj)))
        return orbit + Q * RADIUS**2 * (wi + wj)

    np.testing.assert_allclose(angular_momentum(vi2, vj2, wi2, wj2),
                               angular_momentum(v_i, v_j, w_i, w_j), rtol=1e-12)
    g2 = vi2 - vj2
    np.testing.assert_allclose(g2 @ n, -e * (g @ n), atol=1e-13)
    s, s2 = slip(g, n, w_i + w_j), slip(g2, n, wi2 + wj2)
    t = np.array([n[1], -n[0]])
    jn, jt = abs(j @ n), abs(j @ t)
    # The rule (docs/model.md#pair-impact): the contact sticks (s' = -beta0 s) where that needs
    # no more than Coulomb's tangential impulse, mu (1 + e)(1 + 1/q)|u_n| >= (1 + beta0)|s|.
    sticks = mu * (1 + e) * (1 + 1 / Q) * abs(g @ n) >= (1 + beta0) * abs(s)
    if sticks:
        np.testing.assert_allclose(s2, -beta0 * s, rtol=1e-11, atol=1e-12 * abs(s))
        assert jt <= mu * jn * (1 + 1e-12)
    else:
        # Sliding: the tangential impulse is exactly mu times the normal one, and beta < beta0.
        np.testing.assert_allclose(jt, mu * jn, rtol=1e-12)
        assert -1.0 <= -s2 / s < beta0
    lost = kinetic(v_i, v_j, w_i, w_j) - kinetic(vi2, vj2, wi2, wj2)
    np.testing.assert_allclose(loss, lost, rtol=1e-10)


def test_rough_pair_impulse_without_friction_is_the_smooth_one_bit_for_bit():
    g, n = np.array([0.3, -0.7]), unit(1.9)
    if g @ n > 0:
        n = -n
    j_s, loss_s = smooth(g, n, 0.6, 1.0)
    j_r, dw, loss_r = rough(g, n, 0.6, 55.0, mu=0.0, beta0=-1.0)
    assert np.array_equal(j_s, j_r) and dw == 0.0 and loss_s == loss_r


@ti.kernel
def _beta(beta0: ti.f64, bound: ti.f64, s: ti.f64) -> ti.f64:
    return sliding_beta(beta0, bound, s)


@pytest.mark.parametrize("beta0", [-1.0, 0.0, 0.35, 1.0])
def test_sliding_beta_lies_between_minus_one_and_beta0(beta0):
    for bound in (0.0, 1e-3, 0.1, 10.0):
        for s in (-2.0, -1e-3, 1e-3, 2.0):
            b = _beta(beta0, bound, s)
            assert -1.0 <= b <= beta0 + 1e-15
            # (1 + beta)|s| never exceeds the Coulomb bound unless beta = beta0 (sticking).
            assert b == beta0 or math.isclose((1 + b) * abs(s), bound, rel_tol=1e-12)


@ti.kernel
def _pair_tau(dr: ti.types.ndarray(), g: ti.types.ndarray(), d: ti.f64, dt: ti.f64) -> ti.f64:
    drv = ti.Vector([dr[0], dr[1]])
    gv = ti.Vector([g[0], g[1]])
    return contact_time(gv.dot(drv), gv, drv.dot(drv), d * d, dt, dt * (1.0 + 16.0 * 2.2e-16))


@pytest.mark.parametrize("tau", [0.0, 3e-6, 9.9e-6])
def test_pair_contact_time_is_the_time_since_touching_on_the_straight_path(tau):
    d, dt = 2 * RADIUS, 1e-5
    touch = d * unit(0.7)  # at contact tau ago
    g = np.array([-1.1, -0.6])  # approaching
    assert g @ touch < 0
    dr = touch + g * tau
    np.testing.assert_allclose(_pair_tau(dr, g, d, dt), tau, atol=1e-15)


def test_pair_contact_time_older_than_a_step_is_the_step():
    d, dt = 2 * RADIUS, 1e-5
    g = np.array([-0.5, 0.0])
    dr = np.array([d, 0.0]) + g * 5 * dt
    assert _pair_tau(dr, g, d, dt) == dt


@ti.kernel
def _wall(un: ti.f64, acc: ti.f64, pen: ti.f64, dt: ti.f64, e: ti.f64,
          out: ti.types.ndarray()):
    tau = wall_contact_time(un, acc, pen, dt)
    u_c = ti.min(un - acc * tau, 0.0)
    u_end, gap = wall_replay(e, u_c, acc, tau)
    out[0] = tau
    out[1] = u_c
    out[2] = u_end
    out[3] = gap


@pytest.mark.parametrize("acc", [-9.81, 0.0, 150.0])
def test_wall_contact_time_and_replay_follow_the_parabola(acc):
    # A particle touched the wall tau0 ago with normal velocity u0 < 0 and moves on
    # gap(t) = u0 t + acc t^2 / 2: now it is -pen inside with velocity un.
    u0, tau0, dt = -0.8, 4e-6, 1e-5
    pen = -(u0 * tau0 + 0.5 * acc * tau0**2)
    un = u0 + acc * tau0
    out = np.zeros(4)
    _wall(un, acc, pen, dt, 1.0, out)
    tau, u_c, u_end, gap = out
    np.testing.assert_allclose(tau, tau0, rtol=1e-9)
    np.testing.assert_allclose(u_c, u0, rtol=1e-9)
    # e = 1: the exact reflection; after tau on the rebound parabola the gap and velocity are
    # those of the flight from the wall at -u0, and the energy of the relative motion in the
    # wall's frame, u^2/2 - acc gap, is that of the impact: none is created
    # (docs/model.md#overlap-correction).
    np.testing.assert_allclose(gap, -u0 * tau0 + 0.5 * acc * tau0**2, rtol=1e-9)
    np.testing.assert_allclose(u_end, -u0 + acc * tau0, rtol=1e-9)
    np.testing.assert_allclose(0.5 * u_end**2 - acc * gap, 0.5 * u0**2, rtol=1e-12)


def test_a_plastic_wall_impact_rests_on_the_wall():
    out = np.zeros(4)
    _wall(-0.3, -9.81, 1e-7, 1e-5, 0.0, out)
    assert out[3] == 0.0 and out[2] >= 0.0


@ti.kernel
def _wall_rough(vx: ti.f64, w: ti.f64, t_x: ti.f64, dvz: ti.f64, mu: ti.f64, beta0: ti.f64,
                q: ti.f64, out: ti.types.ndarray()):
    q_ratio, q_mass, spin_pair = spin_factors(q, RADIUS)
    vx2, w2 = rough_wall_tangential(vx, w, t_x, dvz, RADIUS, mu, beta0, q_ratio, q_mass,
                                    2.0 * spin_pair)
    out[0] = vx2
    out[1] = w2


@pytest.mark.parametrize("t_x", [1.0, -1.0])
def test_a_sticking_wall_impact_leaves_the_sphere_rolling_at_five_sevenths(t_x):
    # beta0 = 0 and no sliding: the contact point stops, v' = v/(1 + q) = 5/7 v for q = 2/5,
    # and the sphere rolls (t_x v' = a w'); angular momentum about the contact point is kept.
    v0 = 0.25
    out = np.zeros(2)
    # The normal velocity change points into the domain: +z at the bottom, -z at the lid.
    _wall_rough(v0, 0.0, t_x, t_x * 1.0, 1e6, 0.0, Q, out)
    vx2, w2 = out
    np.testing.assert_allclose(vx2, v0 / (1 + Q), rtol=1e-14)
    np.testing.assert_allclose(vx2, 5 / 7 * v0, rtol=1e-14)
    np.testing.assert_allclose(t_x * vx2, RADIUS * w2, rtol=1e-12)
    np.testing.assert_allclose(vx2 + t_x * Q * RADIUS * w2, v0, rtol=1e-14)


def test_a_sliding_wall_impact_changes_the_tangential_velocity_by_mu_times_the_normal():
    out = np.zeros(2)
    dvz, mu = 0.4, 0.1
    _wall_rough(1.0, 0.0, 1.0, dvz, mu, 0.35, Q, out)
    np.testing.assert_allclose(1.0 - out[0], mu * dvz, rtol=1e-13)


@ti.kernel
def _geometry(v: ti.f64, period: ti.f64, out: ti.types.ndarray()):
    out[0] = wrap(v, period)
    out[1] = min_image(v, period)


@pytest.mark.parametrize("v", [-0.3, -0.05, 0.0, 0.2, 0.6, 1.2])
def test_wrap_and_minimum_image(v):
    out = np.zeros(2)
    _geometry(v, 1.0, out)
    if -1.0 <= v < 2.0:  # one period at most, as in a step
        np.testing.assert_allclose(out[0], v % 1.0, atol=1e-16)
    if -1.5 <= v <= 1.5:
        assert -0.5 <= out[1] <= 0.5
        np.testing.assert_allclose((out[1] - v) % 1.0 * (1 - (out[1] - v) % 1.0), 0,
                                   atol=1e-15)


@ti.kernel
def _container(amplitude: ti.f64, omega: ti.f64, t: ti.f64, out: ti.types.ndarray()):
    out[0] = container_z(amplitude, omega, t)
    out[1] = container_v(amplitude, omega, t)


def test_container_velocity_is_the_derivative_of_its_position():
    omega = 2 * math.pi * 70.0
    amplitude = 30.0 * 9.81 / omega**2  # Gamma = 30
    h = 1e-7
    for t in (0.0, 1.3e-3, 5.1e-3):
        a, b, c = np.zeros(2), np.zeros(2), np.zeros(2)
        _container(amplitude, omega, t - h, a)
        _container(amplitude, omega, t, b)
        _container(amplitude, omega, t + h, c)
        # Central difference, error ~ A omega^3 h^2 / 6 ~ 1e-9 m/s here.
        np.testing.assert_allclose((c[0] - a[0]) / (2 * h), b[1], atol=1e-8)
        # Peak acceleration A omega^2 = Gamma g.
        np.testing.assert_allclose((c[0] - 2 * b[0] + a[0]) / h**2,
                                   -omega**2 * b[0], atol=5e-3 * 30 * 9.81)
