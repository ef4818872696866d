"""What a user meets first: NumPy numbers in configs, the command line's errors and version."""

import subprocess
import sys

import numpy as np
import pytest

import taichi_grains as tg
from taichi_grains.errors import ConfigError


def test_numpy_numbers_are_accepted_and_stored_as_python_numbers():
    c = tg.SimulationConfig(n_particles=np.int64(10), gamma=np.float32(20.0), seed=np.int32(3),
                            restitution=tg.DryRestitution(np.float64(0.2)),
                            friction=tg.CoulombFriction(np.float64(0.3), np.float32(0.25)))
    assert type(c.n_particles) is int and type(c.gamma) is float and type(c.seed) is int
    assert type(c.restitution.kappa) is float and type(c.friction.mu) is float
    assert c == tg.SimulationConfig.from_json(c.to_json())
    assert c == c.replace(n_particles=10)


def test_bools_and_non_integers_are_still_refused():
    with pytest.raises(ConfigError, match=r"n_particles = True is invalid"):
        tg.SimulationConfig(n_particles=True)
    with pytest.raises(ConfigError, match=r"n_particles = 10.5 is invalid"):
        tg.SimulationConfig(n_particles=np.float64(10.5))
    with pytest.raises(ConfigError, match=r"DryRestitution.kappa = nan"):
        tg.DryRestitution(np.float64("nan"))


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "taichi_grains", *args], capture_output=True,
                          text=True, timeout=120)


def test_cli_config_errors_print_one_line_and_exit_2(tmp_path):
    out = str(tmp_path / "run.npz")
    for args, message in (
            (("--n-particles", "5000"), "n_particles = 5000 is invalid for placement='random'"),
            (("--beta0", "0.5"), "--beta0 = 0.5 needs --mu"),
            (("--mu", "-1"), "CoulombFriction.mu = -1.0 is invalid"),
            (("--threads", "0"), "threads must be None or an integer >= 1")):
        result = run_cli("simulate", "--duration", "0.01", "--out", out, "--no-progress", *args)
        assert result.returncode == 2, result.stderr
        assert "Traceback" not in result.stderr
        lines = [ln for ln in result.stderr.splitlines() if ln.startswith("error:")]
        assert len(lines) == 1 and message in lines[0], result.stderr


def test_cli_version():
    result = run_cli("--version")
    assert result.returncode == 0 and result.stdout.strip() == f"taichi_grains {tg.__version__}"


def test_paper_reference_point_in_both_models():
    stated = tg.SimulationConfig.paper("wet")
    assert stated == tg.SimulationConfig()  # the defaults are the paper's wet reference point
    assert tg.SimulationConfig.paper("dry").restitution == tg.DryRestitution(kappa=0.1)
    wet = tg.SimulationConfig.paper("wet", "closure", gamma=20.0)
    dry = tg.SimulationConfig.paper("dry", "closure")
    assert wet.gamma == 20.0 and wet.friction == tg.CoulombFriction(0.5, 0.35)
    assert wet.inertia_factor == 0.5 and dry.friction == wet.friction
    # kappa = 0.1 (s/mm)^(1/5) in SI units; eta = 1 Pa s: every wet impact is plastic.
    assert dry.restitution.kappa == pytest.approx(0.1 * 1000**0.2)
    assert wet.restitution.critical_velocity(diameter=wet.diameter, density=wet.density,
                                             pair=True) > 100 * wet.max_relative_speed
    with pytest.raises(ConfigError, match=r"paper\(model='best'\) is invalid: use one of"):
        tg.SimulationConfig.paper("wet", "best")
    with pytest.raises(ConfigError, match=r"paper\(law='damp'\) is invalid"):
        tg.SimulationConfig.paper("damp")


def test_run_metadata_records_the_backend_actually_used():
    c = tg.SimulationConfig(n_particles=1, duration=1e-3)
    traj = tg.simulate(c, initial_state=tg.InitialState(np.array([[4e-3, 4e-3]])))
    backend = traj.metadata["backend"]
    assert backend["arch"] == "cpu"  # what was asked for
    assert backend["actual_arch"] in ("x64", "arm64")  # what Taichi started
    assert backend["actual_threads"] >= 1


def test_a_stale_offline_cache_lock_is_removed_and_a_fresh_one_kept(tmp_path):
    """A kill -9 during Taichi's cache write leaves ticache.lock; later processes would then
    compile everything from scratch (engine/backend.py)."""
    from taichi_grains.engine.backend import STALE_LOCK_SECONDS, remove_stale_cache_lock

    lock = tmp_path / "ticache.lock"
    assert not remove_stale_cache_lock(str(tmp_path))  # none there
    lock.write_bytes(b"")
    now = lock.stat().st_mtime
    assert not remove_stale_cache_lock(str(tmp_path), now=now + 1.0)  # held right now
    assert lock.exists()
    assert remove_stale_cache_lock(str(tmp_path), now=now + STALE_LOCK_SECONDS + 1.0)
    assert not lock.exists()


def test_the_offline_cache_keeps_every_kernel_the_suite_and_scenes_prepare():
    """Taichi's default limit (100 MiB, then it deletes a quarter of the kernels) is below what
    the suite and the scenes prepare (~150 MB), so every run recompiled evicted kernels
    (docs/performance.md, trap 13): the limit in use is the library's."""
    from taichi.lang import impl

    from taichi_grains.engine.backend import OFFLINE_CACHE_BYTES

    tg.init()
    cfg = impl.current_cfg()
    assert cfg.offline_cache and cfg.offline_cache_max_size_of_files == OFFLINE_CACHE_BYTES
    assert OFFLINE_CACHE_BYTES >= 4 * 150 * 1024**2 and OFFLINE_CACHE_BYTES < 2**31


_COMPILE_AND_EXIT = r"""
import sys
import taichi as ti
from taichi_grains.engine import backend

backend.init()
x = ti.field(ti.f64, 64)


@ti.kernel
def fill():
    for i in range(64):
        x[i] = ti.sin(i * 0.001) * 3.0


fill()
print("compiled", flush=True)
"""


def test_a_process_writes_its_kernels_to_the_cache_only_under_the_dump_lock(tmp_path):
    """Taichi writes a process's new kernels into the offline cache when it ends, and drops
    them if another process holds the cache's own lock at that moment (two xdist workers ending
    together). engine/backend.finalize makes the end wait for ``DUMP_LOCK_NAME`` instead: while
    this test holds it, a child that compiled a kernel cannot end; once it is released, the
    child ends and its kernel is in the cache."""
    import os
    import subprocess
    import sys
    import time

    from filelock import FileLock

    from taichi_grains.engine.backend import DUMP_LOCK_NAME

    cache = tmp_path / "cache"
    folder = cache / "ti_offline_cache_v1"
    folder.mkdir(parents=True)
    script = tmp_path / "child.py"  # Taichi reads a kernel's source from its file
    script.write_text(_COMPILE_AND_EXIT)
    lock = FileLock(str(folder / DUMP_LOCK_NAME))
    with lock:
        child = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True,
                                 env=dict(os.environ, TAICHI_GRAINS_CACHE=str(cache)))
        lines = iter(child.stdout.readline, "")
        assert any(line.strip() == "compiled" for line in lines)
        time.sleep(2.0)
        assert child.poll() is None  # waits for the lock at exit
        assert not list(folder.glob("*.tic"))  # and has written nothing yet
    out, err = child.communicate(timeout=120)
    assert child.returncode == 0, err
    assert list(folder.glob("*.tic")) and "failed" not in err
