"""Sweeps: tables, resume after a kill, refused config changes, executors (Dask), scenes.

All engine sweeps here share one kernel shape (B = 2 systems, N = 60, 40 d wide, 0.3 s, so
chunk = 1024 frames): one compile for the whole file.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import taichi_grains as tg
from taichi_grains.reference import orbit_period, takeoff_phase
from taichi_grains.sweep import TIMING_COLUMNS, SweepResult

D = 0.8e-3
ROOT = Path(__file__).resolve().parents[1]
BASE = tg.SimulationConfig(n_particles=60, width=40 * D, duration=0.3)
GRID = {"gamma": [10.0, 20.0], "frequency": [50.0, 70.0]}
OPTIONS = {"batch_size": 2, "transient": 0.1, "height_stride": 25}


def _physics(rows):
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def _assert_same(a: SweepResult, b: SweepResult):
    """Bit-for-bit equal tables (NaN == NaN) and series, timings aside."""
    ra, rb = _physics(a.rows), _physics(b.rows)
    assert [r["index"] for r in ra] == [r["index"] for r in rb]
    for x, y in zip(ra, rb):
        assert x.keys() == y.keys()
        for k in x:
            same = x[k] == y[k] or (isinstance(x[k], float) and math.isnan(x[k])
                                     and math.isnan(y[k]))
            assert same, (k, x[k], y[k])
    for r in a.rows:
        sa, sb = a.series(r["index"]), b.series(r["index"])
        assert sa.keys() == sb.keys()
        for k in sa:
            np.testing.assert_array_equal(sa[k], sb[k])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted in-process sweep every other run is compared with."""
    out = tmp_path_factory.mktemp("sweep") / "ref"
    calls = []
    result = tg.sweep(BASE, out=out, progress=lambda *a: calls.append(a), **OPTIONS, **GRID)
    return result, calls


def test_table_series_and_files(reference):
    result, calls = reference
    assert result.complete and len(result.rows) == 4
    # Cartesian product, last key fastest.
    assert [(r["gamma"], r["frequency"]) for r in result.rows] == [
        (10.0, 50.0), (10.0, 70.0), (20.0, 50.0), (20.0, 70.0)]
    assert [c[:2] for c in calls] == [(2, 4), (4, 4)]  # progress after each batch, with an ETA
    assert calls[0][3] > 0 and calls[-1][3] == 0
    for r in result.rows:
        assert r["status"] == 0 and r["period"] >= 1
        assert np.isfinite(r["T_mean"]) and r["T_mean"] > 0
        c = result.config(r["index"])
        assert c == BASE.replace(gamma=r["gamma"], frequency=r["frequency"])
        s = result.series(r["index"])
        assert s["zcm"].shape == (c.n_frames,) and s["T_rescaled"].shape == (c.n_frames,)
        assert np.all(np.isfinite(s["zcm"]))
        # The steady-state T~ mean of the table is the mean of the stored series.
        assert r["T_mean"] == pytest.approx(np.nanmean(s["T_rescaled"][r["steady_start"]:]),
                                            rel=1e-12)
        assert s["compartment_height"].shape == (len(range(0, c.n_frames, 25)), 50)
    # Both tables embed the base config; the CSV has one line per point.
    stem = result.path
    with np.load(stem + ".npz") as data:
        assert tg.SimulationConfig.from_json(str(data["base_config_json"])) == BASE
        np.testing.assert_array_equal(data["col_period"], result.column("period"))
    lines = Path(stem + ".csv").read_text().splitlines()
    assert lines[1].startswith("# base_config: ")
    assert tg.SimulationConfig.from_dict(json.loads(lines[1][len("# base_config: "):])) == BASE
    assert sum(1 for line in lines if not line.startswith("#")) == 1 + 4
    # SweepResult.load reads back the same thing.
    _assert_same(SweepResult.load(stem + ".csv"), result)


def test_rerun_skips_finished_points(reference):
    result, _ = reference
    before = {p: p.stat().st_mtime_ns for p in Path(result.path + ".points").iterdir()}
    t0 = time.perf_counter()
    again = tg.sweep(BASE, out=result.path, **OPTIONS, **GRID)
    assert time.perf_counter() - t0 < 5.0
    assert {p: p.stat().st_mtime_ns for p in Path(result.path + ".points").iterdir()} == before
    assert again.rows == result.rows  # timings included: nothing was recomputed


def test_changed_config_or_grid_is_refused(reference):
    result, _ = reference
    with pytest.raises(tg.ConfigError, match=r"base_config.seed: 1 -> 2.*new out path"):
        tg.sweep(BASE.replace(seed=2), out=result.path, **OPTIONS, **GRID)
    with pytest.raises(tg.ConfigError, match=r"grid gamma: \[10.0, 20.0\] -> \[10.0, 30.0\]"):
        tg.sweep(BASE, out=result.path, **OPTIONS, gamma=[10.0, 30.0],
                 frequency=GRID["frequency"])
    with pytest.raises(tg.ConfigError, match="option transient"):
        tg.sweep(BASE, out=result.path, **dict(OPTIONS, transient=0.2), **GRID)
    assert SweepResult.load(result.path).rows == result.rows  # the table is untouched


def test_invalid_grids_are_refused(tmp_path):
    with pytest.raises(tg.ConfigError, match="not a SimulationConfig field"):
        tg.sweep(BASE, out=tmp_path / "x", gama=[1.0])
    with pytest.raises(tg.ConfigError, match="empty"):
        tg.sweep(BASE, out=tmp_path / "x", gamma=[])
    with pytest.raises(tg.ConfigError, match="list of values"):
        tg.sweep(BASE, out=tmp_path / "x", gamma=10.0)
    with pytest.raises(tg.ConfigError, match="sweep point 1.*gamma"):
        tg.sweep(BASE, out=tmp_path / "x", gamma=[10.0, -1.0])
    with pytest.raises(tg.ConfigError, match="transient 0.5 s is not shorter"):
        tg.sweep(BASE, out=tmp_path / "x", gamma=[10.0])  # default transient 0.5 s > 0.3 s
    assert not (tmp_path / "x.npz").exists()


KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    import taichi_grains as tg
    D = 0.8e-3
    base = tg.SimulationConfig(n_particles=60, width=40 * D, duration=0.3)

    def slow(done, total, elapsed, eta):
        time.sleep(30)   # stay mid-sweep after the first batch so the test can kill us

    tg.sweep(base, out=sys.argv[1], batch_size=2, transient=0.1, height_stride=25,
             progress=slow, gamma=[10.0, 20.0], frequency=[50.0, 70.0])
""")


def test_resume_after_kill(reference, tmp_path):
    ref, _ = reference
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 90
        rows = []
        while time.monotonic() < deadline and proc.poll() is None:
            if (tmp_path / "killed.npz").exists():
                rows = SweepResult.load(out).rows
                if rows:
                    break
            time.sleep(0.1)
        assert rows, proc.stderr.read().decode()[-2000:] if proc.poll() is not None else "timeout"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    partial = SweepResult.load(out)
    assert 1 <= len(partial.rows) < 4 and not partial.complete
    resumed = tg.sweep(BASE, out=out, **OPTIONS, **GRID)
    assert resumed.complete
    # The rows finished before the kill are kept as they were (timings included).
    assert resumed.rows[:len(partial.rows)] == partial.rows
    _assert_same(resumed, ref)
    assert not [p for p in tmp_path.rglob(".tmp-*")]


def test_dask_local_cluster_equals_in_process(reference, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    ref, _ = reference
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        result = tg.sweep(BASE, out=tmp_path / "dask", executor=client, **OPTIONS, **GRID)
    _assert_same(result, ref)


def test_single_particle_reference_closed_form():
    """PHYSICS.md V5: completely inelastic ball, open plate: take-off arcsin(1/Gamma), flights."""
    from taichi_grains.laws import ConstantRestitution

    expected = {1.5: (41.810, 0.56758), 2.5: (23.578, 0.85731), 5.5: (10.476, 1.85149),
                8.5: (6.756, 2.82909), 11.8: (4.861, 3.86360)}
    for gamma, (phase_deg, flight_T) in expected.items():
        assert math.degrees(takeoff_phase(gamma)) == pytest.approx(phase_deg, abs=1e-3)
        orbit = orbit_period(70.0, gamma, law=ConstantRestitution(0.0), lid=False)
        assert orbit.period is not None
        assert orbit.takeoff_phases[0] == pytest.approx(math.degrees(math.asin(1 / gamma)),
                                                        abs=1e-6)
        assert orbit.flight_times[0] == pytest.approx(flight_T, abs=1e-5)


@pytest.mark.parametrize("scene", ["fig3_stability_diagram.py", "fig4_parameter_study.py"])
def test_scenes_quick(scene, tmp_path):
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, str(ROOT / "scenes" / scene), "--quick", "--out",
                          str(tmp_path)], check=False, capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert run.returncode == 0, run.stderr[-3000:]
    assert time.perf_counter() - t0 < 60
    pngs = list(tmp_path.glob("*.png"))
    assert len(pngs) == 1 and pngs[0].stat().st_size > 10_000
    tables = list(tmp_path.glob("*.csv"))
    assert tables
    for csv_path in tables:
        result = SweepResult.load(csv_path)
        assert result.complete and all(r["status"] == 0 for r in result.rows)
