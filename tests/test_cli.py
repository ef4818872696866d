"""The command line: flags from the config fields, --config, keeping what a stopped run made,
and the analyse / render subcommands."""

import argparse
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import D

import taichi_grains as tg
from taichi_grains import cli, driver
from taichi_grains import trajectory_io as tio
from taichi_grains.errors import ConfigError

LAW_FIELDS = ("restitution", "wall_restitution", "friction", "wall_friction")


def simulate_parser():
    return cli.simulate.add_command(argparse.ArgumentParser().add_subparsers())


def config_of(*args):
    args = cli.build_parser().parse_args(["simulate", "--out", "x.h5", *args])
    return cli.config_flags.config_from_args(args)


def run_cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "taichi_grains", *args], capture_output=True,
                          text=True, timeout=300, **kwargs)


def error_lines(text):
    return [ln for ln in text.splitlines() if ln.startswith("error:")]


# ----------------------------------------------------------------------------- flags, --config
def test_every_scalar_config_field_has_a_flag_with_its_default():
    p = simulate_parser()
    flags = {s: a for a in p._actions for s in a.option_strings}
    defaults = tg.SimulationConfig()
    for f in dataclasses.fields(tg.SimulationConfig):
        if f.name in LAW_FIELDS:
            continue
        flag = "--" + f.name.replace("_", "-")
        assert flag in flags, flag
        default = getattr(defaults, f.name)
        assert f"default: {'none' if default is None else default}" in flags[flag].help, flag
    assert config_of() == defaults
    assert config_of("--gravity", "0", "--gamma", "0", "--periodic-z") == defaults.replace(
        gravity=0.0, gamma=0.0, periodic_z=True)
    assert config_of("--e-t", "0.8") == config_of("--tangential-restitution", "0.8")
    assert config_of("--e-t", "0.8").tangential_restitution == 0.8
    assert config_of("--dt", "5e-6", "--rest-velocity", "none").dt == 5e-6
    assert config_of("--precision", "f32", "--n-sweeps", "2") == defaults.replace(
        precision="f32", n_sweeps=2)
    assert config_of("--law", "dry", "--kappa", "0.2").restitution == tg.DryRestitution(0.2)
    assert config_of("--mu", "0.4").friction == tg.CoulombFriction(0.4, 0.35)


def test_config_file_with_flags_that_override_it(tmp_path):
    base = tg.SimulationConfig(n_particles=30, width=40 * D, gamma=20.0, seed=4, dt=5e-6,
                               restitution=tg.DryRestitution(0.2),
                               friction=tg.CoulombFriction(0.3, 0.1))
    full = tmp_path / "full.json"
    full.write_text(json.dumps(base.to_dict()))
    assert config_of("--config", str(full)) == base
    assert config_of("--config", str(full), "--n-particles", "20", "--kappa", "0.3",
                     "--beta0", "0.2", "--dt", "none") == base.replace(
        n_particles=20, restitution=tg.DryRestitution(0.3),
        friction=tg.CoulombFriction(0.3, 0.2), dt=None)
    assert config_of("--config", str(full), "--law", "wet").restitution == tg.WetRestitution()
    assert config_of("--config", str(full), "--mu", "none").friction is None
    part = tmp_path / "part.json"
    part.write_text('{"gamma": 25.0, "seed": 9}')
    assert config_of("--config", str(part)) == tg.SimulationConfig(gamma=25.0, seed=9)
    # The config of a saved run.
    n = base.n_frames
    saved = tg.Trajectory(np.arange(n) * base.frame_interval, np.zeros((n, 30, 2)),
                          np.zeros((n, 30, 2)), np.zeros(n), base)
    saved.save(tmp_path / "run.h5")
    assert config_of("--config", str(tmp_path / "run.h5"), "--seed", "5") == base.replace(seed=5)
    with pytest.raises(ConfigError, match=r"--kappa \(dry law\) do not apply to the restitution"
                                          r" wet.*add --law dry"):
        config_of("--kappa", "0.2")


@pytest.mark.parametrize("content, message", [
    ("{not json", "cannot be read as JSON"),
    ('{"n_partcles": 3}', "['n_partcles'] are unknown"),
    ("[1, 2]", "holds a JSON list, not an object"),
    ('{"gamma": -1}', "SimulationConfig.gamma = -1"),
    (None, "no such file"),
])
def test_a_bad_config_file_is_one_error_line_naming_it(tmp_path, capsys, content, message):
    path = tmp_path / "config.json"
    if content is not None:
        path.write_text(content)
    assert cli.main(["simulate", "--config", str(path), "--out", str(tmp_path / "r.h5")]) == 2
    lines = error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and str(path) in lines[0] and message in lines[0], lines


# ----------------------------------------------------------------------------- stopped runs
@pytest.fixture
def fake_driver(monkeypatch):
    """A driver whose stream hands out synthetic chunks (frame 0, then 7 frames a chunk) and can
    stop: ``stop = "interrupt"`` raises KeyboardInterrupt, ``"status"`` ends with an engine
    error, both before chunk ``after``; ``"signal"`` sends SIGINT while chunk ``after`` is
    made."""
    state = {"stop": None, "after": 3}

    def stream(configs, on_chunk, *, initial_states=None, progress=None,
               record_dtype=np.float32, with_spin=False):
        c = configs[0]
        n = c.n_particles
        first, k, status = 0, 0, 0
        while first < c.n_frames:
            if k == state["after"] and state["stop"] == "interrupt":
                raise KeyboardInterrupt
            if k == state["after"] and state["stop"] == "status":
                status = 3
                break
            if k == state["after"] and state["stop"] == "signal":
                os.kill(os.getpid(), signal.SIGINT)  # as a Ctrl-C during the engine's chunk
            m = 1 if k == 0 else min(7, c.n_frames - first)
            pos = np.full((m, n, 2), first, record_dtype) + np.arange(m)[:, None, None]
            on_chunk(0, first, pos, -pos, *((None,) if with_spin else ()))
            first += m
            k += 1
        message = ("particle 0 moved more than 0.25 d in one step. The frames recorded before"
                   " are kept in error.trajectory.") if status else ""
        return [{"status": status, "message": message, "frames": first, "steps": 10 * first,
                 "counters": {}, "final_position": np.zeros((n, 2)),
                 "final_velocity": np.zeros((n, 2)), "final_angular_velocity": np.zeros(n)}]

    monkeypatch.setattr(driver, "init", lambda **kwargs: {})
    monkeypatch.setattr(driver, "stream", stream)
    monkeypatch.setattr(driver, "run_metadata", lambda c, info: {
        "status": info["status"], "message": info["message"], "steps": info["steps"]})
    return state


ARGS = ("--n-particles", "5", "--duration", "0.01", "--no-progress")  # 36 frames


def check_frames(traj, n_frames):
    assert traj.n_frames == n_frames
    assert np.array_equal(traj.position[:, 0, 0], np.arange(n_frames))
    assert traj.metadata["complete"] is False


@pytest.mark.parametrize("suffix", [".h5", ".npz"])
def test_ctrl_c_keeps_the_frames_made_and_exits_130(tmp_path, capsys, fake_driver, suffix):
    fake_driver["stop"] = "interrupt"
    out = str(tmp_path / ("run" + suffix))
    assert cli.main(["simulate", *ARGS, "--out", out]) == 130
    kept = out if suffix == ".h5" else out.replace(".npz", ".partial.npz")
    err = capsys.readouterr().err
    assert "interrupted" in err and kept in err
    traj = tg.Trajectory.load(kept)
    check_frames(traj, 1 + 7 + 7)
    assert traj.metadata["status"] == tio.STATUS_INTERRUPTED
    assert "KeyboardInterrupt" in traj.metadata["message"]


@pytest.mark.parametrize("suffix", [".h5", ".npz"])
def test_ctrl_c_stops_after_the_chunk_being_made_is_kept(tmp_path, capsys, fake_driver, suffix):
    """SIGINT is deferred to the next chunk boundary, so the chunk in progress is kept too (and
    the KeyboardInterrupt cannot land in a garbage-collection callback, which ignores it)."""
    fake_driver["stop"] = "signal"
    out = str(tmp_path / ("run" + suffix))
    assert cli.main(["simulate", *ARGS, "--out", out]) == 130
    kept = out if suffix == ".h5" else out.replace(".npz", ".partial.npz")
    traj = tg.Trajectory.load(kept)
    check_frames(traj, 1 + 7 + 7 + 7)
    assert traj.metadata["status"] == tio.STATUS_INTERRUPTED


@pytest.mark.parametrize("suffix", [".h5", ".npz"])
def test_a_simulation_error_keeps_the_frames_marked_partial_and_exits_1(tmp_path, capsys,
                                                                        fake_driver, suffix):
    fake_driver["stop"] = "status"
    out = str(tmp_path / ("run" + suffix))
    assert cli.main(["simulate", *ARGS, "--out", out]) == 1
    kept = out if suffix == ".h5" else out.replace(".npz", ".partial.npz")
    err = capsys.readouterr().err
    assert "0.25 d in one step" in err and kept in err and "error.trajectory" not in err
    traj = tg.Trajectory.load(kept)
    check_frames(traj, 15)
    assert traj.metadata["status"] == 3 and "0.25 d" in traj.metadata["message"]


def test_a_failed_write_of_a_streamed_run_keeps_the_frames_before(tmp_path, capsys, fake_driver,
                                                                  monkeypatch):
    append = tio.TrajectoryWriter.append
    calls = []

    def failing(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return append(self, *args, **kwargs)

    monkeypatch.setattr(tio.TrajectoryWriter, "append", failing)
    out = str(tmp_path / "run.h5")
    assert cli.main(["simulate", *ARGS, "--out", out]) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and f"kept the 8 frames written before in {out}" in err
    traj = tg.Trajectory.load(out)
    check_frames(traj, 8)
    assert traj.metadata["status"] == tio.STATUS_FAILED


def test_a_failed_npz_save_writes_the_run_to_the_temporary_folder(tmp_path, capsys, fake_driver,
                                                                  monkeypatch):
    out = str(tmp_path / "readonly" / "run.npz")
    from taichi_grains.io import npz

    save = npz.write

    def failing(traj, path):
        if os.fspath(path) == out:
            raise PermissionError(13, "Permission denied", out)
        return save(traj, path)

    monkeypatch.setattr(npz, "write", failing)
    spare = tmp_path / "spare"
    spare.mkdir()
    monkeypatch.setattr("tempfile.tempdir", str(spare))
    assert cli.main(["simulate", *ARGS, "--out", out]) == 1
    err = capsys.readouterr().err
    written = [str(p) for p in spare.iterdir()]
    assert len(written) == 1 and written[0] in err and "Permission denied" in err
    traj = tg.Trajectory.load(written[0])
    assert traj.n_frames == 36 and traj.metadata["complete"] is True


def test_ctrl_c_before_the_first_frame_leaves_an_existing_output_alone(tmp_path, capsys,
                                                                       fake_driver):
    fake_driver.update(stop="interrupt", after=0)
    out = tmp_path / "run.h5"
    out.write_bytes(b"an older run")
    assert cli.main(["simulate", *ARGS, "--out", str(out)]) == 130
    assert "unchanged" in capsys.readouterr().err
    assert out.read_bytes() == b"an older run"


def test_sigint_keeps_every_streamed_frame(tmp_path):
    """A real run, interrupted with SIGINT once it has written frames to disk."""
    out = tmp_path / "long.h5"
    proc = subprocess.Popen([sys.executable, "-m", "taichi_grains", "simulate", "--n-particles",
                             "20", "--duration", "600", "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = 0
    try:
        for _ in range(3000):  # a guard against a hung child, not a timing assertion
            if proc.poll() is not None:
                break
            try:
                seen = tio.file_info(out)["n_frames"]
            except ConfigError:
                seen = 0
            if seen > 1:  # frame 0 and at least one engine chunk
                break
            time.sleep(0.1)
        assert seen > 1 and proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and str(out) in stderr and "Traceback" not in stderr
    traj = tg.Trajectory.load(out)
    c = traj.config
    assert seen <= traj.n_frames < c.n_frames
    assert traj.metadata["complete"] is False
    assert traj.metadata["status"] == tio.STATUS_INTERRUPTED
    assert np.allclose(traj.time, np.arange(traj.n_frames) * c.frame_interval)
    assert np.all(np.isfinite(traj.position)) and np.all(np.isfinite(traj.velocity))
    assert np.all((traj.position[:, :, 1] >= traj.container_z[:, None])
                  & (traj.position[:, :, 1] <= traj.lid_z[:, None]))


# ----------------------------------------------------------------------------- analyse, render
@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli_run")
    out = folder / "run.h5"
    result = run_cli("simulate", "--n-particles", "50", "--law", "dry", "--duration", "0.3",
                     "--out", str(out), "--no-progress")
    assert result.returncode == 0, result.stderr
    assert f"wrote {out}" in result.stdout
    return out


def is_png(path):
    with open(path, "rb") as handle:
        return handle.read(8) == b"\x89PNG\r\n\x1a\n"


def test_simulate_streams_to_hdf5(small_run):
    info = tio.file_info(small_run)
    assert info["format"] == "hdf5" and info["complete"] is True
    assert info["n_frames"] == info["config"].n_frames == 1051
    assert isinstance(info["config"].restitution, tg.DryRestitution)


@pytest.mark.parametrize("fmt", ["h5", "npz"])
def test_analyse_prints_period_temperature_and_kinks_and_draws_the_spectrum(small_run, tmp_path,
                                                                            capsys, fmt):
    path = small_run
    if fmt == "npz":
        path = tmp_path / "run.npz"
        tg.Trajectory.load(small_run).save(path)
    spectrum = tmp_path / "spectrum.png"
    assert cli.main(["analyse", str(path), "--transient", "0.1", "--spectrum",
                     str(spectrum)]) == 0
    text = capsys.readouterr().out
    traj = tg.Trajectory.load(small_run)
    from taichi_grains import analysis

    expected_period = analysis.classify_trajectory(traj, transient=0.1).summary()
    tt = analysis.rescaled_temperature_of(traj)[analysis.steady_state_start(traj.time, 0.1):]
    assert "N = 50, 1051 frames" in text and "complete" in text
    assert expected_period in text
    assert f"mean {np.nanmean(tt):.4g}, sd {np.nanstd(tt):.4g}" in text
    assert "Kinks of the f_d/3" in text
    assert is_png(spectrum) and f"wrote {spectrum}" in text


def test_analyse_reads_only_the_frames_asked_for(small_run, capsys):
    assert cli.main(["analyse", str(small_run), "--frames", "200:900", "--transient", "0.1",
                     "--spectrum", str(small_run.with_suffix(".part.png"))]) == 0
    assert "N = 50, 700 frames" in capsys.readouterr().out


def test_render_draws_a_snapshot_and_a_time_space_plot(small_run, tmp_path, capsys):
    snap, ts = tmp_path / "snap.png", tmp_path / "ts.png"
    assert cli.main(["render", str(small_run), "--frame", "10", "--snapshot", str(snap),
                     "--time-space", str(ts)]) == 0
    text = capsys.readouterr().out
    assert is_png(snap) and is_png(ts) and f"wrote {snap}" in text and f"wrote {ts}" in text
    assert cli.main(["render", str(small_run)]) == 0  # default names next to the run
    for what in ("snapshot", "time_space"):
        assert is_png(small_run.with_name(f"run.{what}.png"))


def test_analyse_of_a_wrong_file_is_one_error_line(tmp_path, capsys):
    text = tmp_path / "notes.h5"
    text.write_text("not a run\n")
    assert cli.main(["analyse", str(text)]) == 2
    lines = error_lines(capsys.readouterr().err)
    assert len(lines) == 1 and str(text) in lines[0] and "is a text file" in lines[0]


def test_sweep_subcommand_runs_a_grid_from_flags_and_a_toml_file(tmp_path):
    """`sweep` builds the grid from --grid flags and a TOML file, writes the resumable table,
    and a rerun resumes it (no point runs twice)."""
    grid = tmp_path / "grid.toml"
    grid.write_text("gamma = [10.0, 20.0]\n")
    out = str(tmp_path / "s")
    args = ["sweep", "--n-particles", "60", "--width", "0.032", "--duration", "0.3",
            "--transient", "0.1", "--grid-file", str(grid), "--grid", "seed=1,2", "--out",
            out, "--no-progress"]
    first = subprocess.run([sys.executable, "-m", "taichi_grains", *args], capture_output=True,
                           text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    result = tg.SweepResult.load(out)
    assert result.complete and len(result.rows) == 4
    assert sorted((r["gamma"], r["seed"]) for r in result.rows) == [
        (10.0, 1), (10.0, 2), (20.0, 1), (20.0, 2)]
    assert result.base_config.n_particles == 60
    again = subprocess.run([sys.executable, "-m", "taichi_grains", *args], capture_output=True,
                           text=True, timeout=300)
    assert again.returncode == 0 and "4 points" in again.stdout
    bad = subprocess.run([sys.executable, "-m", "taichi_grains", "sweep", "--grid", "gamma",
                          "--out", out], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "write FIELD=V1,V2" in bad.stderr
