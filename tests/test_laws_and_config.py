"""Restitution laws against closed forms (docs/validation.md V1-V2), the Taichi twin against NumPy,
and
every config error with its message."""

import math

import numpy as np
import pytest

import taichi_grains as tg

PAPER = dict(diameter=0.8e-3, density=2500.0)


def test_wet_law_closed_forms_v1():
    law = tg.WetRestitution(st_c=40.0, e_inf=0.91)
    # St = rho d v / (9 eta) = 222.22 v (docs/model.md#wet-law).
    np.testing.assert_allclose(law.stokes_number(1.0, **PAPER), 2500 * 0.8e-3 / 9e-3, rtol=1e-12)
    np.testing.assert_allclose(law.critical_velocity(**PAPER), 0.18, rtol=1e-6)
    e = law.coefficient([0.2, 0.3, 0.5, 1.0], **PAPER)
    np.testing.assert_allclose(e, [0.09100, 0.36400, 0.58240, 0.74620], rtol=1e-6)
    assert np.all(law.coefficient([0.0, 0.05, 0.179999], **PAPER) == 0.0)


def test_two_body_stokes_convention_halves_critical_speed():
    paper = tg.WetRestitution()
    two = tg.WetRestitution(stokes_convention="two_body")
    assert two.critical_velocity(**PAPER, pair=True) == pytest.approx(
        0.5 * paper.critical_velocity(**PAPER, pair=True), rel=1e-12)
    # Walls always use the single-sphere St.
    assert two.critical_velocity(**PAPER, pair=False) == pytest.approx(0.18, rel=1e-9)


def test_dry_law_closed_forms_v1():
    law = tg.DryRestitution(kappa=0.1)
    np.testing.assert_allclose(law.coefficient([0.1, 1.0], **PAPER), [0.936904, 0.9], rtol=1e-6)
    np.testing.assert_allclose(law.coefficient([0.001, 2.0], **PAPER), [0.97488, 0.88513],
                               rtol=1e-5)


def test_driving_closed_forms_v2():
    c = tg.SimulationConfig(frequency=70.0, gamma=30.0)
    # A = Gamma g / (2 pi f)^2 = 294.3 / 193444.6 m. docs/validation.md V2 lists 1.52141 mm and
    # 0.669131 m/s, 2.6e-5 and 3e-6 off this closed form with g = 9.81; we test the formula.
    assert c.amplitude == pytest.approx(30 * 9.81 / (2 * math.pi * 70) ** 2, rel=1e-14)
    assert c.amplitude == pytest.approx(1.52137e-3, rel=1e-5)
    assert c.peak_velocity == pytest.approx(0.669131, rel=1e-5)


@pytest.mark.parametrize("law", [tg.DryRestitution(0.1), tg.DryRestitution(3.0),
                                 tg.WetRestitution(), tg.WetRestitution(15.0, 0.5),
                                 tg.WetRestitution(stokes_convention="two_body"),
                                 tg.ConstantRestitution(0.0), tg.ConstantRestitution(0.7)])
def test_taichi_twin_matches_numpy(law):
    from taichi_grains.engine import init
    from taichi_grains.engine.laws import evaluate

    init()
    v = np.concatenate([[0.0, 1e-6, 0.0675, 0.18, 0.180001], np.geomspace(1e-4, 50.0, 200)])
    for pair in (False, True):
        kind, p0, p1, p2 = law.kernel_parameters(**PAPER, pair=pair)
        got = evaluate(kind, p0, p1, p2, v)
        want = law.coefficient(v, **PAPER, pair=pair)
        # Same formula in f64 on both sides: agreement to a few ulps.
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15)
        assert np.all((got >= 0) & (got <= 1))


@pytest.mark.parametrize("field,value,needle", [
    ("n_particles", 0, "n_particles = 0"),
    ("n_particles", 2.5, "n_particles = 2.5"),
    ("diameter", -1e-3, "diameter = -0.001 m"),
    ("density", float("nan"), "density = nan kg/m^3"),
    ("frequency", 0.0, "frequency = 0.0 Hz"),
    ("gamma", -1.0, "gamma = -1.0"),
    ("duration", float("inf"), "duration = inf s"),
    ("width", 1e-3, "at least 3 diameters"),
    ("height", 1e-4, "at least 1 diameters"),
    ("tangential_restitution", 1.5, "tangential_restitution = 1.5"),
    ("rest_velocity", -1.0, "rest_velocity = -1.0 m/s"),
    ("frames_per_cycle", 0, "frames_per_cycle = 0"),
    ("n_sweeps", 0, "n_sweeps = 0"),
    ("overlap_correction", "clamp", "overlap_correction = 'clamp'"),
    ("precision", "f16", "precision = 'f16'"),
    ("dt", 1e-4, "Use dt <="),
    ("dt", -1e-6, "dt = -1e-06 s"),
    ("seed", -3, "seed = -3"),
    ("restitution", 0.9, "restitution = 0.9"),
])
def test_config_errors_name_field_value_rule(field, value, needle):
    with pytest.raises(tg.ConfigError) as info:
        tg.SimulationConfig(**{field: value})
    message = str(info.value)
    assert f"SimulationConfig.{field}" in message
    assert needle in message
    assert "invalid" in message


@pytest.mark.parametrize("make,needle", [
    (lambda: tg.WetRestitution(st_c=-1.0), "WetRestitution.st_c = -1.0"),
    (lambda: tg.WetRestitution(e_inf=1.2), "WetRestitution.e_inf = 1.2"),
    (lambda: tg.WetRestitution(viscosity=0.0), "WetRestitution.viscosity = 0.0 Pa s"),
    (lambda: tg.WetRestitution(stokes_convention="x"), "stokes_convention = 'x'"),
    (lambda: tg.DryRestitution(kappa=float("nan")), "DryRestitution.kappa = nan"),
    (lambda: tg.ConstantRestitution(e=-0.1), "ConstantRestitution.e = -0.1"),
])
def test_law_errors(make, needle):
    with pytest.raises(tg.ConfigError, match="invalid") as info:
        make()
    assert needle in str(info.value)


def test_gravity_free_needs_still_container():
    with pytest.raises(tg.ConfigError, match="gravity = 0 needs gamma = 0"):
        tg.SimulationConfig(gravity=0.0, gamma=5.0)
    with pytest.raises(tg.ConfigError, match="periodic_z"):
        tg.SimulationConfig(periodic_z=True, gamma=0.0)


def test_time_step_divides_frame_interval_and_is_safe():
    c = tg.SimulationConfig()
    assert c.time_step <= 1e-5
    assert c.frame_interval / c.time_step == pytest.approx(c.steps_per_frame, rel=1e-12)
    assert c.max_relative_speed * c.time_step <= 0.025 * c.diameter * (1 + 1e-9)
    c2 = tg.SimulationConfig(dt=3e-6)
    assert c2.time_step <= 3e-6
    assert c2.resolved_rest_velocity == pytest.approx(2 * 9.81 * c2.time_step)
    assert tg.SimulationConfig(gamma=0.0).amplitude == 0.0


def test_config_round_trips_json():
    c = tg.SimulationConfig(restitution=tg.DryRestitution(0.2),
                            wall_restitution=tg.ConstantRestitution(0.5), dt=5e-6, seed=7)
    assert tg.SimulationConfig.from_json(c.to_json()) == c
    assert c.replace(gamma=10.0).gamma == 10.0
    with pytest.raises(tg.ConfigError, match="unknown"):
        tg.SimulationConfig.from_dict({**c.to_dict(), "bogus": 1})


def test_paper_defaults():
    c = tg.SimulationConfig()
    assert (c.n_particles, c.frequency, c.gamma, c.duration, c.frames_per_cycle) == (
        700, 70.0, 30.0, 7.0, 50)
    assert c.width == pytest.approx(200 * c.diameter) and c.height == pytest.approx(14 * c.diameter)
    assert isinstance(c.restitution, tg.WetRestitution)
    assert c.mass == pytest.approx(2500 * math.pi * (0.8e-3) ** 3 / 6)
