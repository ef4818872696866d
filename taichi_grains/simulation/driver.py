"""Host driver: ``simulate`` and ``simulate_many``.

Configs that share a geometry (d, L_x, L_z, periodic_z, precision) run together in one
``BatchEngine``: one kernel launch advances every system by a chunk of frames and writes them
into a NumPy buffer (the one place data crosses from device to host). Engines are kept for
reuse, so repeated runs of one geometry prepare the kernel once.
``stream`` hands each chunk to a consumer, so callers such as sweeps can reduce frames on the
fly instead of keeping whole trajectories.
"""

from __future__ import annotations

import threading
import time as _time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from contextlib import contextmanager

import numpy as np

from .. import __version__
from ..config import DEFAULT_STEP_FRACTION, SimulationConfig
from ..errors import ConfigError, SimulationError
from ..io.recorder import FrameRecorder
from ..io.trajectory import Trajectory
from ..progress import progress_bar
from .placement import InitialState, initial_spin, initial_state, start_step

# Frame buffers of one launch stay below this size [bytes].
CHUNK_BUFFER_BYTES = 96 * 2**20
MAX_CHUNK_FRAMES = 1024
# Engines kept for reuse: building one costs ~1 s of kernel preparation (Taichi's Python-side
# AST transform runs even when the compiled kernel comes from the offline cache).
ENGINE_CACHE_SIZE = 4
_engines: OrderedDict = OrderedDict()
_engines_lock = threading.Lock()

__all__ = ["init", "simulate", "simulate_many", "stream", "InitialState"]


def init(arch: str = "cpu", threads: int | None = None, offline_cache: bool = True,
         debug: bool = False) -> dict:
    """Choose the Taichi backend once (CPU is the default and the reference).

    See ``taichi_grains.engine.backend.init`` for the parameters.
    """
    from ..engine import backend

    return backend.init(arch=arch, threads=threads, offline_cache=offline_cache, debug=debug)


def _ensure_init():
    from ..engine import backend

    if not backend.is_initialized():
        backend.init()
    return backend.current()


def geometry_key(c: SimulationConfig):
    # Everything compiled into a kernel: rough spheres get their own (spin) kernel, so the
    # smooth kernel stays exactly what it was.
    # A depth (spheres in three dimensions) is the sphere engine; None is the 2D one.
    return (c.diameter, c.width, c.height, c.periodic_z, c.precision, c.rough, c.depth,
            c.periodic_y)


def clear_engines():
    """Free the kept engines (their fields); the next run of each geometry prepares anew."""
    from ..engine import backend

    with _engines_lock:
        while _engines:
            key, engine = _engines.popitem()
            if key[0] == backend.generation():
                engine.free()


@contextmanager
def _borrowed_engine(key, n_systems: int, n_max: int, chunk: int, record_dtype):
    """A ``BatchEngine`` for this geometry and size, for the duration of the ``with``: a kept
    one if there is one (``load`` resets all of its state), else a new one. Afterwards it is
    kept for the next run (least recently used dropped); while in use no one else gets it."""
    from ..engine import BatchEngine, backend

    full = (backend.generation(), key, n_systems, n_max, np.dtype(record_dtype).str)
    with _engines_lock:
        for k in [k for k in _engines if k[0] != backend.generation()]:
            del _engines[k]  # Taichi was re-initialised: those fields are gone
        engine = _engines.pop(full, None)
    if engine is None and key[6] is not None:
        from ..engine.spheres import SphereEngine

        engine = SphereEngine(n_systems, n_max, diameter=key[0], width=key[1], depth=key[6],
                              height=key[2], periodic_y=key[7], periodic_z=key[3],
                              precision=key[4], chunk_frames=chunk, record_dtype=record_dtype,
                              rough=key[5])
    elif engine is None:
        engine = BatchEngine(n_systems, n_max, diameter=key[0], width=key[1], height=key[2],
                             periodic_z=key[3], precision=key[4], chunk_frames=chunk,
                             record_dtype=record_dtype, rough=key[5])
    try:
        yield engine
    finally:
        engine.release_frames()
        with _engines_lock:
            if full[0] != backend.generation():
                pass  # re-initialised meanwhile: nothing to keep
            elif full in _engines:  # a concurrent run kept one of the same shape
                engine.free()
            else:
                _engines[full] = engine
                while len(_engines) > ENGINE_CACHE_SIZE:
                    _engines.popitem(last=False)[1].free()


def _system_parameters(c: SimulationConfig, pos, vel, spin=None, start: int = 0,
                       checkpoint: dict | None = None) -> dict:
    pair = c.restitution.kernel_parameters(diameter=c.diameter, density=c.density, pair=True)
    wall = c.wall_law.kernel_parameters(diameter=c.diameter, density=c.density, pair=False)
    # A smooth contact of a rough engine: mu = 0 makes beta = -1 (no tangential impulse).
    pair_f, wall_f = c.friction, c.wall_tangential_law
    return {
        "n": c.n_particles, "position": pos, "velocity": vel, "frames": c.n_frames - 1,
        "start_step": start, "checkpoint": checkpoint,
        "angular_velocity": ((np.zeros((c.n_particles,) if c.dim == 2 else (c.n_particles, 3))
                              if spin is None else spin) if c.rough else None),
        "mu": pair_f.mu if pair_f else 0.0, "beta0": pair_f.beta0 if pair_f else -1.0,
        "wall_mu": wall_f.mu if wall_f else 0.0,
        "wall_beta0": wall_f.beta0 if wall_f else -1.0, "inertia_q": c.inertia_factor,
        "dt": c.time_step, "gravity": c.gravity, "omega": c.angular_frequency,
        "amplitude": c.amplitude, "e_t": c.tangential_restitution,
        "v_rest": c.resolved_rest_velocity,
        "pair_kind": pair[0], "pair_p0": pair[1], "pair_p1": pair[2], "pair_p2": pair[3],
        "wall_kind": wall[0], "wall_p0": wall[1], "wall_p1": wall[2], "wall_p2": wall[3],
        "steps_per_frame": c.steps_per_frame, "n_sweeps": c.n_sweeps,
        "backoff": 1 if c.overlap_correction == "backoff" else 0,
    }


def _status_error(c: SimulationConfig, code: int, particle: int, value: float, t: float) -> str:
    from ..engine import STATUS_MESSAGES
    from ..engine.batch import (
        PAIRS_PER_PARTICLE,
        SKIN,
        STATUS_ESCAPED,
        STATUS_PAIR_OVERFLOW,
        STATUS_TOO_FAST,
    )

    msg = f"simulation stopped at t = {t:.6g} s: {STATUS_MESSAGES[code]}"
    if code != STATUS_PAIR_OVERFLOW:  # the overflow is not one particle's
        msg += f" (particle {particle}"
    if code == STATUS_TOO_FAST:
        safe = DEFAULT_STEP_FRACTION * c.diameter / value
        msg += (f", speed {value:.4g} m/s, {value * c.time_step / c.diameter:.3g} d per step at"
                f" dt = {c.time_step:.4g} s). Use dt <= {safe:.3g} s (0.025 d per step at that"
                " speed) in SimulationConfig.dt.")
    elif code == STATUS_ESCAPED:
        # Walls clamp every particle back each step, so only a particle that crossed about a
        # container height in one step gets out: faster than L_z/dt, far above the speed the
        # config checks dt against, which only an initial velocity can have.
        crossing = c.height / c.time_step
        resolved = DEFAULT_STEP_FRACTION * c.diameter / c.time_step
        msg += (f", container-frame height {value:.4g} m outside [0, {c.height:g}] m). The walls"
                f" put every particle back each step, so it crossed about the container height"
                f" in one step: faster than L_z/dt = {crossing:.3g} m/s. The engine does not"
                f" create such speeds (dt = {c.time_step:.4g} s is checked against the fastest"
                f" expected impact, {c.max_relative_speed:.3g} m/s), so it came from the initial"
                f" velocities: keep InitialState.velocity below {resolved:.3g} m/s (0.025 d per"
                f" step), or use a smaller dt (0.025 d per step at the fastest initial speed) in"
                f" SimulationConfig.dt. More n_sweeps (now {c.n_sweeps}) only reflects it once"
                " more per step and is no fix.")
    elif code == STATUS_PAIR_OVERFLOW and c.dim == 3:
        from ..engine.spheres import PAIRS_PER_SPHERE

        msg += (f" ({value:.0f} pairs closer than (1 + SKIN) d = {1 + SKIN:g} d did not fit: the"
                f" pair list holds PAIRS_PER_SPHERE = {PAIRS_PER_SPHERE} pairs per sphere,"
                f" {PAIRS_PER_SPHERE * c.n_particles} for N = {c.n_particles}, a constant, not a"
                " setting). Non-overlapping spheres need far less (about 15 per sphere within"
                f" {1 + SKIN:g} d), so spheres overlap by a"
                " large fraction of d: the state broke down. Keep InitialState.velocity below"
                f" {DEFAULT_STEP_FRACTION * c.diameter / c.time_step:.3g} m/s (0.025 d per step"
                f" at dt = {c.time_step:.4g} s), or use a smaller dt in SimulationConfig.dt.")
    elif code == STATUS_PAIR_OVERFLOW:
        capacity = PAIRS_PER_PARTICLE * c.n_particles
        msg += (f" ({value:.0f} pairs closer than (1 + SKIN) d = {1 + SKIN:g} d; the capacity is"
                f" a constant, PAIRS_PER_PARTICLE = {PAIRS_PER_PARTICLE} pairs per particle,"
                f" {capacity} for N = {c.n_particles}, not a setting). Equal disks that do not"
                f" overlap have at most 9 neighbours within {1 + SKIN:g} d (4.5 pairs per"
                " particle), so particles overlap by a large fraction of d: the state broke down,"
                " typically because particles crossed each other in one step. Fix the cause:"
                " keep InitialState.velocity below"
                f" {DEFAULT_STEP_FRACTION * c.diameter / c.time_step:.3g} m/s (0.025 d per step"
                f" at dt = {c.time_step:.4g} s), or use a smaller dt (0.025 d per step at the"
                " fastest initial speed) in SimulationConfig.dt.")
    else:
        msg += f"). Check the parameters, or use a smaller dt (now {c.time_step:.4g} s)."
    return msg + " The frames recorded before are kept in error.trajectory."


def stream(configs: Sequence[SimulationConfig], on_chunk: Callable, *,
           initial_states: Sequence[InitialState | None] | None = None,
           progress: bool | None = None, record_dtype=np.float32,
           with_spin: bool = False) -> list[dict]:
    """Run ``configs`` and pass every chunk of frames to ``on_chunk``.

    ``on_chunk(index, first_frame, position, velocity)`` gets, for config ``index``, the frames
    ``first_frame .. first_frame + len(position) - 1`` as (frames, N, 2) arrays [m], [m/s] in the
    lab frame; frame 0 (the initial state) comes first. With ``with_spin=True`` it is called as
    ``on_chunk(index, first_frame, position, velocity, angular_velocity)`` with the spins
    (frames, N) [rad/s] (None for smooth spheres). The arrays are read-only views of the
    engine's buffer, valid during the call only: copy what you keep. Returns one info dict per
    config (``status``, ``message``, ``frames``, counters, timings, final state).
    """
    configs = list(configs)
    if not configs:
        raise ConfigError("simulate_many(configs=[]) is invalid: give at least one"
                          " SimulationConfig.")
    for k, c in enumerate(configs):
        if not isinstance(c, SimulationConfig):
            raise ConfigError(f"configs[{k}] = {c!r} is invalid: it must be a SimulationConfig.")
    if initial_states is None:
        initial_states = [None] * len(configs)
    if len(initial_states) != len(configs):
        raise ConfigError(f"initial_states has {len(initial_states)} entries but configs has"
                          f" {len(configs)}: give one (or None) per config.")
    backend_info = _ensure_init()

    groups: dict = {}
    for k, c in enumerate(configs):
        groups.setdefault(geometry_key(c), []).append(k)
    infos: list[dict] = [{} for _ in configs]
    # Every initial state is placed (and so checked) before anything runs.
    all_states = [(*initial_state(c, s), initial_spin(c, s)) for c, s in zip(configs,
                                                                            initial_states)]
    starts = [start_step(c, s) for c, s in zip(configs, initial_states)]
    bar = progress_bar(sum(c.n_frames for c in configs), progress, unit="frame",
                       desc="simulate")
    frames_total = 0
    for key, members in groups.items():
        members_cfg = [configs[k] for k in members]
        states = [all_states[k] for k in members]
        n_max = max(c.n_particles for c in members_cfg)
        item = np.dtype(record_dtype).itemsize
        per_frame = len(members) * n_max * 2 * members_cfg[0].dim * item
        longest = max(c.n_frames for c in members_cfg) - 1
        # The frame buffer is a kernel argument, so any chunk length runs on the same kernel.
        chunk = int(max(1, min(longest, CHUNK_BUFFER_BYTES // per_frame, MAX_CHUNK_FRAMES)))
        t0 = _time.perf_counter()
        with _borrowed_engine(key, len(members), n_max, chunk, record_dtype) as engine:
            engine.load([_system_parameters(c, p, v, w, starts[k],
                                            initial_states[k].checkpoint
                                            if initial_states[k] is not None else None)
                         for k, c, (p, v, w) in zip(members, members_cfg, states)])
            setup = _time.perf_counter() - t0
            for k, (p, v, w) in zip(members, states):
                extra = ((w[None].astype(record_dtype) if configs[k].rough else None,)
                         if with_spin else ())
                on_chunk(k, 0, p[None].astype(record_dtype), v[None].astype(record_dtype),
                         *extra)
                frames_total += 1
            next_frame = [1] * len(members)
            t_run = _time.perf_counter()
            first_launch = None
            while True:
                status = engine.status.to_numpy()
                left = engine.frames_left.to_numpy()
                if not np.any((left > 0) & (status == 0)):
                    break
                t_launch = _time.perf_counter()
                done = engine.advance(chunk)
                if first_launch is None:
                    first_launch = _time.perf_counter() - t_launch
                if np.any(done > 0):
                    pos, vel, spin = engine.frames()
                    for local, k in enumerate(members):
                        m = int(done[local])
                        if m:
                            n = configs[k].n_particles
                            extra = ((spin[local, :m, :n] if spin is not None else None,)
                                     if with_spin else ())
                            on_chunk(k, next_frame[local], pos[local, :m, :n], vel[local, :m, :n],
                                     *extra)
                            next_frame[local] += m
                            frames_total += m
                bar.update_to(frames_total)
            run_time = _time.perf_counter() - t_run
            codes, particles, values, steps = engine.status_info()
            counters = engine.counter_values()
            final_pos, final_vel, final_spin = engine.state()
            checkpoints = engine.checkpoint()
        for local, k in enumerate(members):
            c = configs[k]
            info = {
                "status": int(codes[local]),
                "frames": next_frame[local],
                "steps": int(steps[local]),
                "counters": counters[local],
                "setup_seconds": setup,
                "first_launch_seconds": first_launch,
                "run_seconds": run_time,
                "batch_size": len(members),
                "backend": backend_info,
                "final_position": final_pos[local, :c.n_particles],
                "final_velocity": final_vel[local, :c.n_particles],
                "final_angular_velocity": final_spin[local, :c.n_particles],
                "checkpoint": checkpoints[local],
                "start_time": starts[k] * c.time_step,
                "message": "",
            }
            if codes[local] != 0:
                info["message"] = _status_error(c, int(codes[local]), int(particles[local]),
                                                float(values[local]),
                                                int(steps[local]) * c.time_step)
            infos[k] = info
    bar.update_to(frames_total)
    bar.close()
    return infos


def run_metadata(c: SimulationConfig, info: dict) -> dict:
    """The metadata a finished run records: versions, backend, resolved values, status,
    counters, timings and the restart checkpoint (``info``: a ``stream`` info dict)."""
    from ..engine import backend

    return {
        "taichi_grains_version": __version__,
        "taichi_version": backend.taichi_version(),
        "backend": info["backend"],
        "resolved": c.resolved(),
        "status": info["status"],
        "message": info["message"],
        "steps": info["steps"],
        "counters": info["counters"],
        "batch_size": info["batch_size"],
        "setup_seconds": info["setup_seconds"],
        "first_launch_seconds": info["first_launch_seconds"],
        "run_seconds": info["run_seconds"],
        "start_time": info["start_time"],
        # Continues the run bit for bit: InitialState.from_trajectory.
        "checkpoint": info["checkpoint"],
    }


def simulate_many(configs: Sequence[SimulationConfig], *,
                  initial_states: Sequence[InitialState | None] | None = None,
                  progress: bool | None = None, record_dtype=np.float32) -> list[Trajectory]:
    """Simulate independent systems together (one thread per system, all cores in use).

    Parameters
    ----------
    configs : sequence of SimulationConfig
        The systems; those sharing a geometry share one compiled kernel and one launch.
    initial_states : sequence of InitialState or None
        Optional user-given initial states, one per config (None: placed from the seed).
    progress : bool or None
        Show a progress bar on stderr (None: when stderr is a terminal).
    record_dtype : numpy dtype
        Storage type of the recorded frames (float32 halves memory: 1e-8 m resolution at
        0.16 m; the final state is kept at engine precision).

    Returns
    -------
    list of Trajectory, in the order of ``configs``. If a system fails (NaN, a particle out of
    the container or too fast), the others still finish and ``SimulationError`` is raised with
    ``error.trajectory`` (the failed system's frames so far), ``error.system`` and
    ``error.trajectories`` (all of them).
    """
    configs = list(configs)
    # One in-memory recorder per system (the CLI's interrupted runs use the same class).
    recorders = [FrameRecorder(c, record_dtype) for c in configs]

    def collect(k, *chunk):
        recorders[k](k, *chunk)

    infos = stream(configs, collect, initial_states=initial_states, progress=progress,
                   record_dtype=record_dtype, with_spin=True)
    trajectories = [recorder.trajectory(run_metadata(c, info), info)
                    for c, recorder, info in zip(configs, recorders, infos)]
    failed = [k for k, info in enumerate(infos) if info["status"] != 0]
    if failed:
        k = failed[0]
        err = SimulationError(f"system {k}: {infos[k]['message']}", trajectory=trajectories[k],
                              system=k)
        err.trajectories = trajectories
        raise err
    return trajectories


def simulate(config: SimulationConfig | None = None, *, initial_state: InitialState | None = None,
             progress: bool | None = None, record_dtype=np.float32) -> Trajectory:
    """Simulate one system and return its ``Trajectory`` (see ``simulate_many``)."""
    config = SimulationConfig() if config is None else config
    try:
        return simulate_many([config], initial_states=[initial_state], progress=progress,
                             record_dtype=record_dtype)[0]
    except SimulationError as err:
        raise SimulationError(str(err).removeprefix("system 0: "), trajectory=err.trajectory,
                              system=0) from None
