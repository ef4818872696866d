"""Initial states: non-overlapping placement from a seed, and validation of user-given states.

Host side, NumPy only. Positions are in the lab frame at t = 0, where the container bottom is at
z = 0 (z_c(0) = A sin 0 = 0) and the lid at z = L_z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..capacity import PLACEMENT_GAP, RANDOM_PLACEMENT_LIMIT, capacity_error, lattice_rows
from ..config import SimulationConfig
from ..errors import ConfigError
from . import placement_3d

# The capacity rule (also checked by SimulationConfig at construction) lives in capacity.py.
__all__ = ["PLACEMENT_GAP", "RANDOM_PLACEMENT_LIMIT", "InitialState", "initial_spin",
           "initial_state", "lattice_positions", "random_positions", "start_step",
           "validate_initial_state"]


@dataclass(frozen=True)
class InitialState:
    """User-given initial state, lab frame at t = 0 (bottom at z = 0, lid at z = L_z).

    Parameters
    ----------
    position : (N, 2) array, or (N, 3) in three dimensions
        Particle centres (x, z), or (x, y, z) for a config with a ``depth`` [m].
    velocity : (N, 2) or (N, 3) array or None
        Velocities [m/s]; None means at rest.
    angular_velocity : (N,) array, (N, 3) in three dimensions, or None
        Spins about +y [rad/s] (right-handed x, y, z with z up: omega > 0 turns z into x),
        or spin vectors in three dimensions; None means no spin. Non-zero spins need rough
        spheres (``SimulationConfig.friction`` or ``wall_friction``).
    time : float
        Time of this state [s]: the run continues from it, with the container at
        z_c = A sin(2 pi f time) (positions are lab frame at that time). A multiple of the
        config's time step.
    checkpoint : dict or None
        The engine's bookkeeping at that time (``Trajectory.metadata["checkpoint"]``): with it
        a continued run is bit for bit the uninterrupted one. See ``from_trajectory``.
    """

    position: np.ndarray
    velocity: np.ndarray | None = None
    angular_velocity: np.ndarray | None = None
    time: float = 0.0
    checkpoint: dict | None = None

    @classmethod
    def from_trajectory(cls, traj) -> InitialState:
        """The last state of a finished run, to continue it: engine-precision positions,
        velocities and spins, the time of its last frame and the engine checkpoint (so the
        continuation equals the uninterrupted run bit for bit, on the same backend).

        ``tg.simulate(traj.config.replace(duration=more), initial_state=
        InitialState.from_trajectory(traj))`` runs ``more`` seconds after the end of ``traj``.
        """
        if traj.final_position is None or traj.final_velocity is None:
            raise ConfigError("InitialState.from_trajectory: this trajectory has no final"
                              " engine state (final_position / final_velocity), e.g. a partial"
                              " or sliced file. Use its last frame instead:"
                              " InitialState(traj.position[-1], traj.velocity[-1],"
                              " time=traj.time[-1]) (not bit for bit).")
        spin = traj.final_angular_velocity if traj.config.rough else None
        return cls(np.asarray(traj.final_position), np.asarray(traj.final_velocity), spin,
                   time=float(traj.time[-1]), checkpoint=traj.metadata.get("checkpoint"))


def random_positions(config: SimulationConfig) -> np.ndarray:
    """Non-overlapping random sequential placement from ``config.seed`` -> (N, 2) [m]
    ((N, 3) in three dimensions: ``placement_3d``)."""
    c = config
    if c.dim == 3:
        return placement_3d.random_positions(c)
    message = capacity_error(c.n_particles, c.diameter, c.width, c.height, "random")
    if message:
        raise ConfigError(message)
    rng = np.random.default_rng(c.seed)
    d = c.diameter * (1.0 + PLACEMENT_GAP)
    r = 0.5 * c.diameter
    lo_z, hi_z = (0.0, c.height) if c.periodic_z else (r * (1 + 2 * PLACEMENT_GAP),
                                                       c.height - r * (1 + 2 * PLACEMENT_GAP))
    nx = max(1, int(c.width // d))
    nz = max(1, int(c.height // d))
    cell_w, cell_h = c.width / nx, c.height / nz
    grid: dict[tuple[int, int], list[int]] = {}
    pos = np.empty((c.n_particles, 2))
    # Candidates come in blocks from one generator, so the result depends only on the seed.
    block = rng.random((4096, 2))
    used = 0
    for i in range(c.n_particles):
        for _attempt in range(200_000):
            if used == len(block):
                block = rng.random((4096, 2))
                used = 0
            px = block[used, 0] * c.width
            pz = lo_z + block[used, 1] * (hi_z - lo_z)
            used += 1
            ci, cj = int(px // cell_w) % nx, min(int(pz // cell_h), nz - 1)
            ok = True
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    nj = cj + dj
                    if c.periodic_z:
                        nj %= nz
                    for j in grid.get(((ci + di) % nx, nj), ()):
                        dx = px - pos[j, 0]
                        dx -= c.width * round(dx / c.width)
                        dz = pz - pos[j, 1]
                        if c.periodic_z:
                            dz -= c.height * round(dz / c.height)
                        if dx * dx + dz * dz < d * d:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                pos[i] = (px, pz)
                grid.setdefault((ci, cj), []).append(i)
                break
        else:
            raise ConfigError(
                f"SimulationConfig.n_particles = {c.n_particles} did not fit by random placement"
                f" (placed {i}; area fraction {c.area_fraction:.3f}). Use placement='lattice',"
                " fewer particles, or a larger container.")
    return pos


def lattice_positions(config: SimulationConfig) -> np.ndarray:
    """Triangular rows from the bottom, jittered by ``config.seed`` -> (N, 2) [m] ((N, 3) in
    three dimensions: ``placement_3d``)."""
    c = config
    if c.dim == 3:
        return placement_3d.lattice_positions(c)
    d = c.diameter
    gap = PLACEMENT_GAP * d
    message = capacity_error(c.n_particles, d, c.width, c.height, "lattice")
    if message:
        raise ConfigError(message)
    per_row, _, spacing, row_h, z0 = lattice_rows(d, c.width, c.height)
    rng = np.random.default_rng(c.seed)
    k = np.arange(c.n_particles)
    row, col = k // per_row, k % per_row
    jitter = (rng.random(c.n_particles) - 0.5) * 0.5 * (spacing - d - gap)
    x = (col + 0.5 * (row % 2) + 0.25) * spacing + jitter
    z = z0 + row * row_h
    return np.column_stack([np.mod(x, c.width), z])


def start_step(config: SimulationConfig, given: InitialState | None = None) -> int:
    """The step a run starts at: ``given.time / dt``, which must be a whole number."""
    if given is None or given.time == 0:
        return 0
    t = given.time
    if not (isinstance(t, (int, float)) and np.isfinite(t) and t >= 0):
        raise ConfigError(f"InitialState.time = {t!r} s is invalid: it must be a finite time"
                          " >= 0.")
    steps = t / config.time_step
    k = int(round(steps))
    if abs(steps - k) > 1e-6:
        raise ConfigError(f"InitialState.time = {t:.9g} s is invalid: it must be a whole number"
                          f" of time steps dt = {config.time_step:.9g} s (it is {steps:.6f}"
                          " steps). Continue with the same dt and frame rate as the run it"
                          " comes from.")
    cp = given.checkpoint
    if cp is not None:
        (placement_3d.check_checkpoint if config.dim == 3 else check_checkpoint)(config, cp)
    if cp is not None and int(cp["step"]) != k:
        raise ConfigError(f"InitialState.checkpoint is at step {cp['step']} but time"
                          f" {t:.9g} s is step {k} at dt = {config.time_step:.9g} s: the"
                          " checkpoint belongs to a run with another time step. Continue"
                          " with that run's config.")
    return k


# The engine's checkpoint (engine/state.py, CHECKPOINT_KEYS): per particle the flights'
# intercepts [m, m, m/s] and corrections [m] (floats) and the x order; the pair list; per system
# the flights' origin step, the frame velocity [m/s] and the rebuild bound's scalars.
CHECKPOINT_PARTICLE_FLOATS = ("flight_x", "flight_z", "flight_vz", "jump")
CHECKPOINT_SCALARS = ("speed2", "travel", "jump_max")
CHECKPOINT_FIELDS = ("step", *CHECKPOINT_PARTICLE_FLOATS, "x_order", "pair_p", "pair_q",
                     "origin_step", "frame_v", *CHECKPOINT_SCALARS)


def check_checkpoint(config: SimulationConfig, cp) -> None:
    """``ConfigError`` unless ``cp`` is engine bookkeeping a run of ``config`` could have written
    (``Trajectory.metadata["checkpoint"]``): the engine reads it without checks, so a damaged
    one (a hand-edited or broken file) would index out of its fields or continue silently
    wrong."""
    n = config.n_particles

    def bad(what: str):
        raise placement_3d.checkpoint_refusal(n, what, "engine bookkeeping", "particles")

    placement_3d.check_checkpoint_head(cp, CHECKPOINT_FIELDS, bad)
    step = cp["step"]
    origin = cp["origin_step"]
    if (not isinstance(origin, (int, np.integer)) or isinstance(origin, bool) or origin < 0
            or origin > step):
        bad(f"has origin_step = {origin!r} (an integer from 0 to step = {step})")
    try:
        floats = {k: np.asarray(cp[k], dtype=np.float64)
                  for k in (*CHECKPOINT_PARTICLE_FLOATS, "frame_v", *CHECKPOINT_SCALARS)}
        ints = {k: np.asarray(cp[k]) for k in ("x_order", "pair_p", "pair_q")}
    except (TypeError, ValueError) as err:
        bad(f"holds a value that is not a number ({err})")
    shapes = {**{k: (n,) for k in CHECKPOINT_PARTICLE_FLOATS}, "frame_v": (2,),
              **{k: () for k in CHECKPOINT_SCALARS}}
    for k, shape in shapes.items():
        if floats[k].shape != shape or not np.all(np.isfinite(floats[k])):
            bad(f"has {k} of shape {floats[k].shape} (finite numbers of shape {shape})")
    for k in ("jump", *CHECKPOINT_SCALARS):
        if np.any(floats[k] < 0):
            bad(f"has a negative {k} (lengths and squared speeds are >= 0)")
    for k, value in ints.items():
        if value.ndim != 1 or (value.size and value.dtype.kind not in "iu"):
            bad(f"has {k} that is not a list of integers")
    if ints["x_order"].shape != (n,) or not np.array_equal(np.sort(ints["x_order"]),
                                                           np.arange(n)):
        bad("has an x_order that is not an order of the particles 0..N-1")
    p, q = ints["pair_p"], ints["pair_q"]
    if p.shape != q.shape or p.size > 8 * n or (p.size and (
            min(p.min(), q.min()) < 0 or max(p.max(), q.max()) >= n or np.any(p == q))):
        bad(f"has a pair list ({p.size} and {q.size} entries) that is not pairs of particles"
            f" 0..{n - 1}, at most 8 per particle")


def initial_state(config: SimulationConfig, given: InitialState | None = None):
    """Positions and velocities at t = 0, (N, 2) each, placed or validated."""
    if given is None:
        pos = random_positions(config) if config.placement == "random" else lattice_positions(
            config)
        return pos, np.zeros_like(pos)
    return validate_initial_state(config, given)


def initial_spin(config: SimulationConfig, given: InitialState | None = None) -> np.ndarray:
    """Angular velocities at t = 0, (N,) [rad/s] ((N, 3) in three dimensions): zeros, or the
    user's, checked."""
    if config.dim == 3:
        return placement_3d.initial_spin(config, given)
    n = config.n_particles
    if given is None or given.angular_velocity is None:
        return np.zeros(n)
    spin = np.asarray(given.angular_velocity, dtype=np.float64)
    if spin.shape != (n,):
        raise ConfigError(f"InitialState.angular_velocity has shape {spin.shape}, but it must be"
                          f" (n_particles,) = ({n},) [rad/s].")
    if not np.all(np.isfinite(spin)):
        bad = int(np.argwhere(~np.isfinite(spin))[0, 0])
        raise ConfigError(f"InitialState.angular_velocity[{bad}] = {spin[bad]} is not finite"
                          " [rad/s]: every value must be a finite number.")
    if not config.rough and np.any(spin != 0):
        raise ConfigError("InitialState.angular_velocity is non-zero, but smooth spheres"
                          " (SimulationConfig.friction = None and wall_friction = None) never"
                          " spin. Set friction=tg.CoulombFriction(...), or drop the spins.")
    return spin


def validate_initial_state(config: SimulationConfig, given: InitialState):
    """Check a user-given state: shape, finite, inside the container, no overlapping pair."""
    c = config
    if c.dim == 3:
        return placement_3d.validate_initial_state(c, given)
    n = c.n_particles
    pos = np.asarray(given.position, dtype=np.float64)
    vel = np.zeros_like(pos) if given.velocity is None else np.asarray(given.velocity,
                                                                        dtype=np.float64)
    for name, arr, unit in (("position", pos, "m"), ("velocity", vel, "m/s")):
        if arr.shape != (n, 2):
            raise ConfigError(f"InitialState.{name} has shape {arr.shape}, but it must be"
                              f" (n_particles, 2) = ({n}, 2) [{unit}].")
        if not np.all(np.isfinite(arr)):
            bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
            raise ConfigError(f"InitialState.{name}[{bad}] = {arr[bad].tolist()} is not finite"
                              f" [{unit}]: every value must be a finite number.")
    pos = pos.copy()
    if given.checkpoint is not None:
        # The engine's own state (it may hold the small overlaps of resting contacts): only
        # shapes and finiteness are checked, and nothing is moved, so it continues exactly.
        return pos, vel
    pos[:, 0] = np.mod(pos[:, 0], c.width)
    r = c.radius
    tol = 1e-9 * c.diameter
    # The container bottom at the state's time (0 at t = 0).
    z_c = c.amplitude * math.sin(c.angular_frequency * given.time) if given.time else 0.0
    if c.periodic_z:
        pos[:, 1] = np.mod(pos[:, 1], c.height)
    else:
        rel = pos[:, 1] - z_c
        outside = np.nonzero((rel < r - tol) | (rel > c.height - r + tol))[0]
        if outside.size:
            i = int(outside[0])
            raise ConfigError(
                f"InitialState.position[{i}] has z = {pos[i, 1]:.6g} m, outside the container:"
                f" centres must lie in [z_c + d/2, z_c + L_z - d/2] = [{z_c + r:g},"
                f" {z_c + c.height - r:g}] m at t = {given.time:g} s (bottom at z_c ="
                f" {z_c:g} m). Move the particle inside.")
    box = [c.width, c.height if c.periodic_z else 4.0 * c.height]
    tree = cKDTree(np.column_stack([pos[:, 0], pos[:, 1] + (0 if c.periodic_z else c.height)]),
                   boxsize=box)
    pairs = tree.query_pairs(c.diameter - tol, output_type="ndarray")
    if len(pairs):
        i, j = (int(v) for v in pairs[0])
        dist = float(np.hypot(*(pos[i] - pos[j])))
        raise ConfigError(
            f"InitialState.position: particles {i} and {j} overlap ({len(pairs)} overlapping"
            f" pairs in all; e.g. centre distance {dist:.6g} m < d = {c.diameter:g} m). Hard"
            " spheres must start at least one diameter apart: separate them, or let the library"
            " place particles (initial_state=None).")
    return pos, vel
