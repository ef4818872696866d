"""Property search (Hypothesis) over damaged files, and durable writes (issue 24).

Trajectory files (.npz and HDF5), sweep tables (.npz and .csv) and restart states: truncated,
bit-flipped, zeroed, empty, of the wrong kind or version. Each either loads exactly what was
written, or raises ``ConfigError`` naming the path: never another exception, a hang, or an
array that differs silently from the one written. No engine here: the files are made up.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from conftest import D

import taichi_grains as tg
from taichi_grains.errors import ConfigError

pytest.importorskip("hypothesis")
from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


def synthetic(n_frames=30, n=5, rough=True, seed=0):
    """A trajectory made without the engine (frame k at k / (M f)), with a restart state."""
    friction = tg.CoulombFriction(0.5, 0.35) if rough else None
    c = tg.SimulationConfig(n_particles=n, width=20 * D, height=14 * D, frequency=70.0,
                            frames_per_cycle=50, friction=friction,
                            duration=(n_frames - 1) / (50 * 70.0))
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) * c.frame_interval
    checkpoint = {"step": 7, "x0": rng.uniform(0, 1e-2, n).tolist(), "z0": [1e-3] * n,
                  "x_order": list(range(n)), "pair_p": [0, 1], "pair_q": [1, 2],
                  "mean_shift": 0.0, "mean_v": 0.0, "built": True}
    return tg.Trajectory(
        time=t, position=rng.uniform(0, 1e-2, (n_frames, n, 2)).astype(np.float32),
        velocity=rng.normal(size=(n_frames, n, 2)).astype(np.float32),
        container_z=c.amplitude * np.sin(c.angular_frequency * t), config=c,
        metadata={"status": 0, "message": "", "complete": True, "checkpoint": checkpoint},
        final_position=rng.uniform(0, 1e-2, (n, 2)), final_velocity=rng.normal(size=(n, 2)),
        angular_velocity=rng.normal(size=(n_frames, n)).astype(np.float32),
        final_angular_velocity=rng.normal(size=n))


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    folder = tmp_path_factory.mktemp("originals")
    traj = synthetic()
    files = {}
    for name in ("t.npz", "t.h5"):
        traj.save(folder / name)
        files[name] = (folder / name).read_bytes()
    # An uncompressed HDF5 file too (``simulate --compression none``).
    with tg.io.hdf5.TrajectoryWriter(folder / "raw.h5", traj.config, compression=None,
                                     metadata={"checkpoint": traj.metadata["checkpoint"]}) as w:
        w.append(traj.position, traj.velocity, traj.angular_velocity)
    files["raw.h5"] = (folder / "raw.h5").read_bytes()
    return traj, files, {name: tg.Trajectory.load(folder / name) for name in files}


# Byte offsets are drawn as integers and taken modulo the file's length (fractions of the length
# drawn as floats cluster at a few values and missed the data chunks).
OFFSET = st.integers(0, 2**31)
MUTATIONS = st.one_of(
    st.tuples(st.just("truncate"), OFFSET),
    st.tuples(st.just("flip"), st.lists(st.tuples(OFFSET, st.integers(0, 7)), min_size=1,
                                        max_size=3)),
    st.tuples(st.just("zero"), OFFSET, st.integers(1, 4096)),
    st.tuples(st.just("empty")),
)


def mutate(data: bytes, mutation) -> bytes:
    kind = mutation[0]
    if kind == "empty":
        return b""
    if kind == "truncate":
        return data[:mutation[1] % len(data)]
    buf = bytearray(data)
    if kind == "flip":
        for where, bit in mutation[1]:
            buf[where % len(buf)] ^= 1 << bit
    else:
        start = mutation[1] % len(buf)
        buf[start:start + mutation[2]] = bytes(len(buf[start:start + mutation[2]]))
    return bytes(buf)


def _load_or_config_error(path, load):
    try:
        return load(path)
    except ConfigError as err:
        assert str(path) in str(err) or os.path.basename(str(path)) in str(err), str(err)
        return None


def frames_of(traj, frames) -> dict:
    """The per-frame arrays of ``traj`` that ``frames`` selects (as a partial read gives)."""
    rows = range(traj.n_frames)
    rows = rows[frames] if isinstance(frames, slice) else ([rows[frames]] if frames is not None
                                                           else rows)
    rows = np.asarray(list(rows), dtype=int)
    return {name: np.asarray(getattr(traj, name))[rows]
            for name in ("time", "position", "velocity", "container_z", "angular_velocity")}


@settings(max_examples=3 * settings.default.max_examples)
@given(name=st.sampled_from(["t.npz", "t.h5", "raw.h5"]), mutation=MUTATIONS,
       frames=st.sampled_from([None, slice(3, 9), -1]))
def test_damaged_trajectory_files_load_exactly_or_raise_config_error(originals, tmp_path_factory,
                                                                     name, mutation, frames):
    _, files, loaded = originals
    if name.endswith(".h5") and mutation[0] == "zero":
        # Zeroed runs of bytes can hang the HDF5 library itself (test_zeroed_hdf5_never_hangs).
        assume(mutation[2] <= 16)
    path = tmp_path_factory.mktemp("bad") / name
    path.write_bytes(mutate(files[name], mutation))
    traj = _load_or_config_error(path, lambda p: tg.Trajectory.load(p, frames=frames))
    if traj is None:
        return
    ref = loaded[name]
    # What loads is what was written, bit for bit: the config, the metadata, the final state,
    # and the frames asked for (fewer only in a file that says it is partial).
    assert traj.config == ref.config and traj.metadata == ref.metadata, (name, mutation)
    for k in ("final_position", "final_velocity", "final_angular_velocity"):
        x, y = getattr(traj, k), getattr(ref, k)
        assert (x is None) == (y is None) and (x is None or np.array_equal(x, y)), (k, mutation)
    got, want = frames_of(traj, None), frames_of(ref, frames)
    if len(got["time"]) < len(want["time"]):
        assert traj.metadata.get("complete") is not True, (name, mutation)
        want = {k: v[:len(got["time"])] for k, v in want.items()}
    for k in got:
        assert np.array_equal(got[k], want[k]), f"{name} with {mutation}: {k} differs silently"
    info = _load_or_config_error(path, tg.io.files.file_info)  # the header reads too
    assert info is None or info["config"] == ref.config


# ----------------------------------------------------------------------------- regressions
def test_regression_flipped_bits_that_loaded_silently(originals, tmp_path):
    """Shrunk cases of the search: each loaded without an error, with different values."""
    _, files, _ = originals
    cases = [("raw.h5", ("flip", [(752, 0)])),  # an uncompressed chunk: no checksum before
             ("t.npz", ("flip", [(137860402, 0)]))]  # a member's name: final_velocity lost
    data = bytearray(files["raw.h5"])
    # Any single flipped bit inside the frame data of an uncompressed file (Fletcher-32 now).
    start = data.find(np.asarray(originals[0].position[0], dtype="<f4").tobytes())
    assert start > 0
    cases += [("raw.h5", ("flip", [(start + k, 3)])) for k in (0, 17, 200)]
    for name, mutation in cases:
        path = tmp_path / name
        path.write_bytes(mutate(files[name], mutation))
        with pytest.raises(ConfigError, match=str(path)):
            tg.Trajectory.load(path)


def test_regression_npz_with_a_flipped_compression_method_is_a_config_error(tmp_path):
    """np.load raised NotImplementedError ("That compression method is not supported")."""
    traj = synthetic()
    traj.save(tmp_path / "t.npz")
    data = bytearray((tmp_path / "t.npz").read_bytes())
    # The compression method (offset 10) of the first central directory entry.
    data[data.find(b"PK\x01\x02") + 10] ^= 0x10
    (tmp_path / "t.npz").write_bytes(bytes(data))
    with pytest.raises(ConfigError, match="t.npz"):
        tg.Trajectory.load(tmp_path / "t.npz")


def test_regression_hdf5_runtime_error_is_a_config_error(tmp_path):
    """h5py raised RuntimeError ("free block size is zero?", "ran off end of input buffer")
    from a damaged object header; it is a ConfigError naming the path now."""
    traj = synthetic()
    traj.save(tmp_path / "t.h5")
    data = (tmp_path / "t.h5").read_bytes()
    seen = set()
    for k in range(0, 3000, 29):  # flips in the first object headers
        bad = bytearray(data)
        bad[k] ^= 4
        (tmp_path / "b.h5").write_bytes(bytes(bad))
        try:
            tg.Trajectory.load(tmp_path / "b.h5")
        except ConfigError as err:
            assert "b.h5" in str(err)
            seen.add(str(err).split("(")[1].split(":")[0] if "(" in str(err) else "")
    assert seen  # some of them are refused


@pytest.mark.validation
@pytest.mark.xfail(reason="HDF5 2.0.0 (h5py 3.16) itself loops forever reading an attribute of"
                   " some files with a zeroed run of bytes in their metadata (found by the"
                   " search: 5 of 300 random zeroed runs); not fixable in this library",
                   strict=False)
def test_zeroed_hdf5_never_hangs(tmp_path):
    import signal
    import subprocess
    import sys

    traj = synthetic()
    traj.save(tmp_path / "t.h5")
    data = bytearray((tmp_path / "t.h5").read_bytes())
    data[3811:3811 + 3001] = bytes(3001)  # the shrunk case
    (tmp_path / "z.h5").write_bytes(bytes(data))
    code = ("import taichi_grains as tg, sys\ntry:\n tg.Trajectory.load(sys.argv[1])\n"
            "except tg.ConfigError:\n pass\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "z.h5")])
    try:
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            proc.wait()


# ----------------------------------------------------------------------------- durable writes
@pytest.mark.parametrize("writer", ["npz", "h5", "atomic_write"])
def test_atomic_rename_is_preceded_by_fsync_of_the_file_and_followed_by_one_of_its_folder(
        tmp_path, monkeypatch, writer):
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        target = os.readlink(f"/proc/self/fd/{fd}")
        events.append(("fsync", target, os.path.isdir(target),
                       os.path.getsize(target) if not os.path.isdir(target) else None))
        return real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", os.fspath(src), os.fspath(dst)))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    target = tmp_path / f"out.{'h5' if writer == 'h5' else 'npz'}"
    if writer == "atomic_write":
        tg.io.atomic.atomic_write(target, lambda handle: handle.write(b"x" * 1000))
    else:
        synthetic().save(target)
    kinds = [e[0] for e in events]
    assert "replace" in kinds
    k = kinds.index("replace")
    tmp = events[k][1]
    # The temporary file's data is on disk (fsynced, with its full size) before the rename.
    assert any(e[0] == "fsync" and e[1] == tmp and e[3] == os.path.getsize(target)
               for e in events[:k]), events
    # And the folder's entry after it.
    assert any(e[0] == "fsync" and e[2] and e[1] == str(tmp_path) for e in events[k + 1:]), events


# ----------------------------------------------------------------------------- sweep tables
@pytest.fixture(scope="module")
def table_files(tmp_path_factory):
    """A sweep table written by the sweep's own writer (no engine: made-up rows)."""
    from taichi_grains.studies import table

    base = tg.SimulationConfig(n_particles=30, width=30 * D, duration=0.3)
    grid = {"gamma": [10.0, 20.0, 30.0]}
    meta = table.table_meta(base, grid, {"transient": 0.1})
    rows = [{"index": i, "gamma": g, "period": 1 + i, "T_mean": 0.05 * (i + 1),
             "fd3_snr": float("nan") if i == 1 else 2.5, "status": 0}
            for i, g in enumerate(grid["gamma"])]
    stem = str(tmp_path_factory.mktemp("table") / "t")
    table.write_tables(stem, meta, table.meta_hash(meta), rows)
    return stem, _load_table(stem)


def _load_table(stem):
    from taichi_grains.studies.table import SweepResult

    return SweepResult.load(stem)


@given(mutation=MUTATIONS, which=st.sampled_from([".npz", ".csv"]))
def test_damaged_sweep_tables_load_exactly_or_raise_config_error(table_files, tmp_path_factory,
                                                                 mutation, which):
    """The .npz (the table read when present; zip CRCs) damaged, or the .csv read alone."""
    import shutil

    stem, ref = table_files
    folder = tmp_path_factory.mktemp("badtable")
    target = str(folder / "t")
    shutil.copy(stem + which, target + which)
    data = mutate(open(target + which, "rb").read(), mutation)
    with open(target + which, "wb") as handle:
        handle.write(data)
    got = _load_or_config_error(target + which, _load_table)
    if got is None or which == ".csv":
        # The .csv alone has no checksum: a changed digit reads as another value (see
        # docs/validation.md); only "a ConfigError, never another exception" is asserted.
        return
    assert got.base_config == ref.base_config and got.grid == ref.grid
    assert [{k: v for k, v in r.items()} for r in got.rows] == ref.rows or all(
        all(a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]) for k in a)
        for a, b in zip(got.rows, ref.rows, strict=True)), mutation


def test_regression_damaged_csv_tables(table_files, tmp_path):
    """Shrunk cases: a .csv kept alone whose first byte lost its meaning (0x23 -> 0xa3) raised
    UnicodeDecodeError; one whose stored base config was damaged was reported as the .npz."""
    stem, _ = table_files
    text = open(stem + ".csv", "rb").read()
    (tmp_path / "a.csv").write_bytes(bytes([text[0] ^ 0x80]) + text[1:])
    with pytest.raises(ConfigError, match=r"a\.csv cannot be read as a sweep table's CSV"):
        _load_table(tmp_path / "a.csv")
    (tmp_path / "b.csv").write_bytes(text.replace(b"tangential_restitution",
                                                  b"uangential_restitution", 1))
    with pytest.raises(ConfigError, match=r"b\.csv: the sweep's stored config cannot be read"):
        _load_table(tmp_path / "b.csv")
