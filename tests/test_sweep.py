"""Sweeps: tables, resume after a kill, refused config changes, executors (Dask), scenes.

All engine sweeps here share one kernel shape (B = 2 systems, N = 60, 40 d wide, 0.3 s, so
chunk = 1024 frames): one compile for the whole file.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import filelock
import numpy as np
import pytest
from taichi_grains.sweep import SWEEP_KIND, TIMING_COLUMNS, SweepResult

import taichi_grains as tg
from taichi_grains.reference import orbit_period, takeoff_phase

# The module (``tg.sweep`` and ``taichi_grains.sweep`` as an attribute are the function).
sweep_module = importlib.import_module("taichi_grains.sweep")
from taichi_grains import jsonutil  # noqa: E402
from taichi_grains.studies import batches as batch_module  # noqa: E402
from taichi_grains.studies import table as table_module  # noqa: E402
from taichi_grains.studies import table_format  # noqa: E402
from taichi_grains.studies import values as value_module  # noqa: E402
from taichi_grains.studies.values import column_value  # noqa: E402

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
        # Kink columns (analysis.detect_kinks on the steady state): a short hot gas has no
        # f_d/3 component, so no kinks may be reported.
        for key in ("kink_has_period", "kink_mean_count", "kink_fraction", "kink_fronts",
                    "kink_traveling", "kink_speed"):
            assert key in r
        if not r["kink_has_period"]:
            assert r["kink_fronts"] == 0 and not r["kink_mean_count"] > 0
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
    again = tg.sweep(BASE, out=result.path, **OPTIONS, **GRID)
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
                # The .csv is written after the .npz (each fsynced): kill once both hold the
                # row, in the child's pause, not while the .csv is written (that would leave
                # its fresh .tmp-*.csv, which only a stale-file sweep removes).
                csv = tmp_path / "killed.csv"
                if rows and csv.exists() and table_module.csv_rows(str(csv)) >= len(rows):
                    break
            time.sleep(0.1)
        assert rows, proc.stderr.read().decode()[-2000:] if proc.poll() is not None else "timeout"
        # Two processes, one out: the second sweep fails at once (the first holds the lock).
        with pytest.raises(tg.ConfigError, match=r"another sweep is running.*killed\.lock"):
            tg.sweep(BASE, out=out, **OPTIONS, **GRID)
        assert proc.poll() is None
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
    """docs/validation.md V5: completely inelastic ball, open plate: take-off arcsin(1/Gamma),
    flights."""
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


# The two scenes on their fixed grids (no --adaptive): validation, as the same scripts run with
# --adaptive (what scenes/paper.py runs) in tests/test_scenes.py, and the grid sweep and its
# figure are tested above and in tests/test_render.py.
@pytest.mark.validation
@pytest.mark.parametrize("scene", ["fig3_stability_diagram.py", "fig4_parameter_study.py"])
def test_scenes_quick(scene, tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "scenes" / scene), "--quick", "--out",
                          str(tmp_path)], check=False, capture_output=True, text=True, timeout=600,
                         env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert run.returncode == 0, run.stderr[-3000:]
    pngs = list(tmp_path.glob("*.png"))
    assert len(pngs) == 1 and pngs[0].stat().st_size > 10_000
    tables = list(tmp_path.glob("*.csv"))
    assert tables
    for csv_path in tables:
        result = SweepResult.load(csv_path)
        assert result.complete and all(r["status"] == 0 for r in result.rows)


# ----------------------------------------------------------------------------- issue 13
def _strict_loads(text):
    """json.loads that refuses the non-standard NaN / Infinity tokens."""
    def refuse(token):
        raise ValueError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=refuse)


FAKE_GRID = {"gamma": [10.0, 20.0], "friction": [None, tg.CoulombFriction(mu=0.4, beta0=0.2)]}
FAKE_OPTIONS = {"transient": 0.1, "criterion": {"max_period": 4}, "height_stride": None,
                "n_compartments": 50}


def _fake_table(stem, rows_done=(0, 1, 2, 3), grid=FAKE_GRID):
    """Write a sweep table and its point files with made-up results (no engine)."""
    meta = json.loads(jsonutil.dumps(table_module.table_meta(BASE, grid, FAKE_OPTIONS)))
    rows = []
    for i in rows_done:
        values = value_module.point_values(grid, i)
        row = {"index": i}
        row.update({k: column_value(v) for k, v in values.items()})
        row.update(status=0, message="", period=1, T_mean=math.nan if i == 0 else 0.5 * i,
                   T_std=math.inf, wall_seconds=1.0)
        rows.append(row)
        table_module.write_series(stem, i, BASE.replace(**values),
                                   {"zcm": np.arange(5.0) + i, "T_rescaled": np.full(5, np.nan)})
    table_module.write_tables(stem, meta, table_module.meta_hash(meta), rows)
    return rows


def test_tables_are_strict_json_and_nan_reads_back(tmp_path):
    stem = str(tmp_path / "fake")
    _fake_table(stem)
    with np.load(stem + ".npz") as data:
        assert str(data["kind"]) == SWEEP_KIND
        rows = _strict_loads(str(data["rows_json"]))
        _strict_loads(str(data["meta_json"]))
        _strict_loads(str(data["base_config_json"]))
    assert rows[0]["T_mean"] is None and rows[1]["T_mean"] == 0.5 and rows[0]["T_std"] is None
    header = [line for line in Path(stem + ".csv").read_text().splitlines()
              if line.startswith("# ")][1:]
    assert [line.split(":")[0] for line in header] == ["# base_config", "# grid", "# options",
                                                        "# engine_revision", "# types"]
    for line in header:
        _strict_loads(line.split(": ", 1)[1])
    result = SweepResult.load(stem)
    t_mean = result.column("T_mean")
    assert t_mean.dtype == np.float64 and math.isnan(t_mean[0]) and t_mean[1] == 0.5
    assert np.all(np.isnan(result.column("T_std")))  # inf is stored as null, read as NaN


def test_non_finite_criterion_is_refused(tmp_path):
    with pytest.raises(tg.ConfigError, match="criterion.*strict JSON"):
        tg.sweep(BASE, out=tmp_path / "x", criterion={"min_snr": math.inf}, transient=0.1,
                 gamma=[10.0])
    assert not (tmp_path / "x.npz").exists()


def test_friction_grid_values_round_trip_through_the_table(tmp_path):
    friction = tg.CoulombFriction(mu=0.4, beta0=0.2)
    encoded = json.loads(json.dumps(value_module.encode_value(friction)))
    assert value_module.decode_value(encoded) == friction
    assert column_value(friction) == "coulomb mu=0.4 beta0=0.2"
    stem = str(tmp_path / "rough")
    _fake_table(stem)
    result = SweepResult.load(stem)
    assert result.grid["friction"] == [None, friction]
    assert [r["friction"] for r in result.rows] == ["", "coulomb mu=0.4 beta0=0.2"] * 2
    assert result.config(3) == BASE.replace(gamma=20.0, friction=friction)
    assert result.config(3).friction == friction and result.config(2).friction is None
    np.testing.assert_array_equal(result.series(3)["zcm"], np.arange(5.0) + 3)


def test_series_refuses_a_point_file_of_another_grid(tmp_path):
    stem = str(tmp_path / "mixed")
    _fake_table(stem, rows_done=(0, 1))
    result = SweepResult.load(stem)
    np.testing.assert_array_equal(result.series(1)["zcm"], np.arange(5.0) + 1)
    # Another grid wrote its own point 1 into the same .points folder.
    table_module.write_series(stem, 1, BASE.replace(gamma=35.0),
                               {"zcm": np.zeros(5), "T_rescaled": np.zeros(5)})
    with pytest.raises(tg.ConfigError, match=r"mixed\.points.*000001\.npz.*different config"
                                             r".*gamma: 35\.0 -> 10\.0.*new out"):
        result.series(1)
    with pytest.raises(tg.ConfigError, match="no series for point 3"):
        result.series(3)
    with pytest.raises(tg.ConfigError, match="point index 4 is invalid"):
        result.series(4)


def test_load_names_the_file_and_what_was_expected(tmp_path):
    expected = r"expected a sweep table written by tg\.sweep"
    text = tmp_path / "notes.npz"
    text.write_text("gamma,period\n10,1\n")
    with pytest.raises(tg.ConfigError, match=r"notes\.npz is not an \.npz \(zip\) file.*"
                                             + expected):
        SweepResult.load(text)
    config = tg.SimulationConfig(n_particles=2, duration=0.01)
    n = config.n_frames
    traj = tg.Trajectory(np.arange(n) * config.frame_interval, np.zeros((n, 2, 2)),
                         np.zeros((n, 2, 2)), np.zeros(n), config)
    traj.save(tmp_path / "run.npz")
    with pytest.raises(tg.ConfigError, match=r"run\.npz is a trajectory file .*"
                                             r"taichi_grains\.trajectory.*Trajectory\.load"):
        SweepResult.load(tmp_path / "run.npz")
    np.savez(tmp_path / "foreign.npz", x=np.arange(3))
    with pytest.raises(tg.ConfigError, match=r"foreign\.npz has no kind tag.*" + expected):
        SweepResult.load(tmp_path / "foreign.npz")
    np.savez(tmp_path / "other.npz", kind=np.array("someone.else"))
    with pytest.raises(tg.ConfigError, match=r"other\.npz has kind 'someone\.else'"):
        SweepResult.load(tmp_path / "other")
    stem = str(tmp_path / "cut")
    _fake_table(stem)
    data = Path(stem + ".npz").read_bytes()
    Path(stem + ".npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(tg.ConfigError, match=r"cut\.npz cannot be read as a sweep table.*"
                                             r"truncated"):
        SweepResult.load(stem + ".csv")
    with pytest.raises(tg.ConfigError, match=r"missing\.npz: no such file.*" + expected) as err:
        SweepResult.load(tmp_path / "missing")
    assert isinstance(err.value, FileNotFoundError)
    # A sweep into an out that holds a foreign file refuses to touch it.
    with pytest.raises(tg.ConfigError, match=r"cannot resume.*run\.npz is a trajectory file"):
        tg.sweep(BASE, out=tmp_path / "run", transient=0.1, gamma=[10.0])


def test_old_tables_without_kind_tag_still_load(tmp_path):
    stem = str(tmp_path / "old")
    _fake_table(stem, rows_done=(0,))
    with np.load(stem + ".npz") as data:
        arrays = {k: data[k] for k in data.files if k != "kind"}
    rows = json.loads(str(arrays["rows_json"]))
    rows[0]["T_mean"] = math.nan
    arrays["rows_json"] = np.array(json.dumps(rows))  # version 1 wrote bare NaN
    assert "NaN" in str(arrays["rows_json"])
    arrays["format_version"] = np.array(1)
    np.savez(stem + ".npz", **arrays)
    result = SweepResult.load(stem)
    assert len(result.rows) == 1 and math.isnan(result.rows[0]["T_mean"])


def test_second_sweep_into_the_same_out_fails_at_once(tmp_path):
    out = tmp_path / "busy"
    with filelock.FileLock(str(out) + ".lock", timeout=0):
        with pytest.raises(tg.ConfigError, match=r"another sweep is running into .*busy\.npz"
                                                 r".*busy\.lock.*Wait for it.*another out"):
            tg.sweep(BASE, out=out, **OPTIONS, **GRID)
    assert not (tmp_path / "busy.npz").exists()


def test_resume_cleans_stale_temporaries_and_releases_the_lock(reference):
    result, _ = reference
    folder = Path(result.path).parent
    points = Path(result.path + ".points")
    old = time.time() - 2 * table_format.STALE_TMP_SECONDS
    ours = points / ".tmp-killed.npz"          # fresh, but in our points folder: ours
    stale = [folder / ".tmp-stale.npz", folder / ".tmp-stale.csv"]
    fresh = folder / ".tmp-fresh.npz"          # maybe another writer's, in progress
    other = folder / ".tmp-stale.png"          # not a sweep's kind of file
    for p in [ours, *stale, fresh, other]:
        p.write_bytes(b"half")
    for p in [*stale, other]:
        os.utime(p, (old, old))
    try:
        again = tg.sweep(BASE, out=result.path, **OPTIONS, **GRID)
        assert again.rows == result.rows
        assert not ours.exists() and not any(p.exists() for p in stale)
        assert fresh.exists() and other.exists()
    finally:
        for p in (fresh, other):
            p.unlink(missing_ok=True)
    # The lock is released when the sweep returns.
    with filelock.FileLock(result.path + ".lock", timeout=0):
        pass


def test_grids_accept_array_likes_and_numpy_numbers(reference, capsys):
    result, _ = reference
    # NumPy arrays and tuples are the same grid as the lists: the finished sweep resumes, and
    # progress=True draws one tqdm bar on stderr.
    again = tg.sweep(BASE, out=result.path, **OPTIONS, progress=True,
                     gamma=np.arange(10.0, 30.0, 10.0), frequency=(np.float64(50), 70.0))
    assert again.rows == result.rows
    assert re.search(r"sweep: 100%.*4/4 \[", capsys.readouterr().err)
    checked = value_module.check_grid(BASE, {"gamma": np.arange(10, 40, 2.5),
                                              "n_particles": np.array([10, 20]),
                                              "seed": range(3),
                                              "frames_per_cycle": (np.int32(40),)})
    assert checked["gamma"][:3] == [10.0, 12.5, 15.0] and len(checked["gamma"]) == 12
    assert all(type(v) is float for v in checked["gamma"])
    assert checked["n_particles"] == [10, 20] and all(type(v) is int
                                                      for v in checked["n_particles"])
    assert checked["seed"] == [0, 1, 2] and checked["frames_per_cycle"] == [40]
    assert BASE.replace(n_particles=checked["n_particles"][0]).n_particles == 10
    with pytest.raises(tg.ConfigError, match=r"grid gamma has shape \(2, 2\).*1-D"):
        value_module.check_grid(BASE, {"gamma": np.array([[10.0, 20.0], [30.0, 40.0]])})
    with pytest.raises(tg.ConfigError, match=r"grid restitution='dry' is invalid.*list"):
        value_module.check_grid(BASE, {"restitution": "dry"})
    with pytest.raises(tg.ConfigError, match="list of values"):
        value_module.check_grid(BASE, {"gamma": np.float64(10.0)})


# ----------------------------------------------------------------------------- CSV alone
def _typed_rows():
    """Rows with every column type the CSV must keep: int, float, NaN, inf (NaN in the .npz
    too), bool, text, numeric-looking text, NumPy scalars and a None grid value ("")."""
    grid = {"gamma": [10.0, 20.0], "rest_velocity": [None, 0.01]}
    meta = json.loads(jsonutil.dumps(table_module.table_meta(BASE, grid, FAKE_OPTIONS)))
    rows = []
    for i in range(4):
        values = value_module.point_values(grid, i)
        row = {"index": i}
        row.update({k: column_value(v) for k, v in values.items()})
        row.update(status=0, message="" if i else "a, \"quoted\" message", period=2 + i % 2,
                   passing=str(2 + i % 2), label="007", steps=np.int64(10 * i),
                   T_mean=np.float64(0.5) if i else math.nan, T_std=math.inf,
                   fd3_passed=bool(i % 2), mixed=1 if i % 2 else 2.5, wall_seconds=1.0)
        rows.append(row)
    return meta, rows


def _same_rows(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert list(x) == list(y)
        for k in x:
            assert type(x[k]) is type(y[k]), (k, x[k], y[k])
            assert x[k] == y[k] or (isinstance(x[k], float) and math.isnan(x[k])
                                    and math.isnan(y[k])), (k, x[k], y[k])


def test_csv_alone_keeps_every_column_type(tmp_path):
    meta, rows = _typed_rows()
    stem = str(tmp_path / "typed")
    table_module.write_tables(stem, meta, table_module.meta_hash(meta), rows)
    text = Path(stem + ".csv").read_text()
    body = "".join(line for line in text.splitlines(True) if not line.startswith("#"))
    assert "np." not in body and "inf" not in body
    only = tmp_path / "only"
    only.mkdir()
    (only / "typed.csv").write_text(text)
    npz, csv_alone = SweepResult.load(stem), SweepResult.load(only / "typed")
    _same_rows(csv_alone.rows, npz.rows)
    assert csv_alone.grid == npz.grid and csv_alone.options == npz.options
    got = csv_alone.rows
    assert [r["rest_velocity"] for r in got] == ["", 0.01, "", 0.01]
    assert [r["passing"] for r in got] == ["2", "3", "2", "3"] and got[0]["label"] == "007"
    assert got[0]["message"] == 'a, "quoted" message' and got[1]["message"] == ""
    assert [type(r["mixed"]) for r in got] == [float, int, float, int]
    assert math.isnan(got[0]["T_mean"]) and got[1]["T_mean"] == 0.5
    assert all(math.isnan(r["T_std"]) for r in got) and got[3]["steps"] == 30
    # An old CSV without the types line still loads, by inference (numeric-looking text
    # becomes numbers there; the .npz and the typed CSV keep it).
    lines = [line for line in text.splitlines(True) if not line.startswith("# types:")]
    (only / "typed.csv").write_text("".join(lines))
    assert SweepResult.load(only / "typed").rows[1]["passing"] == 3


@pytest.mark.parametrize("edit, pattern", [
    (lambda t: t.replace("format 2,", "format 9,", 1), r"only.*typed\.csv: sweep CSV format 9"
     r" is not supported"),
    (lambda t: t.replace("format 2,", "formt 2,", 1), r"typed\.csv, line 1: no format version"),
    (lambda t: t.replace("# grid: [", "# grid: [[", 1), r"typed\.csv, line 3: the header line"
     r" '# grid: .*cannot be read.*'# key: JSON'.*restore the file"),
    (lambda t: t.replace("# options:", "#options", 1), r"typed\.csv, line 4: the header line"),
    (lambda t: t.replace('"period": "int"', '"period": "complex"', 1), r"'# types:' header"
     r" line is invalid \(unknown types \['complex'\]"),
    (lambda t: t.replace('"period": "int", ', "", 1), r"'# types:' header line is invalid"
     r" \(columns \['period'\]"),
    (lambda t: t.replace("\n1,10.0,0.01,0,,3,", "\n1,10.0,0.01,0,,x,", 1), r"row 2, column"
     r" 'period': 'x' is not a int"),
])
def test_bad_csv_headers_name_the_file_the_problem_and_the_fix(tmp_path, edit, pattern):
    meta, rows = _typed_rows()
    stem = str(tmp_path / "typed")
    table_module.write_tables(stem, meta, table_module.meta_hash(meta), rows)
    only = tmp_path / "only"
    only.mkdir()
    text = Path(stem + ".csv").read_text()
    changed = edit(text)
    assert changed != text
    (only / "typed.csv").write_text(changed)
    with pytest.raises(tg.ConfigError, match=pattern):
        SweepResult.load(only / "typed")


class _CountingRunBatch:
    """A fake ``run_batch`` (period 1 everywhere) that counts its configs and can fail."""

    def __init__(self, fail_at=None):
        self.configs, self.calls, self.fail_at = [], 0, fail_at

    def __call__(self, configs, **_):
        self.calls += 1
        if self.fail_at == self.calls:
            raise RuntimeError("killed")
        configs = [c if isinstance(c, tg.SimulationConfig) else tg.SimulationConfig.from_dict(c)
                   for c in configs]
        self.configs += configs
        return [{"row": {"status": 0, "message": "", "period": 1, "passing": "1",
                         "T_mean": 0.1 * c.gamma}, "series": {"zcm": np.zeros(3)}}
                for c in configs]


def test_resume_from_the_csv_alone_keeps_its_rows(tmp_path, monkeypatch):
    # A table kept as its .csv (committed without the .npz): the restart resumes its rows
    # instead of emptying the CSV and rerunning every point.
    grid = {"gamma": [10.0, 20.0, 30.0], "frequency": [50.0, 70.0]}
    out = tmp_path / "kept"
    first = _CountingRunBatch(fail_at=3)
    monkeypatch.setattr(sweep_module, "run_batch", first)
    with pytest.raises(RuntimeError, match="killed"):
        tg.sweep(BASE, out=out, progress=False, transient=0.1, batch_size=2, **grid)
    kept = Path(str(out) + ".csv").read_text()
    os.remove(str(out) + ".npz")
    partial = SweepResult.load(str(out) + ".csv")
    assert len(partial.rows) == 4
    second = _CountingRunBatch()
    monkeypatch.setattr(sweep_module, "run_batch", second)
    result = tg.sweep(BASE, out=out, progress=False, transient=0.1, batch_size=2, **grid)
    assert len(second.configs) == 2 and result.complete
    _same_rows(result.rows[:4], partial.rows)
    assert Path(str(out) + ".npz").exists()
    assert Path(str(out) + ".csv").read_text().startswith(kept.splitlines()[0])
    # Never an empty table over a CSV that holds rows.
    meta, _ = table_module.read_table(str(out))
    with pytest.raises(tg.ConfigError, match=r"kept\.csv holds 6 finished rows.*erase them"):
        table_module.write_tables(str(out), meta, "x", [])


def test_adaptive_sweep_resumes_from_the_csv_alone(tmp_path):
    from test_adaptive import FIG3_LIKE, FakeRunner, _continued, _table_truth

    truth = _table_truth(FIG3_LIKE)
    reference, _ = _continued(tmp_path / "ref", truth)
    first = FakeRunner(truth, fail_at=5)
    with pytest.raises(RuntimeError, match="killed"):
        _continued(tmp_path / "k", truth, runner=first)
    os.remove(tmp_path / "k.npz")
    resumed, second = _continued(tmp_path / "k", truth)
    assert not set(first.runs) & set(second.runs)
    assert len(first.runs) + len(second.runs) == reference.n_runs
    _same_rows(resumed.rows, reference.rows)


@pytest.mark.parametrize("n, size", [(1, 16), (16, 16), (17, 16), (65, 16), (5, 2), (7, 3)])
def test_balanced_batches_are_few_ordered_and_even(n, size):
    batches = batch_module.balanced_batches(list(range(n)), size)
    assert [i for b in batches for i in b] == list(range(n))  # every point once, in order
    assert len(batches) == -(-n // size)  # as few batches as the size allows
    lengths = [len(b) for b in batches]
    assert max(lengths) <= size and max(lengths) - min(lengths) <= 1
    assert batch_module.balanced_batches([], size) == []


def test_default_batch_size_is_a_multiple_of_the_cores():
    cores = os.cpu_count() or 1
    assert batch_module.default_batch_size() == batch_module.BATCH_PER_CORE * cores
    assert batch_module.default_batch_size(executor=object()) == cores  # tasks for the workers
