"""Property search (Hypothesis) over SimulationConfig and the laws (issue 24).

Every field of ``SimulationConfig``, ``DryRestitution``, ``WetRestitution`` and
``CoulombFriction``: any valid value is accepted and round-trips through ``to_dict``, JSON and the
trajectory file formats; any invalid one raises ``ConfigError`` naming the field (and, for a
rule on one value, the value), never another exception, and at construction. The laws stay in
[0, 1] and are monotone where the paper says so. The bounds used here come from the paper and
docs/model.md (area fraction of random sequential addition, hexagonal close packing, the dt
limit 0.1 d per step at 2 v0 + sqrt(2 g L_z)), not from the code under test.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import taichi_grains as tg
from taichi_grains.errors import ConfigError

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

D = 0.8e-3
G = 9.81
BASE = dict(n_particles=10, width=20 * D, height=10 * D, duration=0.01, frames_per_cycle=10)
FIELDS = [f.name for f in dataclasses.fields(tg.SimulationConfig)]

# Any Python or NumPy value a caller might pass by mistake (or on purpose); no subnormal floats,
# which a process flushes to zero once Taichi has run in it (see ``physical`` below).
ANYTHING = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=False),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.booleans(), st.none(), st.text(max_size=4),
    st.sampled_from([np.float64("nan"), np.float32(np.inf), np.int64(-3), np.int32(7),
                     np.float64(1e-3), np.bool_(True), np.bool_(False), 1 + 2j, b"1",
                     [1.0], (0.5,), {"e": 1}, np.array([1.0, 2.0]), np.array(0.5),
                     "backoff", "lattice", "f32", float("-0.0"), 2**64, 10**400]),
    st.builds(tg.DryRestitution, st.floats(0, 2)),
    st.builds(tg.CoulombFriction, st.floats(0, 2), st.floats(-1, 1)),
)


def _round_trips(config: tg.SimulationConfig) -> None:
    again = tg.SimulationConfig.from_dict(config.to_dict())
    assert again == config
    assert tg.SimulationConfig.from_json(config.to_json()) == config
    # Strict JSON (no NaN tokens), and the JSON of the dict matches the config's own.
    assert json.loads(config.to_json(), parse_constant=_no_constant) == json.loads(
        json.dumps(config.to_dict(), sort_keys=True))


def _no_constant(token):
    raise AssertionError(f"non-finite {token} in a config's JSON")


def _accepted_or_config_error(make, name):
    """``make()``: a value, or a ConfigError naming ``name``; anything else fails the test."""
    try:
        return make()
    except ConfigError as err:
        assert name in str(err), f"the error does not name {name!r}: {err}"
        assert "\n" not in str(err)
        return None


# ----------------------------------------------------------------------------- any value
@given(name=st.sampled_from(FIELDS), value=ANYTHING)
def test_any_value_of_any_field_is_accepted_or_a_config_error(name, value):
    config = _accepted_or_config_error(lambda: tg.SimulationConfig(**{**BASE, name: value}),
                                       name)
    if config is not None:
        _round_trips(config)


@given(name=st.sampled_from(["kappa"]), value=ANYTHING)
def test_any_dry_law_value(name, value):
    law = _accepted_or_config_error(lambda: tg.DryRestitution(**{name: value}),
                                    f"DryRestitution.{name}")
    if law is not None:
        assert 0 <= law.kappa < math.inf
        assert tg.laws.law_from_dict(tg.laws.law_to_dict(law)) == law


@given(name=st.sampled_from(["st_c", "e_inf", "viscosity", "stokes_convention"]),
       value=ANYTHING)
def test_any_wet_law_value(name, value):
    law = _accepted_or_config_error(lambda: tg.WetRestitution(**{name: value}),
                                    f"WetRestitution.{name}")
    if law is not None:
        assert 0 <= law.e_inf <= 1 and law.viscosity > 0 and 0 <= law.st_c < math.inf
        assert tg.laws.law_from_dict(tg.laws.law_to_dict(law)) == law


@given(name=st.sampled_from(["mu", "beta0"]), value=ANYTHING)
def test_any_friction_value(name, value):
    law = _accepted_or_config_error(lambda: tg.CoulombFriction(**{name: value}),
                                    f"CoulombFriction.{name}")
    if law is not None:
        assert law.mu >= 0 and -1 <= law.beta0 <= 1
        assert tg.laws.law_from_dict(tg.laws.law_to_dict(law)) == law


@given(data=st.dictionaries(st.sampled_from(["type", "e", "kappa", "st_c", "mu", "other"]),
                            ANYTHING, max_size=4)
       | st.sampled_from([None, 3, "dry", [], {"type": "DryRestitution", "kappa": "x"}]))
def test_law_from_dict_of_anything(data):
    _accepted_or_config_error(lambda: tg.laws.law_from_dict(data), "")


@given(changes=st.dictionaries(st.sampled_from(FIELDS), ANYTHING, max_size=3))
def test_from_dict_of_anything(changes):
    """A damaged stored config (as read from a file) gives a ConfigError, never a crash."""
    data = {**tg.SimulationConfig(**BASE).to_dict(), **changes}
    _accepted_or_config_error(lambda: tg.SimulationConfig.from_dict(data), "")


# ----------------------------------------------------------------------------- invalid values
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf, np.float64("nan"),
                              np.float32("inf")])
WRONG_TYPE = st.sampled_from(["1.0", None, True, [1.0], b"x", 1j, {"a": 1}])

POSITIVE = ["diameter", "density", "width", "height", "frequency", "duration"]
NON_NEGATIVE = ["gamma", "gravity"]


@given(name=st.sampled_from(POSITIVE + NON_NEGATIVE + ["tangential_restitution",
                                                     "inertia_factor", "dt", "rest_velocity"]),
       value=NON_FINITE | WRONG_TYPE.filter(lambda v: v is not None))
def test_non_finite_or_wrong_type_real_fields_are_refused(name, value):
    with pytest.raises(ConfigError) as err:
        tg.SimulationConfig(**{**BASE, name: value})
    shown = value.item() if isinstance(value, np.generic) else value
    assert f"SimulationConfig.{name} = {shown!r}" in str(err.value)
    assert "must" in str(err.value)  # the rule


@given(name=st.sampled_from(POSITIVE + ["n_particles", "frames_per_cycle", "n_sweeps"]),
       value=st.floats(max_value=0.0, allow_nan=False, allow_infinity=False)
       | st.integers(max_value=0))
def test_zero_or_negative_is_refused(name, value):
    if name in ("n_particles", "frames_per_cycle", "n_sweeps"):
        value = int(value)
    with pytest.raises(ConfigError) as err:
        tg.SimulationConfig(**{**BASE, name: value})
    assert f"SimulationConfig.{name} = {value!r}" in str(err.value)


@given(name=st.sampled_from(["n_particles", "frames_per_cycle", "n_sweeps", "seed"]),
       value=st.floats(allow_nan=True) | WRONG_TYPE)
def test_integer_fields_refuse_non_integers(name, value):
    with pytest.raises(ConfigError, match=f"SimulationConfig.{name} = "):
        tg.SimulationConfig(**{**BASE, name: value})


@given(value=st.floats(allow_nan=False).filter(lambda v: not 0 <= v <= 1))
def test_restitution_out_of_range(value):
    with pytest.raises(ConfigError, match=r"SimulationConfig.tangential_restitution"):
        tg.SimulationConfig(**{**BASE, "tangential_restitution": value})
    with pytest.raises(ConfigError, match=r"ConstantRestitution.e = "):
        tg.ConstantRestitution(value)
    with pytest.raises(ConfigError, match=r"WetRestitution.e_inf = "):
        tg.WetRestitution(e_inf=value)


@given(value=st.floats(allow_nan=False).filter(lambda v: not -1 <= v <= 1))
def test_beta0_out_of_range(value):
    with pytest.raises(ConfigError, match=r"CoulombFriction.beta0 = "):
        tg.CoulombFriction(beta0=value)


@given(name=st.sampled_from(["overlap_correction", "precision", "placement"]),
       value=ANYTHING.filter(lambda v: not isinstance(v, str)) | st.text(max_size=8))
def test_choice_fields(name, value):
    allowed = {"overlap_correction": ("backoff", "push"), "precision": ("f64", "f32"),
               "placement": ("random", "lattice")}[name]
    if isinstance(value, str) and value in allowed:
        assert getattr(tg.SimulationConfig(**{**BASE, name: value}), name) == value
    else:
        with pytest.raises(ConfigError, match=f"SimulationConfig.{name} = "):
            tg.SimulationConfig(**{**BASE, name: value})


# ----------------------------------------------------------------------------- valid configs
def _vmax(gamma, frequency, height, gravity=G):
    # docs/model.md#time-step: the fastest expected impact, 2 v0 + sqrt(2 g L_z), v0 = Gamma g/w.
    return max(2 * gamma * gravity / (2 * math.pi * frequency) + math.sqrt(2 * gravity * height),
               0.1)


def physical(lo, hi):
    """Floats in [lo, hi] without subnormals: once Taichi has run in a process, the CPU flushes
    subnormal operands to zero (a gamma of 2e-313 read back as 0.0 after an engine test ran in
    the same worker), and no physical parameter is below 1e-308 in SI units."""
    return st.floats(lo, hi, allow_subnormal=False)


@st.composite
def valid_configs(draw):
    d = draw(physical(1e-5, 1e-2))
    a = draw(physical(3.0, 400.0))
    b = draw(physical(1.8, 60.0))
    width, height = a * d, b * d
    placement = draw(st.sampled_from(["random", "lattice"]))
    # Well below both capacities: 0.40 area fraction (random addition jams near 0.547).
    n_max = max(1, int(0.40 * width * height / (math.pi * d * d / 4)))
    if placement == "lattice":  # full rows of int(L_x / d) fit from z = d/2 in steps of 0.87 d
        rows = int((b - 1.01) / 0.8671) + 1 if b > 1.01 else 0
        assume(rows >= 1)
        n_max = min(n_max, int(a / 1.0011) * rows)
    assume(n_max >= 1)
    frequency = draw(physical(1.0, 500.0))
    gamma = draw(physical(0.0, 50.0))
    law = draw(st.one_of(
        st.builds(tg.DryRestitution, physical(0.0, 1.0)),
        st.builds(tg.WetRestitution, physical(0.0, 200.0), physical(0.0, 1.0),
                  physical(1e-5, 1.0), st.sampled_from(["paper", "two_body"])),
        st.builds(tg.ConstantRestitution, physical(0.0, 1.0))))
    friction = draw(st.none() | st.builds(tg.CoulombFriction, physical(0, 2),
                                          physical(-1, 1)))
    dt = draw(st.none() | physical(0.001, 0.09).map(
        lambda s: s * d / _vmax(gamma, frequency, height)))
    return tg.SimulationConfig(
        n_particles=draw(st.integers(1, n_max)), diameter=d, width=width, height=height,
        density=draw(physical(1.0, 2e4)), frequency=frequency, gamma=gamma,
        restitution=law, wall_restitution=draw(st.none() | st.just(tg.ConstantRestitution(0.5))),
        friction=friction, inertia_factor=draw(physical(0.01, 1.0)),
        tangential_restitution=1.0 if friction else draw(physical(0.0, 1.0)),
        rest_velocity=draw(st.none() | physical(0.0, 1.0)),
        duration=draw(physical(1e-3, 10.0)), frames_per_cycle=draw(st.integers(1, 200)),
        dt=dt, n_sweeps=draw(st.integers(1, 20)),
        overlap_correction=draw(st.sampled_from(["backoff", "push"])),
        precision=draw(st.sampled_from(["f64", "f32"])), placement=placement,
        seed=draw(st.integers(0, 2**63)))


@given(config=valid_configs())
def test_valid_configs_are_accepted_and_round_trip(config):
    _round_trips(config)
    # The derived values a run uses are finite and consistent.
    assert config.time_step <= (config.dt or math.inf) * (1 + 1e-12)
    assert config.steps_per_frame >= 1
    assert math.isclose(config.time_step * config.steps_per_frame, config.frame_interval)
    json.dumps(config.resolved(), allow_nan=False)


@settings(max_examples=10)
@given(config=valid_configs())
def test_valid_configs_round_trip_through_trajectory_files(config, tmp_path_factory):
    """The stored config of an .npz and an .h5 trajectory is the config (no engine: two frames
    made up here)."""
    n = config.n_particles
    t = np.array([0.0, config.frame_interval])
    traj = tg.Trajectory(config=config, time=t, position=np.zeros((2, n, 2)),
                         velocity=np.zeros((2, n, 2)), container_z=np.zeros(2),
                         angular_velocity=np.zeros((2, n)) if config.rough else None)
    folder = tmp_path_factory.mktemp("rt")
    for name in ("t.npz", "t.h5"):
        traj.save(folder / name)
        assert tg.Trajectory.load(folder / name).config == config


# ----------------------------------------------------------------------------- capacity
@given(d=st.floats(1e-4, 1e-2), a=st.floats(3.0, 300.0), b=st.floats(1.0, 30.0),
       excess=st.floats(1.0, 3.0), placement=st.sampled_from(["random", "lattice"]))
def test_more_grains_than_the_box_holds_are_refused_at_construction(d, a, b, excess, placement):
    """Above hexagonal close packing (area fraction pi / sqrt(12) = 0.9069) nothing fits; above
    0.547 random sequential addition cannot place them: refused by the config itself."""
    limit = 0.547 if placement == "random" else math.pi / math.sqrt(12)
    n = math.ceil(excess * limit * (a * d) * (b * d) / (math.pi * d * d / 4)) + 1
    with pytest.raises(ConfigError) as err:
        tg.SimulationConfig(n_particles=n, diameter=d, width=a * d, height=b * d,
                            placement=placement, duration=0.01, frames_per_cycle=10)
    assert f"SimulationConfig.n_particles = {n}" in str(err.value)


def test_issue_example_717_grains_in_200_by_5_9_d_refused_at_construction():
    """The issue's case: accepted by SimulationConfig before, refused only by placement."""
    with pytest.raises(ConfigError, match=r"n_particles = 717 .*random"):
        tg.SimulationConfig(n_particles=717, width=200 * D, height=5.9 * D)
    # The same grains fit in lattice rows (6 rows of 199).
    tg.SimulationConfig(n_particles=717, width=200 * D, height=5.9 * D, placement="lattice")


@settings(max_examples=25)
@given(n=st.integers(1, 1400), b=st.floats(1.0, 8.0), placement=st.sampled_from(
    ["random", "lattice"]), periodic=st.booleans())
def test_construction_and_placement_agree(n, b, placement, periodic):
    """A config that constructs can be placed (placement never refuses it later)."""
    from taichi_grains.simulation.placement import initial_state

    extra = dict(gamma=0.0, gravity=0.0, periodic_z=True) if periodic else {}
    config = _accepted_or_config_error(lambda: tg.SimulationConfig(
        n_particles=n, width=50 * D, height=b * D, placement=placement, duration=0.01,
        **extra), "")
    if config is not None:
        pos, _ = initial_state(config)
        assert pos.shape == (n, 2) and np.all(np.isfinite(pos))


# ----------------------------------------------------------------------------- dt
@given(gamma=st.floats(0, 60), f=st.floats(5, 300), b=st.floats(1.5, 40),
       s=st.floats(0.11, 1e6))
def test_unsafe_dt_is_refused(gamma, f, b, s):
    dt = s * D / _vmax(gamma, f, b * D)
    with pytest.raises(ConfigError, match=r"SimulationConfig.dt = .* d per step"):
        tg.SimulationConfig(**{**BASE, "height": b * D, "gamma": gamma, "frequency": f,
                               "n_particles": 1, "dt": dt})


# ----------------------------------------------------------------------------- laws
V = st.floats(0.0, 1e6, allow_nan=False)
PAIR = st.booleans()


@given(kappa=st.floats(0, 10), v1=V, v2=V)
def test_dry_law_in_unit_interval_and_non_increasing(kappa, v1, v2):
    law = tg.DryRestitution(kappa)
    lo, hi = sorted((v1, v2))
    e_lo, e_hi = law.coefficient([lo, hi], diameter=D, density=2500.0)
    assert 0 <= e_hi <= e_lo <= 1
    # e = 1 - kappa v^(1/5) where that is in [0, 1].
    expected = 1 - kappa * lo ** 0.2
    if 0 <= expected <= 1:
        assert e_lo == pytest.approx(expected, abs=1e-12)


@given(st_c=st.floats(0, 500), e_inf=st.floats(0, 1), eta=st.floats(1e-6, 10),
       rho=st.floats(1, 2e4), d=st.floats(1e-5, 1e-2), conv=st.sampled_from(
           ["paper", "two_body"]), pair=PAIR, v1=V, v2=V)
def test_wet_law_zero_below_st_c_and_rising(st_c, e_inf, eta, rho, d, conv, pair, v1, v2):
    law = tg.WetRestitution(st_c, e_inf, eta, conv)
    lo, hi = sorted((v1, v2))
    e_lo, e_hi = law.coefficient([lo, hi], diameter=d, density=rho, pair=pair)
    assert 0 <= e_lo <= e_hi <= e_inf <= 1
    # St = rho d v / (9 eta) (x2 for pairs in the two-body convention): e = 0 below St_c.
    per_v = rho * d / (9 * eta) * (2 if pair and conv == "two_body" else 1)
    if per_v * hi < st_c * (1 - 1e-9):
        assert e_hi == 0
    if st_c > 0 and per_v * lo > st_c * (1 + 1e-9):
        assert e_lo == pytest.approx(e_inf * (1 - st_c / (per_v * lo)), rel=1e-9, abs=1e-15)


@given(e=st.floats(0, 1), v=V)
def test_constant_law(e, v):
    assert tg.ConstantRestitution(e).coefficient(v, diameter=D, density=2500.0) == e


# ----------------------------------------------------------------------------- regressions
# Shrunk inputs the search found (docs/validation.md, "Property and fault search"): each raised
# another exception (shown) instead of a ConfigError before the fix.
REGRESSIONS = [
    (lambda: tg.DryRestitution(kappa=10**400), "DryRestitution.kappa"),  # OverflowError
    (lambda: tg.WetRestitution(st_c=10**400), "WetRestitution.st_c"),  # OverflowError
    (lambda: tg.CoulombFriction(mu=10**400), "CoulombFriction.mu"),  # OverflowError
    (lambda: tg.SimulationConfig(**BASE, density=10**400), "density"),  # OverflowError
    (lambda: tg.SimulationConfig(**{**BASE, "n_particles": 10**400}), "n_particles"),
    (lambda: tg.SimulationConfig(**BASE, overlap_correction=np.array([1.0, 2.0])),
     "overlap_correction"),  # ValueError: truth value of an array is ambiguous
    (lambda: tg.WetRestitution(stokes_convention=np.array(["paper", "x"])),
     "stokes_convention"),  # ValueError
    (lambda: tg.SimulationConfig(**BASE, periodic_z=np.array([1.0, 2.0])),
     "periodic_z"),  # ValueError
    (lambda: tg.laws.law_from_dict("dry"), "law"),  # ValueError (dict update sequence)
    (lambda: tg.laws.law_from_dict(None), "law"),  # TypeError
    (lambda: tg.laws.law_from_dict({}), "law"),  # KeyError: 'type'
    (lambda: tg.laws.law_from_dict({"type": "DryRestitution", "e": 1.0}),
     "DryRestitution"),  # TypeError: unexpected keyword argument
    (lambda: tg.SimulationConfig.from_dict({**tg.SimulationConfig(**BASE).to_dict(),
                                            "restitution": ""}), "restitution"),  # KeyError
    (lambda: tg.SimulationConfig.from_dict({**tg.SimulationConfig(**BASE).to_dict(),
                                            "restitution": None}), "restitution"),  # TypeError
    (lambda: tg.SimulationConfig.from_dict([("n_particles", 3)]), "from_dict"),  # accepted
    (lambda: tg.SimulationConfig(**{**BASE, "gamma": 1e308, "gravity": 1e308}),
     "gamma"),  # accepted with an infinite peak velocity, then ZeroDivisionError in time_step
    (lambda: tg.SimulationConfig(**{**BASE, "duration": 1e-300, "frequency": 1e300,
                                    "frames_per_cycle": 10**9}), "frequency"),  # OverflowError
    # (duration 1e-300, not the 1e-308 of the search: a subnormal reads as 0 once Taichi has
    # run in the process, docs/performance.md trap 11)
    (lambda: tg.SimulationConfig(**{**BASE, "frequency": 1e308, "duration": 1e-300,
                                    "frames_per_cycle": 10}), "frequency"),  # ZeroDivisionError
    (lambda: tg.SimulationConfig(**{**BASE, "frames_per_cycle": 10**400}),
     "frames_per_cycle"),  # OverflowError
    (lambda: tg.SimulationConfig(n_particles=1, width=20 * D, height=D, placement="lattice"),
     "n_particles = 1"),  # accepted, then refused by placement (no lattice row fits at L_z = d)
]


@pytest.mark.parametrize("make,needle", REGRESSIONS, ids=range(len(REGRESSIONS)))
def test_regressions_found_by_the_search(make, needle):
    with pytest.raises(ConfigError) as err:
        make()
    assert needle in str(err.value)


def test_numpy_bool_is_a_bool():
    c = tg.SimulationConfig(n_particles=2, width=20 * D, height=14 * D, gamma=0.0, gravity=0.0,
                            periodic_z=np.True_)
    assert c.periodic_z is True
    assert tg.SimulationConfig.from_json(c.to_json()) == c
