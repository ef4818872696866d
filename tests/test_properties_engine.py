"""Property search (Hypothesis) of the engine over its parameter space (issue 24).

For any valid (f, Gamma, law, wall law, friction, dt, ...) a short run either finishes with
every grain inside the container, finite, and no pair overlapping by more than
``OVERLAP_TOL`` in a recorded frame, or stops with a ``SimulationError`` whose message names
the cause. Never NaN, never a silent escape.

Each engine geometry (N, box, smooth or rough) costs ~3 s to prepare, so the default suite
draws few examples on one geometry (N = 20 in 20 d x 10 d, as test_properties_faults.py);
``-m validation`` searches more examples, N and rough spheres.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import D
from scipy.spatial import cKDTree

import taichi_grains as tg

pytest.importorskip("hypothesis")
from hypothesis import event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

OVERLAP_TOL = 0.10  # [d] in recorded frames (tests/test_hard_cases.py: e = 0 at Gamma = 60)
# Frames are recorded in float32 (as the CLI does; one prepared engine with the fault tests):
# its spacing near 1 cm is 1e-9 m.
WALL_TOL = 4e-9
G = 9.81


def vmax(gamma, f, height):
    # docs/model.md#time-step: the fastest expected impact, 2 v0 + sqrt(2 g L_z).
    return max(2 * gamma * G / (2 * math.pi * f) + math.sqrt(2 * G * height), 0.1)


LAWS = st.one_of(
    st.builds(tg.DryRestitution, st.floats(0.0, 1.0)),
    st.builds(tg.WetRestitution, st.floats(0.0, 100.0), st.floats(0.0, 1.0),
              st.floats(1e-4, 1e-2), st.sampled_from(["paper", "two_body"])),
    st.builds(tg.ConstantRestitution, st.floats(0.0, 1.0)))


@st.composite
def engine_configs(draw, n_particles=(20,), rough=(False,)):
    f = draw(st.floats(20.0, 120.0))
    gamma = draw(st.floats(0.0, 50.0))
    height = 10 * D
    # Up to the largest dt the config accepts (0.1 d per step at the fastest expected impact).
    dt = draw(st.none() | st.floats(0.005, 0.1).map(lambda s: s * D / vmax(gamma, f, height)))
    is_rough = draw(st.sampled_from(rough))
    friction = (draw(st.builds(tg.CoulombFriction, st.floats(0.0, 1.0), st.floats(-1.0, 1.0)))
                if is_rough else None)
    return tg.SimulationConfig(
        n_particles=draw(st.sampled_from(n_particles)), width=20 * D, height=height,
        frequency=f, gamma=gamma, restitution=draw(LAWS),
        wall_restitution=draw(st.none() | LAWS), friction=friction,
        tangential_restitution=1.0 if is_rough else draw(st.sampled_from([1.0, 0.9, 0.0])),
        dt=dt, frames_per_cycle=400, duration=0.03,
        overlap_correction=draw(st.sampled_from(["backoff", "push"])),
        placement=draw(st.sampled_from(["random", "lattice"])),
        seed=draw(st.integers(0, 1000)))


def check_run(config):
    try:
        traj = tg.simulate(config)
        event("finished")
    except tg.SimulationError as err:
        # A clear status naming the cause, and the frames before kept and sound.
        message = str(err)
        assert any(cause in message for cause in ("0.25 d in one step", "overflowed", "NaN",
                                                  "left the container")), message
        assert err.trajectory is not None
        event(f"stopped: {message.split(': ', 1)[-1][:60]}")
        traj = err.trajectory
    assert_invariants(traj)
    return traj


def assert_invariants(traj):
    c = traj.config
    assert np.all(np.isfinite(traj.position)) and np.all(np.isfinite(traj.velocity))
    zc = traj.position[..., 1].astype(np.float64) - traj.container_z[:, None]
    assert zc.min() >= c.radius - WALL_TOL, ("below the bottom", zc.min() / D)
    assert zc.max() <= c.height - c.radius + WALL_TOL, ("above the lid", zc.max() / D)
    x = traj.position[..., 0].astype(np.float64)
    assert np.all((x >= 0) & (x <= c.width)), "x outside [0, L_x]"
    worst = 0.0
    for k in range(0, traj.n_frames, 4):
        tree = cKDTree(np.column_stack([x[k], zc[k]]), boxsize=[c.width, 10 * c.height])
        pairs = tree.query_pairs(c.diameter * (1 - 1e-12), output_type="ndarray")
        if len(pairs):
            d = np.column_stack([x[k], zc[k]])
            gap = d[pairs[:, 0]] - d[pairs[:, 1]]
            gap[:, 0] -= c.width * np.round(gap[:, 0] / c.width)
            worst = max(worst, float(1 - np.hypot(*gap.T).min() / c.diameter))
    assert worst <= OVERLAP_TOL, f"a pair overlaps by {worst:.3f} d"


@settings(max_examples=5)
@given(config=engine_configs())
def test_short_runs_stay_inside_finite_and_apart(config):
    check_run(config)


@pytest.mark.validation
@settings(max_examples=80)
@given(config=engine_configs(n_particles=(1, 20, 60), rough=(False, True)))
def test_short_runs_stay_inside_finite_and_apart_wide(config):
    check_run(config)
