"""Initial states of spheres in three dimensions: placement from a seed and validation.

Host side, NumPy only; ``simulation.placement`` dispatches here for a config with a ``depth``.
Positions (x, y, z) are in the lab frame at t = 0, with the bottom at z = 0, the front and back
walls at y = 0 and y = depth (docs/model.md#spheres-in-three-dimensions).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ..capacity import PLACEMENT_GAP, capacity_error, depth_planes, lattice_rows
from ..errors import ConfigError


def _centre_ranges(c):
    """Per axis (lo, hi) of the centres [m]: walls keep them a radius (and a gap) inside."""
    r = c.radius * (1 + 2 * PLACEMENT_GAP)
    y = (0.0, c.depth) if c.periodic_y else (min(r, 0.5 * c.depth), max(c.depth - r,
                                                                        0.5 * c.depth))
    z = (0.0, c.height) if c.periodic_z else (r, c.height - r)
    return (0.0, c.width), y, z


def random_positions(c) -> np.ndarray:
    """Non-overlapping random sequential placement of spheres from ``c.seed`` -> (N, 3) [m]."""
    message = capacity_error(c.n_particles, c.diameter, c.width, c.height, "random",
                             depth=c.depth, periodic_y=c.periodic_y, periodic_z=c.periodic_z)
    if message:
        raise ConfigError(message)
    rng = np.random.default_rng(c.seed)
    d = c.diameter * (1.0 + PLACEMENT_GAP)
    d2 = d * d
    lengths = (c.width, c.depth, c.height)
    periodic = (True, c.periodic_y, c.periodic_z)
    ranges = _centre_ranges(c)
    lo = [a for a, _ in ranges]
    span = [b - a for a, b in ranges]
    shape = [max(1, int(length // d)) for length in lengths]
    cell = [length / k for length, k in zip(lengths, shape)]
    # Each axis's neighbour cells of a cell index (wrapped, or cut at a wall), made once.
    around = [[sorted({(k + o) % n if per else k + o for o in (-1, 0, 1)
                       if per or 0 <= k + o < n}) for k in range(n)]
              for n, per in zip(shape, periodic)]
    grid: dict[tuple, list[int]] = {}
    pos: list[tuple] = []
    # Candidates come in blocks from one generator, so the result depends only on the seed.
    # Plain floats in the loop: the same IEEE operations as NumPy's, without its per-call cost.
    block = rng.random((4096, 3)).tolist()
    used = 0
    for i in range(c.n_particles):
        for _attempt in range(200_000):
            if used == len(block):
                block = rng.random((4096, 3)).tolist()
                used = 0
            p = [lo[a] + block[used][a] * span[a] for a in range(3)]
            used += 1
            key = tuple(min(int(p[a] // cell[a]), shape[a] - 1) for a in range(3))
            if _clear(p, key, grid, pos, around, lengths, periodic, d2):
                pos.append(tuple(p))
                grid.setdefault(key, []).append(i)
                break
        else:
            raise ConfigError(
                f"SimulationConfig.n_particles = {c.n_particles} did not fit by random placement"
                f" (placed {i}; volume fraction {c.volume_fraction:.3f}). Use"
                " placement='lattice', fewer particles, or a larger cell.")
    return np.array(pos, dtype=np.float64).reshape(c.n_particles, 3)


def _clear(p, key, grid, pos, around, lengths, periodic, d2) -> bool:
    """Whether a sphere at ``p`` [m] keeps the distance sqrt(``d2``) from every placed one in
    the cells around ``key`` (minimum image along the periodic axes)."""
    for kx in around[0][key[0]]:
        for ky in around[1][key[1]]:
            for kz in around[2][key[2]]:
                for j in grid.get((kx, ky, kz), ()):
                    q = pos[j]
                    r2 = 0.0
                    for a in range(3):
                        dr = p[a] - q[a]
                        if periodic[a]:
                            dr = dr - lengths[a] * round(dr / lengths[a])
                        r2 += dr * dr
                    if r2 < d2:
                        return False
    return True


def lattice_positions(c) -> np.ndarray:
    """The two-dimensional triangular rows from the bottom in planes across the depth, bottom
    rows of every plane first, jittered in x by ``c.seed`` -> (N, 3) [m]."""
    d = c.diameter
    gap = PLACEMENT_GAP * d
    message = capacity_error(c.n_particles, d, c.width, c.height, "lattice", depth=c.depth,
                             periodic_y=c.periodic_y, periodic_z=c.periodic_z)
    if message:
        raise ConfigError(message)
    per_row, _, spacing, row_h, z0 = lattice_rows(d, c.width, c.height)
    n_y, y_spacing, y0 = depth_planes(d, c.depth, c.periodic_y)
    rng = np.random.default_rng(c.seed)
    k = np.arange(c.n_particles)
    row, plane, col = k // (per_row * n_y), (k // per_row) % n_y, k % per_row
    jitter = (rng.random(c.n_particles) - 0.5) * 0.5 * (spacing - d - gap)
    x = (col + 0.5 * ((row + plane) % 2) + 0.25) * spacing + jitter
    return np.column_stack([np.mod(x, c.width), y0 + plane * y_spacing, z0 + row * row_h])


def validate_initial_state(c, given):
    """Check a user-given state of spheres: shape (N, 3), finite, inside the cell, no overlap."""
    n = c.n_particles
    pos = np.asarray(given.position, dtype=np.float64)
    vel = np.zeros_like(pos) if given.velocity is None else np.asarray(given.velocity,
                                                                        dtype=np.float64)
    for name, arr, unit in (("position", pos, "m"), ("velocity", vel, "m/s")):
        if arr.shape != (n, 3):
            raise ConfigError(f"InitialState.{name} has shape {arr.shape}, but it must be"
                              f" (n_particles, 3) = ({n}, 3) [{unit}] for spheres in three"
                              " dimensions (SimulationConfig.depth is set).")
        if not np.all(np.isfinite(arr)):
            bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
            raise ConfigError(f"InitialState.{name}[{bad}] = {arr[bad].tolist()} is not finite"
                              f" [{unit}]: every value must be a finite number.")
    pos = pos.copy()
    if given.checkpoint is not None:
        return pos, vel  # the engine's own state: continued exactly, nothing moved
    pos[:, 0] = np.mod(pos[:, 0], c.width)
    r = c.radius
    tol = 1e-9 * c.diameter
    z_c = c.amplitude * math.sin(c.angular_frequency * given.time) if given.time else 0.0
    checks = []
    if c.periodic_y:
        pos[:, 1] = np.mod(pos[:, 1], c.depth)
    else:
        checks.append(("y", 1, 0.0, c.depth))
    if c.periodic_z:
        pos[:, 2] = np.mod(pos[:, 2], c.height)
    else:
        checks.append(("z", 2, z_c, c.height))
    for axis_name, a, low, length in checks:
        rel = pos[:, a] - low
        outside = np.nonzero((rel < r - tol) | (rel > length - r + tol))[0]
        if outside.size:
            i = int(outside[0])
            raise ConfigError(
                f"InitialState.position[{i}] has {axis_name} = {pos[i, a]:.6g} m, outside the"
                f" cell: centres must lie in [{low + r:g}, {low + length - r:g}] m along"
                f" {axis_name} at t = {given.time:g} s. Move the sphere inside.")
    box = [c.width, c.depth if c.periodic_y else 4 * c.depth,
           c.height if c.periodic_z else 4 * c.height]
    shift = np.array([0.0, 0.0 if c.periodic_y else c.depth, 0.0 if c.periodic_z else c.height])
    tree = cKDTree(pos + shift, boxsize=box)
    pairs = tree.query_pairs(c.diameter - tol, output_type="ndarray")
    if len(pairs):
        i, j = (int(v) for v in pairs[0])
        raise ConfigError(
            f"InitialState.position: spheres {i} and {j} overlap ({len(pairs)} overlapping pairs"
            f" in all; d = {c.diameter:g} m). Hard spheres must start at least one diameter"
            " apart: separate them, or let the library place them (initial_state=None).")
    return pos, vel


def initial_spin(c, given) -> np.ndarray:
    """Spins at t = 0, (N, 3) [rad/s]: zeros, or the user's, checked."""
    n = c.n_particles
    if given is None or given.angular_velocity is None:
        return np.zeros((n, 3))
    spin = np.asarray(given.angular_velocity, dtype=np.float64)
    if spin.shape != (n, 3):
        raise ConfigError(f"InitialState.angular_velocity has shape {spin.shape}, but it must be"
                          f" (n_particles, 3) = ({n}, 3) [rad/s] for spheres in three"
                          " dimensions.")
    if not np.all(np.isfinite(spin)):
        raise ConfigError("InitialState.angular_velocity holds a value that is not finite"
                          " [rad/s]: every value must be a finite number.")
    if not c.rough and np.any(spin != 0):
        raise ConfigError("InitialState.angular_velocity is non-zero, but smooth spheres"
                          " (SimulationConfig.friction = None and wall_friction = None) never"
                          " spin. Set friction=tg.CoulombFriction(...), or drop the spins.")
    return spin


# The sphere engine's checkpoint (engine/spheres/state.py, CHECKPOINT_KEYS), and its pair
# list's capacity per sphere (engine/spheres/engine.py, PAIRS_PER_SPHERE; a test keeps the two
# equal without this module importing Taichi).
CHECKPOINT_FIELDS = ("step", "built", "build_position", "mean_shift", "pair_p", "pair_q")
PAIRS_PER_SPHERE = 24


def checkpoint_refusal(n: int, what: str, engine: str, bodies: str) -> ConfigError:
    """The ``ConfigError`` for a checkpoint that ``what`` (a damaged or foreign one) of a run of
    ``n`` ``bodies`` in ``engine`` (shared by the 2D and the sphere engine's checks)."""
    return ConfigError(f"InitialState.checkpoint {what}: it is not the {engine} of a run of"
                       f" this config ({n} {bodies}; a damaged file, or another run's). Continue"
                       " from the run's own file with InitialState.from_trajectory, or drop the"
                       " checkpoint (the continuation is then not bit for bit).")


def check_checkpoint_head(cp, fields, bad) -> None:
    """What every checkpoint must be: a dict with ``fields``, an integer step >= 0, and a
    boolean ``built`` where present; ``bad(what)`` raises."""
    if not isinstance(cp, dict):
        bad(f"is a {type(cp).__name__}, not a dict")
    missing = [k for k in fields if k not in cp]
    if missing:
        bad(f"lacks {missing}")
    step = cp["step"]
    if not isinstance(step, (int, np.integer)) or isinstance(step, bool) or step < 0:
        bad(f"has step = {step!r} (an integer >= 0)")
    if not isinstance(cp.get("built", True), bool):
        bad(f"has built = {cp['built']!r} (True or False)")


def check_checkpoint(c, cp) -> None:
    """``ConfigError`` unless ``cp`` is bookkeeping a sphere run of ``c`` could have written."""
    n = c.n_particles

    def bad(what: str):
        raise checkpoint_refusal(n, what, "sphere engine's bookkeeping", "spheres")

    check_checkpoint_head(cp, CHECKPOINT_FIELDS, bad)
    try:
        build = np.asarray(cp["build_position"], dtype=np.float64)
        shift = np.asarray(cp["mean_shift"], dtype=np.float64)
        p, q = np.asarray(cp["pair_p"]), np.asarray(cp["pair_q"])
    except (TypeError, ValueError) as err:
        bad(f"holds a value that is not a number ({err})")
    if build.shape != (n, 3) or not np.all(np.isfinite(build)):
        bad(f"has build_position of shape {build.shape} (finite numbers of shape ({n}, 3))")
    if shift.shape != (3,) or not np.all(np.isfinite(shift)):
        bad(f"has mean_shift of shape {shift.shape} (three finite numbers)")
    if p.shape != q.shape or p.ndim != 1 or p.size > PAIRS_PER_SPHERE * n or (p.size and (
            p.dtype.kind not in "iu" or min(p.min(), q.min()) < 0
            or max(p.max(), q.max()) >= n or np.any(p == q))):
        bad(f"has a pair list ({p.size} and {q.size} entries) that is not pairs of spheres"
            f" 0..{n - 1}, at most {PAIRS_PER_SPHERE} per sphere")
