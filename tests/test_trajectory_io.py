"""Trajectory files: kind tag and clear errors, partial reads, frames streamed into HDF5."""

import json
import os
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest
from conftest import D, gas_config

import taichi_grains as tg
from taichi_grains import trajectory_io as tio
from taichi_grains.errors import ConfigError


def synthetic(n_frames=40, n=6, rough=False, seed=0, duration=None):
    """A trajectory made without the engine (frame k at k / (M f))."""
    friction = tg.CoulombFriction(0.5, 0.35) if rough else None
    c = tg.SimulationConfig(n_particles=n, width=20 * D, height=14 * D, frequency=70.0,
                            frames_per_cycle=50, friction=friction,
                            duration=(n_frames - 1) / (50 * 70.0) if duration is None
                            else duration)
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) * c.frame_interval
    spin = rng.normal(size=(n_frames, n)).astype(np.float32) if rough else None
    return tg.Trajectory(
        time=t, position=rng.uniform(0, 1e-2, (n_frames, n, 2)).astype(np.float32),
        velocity=rng.normal(size=(n_frames, n, 2)).astype(np.float32),
        container_z=c.amplitude * np.sin(c.angular_frequency * t), config=c,
        metadata={"status": 0, "message": "", "run_seconds": float("nan"),
                  "counters": {"pair_collisions": np.int64(3)}},
        final_position=rng.uniform(0, 1e-2, (n, 2)), final_velocity=rng.normal(size=(n, 2)),
        angular_velocity=spin, final_angular_velocity=rng.normal(size=n) if rough else None)


def assert_same(a, b):
    assert a.config == b.config
    for name in ("time", "position", "velocity", "container_z", "angular_velocity"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and np.array_equal(x, y), name
    for name in ("final_position", "final_velocity", "final_angular_velocity"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert np.array_equal(x, y), name


# ----------------------------------------------------------------------------- kind tag, errors
@pytest.mark.parametrize("name", ["run.npz", "run.h5"])
def test_save_writes_the_kind_tag_and_strict_json(tmp_path, name):
    traj = synthetic(rough=True)
    path = tmp_path / name
    traj.save(path)
    if name.endswith(".npz"):
        with np.load(path) as data:
            kind, version = str(data["kind"]), int(data["format_version"])
            text = str(data["metadata_json"])
    else:
        with h5py.File(path, "r") as f:
            kind, version = f.attrs["kind"], int(f.attrs["format_version"])
            text = f.attrs["metadata_json"]
    assert kind == "taichi_grains.trajectory" and version == 2
    meta = json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c} in metadata"))
    assert meta["run_seconds"] is None and meta["counters"] == {"pair_collisions": 3}
    back = tg.Trajectory.load(path)
    assert_same(back, traj)
    assert back.metadata["status"] == 0


def test_version_1_files_without_the_tag_still_load_in_part(tmp_path):
    """An .npz written before the kind tag (format_version 1, config_json) still loads."""
    traj = synthetic(n_frames=12)
    path = tmp_path / "old.npz"
    np.savez(path, time=traj.time, position=traj.position, velocity=traj.velocity,
             container_z=traj.container_z, config_json=np.array(traj.config.to_json()),
             metadata_json=np.array(json.dumps({"status": 0})), format_version=np.array(1),
             final_position=traj.final_position, final_velocity=traj.final_velocity)
    back = tg.Trajectory.load(path, frames=slice(2, 7))
    assert back.config == traj.config and back.n_frames == 5
    assert np.array_equal(back.position, traj.position[2:7])
    assert np.array_equal(back.final_position, traj.final_position)


def _sweep_table(path):
    np.savez(path, kind=np.array("taichi_grains.sweep"), meta_json=np.array("{}"),
             rows_json=np.array("[]"), format_version=np.array(2))


def _bad_files(tmp_path):
    good = tmp_path / "good.npz"
    synthetic().save(good)
    raw = good.read_bytes()
    good_h5 = tmp_path / "good.h5"
    synthetic().save(good_h5)
    raw_h5 = good_h5.read_bytes()
    files = {}

    def add(name, expect, data=None, make=None):
        path = tmp_path / name
        if data is not None:
            path.write_bytes(data)
        if make is not None:
            make(path)
        files[name] = (path, expect)

    add("notes.npz", "is a text file", data=b"x, y\n1, 2\n")
    add("empty.h5", "is empty", data=b"")
    add("sweep.npz", "is a sweep table", make=_sweep_table)
    add("old_sweep.npz", "is a sweep table",
        make=lambda p: np.savez(p, meta_json=np.array("{}"), rows_json=np.array("[]")))
    add("point.npz", "series of one sweep point",
        make=lambda p: np.savez(p, zcm=np.zeros(3), config_json=np.array("{}")))
    add("foreign.npz", "without a kind tag that is not a trajectory",
        make=lambda p: np.savez(p, a=np.arange(3)))
    add("other_kind.npz", "has kind 'someone.else'",
        make=lambda p: np.savez(p, kind=np.array("someone.else"), position=np.zeros(3)))
    add("truncated.npz", "truncated or damaged", data=raw[: len(raw) // 2])
    add("truncated.h5", "truncated or damaged", data=raw_h5[: len(raw_h5) // 2])
    add("stub.h5", "truncated HDF5 file", data=raw_h5[:5])

    def foreign_h5(path):
        with h5py.File(path, "w") as f:
            f["data"] = np.arange(4)

    add("foreign.h5", "HDF5 file without the kind tag", make=foreign_h5)
    add("binary.npz", "neither an .npz (zip) nor an HDF5 file", data=bytes(range(256)) * 4)
    return files


def test_wrong_truncated_or_foreign_files_give_config_errors_naming_the_path(tmp_path):
    for name, (path, expect) in _bad_files(tmp_path).items():
        with pytest.raises(ConfigError) as info:
            tg.Trajectory.load(path)
        message = str(info.value)
        assert str(path) in message and expect in message, (name, message)
        assert "expected a trajectory file" in message or "sweep" in message, (name, message)
        assert "pickled" not in message
    with pytest.raises(ConfigError, match=r"tg\.SweepResult\.load"):
        tg.Trajectory.load(tmp_path / "sweep.npz")


def test_missing_file_is_a_config_error_and_a_file_not_found_error(tmp_path):
    path = tmp_path / "nowhere" / "run.h5"
    with pytest.raises(FileNotFoundError) as info:
        tg.Trajectory.load(path)
    assert isinstance(info.value, ConfigError) and str(path) in str(info.value)


def test_a_sweep_table_says_it_is_one(tmp_path):
    """The table written by tg.sweep itself (not a stand-in) is recognised."""
    import importlib

    table_module = importlib.import_module("taichi_grains.studies.table")
    stem = str(tmp_path / "grid")
    meta = {"base_config": tg.SimulationConfig().to_dict(), "grid": [["gamma", [1.0]]],
            "options": {}, "engine_revision": 5}
    table_module.write_tables(stem, meta, "0" * 16, [])
    with pytest.raises(ConfigError, match=r"is a sweep table .*tg\.SweepResult\.load"):
        tg.Trajectory.load(stem + ".npz")


def test_a_file_with_the_wrong_extension_is_read_by_content(tmp_path):
    traj = synthetic()
    traj.save(tmp_path / "run.h5")
    os.rename(tmp_path / "run.h5", tmp_path / "run.npz")
    assert_same(tg.Trajectory.load(tmp_path / "run.npz"), traj)


# ----------------------------------------------------------------------------- partial reads
SELECTIONS = [slice(None), slice(5, 17), slice(3, None, 4), slice(-9, -2), slice(None, None, -3),
              slice(30, 5, -7), slice(8, 8), slice(100, 200), range(2, 20, 5), 0, -1, 17]


@pytest.mark.parametrize("name", ["run.npz", "run.h5"])
@pytest.mark.parametrize("rough", [False, True])
def test_partial_reads_equal_slicing_the_full_load(tmp_path, name, rough):
    traj = synthetic(n_frames=41, rough=rough)
    path = tmp_path / name
    traj.save(path)
    full = tg.Trajectory.load(path)
    assert_same(full, traj)
    for frames in SELECTIONS:
        part = tg.Trajectory.load(path, frames=frames)
        if isinstance(frames, int):
            frames = slice(frames % full.n_frames, frames % full.n_frames + 1)
        elif isinstance(frames, range):
            frames = slice(frames.start, frames.stop, frames.step)
        expected = tg.Trajectory(full.time[frames], full.position[frames],
                                 full.velocity[frames], full.container_z[frames], full.config,
                                 full.metadata, full.final_position, full.final_velocity,
                                 full.angular_velocity[frames] if rough else None,
                                 full.final_angular_velocity)
        assert_same(part, expected)
        assert part.metadata == full.metadata
    for bad in (slice(0, 5, 0), 41, -42, "1:3", 2.5):
        with pytest.raises(ConfigError, match="frames="):
            tg.Trajectory.load(path, frames=bad)


def test_hdf5_partial_reads_touch_only_the_chunks_of_those_frames(tmp_path):
    """Damage the chunks of the last frames: reading the first frames still works (so their
    chunks were never read), reading everything fails."""
    traj = synthetic(n_frames=200)
    path = tmp_path / "run.h5"
    with tio.TrajectoryWriter(path, traj.config, chunk_frames=16) as writer:
        writer.append(traj.position, traj.velocity)
    with h5py.File(path, "r") as f:
        chunk = f["position"].chunks[0]
        assert chunk == 16
        damaged = []
        for name in ("position", "velocity"):
            dset = f[name]
            for k in range(dset.id.get_num_chunks()):
                info = dset.id.get_chunk_info(k)
                if info.chunk_offset[0] >= 100:
                    damaged.append((info.byte_offset, info.size))
    assert damaged
    with open(path, "r+b") as handle:
        for offset, size in damaged:
            handle.seek(offset)
            handle.write(b"\xff" * size)
    first = tg.Trajectory.load(path, frames=slice(0, 100 - 100 % chunk))
    assert np.array_equal(first.position, traj.position[:first.n_frames])
    with pytest.raises(ConfigError, match="truncated or damaged"):
        tg.Trajectory.load(path)


# ----------------------------------------------------------------------------- the writer
def test_writer_streams_frames_that_are_readable_before_it_closes(tmp_path):
    traj = synthetic(n_frames=50, rough=True)
    c = traj.config
    path = tmp_path / "stream.h5"
    with tio.TrajectoryWriter(path, c, chunk_frames=8) as writer:
        seen = []
        for a, b in ((0, 1), (1, 20), (20, 35), (35, 50)):
            writer.append(traj.position[a:b], traj.velocity[a:b], traj.angular_velocity[a:b],
                          first_frame=a)
            now = tg.Trajectory.load(path)  # while the writer holds the file
            seen.append(now.n_frames)
            assert np.array_equal(now.position, traj.position[:b])
            assert np.array_equal(now.angular_velocity, traj.angular_velocity[:b])
            assert np.allclose(now.time, traj.time[:b], rtol=1e-14, atol=0)
            assert now.metadata["complete"] is False
            assert now.metadata["status"] == tio.STATUS_RUNNING
        with pytest.raises(ConfigError, match="must start at frame 50"):
            writer.append(traj.position[:3], traj.velocity[:3], first_frame=10)
        writer.finish(metadata={"status": 0, "counters": {"pair_collisions": 7}},
                      final_position=traj.final_position, final_velocity=traj.final_velocity,
                      final_angular_velocity=traj.final_angular_velocity)
    assert seen == [1, 20, 35, 50]
    back = tg.Trajectory.load(path)
    assert back.metadata["complete"] is True and back.metadata["frames"] == 50
    assert back.metadata["counters"] == {"pair_collisions": 7}
    assert np.array_equal(back.final_angular_velocity, traj.final_angular_velocity)
    assert tio.file_info(path)["complete"] is True


@pytest.mark.parametrize("stop, status", [(KeyboardInterrupt, tio.STATUS_INTERRUPTED),
                                          (OSError, tio.STATUS_FAILED),
                                          (None, tio.STATUS_INCOMPLETE)])
def test_a_writer_left_early_marks_the_file_partial_and_keeps_its_frames(tmp_path, stop, status):
    traj = synthetic(n_frames=30)
    path = tmp_path / "partial.h5"

    def run():
        with tio.TrajectoryWriter(path, traj.config) as writer:
            writer.append(traj.position[:12], traj.velocity[:12])
            if stop is not None:
                raise stop("disk full")

    if stop is None:
        run()
    else:
        with pytest.raises(stop):
            run()
    back = tg.Trajectory.load(path)
    assert back.n_frames == 12 and np.array_equal(back.position, traj.position[:12])
    assert back.metadata["complete"] is False and back.metadata["status"] == status
    assert "12 of 30 frames" in back.metadata["message"]


KILLED_WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    import taichi_grains as tg
    from taichi_grains import trajectory_io as tio

    config = tg.SimulationConfig(n_particles=5, duration=1.0)
    rng = np.random.default_rng(1)
    writer = tio.TrajectoryWriter(sys.argv[1], config, chunk_frames=16)
    for k in range(3):
        writer.append(np.full((25, 5, 2), k, np.float32), rng.normal(size=(25, 5, 2)))
    print("written", flush=True)
    time.sleep(120)
""")


def test_a_killed_writer_leaves_a_readable_file_and_a_second_writer_is_refused(tmp_path):
    path = tmp_path / "killed.h5"
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.strip() == "written", proc.stderr.read()
        # The file is open in the other process: writing it would truncate it, so refused.
        config = tg.SimulationConfig(n_particles=5, duration=1.0)
        with pytest.raises(ConfigError, match="open in another process"):
            tio.TrajectoryWriter(path, config)
        proc.kill()
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
        proc.stdout.close()
        proc.stderr.close()
    back = tg.Trajectory.load(path)
    assert back.n_frames == 75
    assert np.array_equal(back.position[:, 0, 0], np.repeat([0.0, 1.0, 2.0], 25))
    assert back.metadata["complete"] is False and back.metadata["status"] == tio.STATUS_RUNNING


def test_ctrl_c_is_deferred_to_the_next_check_and_a_second_one_interrupts_at_once():
    import signal

    with tio.deferred_interrupt() as interrupt:
        os.kill(os.getpid(), signal.SIGINT)
        interrupt_seen_here = True  # no KeyboardInterrupt yet
        with pytest.raises(KeyboardInterrupt):
            interrupt.check()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # the handler runs at the next bytecode
                pass
    assert interrupt_seen_here
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_writer_checks_its_input(tmp_path):
    c = synthetic().config
    with pytest.raises(ConfigError, match=r"must end in \.h5"):
        tio.TrajectoryWriter(tmp_path / "run.npz", c)
    with tio.TrajectoryWriter(tmp_path / "run.h5", c) as writer:
        with pytest.raises(ConfigError, match=r"position has shape \(3, 5, 2\)"):
            writer.append(np.zeros((3, 5, 2)), np.zeros((3, 5, 2)))
        with pytest.raises(ConfigError, match="non-zero angular_velocity for smooth"):
            writer.append(np.zeros((3, 6, 2)), np.zeros((3, 6, 2)), np.ones((3, 6)))


# ----------------------------------------------------------------------------- real runs
def test_simulate_to_file_equals_simulate(tmp_path):
    c = gas_config(n_particles=10, duration=2e-3)
    start = tg.InitialState(tg.placement.initial_state(c)[0],
                            np.random.default_rng(3).normal(0, 0.2, (10, 2)))
    ref = tg.simulate(c, initial_state=start)
    path = tmp_path / "run.h5"
    assert tio.simulate_to_file(c, path, initial_state=start, chunk_frames=3) == str(path)
    back = tg.Trajectory.load(path)
    assert_same(back, ref)
    timings = {"setup_seconds", "first_launch_seconds", "run_seconds"}
    assert set(back.metadata) == set(ref.metadata) | {"complete", "frames"}
    for key in set(ref.metadata) - timings:
        assert back.metadata[key] == json.loads(json.dumps(ref.metadata[key])), key
    assert back.metadata["complete"] is True and back.metadata["frames"] == c.n_frames
    part = tg.Trajectory.load(path, frames=slice(4, 9))
    assert np.array_equal(part.velocity, ref.velocity[4:9])


def test_simulate_to_file_stores_spins_of_rough_spheres(tmp_path):
    """The rough gas of test_friction (rough spheres in a periodic box) spins up."""
    n = 50
    c = tg.SimulationConfig(n_particles=n, width=20 * D, height=20 * D, gamma=0.0, gravity=0.0,
                            periodic_z=True, restitution=tg.ConstantRestitution(1.0),
                            rest_velocity=0.0, friction=tg.CoulombFriction(1e6, 0.35),
                            frequency=100.0, frames_per_cycle=40, duration=0.01, dt=5e-6,
                            seed=2)
    vel = np.random.default_rng(2).normal(0.0, 0.1, (n, 2))
    start = tg.InitialState(tg.placement.initial_state(c)[0], vel - vel.mean(axis=0))
    ref = tg.simulate(c, initial_state=start)
    assert np.any(ref.angular_velocity[-1] != 0)
    path = tmp_path / "rough.h5"
    tio.simulate_to_file(c, path, initial_state=start)
    assert_same(tg.Trajectory.load(path), ref)


def test_simulation_error_in_simulate_to_file_keeps_the_frames_marked_partial(tmp_path):
    c = tg.SimulationConfig(n_particles=1, width=20 * D, height=2.0, gamma=0.0, frequency=10.0,
                            frames_per_cycle=100, duration=0.2, dt=1e-5,
                            restitution=tg.ConstantRestitution(1.0))
    start = tg.InitialState(np.array([[5 * D, 1.99]]), np.array([[0.0, -19.2]]))
    path = tmp_path / "fails.h5"
    with pytest.raises(tg.SimulationError) as info:
        tio.simulate_to_file(c, path, initial_state=start)
    message = str(info.value)
    assert "0.25 d in one step" in message and str(path) in message
    assert "error.trajectory" not in message and info.value.path == str(path)
    back = tg.Trajectory.load(path)
    assert 20 < back.n_frames == info.value.n_frames < c.n_frames
    assert back.metadata["complete"] is False and back.metadata["status"] > 0
    assert "0.25 d in one step" in back.metadata["message"]
    assert np.all(np.isfinite(back.position))


def test_a_config_error_leaves_an_existing_file_untouched(tmp_path):
    path = tmp_path / "keep.h5"
    old = synthetic()
    old.save(path)
    before = path.read_bytes()
    c = gas_config(n_particles=2)
    bad = tg.InitialState(np.array([[5 * D, 7 * D], [5 * D, 7 * D]]))  # overlapping
    with pytest.raises(ConfigError):
        tio.simulate_to_file(c, path, initial_state=bad)
    assert path.read_bytes() == before


NO_TAICHI = textwrap.dedent("""
    import importlib.abc, sys

    class BlockTaichi(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "taichi" or name.startswith("taichi."):
                raise ImportError(f"taichi is blocked in this test (import of {name!r})")

    sys.meta_path.insert(0, BlockTaichi())
    import numpy as np
    import taichi_grains as tg
    from taichi_grains import cli, trajectory_io

    c = tg.SimulationConfig(n_particles=4, duration=0.1)
    with trajectory_io.TrajectoryWriter(sys.argv[1], c) as writer:
        writer.append(np.zeros((c.n_frames, 4, 2)), np.zeros((c.n_frames, 4, 2)))
    assert tg.Trajectory.load(sys.argv[1], frames=slice(5, 9)).n_frames == 4
    assert cli.main(["render", sys.argv[1], "--frames", "0:50"]) == 0
    assert "taichi" not in sys.modules
    print("ok")
""")


def test_files_and_the_file_commands_need_no_taichi(tmp_path):
    result = subprocess.run([sys.executable, "-c", NO_TAICHI, str(tmp_path / "run.h5")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.splitlines()[-1] == "ok", result.stderr
