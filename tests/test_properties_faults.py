"""Faults (issue 24): a write that fails in the middle of a stream, and kill -9 at random points
of ``simulate --out``, a sweep and an adaptive sweep.

After a kill, nothing finished is lost (the frames flushed, the sweep rows written) and the
run restarted with the same arguments gives results bit for bit those of an uninterrupted
run. The default suite has one kill of ``simulate --out`` (by chunk); the search (dozens of
kills, by time and by chunk) is behind ``-m validation``. Every engine run here shares one
geometry (``FAULT_CONFIG``; the sweeps share ``SWEEP_BASE``), so each process prepares one
engine.
"""

from __future__ import annotations

import errno
import json
import math
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import D

import taichi_grains as tg
from taichi_grains.errors import ConfigError
from taichi_grains.io import hdf5
from taichi_grains.simulation import to_file

ROOT = Path(__file__).resolve().parents[1]
# 2241 frames: three engine chunks of at most 1024 frames.
FAULT_CONFIG = dict(n_particles=20, width=20 * D, height=10 * D, gamma=20.0, frequency=70.0,
                    frames_per_cycle=400, duration=0.08, seed=3)
FAULT_FLAGS = ["--n-particles", "20", "--width", str(20 * D), "--height", str(10 * D),
               "--gamma", "20", "--frequency", "70", "--frames-per-cycle", "400",
               "--duration", "0.08", "--seed", "3"]
TIMINGS = {"setup_seconds", "first_launch_seconds", "run_seconds"}


def fault_config():
    return tg.SimulationConfig(**FAULT_CONFIG)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted streamed run every other is compared with."""
    path = tmp_path_factory.mktemp("ref") / "ref.h5"
    to_file.simulate_to_file(fault_config(), path, progress=False)
    return tg.Trajectory.load(path)


def assert_prefix(traj, ref, k=None):
    """``traj`` holds the first ``k`` (default: all its) frames of ``ref``, bit for bit."""
    k = traj.n_frames if k is None else k
    assert traj.config == ref.config
    for name in ("time", "position", "velocity", "container_z"):
        assert np.array_equal(getattr(traj, name)[:k], getattr(ref, name)[:k]), name


def assert_same_run(traj, ref):
    assert traj.n_frames == ref.n_frames and traj.metadata["complete"] is True
    assert_prefix(traj, ref)
    assert np.array_equal(traj.final_position, ref.final_position)
    assert np.array_equal(traj.final_velocity, ref.final_velocity)
    strip = lambda m: {k: v for k, v in m.items() if k not in TIMINGS}  # noqa: E731
    assert strip(traj.metadata) == strip(ref.metadata)


# ----------------------------------------------------------------------------- a failing write
@pytest.mark.parametrize("k", [1, 2, 3])
def test_a_write_failing_at_the_kth_chunk_keeps_every_chunk_before(tmp_path, monkeypatch,
                                                                   reference, k):
    """The disk fills while chunk k is written (after part of it went in): the file keeps the
    chunks before it, readable and marked partial, and the error says how many and where."""
    append = hdf5.TrajectoryWriter.append
    calls = []

    def failing(self, position, *args, **kwargs):
        calls.append(len(position))
        if len(calls) == k:
            dset = self._file["position"]  # half a chunk in, as a real full disk might
            dset.resize(self.n_frames + len(position), axis=0)
            raise OSError(errno.ENOSPC, "No space left on device")
        return append(self, position, *args, **kwargs)

    monkeypatch.setattr(hdf5.TrajectoryWriter, "append", failing)
    path = tmp_path / "run.h5"
    with pytest.raises(OSError) as err:
        to_file.simulate_to_file(fault_config(), path, progress=False)
    kept = sum(calls[:k - 1])
    assert err.value.errno == errno.ENOSPC and err.value.n_frames == kept
    message = str(err.value)
    assert "No space left on device" in message
    if kept:
        assert f"kept the {kept} frames written before in {path}" in message
    else:
        assert f"no frame was written to {path}" in message
    traj = tg.Trajectory.load(path)
    assert traj.n_frames == kept and traj.metadata["complete"] is False
    assert traj.metadata["status"] == tg.io.format.STATUS_FAILED
    assert_prefix(traj, reference)


# ----------------------------------------------------------------------------- kill -9
# The child slows down after each chunk it writes (0.4 s; results unchanged), so that kills by
# time and by chunk land inside the run and not only before or after it.
CHILD = textwrap.dedent("""
    import sys, time
    from taichi_grains.io import hdf5
    append = hdf5.TrajectoryWriter.append
    def slow(self, *a, **k):
        append(self, *a, **k)
        time.sleep(0.4)
    hdf5.TrajectoryWriter.append = slow
    from taichi_grains.cli import main
    sys.exit(main(sys.argv[1:]))
""")


def spawn(code, *args):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, "-c", code, *map(str, args)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def kill_when(proc, ready, delay: float, timeout: float = 120.0) -> bool:
    """SIGKILL ``proc`` ``delay`` s after ``ready()`` holds (or when it has exited); returns
    whether it was still running when killed."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None and not ready():
        assert time.monotonic() < deadline, "the child never got ready"
        time.sleep(0.02)
    time.sleep(delay)
    alive = proc.poll() is None
    if alive:
        proc.send_signal(signal.SIGKILL)
    proc.wait()
    return alive


def frames_in(path) -> int:
    try:
        return tg.io.files.file_info(path)["n_frames"]
    except ConfigError:
        return 0


def kill_simulate_once(tmp_path, reference, rng, mode: str) -> dict:
    """One kill of ``simulate --out``; then the file, and a rerun of the same command."""
    out = tmp_path / "run.h5"
    if out.exists():
        out.unlink()
    proc = spawn(CHILD, "simulate", *FAULT_FLAGS, "--no-progress", "--out", out)
    if mode == "time":  # anywhere from the start of the process to past the end of the run
        alive = kill_when(proc, lambda: True, rng.uniform(0.0, 8.0))
    else:  # just after chunk c is flushed, or up to 0.45 s later (inside the next one)
        c = rng.choice([1, 2])
        alive = kill_when(proc, lambda: frames_in(out) >= min(c * 1024, 2241),
                          rng.uniform(0.0, 0.45))
    result = {"killed": alive, "frames": 0, "unreadable": None}
    if out.exists():
        try:
            partial = tg.Trajectory.load(out)
        except ConfigError as err:  # e.g. killed before h5py wrote the first flush
            result["unreadable"] = str(err)
        else:
            result["frames"] = partial.n_frames
            assert_prefix(partial, reference)  # nothing flushed is lost or changed
            if partial.n_frames < reference.n_frames:
                assert partial.metadata["complete"] is False
    # Restart: the same command, to the end; bit for bit the uninterrupted run.
    to_file.simulate_to_file(fault_config(), out, progress=False)
    assert_same_run(tg.Trajectory.load(out), reference)
    return result


def test_kill_9_of_simulate_out_after_a_chunk_loses_nothing(tmp_path, reference):
    result = kill_simulate_once(tmp_path, reference, random.Random(1), "chunk")
    assert result["killed"] and result["frames"] >= 1024 and result["unreadable"] is None


@pytest.mark.validation
def test_kill_9_of_simulate_out_at_random_points(tmp_path, reference):
    rng = random.Random(24)
    results = [kill_simulate_once(tmp_path, reference, rng, mode)
               for mode in ["time"] * 8 + ["chunk"] * 8]
    print("simulate kills:", results)
    assert sum(r["killed"] for r in results) >= 12
    # Killed after a flush, the file always reads back.
    assert all(r["unreadable"] is None for r in results[8:]), results


# ----------------------------------------------------------------------------- sweeps
SWEEP_BASE = dict(n_particles=30, width=30 * D, duration=0.3, seed=2)
SWEEP_ARGS = dict(batch_size=1, transient=0.1, height_stride=25)
SWEEP_GRID = {"gamma": [10.0, 20.0], "frequency": [50.0, 70.0]}
ADAPTIVE_ARGS = dict(lo=10.0, hi=30.0, resolution=10.0, coarse_step=10.0, flicker_seeds=(),
                     frequency=[50.0], batch_size=1, transient=0.1)
SWEEP_CHILD = textwrap.dedent("""
    import sys, time
    import taichi_grains as tg
    from taichi_grains.studies import table
    kind, out, base, options = sys.argv[1], sys.argv[2], eval(sys.argv[3]), eval(sys.argv[4])
    write = table.write_tables
    def slow(*a, **k):  # a row is written, then a pause: kills land between points too
        write(*a, **k)
        time.sleep(0.3)
    table.write_tables = slow
    run = tg.sweep if kind == "sweep" else tg.adaptive_sweep
    run(tg.SimulationConfig(**base), out=out, progress=False, **options)
""")


def run_sweep(kind, out):
    if kind == "sweep":
        return tg.sweep(tg.SimulationConfig(**SWEEP_BASE), out=out, progress=False,
                        **SWEEP_ARGS, **SWEEP_GRID)
    return tg.adaptive_sweep(tg.SimulationConfig(**SWEEP_BASE), out, progress=False,
                             **ADAPTIVE_ARGS)


def physics(rows):
    from taichi_grains.sweep import TIMING_COLUMNS

    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def same_rows(a, b) -> bool:
    def eq(x, y):
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x)
                          and math.isnan(y))

    return len(a) == len(b) and all(x.keys() == y.keys() and all(eq(x[k], y[k]) for k in x)
                                    for x, y in zip(a, b))


def kill_sweep_once(tmp_path, ref, kind, rng, mode, trial) -> dict:
    from taichi_grains.sweep import SweepResult

    out = tmp_path / f"{kind}{trial}"
    options = {**SWEEP_ARGS, **SWEEP_GRID} if kind == "sweep" else ADAPTIVE_ARGS
    proc = spawn(SWEEP_CHILD, kind, out, repr(SWEEP_BASE), repr(options))

    def rows():
        try:
            return len(SweepResult.load(out).rows)
        except ConfigError:
            return 0

    if mode == "time":
        alive = kill_when(proc, lambda: True, rng.uniform(0.0, 10.0))
    else:
        c = rng.choice([1, 2])
        alive = kill_when(proc, lambda: rows() >= c, rng.uniform(0.0, 0.6))
    kept = []
    if Path(f"{out}.npz").exists() or Path(f"{out}.csv").exists():
        kept = SweepResult.load(out).rows
    resumed = run_sweep(kind, out)
    assert resumed.complete
    # Rows finished before the kill are kept as they were (timings included), and the whole
    # table and every series equal the uninterrupted sweep's.
    assert resumed.rows[:len(kept)] == kept
    assert same_rows(physics(resumed.rows), physics(ref.rows))
    for r in ref.rows:
        a, b = resumed.series(r["index"]), ref.series(r["index"])
        assert a.keys() == b.keys()
        for k in a:  # bit for bit, NaN where NaN
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"point {r['index']}: {k}")
    assert not list(tmp_path.rglob(f"{kind}{trial}*/.tmp-*"))
    return {"killed": alive, "rows_kept": len(kept), "of": len(ref.rows)}


@pytest.mark.validation
@pytest.mark.parametrize("kind", ["sweep", "adaptive"])
def test_kill_9_of_a_sweep_at_random_points(tmp_path, kind):
    ref = run_sweep(kind, tmp_path / "ref")
    rng = random.Random(7)
    results = [kill_sweep_once(tmp_path, ref, kind, rng, mode, trial)
               for trial, mode in enumerate(["time"] * 5 + ["chunk"] * 5)]
    print(f"{kind} kills:", results)
    assert sum(r["killed"] for r in results) >= 6
    assert any(0 < r["rows_kept"] < r["of"] for r in results)


# ----------------------------------------------------------------------------- restart states
def _damages():
    from hypothesis import strategies as st

    keys = st.sampled_from(["step", "flight_x", "flight_z", "flight_vz", "jump", "x_order",
                            "pair_p", "pair_q", "origin_step", "frame_v", "speed2", "travel",
                            "jump_max", "built"])
    how = st.sampled_from(["delete", "none", "text", "nan", "shorter", "longer", "out_of_range",
                           "negative", "duplicate", "float", "bool"])
    return st.tuples(keys, how)


def damage(cp: dict, key: str, how: str):
    """A copy of ``cp`` with ``key`` damaged ``how``; None where that damage would leave it a
    valid checkpoint (or does not apply)."""
    cp = {k: (list(v) if isinstance(v, list) else v) for k, v in cp.items()}
    value = cp[key]
    if how == "delete":
        if key == "built":
            return None  # optional
        del cp[key]
    elif how in ("none", "text"):
        cp[key] = None if how == "none" else "x"
    elif not isinstance(value, list):  # step, origin_step (ints), built (a bool), scalars
        new = {"nan": math.nan, "negative": -1, "float": 1.5, "longer": [1, 2],
               "bool": True}.get(how)
        if new is None or (key == "built" and how == "bool"):
            return None
        if key in ("speed2", "travel", "jump_max") and how in ("float", "bool"):
            return None  # a valid number there
        cp[key] = new
    elif not value or how == "bool":
        return None
    elif how == "shorter":  # a wrong length (pair_p and pair_q: lengths that differ)
        cp[key] = value[:-1]
    elif how == "longer":
        cp[key] = value + value[:1]
    elif how == "nan":
        cp[key] = [math.nan, *value[1:]]
    elif how == "float":
        if key in ("flight_x", "flight_z", "flight_vz", "jump", "frame_v"):
            return None  # 0.5 is a valid value there
        cp[key] = [0.5, *value[1:]]
    elif key not in ("x_order", "pair_p", "pair_q"):
        return None
    elif how == "duplicate":
        if key == "x_order":
            cp[key] = [value[-1], *value[1:]]  # one particle twice, one missing
        else:
            cp["pair_p"][0] = cp["pair_q"][0]  # a particle paired with itself
    else:  # out of range, negative
        cp[key] = [len(cp["x_order"]) if how == "out_of_range" else -1, *value[1:]]
    return cp


def test_damaged_restart_states_are_refused_before_the_engine(reference):
    """A restart state (the checkpoint of a saved run) damaged in each key and way: refused
    with a ConfigError naming the checkpoint, never a crash or a silently different run."""
    from hypothesis import given, settings

    from taichi_grains.simulation.placement import start_step

    start = tg.InitialState.from_trajectory(reference)
    config = fault_config()
    assert start.checkpoint and start_step(config, start) > 0  # the real one passes

    @settings(max_examples=60)
    @given(damage_=_damages())
    def search(damage_):
        cp = damage(start.checkpoint, *damage_)
        if cp is None:
            return
        state = tg.InitialState(start.position, start.velocity, time=start.time, checkpoint=cp)
        with pytest.raises(ConfigError, match="InitialState.checkpoint"):
            tg.simulate(config.replace(duration=0.01), initial_state=state)

    search()


# ----------------------------------------------------------------------------- the whole paper
PAPER_PARTS = ("--quick", "--only", "fig3", "fig6")


def run_paper(out, *, wait=True):
    cmd = [sys.executable, str(ROOT / "scenes" / "paper.py"), *PAPER_PARTS, "--out-dir", str(out)]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    if wait:
        return subprocess.run(cmd, env=env, check=True, capture_output=True, text=True,
                              timeout=1200)
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def paper_tables(out) -> dict:
    from taichi_grains.sweep import SweepResult

    return {p.stem: SweepResult.load(p.with_suffix("")) for p in sorted(Path(out).glob("*.csv"))}


@pytest.mark.validation
def test_kill_9_of_the_whole_paper_at_random_points(tmp_path):
    """``scenes/paper.py`` (its quick Fig. 3 sweep and Fig. 6) killed at random times and run
    again: every sweep table ends bit for bit that of an uninterrupted run, and the rerun
    skips what was finished before the kill."""
    ref_dir = tmp_path / "ref"
    run_paper(ref_dir)
    ref = paper_tables(ref_dir)
    assert ref
    rng = random.Random(11)
    killed = 0
    for trial in range(4):
        out = tmp_path / f"trial{trial}"
        killed += kill_when(run_paper(out, wait=False), lambda: True, rng.uniform(2.0, 15.0))
        again = run_paper(out)
        tables = paper_tables(out)
        assert tables.keys() == ref.keys()
        for name, table in tables.items():
            # (an adaptive table is never "complete": it runs a part of its grid on purpose)
            assert same_rows(physics(table.rows), physics(ref[name].rows)), (trial, name)
            for r in ref[name].rows:
                a, b = table.series(r["index"]), ref[name].series(r["index"])
                for k in b:
                    np.testing.assert_array_equal(a[k], b[k], err_msg=f"{name} {r['index']}")
        progress = json.loads(next(Path(out).glob("paper_progress*.json")).read_text())
        assert progress, again.stdout[-2000:]
        assert not list(Path(out).rglob(".tmp-*"))
    assert killed >= 2
