"""Taichi backend selection: ``init`` once, explicitly or lazily on the first simulation."""

from __future__ import annotations

import atexit
import os
import time

import taichi as ti
from filelock import FileLock, Timeout

from . import source_positions

_ARCHES = {"cpu": ti.cpu, "gpu": ti.gpu, "cuda": ti.cuda, "vulkan": ti.vulkan, "metal": ti.metal}
_current: dict | None = None
# Incremented by every (re)initialisation: Taichi objects of an older generation are invalid.
_generation = 0


def _cache_dir() -> str:
    # The offline-cache key ignores the two CPU threading flags set below, so kernels compiled
    # with them need a cache directory of their own (docs/performance.md#traps-of-taichi-on-a-cpu).
    base = os.environ.get("TAICHI_GRAINS_CACHE",
                          os.path.join(os.path.expanduser("~"), ".cache", "taichi_grains"))
    return os.path.join(base, "ti_offline_cache_v1")


# Taichi prunes its offline cache once it is larger than its limit (default 100 MiB): it deletes
# the least recently used quarter of the kernels. The test suite and the paper's scenes prepare
# many geometries (~150 MB of kernels), so with the default every run evicted kernels that the
# next one needed and compiled them again, ~10 s per geometry (measured 2026-12-20: the default
# suite's CPU time went from 10.5 to 16.3 min; docs/performance.md, trap 13).
OFFLINE_CACHE_BYTES = 1024**3  # (Taichi keeps the limit in a 32-bit int)

# Taichi holds its offline cache's lock file only while it reads or writes the cache's index
# (well under a second); one older than this was left by a killed process.
STALE_LOCK_SECONDS = 60.0


def remove_stale_cache_lock(cache_dir: str, now: float | None = None) -> bool:
    """Remove ``cache_dir``/ticache.lock if it is older than ``STALE_LOCK_SECONDS``; returns
    whether it did.

    A process killed (kill -9, a power cut) while it held the lock leaves the file behind, and
    every later process then fails to take it: Taichi warns "Lock ... failed", neither reads
    nor writes the offline cache, and compiles every kernel from scratch (measured 2026-12-19:
    a lock left at 22:33 by a killed run slowed every start after it, ~20 s per new engine
    under load; docs/performance.md).
    """
    lock = os.path.join(cache_dir, "ticache.lock")
    try:
        age = (time.time() if now is None else now) - os.stat(lock).st_mtime
    except FileNotFoundError:
        return False
    if age <= STALE_LOCK_SECONDS:
        return False
    try:
        os.remove(lock)
    except FileNotFoundError:  # another process removed it first
        return False
    return True


# Taichi writes the kernels a process compiled into the offline cache when its program ends,
# holding the cache's lock file only briefly and giving up if another process holds it: two
# processes ending together (the two pytest-xdist workers, a sweep's processes) then lose one's
# new kernels, and the next run compiles them again (measured 2026-12-20: "Lock ... failed" at
# the end of a suite run on a fresh cache). So each process ends Taichi itself, at exit, one
# after another under a lock of our own (docs/performance.md, trap 15).
DUMP_LOCK_NAME = "taichi_grains_dump.lock"
DUMP_LOCK_SECONDS = 300.0
_exit_hook_registered = False


def finalize(wait: float = DUMP_LOCK_SECONDS) -> bool:
    """End Taichi now (its fields and kernels become invalid), writing this process's new
    kernels to the offline cache while holding ``DUMP_LOCK_NAME`` (at most ``wait`` [s]);
    returns whether it ended Taichi. Runs at exit by itself; a later ``init`` starts anew."""
    global _current, _generation
    if _current is None:
        return False
    try:
        if _current["offline_cache"]:
            with FileLock(os.path.join(_cache_dir(), DUMP_LOCK_NAME), timeout=wait):
                ti.reset()
        else:
            ti.reset()
    except Timeout:
        return False  # another process holds it for long: Taichi's own exit writes, as before
    _current = None
    _generation += 1
    return True


def _finalize_at_exit():
    try:
        finalize()
    except Exception:  # noqa: BLE001 - at exit a failed cache write must not fail the run
        pass


def init(arch: str = "cpu", threads: int | None = None, offline_cache: bool = True,
         debug: bool = False) -> dict:
    """Initialise the Taichi backend for taichi_grains.

    Parameters
    ----------
    arch : str
        ``"cpu"`` (default, the reference backend) or a GPU backend (``"cuda"``, ``"gpu"``, ...).
    threads : int or None
        CPU threads for ``simulate_many`` (None: all cores). One system always runs on one
        thread: the sequential collision resolution is serial by design.
    offline_cache : bool
        Reuse compiled kernels across processes.
    debug : bool
        Taichi debug mode (bounds checks; slow).

    Calling it again with the same arguments does nothing; with different ones it resets
    Taichi (every engine object allocated before becomes invalid).
    """
    global _current, _generation
    if arch not in _ARCHES:
        raise ValueError(f"init(arch={arch!r}) is invalid: arch must be one of {sorted(_ARCHES)}."
                         " Use 'cpu' for the reference backend.")
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise ValueError(f"init(threads={threads!r}) is invalid: threads must be None or an"
                         " integer >= 1.")
    wanted = {"arch": arch, "threads": threads, "offline_cache": offline_cache, "debug": debug}
    if _current is not None and all(_current[k] == v for k, v in wanted.items()):
        return dict(_current)
    if _current is not None and not finalize():
        ti.reset()  # another process held the dump lock for long: Taichi's own write, as before
    if offline_cache:
        remove_stale_cache_lock(_cache_dir())
        os.makedirs(_cache_dir(), exist_ok=True)
    global _exit_hook_registered
    if not _exit_hook_registered:
        # Registered after Taichi's own exit handlers, so it runs before them (atexit is LIFO).
        atexit.register(_finalize_at_exit)
        _exit_hook_registered = True
    source_positions.install()  # seconds less per new engine (engine/source_positions.py)
    kwargs = dict(
        arch=_ARCHES[arch],
        default_fp=ti.f64,
        default_ip=ti.i32,
        debug=debug,
        offline_cache=offline_cache,
        offline_cache_file_path=_cache_dir(),
        offline_cache_max_size_of_files=OFFLINE_CACHE_BYTES,
        log_level=ti.WARN,
        # Without these two flags a parallel loop over fewer than ~512 systems runs on one
        # thread (docs/performance.md#traps-of-taichi-on-a-cpu).
        make_cpu_multithreading_loop=False,
        cpu_block_dim_adaptive=False,
    )
    if threads is not None:
        kwargs["cpu_max_num_threads"] = threads
    ti.init(**kwargs)
    _current = dict(wanted)
    # What Taichi actually started (a GPU request can fall back to the CPU): recorded in every
    # run's metadata next to what was asked for.
    from taichi.lang import impl

    cfg = impl.current_cfg()
    _current["actual_arch"] = str(cfg.arch).removeprefix("Arch.")
    _current["actual_threads"] = int(cfg.cpu_max_num_threads)
    _generation += 1
    return dict(_current)


def taichi_version() -> str:
    """The Taichi version in use, e.g. ``"1.7.4"`` (recorded in every run's metadata)."""
    return ".".join(str(v) for v in ti.__version__)


def is_initialized() -> bool:
    return _current is not None


def generation() -> int:
    """Number of Taichi initialisations so far (engines of an older one are invalid)."""
    return _generation


def current() -> dict | None:
    return None if _current is None else dict(_current)
