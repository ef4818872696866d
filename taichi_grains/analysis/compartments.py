"""Horizontal compartments: local c.m. heights and granular temperature (paper, section 4).

The container is cut into N_c = 50 vertical strips of width L_x / N_c (4 d in the paper); with x
periodic, particle i is in strip j = floor((x_i mod L_x) / (L_x / N_c)).

Granular temperature, **the paper's definition** (docs/model.md#observables and finding 5), per
strip and
frame:

    vbar_j = sum_i v_i / N_j,        T_j = sum_i ``|v_i - vbar_j|^2`` / N_j     [m^2/s^2]

summed over **all** velocity components (v_x and v_z; v_x, v_y and v_z for spheres in three
dimensions, whose strips span the whole depth). In 2D this is 2 T_kin / m, twice the
per-component kinetic temperature that the hard-disk kinetic theory
(docs/validation.md#where-the-expected-numbers-come-from) uses, so it
is *not* that quantity. The mean over strips is T_bar = (1/N_c') sum_j T_j, unweighted, over the
N_c' strips holding at least ``min_count`` (default 2) particles; the paper does not say how it
treats strips with fewer. The rescaled temperature is T~ = T_bar / v0^2 with
v0 = Gamma g / (2 pi f).
The paper reports its steady-state time mean, T~_wet = 0.039 and T~_dry = 0.061 at the Fig. 1
point.

Velocities are those recorded at the frames, i.e. the velocities *after* the time step that ends
at the frame (``Trajectory.velocity``), so they are post-collision values.

Everything is vectorised with ``np.bincount`` on (frame, strip) labels, in chunks of frames to
bound memory; 25 000 frames of 700 particles take about a second.
"""

from __future__ import annotations

import numpy as np

from .centre_of_mass import check_frame

N_COMPARTMENTS = 50
"""The paper's number of compartments N_c [-]."""

_CHUNK_ELEMENTS = 1 << 21


def compartment_index(position_x, width: float, n_compartments: int = N_COMPARTMENTS):
    """Strip index j in 0..N_c-1 of each x [m] (periodic: x is wrapped into [0, L_x))."""
    if not width > 0:
        raise ValueError(f"width = {width!r} m is invalid: it must be > 0.")
    if int(n_compartments) != n_compartments or n_compartments < 1:
        raise ValueError(f"n_compartments = {n_compartments!r} is invalid: it must be an"
                         " integer >= 1.")
    x = np.mod(np.asarray(position_x, dtype=np.float64), width)
    j = np.floor(x * (n_compartments / width)).astype(np.int64)
    # x a rounding error below L_x can wrap to exactly L_x.
    return np.clip(j, 0, n_compartments - 1)


def compartment_centres(width: float, n_compartments: int = N_COMPARTMENTS) -> np.ndarray:
    """x of the strip centres, (j + 1/2) L_x / N_c [m]."""
    return (np.arange(n_compartments) + 0.5) * (width / n_compartments)


def _chunks(n_frames: int, n_particles: int):
    step = max(1, _CHUNK_ELEMENTS // max(1, n_particles))
    for start in range(0, n_frames, step):
        yield slice(start, min(n_frames, start + step))


def _labels(x_chunk, width, n_compartments):
    f = x_chunk.shape[0]
    j = compartment_index(x_chunk, width, n_compartments)
    return (np.arange(f)[:, None] * n_compartments + j).ravel()


def compartment_counts(position_x, width: float,
                       n_compartments: int = N_COMPARTMENTS) -> np.ndarray:
    """Particles per strip and frame, N_j, shape (F, N_c) [-]."""
    x = np.asarray(position_x)
    if x.ndim != 2:
        raise ValueError(f"position_x has shape {x.shape}: expected (F, N).")
    out = np.empty((x.shape[0], n_compartments), dtype=np.int64)
    for s in _chunks(*x.shape):
        lab = _labels(x[s], width, n_compartments)
        out[s] = np.bincount(lab, minlength=out[s].size).reshape(-1, n_compartments)
    return out


def compartment_com_height(position, width: float, container_z=None,
                           n_compartments: int = N_COMPARTMENTS, frame: str = "lab") -> np.ndarray:
    """Local c.m. height z_j = sum_{i in j} z_i / N_j per frame and strip [m] (Fig. 1, Fig. 5).

    Parameters
    ----------
    position : (F, N, 2) or (F, N, 3) array
        Particle centres (x, z) or (x, y, z), lab frame [m]; a strip spans the whole depth.
    width : float
        Container width L_x [m].
    container_z : (F,) array or None
        Bottom height z_c(t) [m]; needed for ``frame="container"``.
    n_compartments : int
        N_c [-] (paper: 50).
    frame : {"lab", "container"}
        Heights in the lab frame, or above the container bottom (z - z_c).

    Returns
    -------
    (F, N_c) float64 [m], NaN where a strip is empty.
    """
    check_frame(frame)
    position = np.asarray(position)
    if position.ndim != 3 or position.shape[2] not in (2, 3):
        raise ValueError(f"position has shape {position.shape}: expected (F, N, 2) or"
                         " (F, N, 3).")
    n_frames, n_particles = position.shape[:2]
    if frame == "container":
        if container_z is None:
            raise ValueError("frame = 'container' needs container_z (the bottom height per frame).")
        container_z = np.asarray(container_z, dtype=np.float64)
        if container_z.shape != (n_frames,):
            raise ValueError(f"container_z has shape {container_z.shape}, expected ({n_frames},).")
    out = np.empty((n_frames, n_compartments), dtype=np.float64)
    for s in _chunks(n_frames, n_particles):
        lab = _labels(position[s, :, 0], width, n_compartments)
        size = out[s].size
        z = position[s, :, -1].astype(np.float64)  # z is the last component in 2D and 3D
        if frame == "container":
            z = z - container_z[s, None]
        count = np.bincount(lab, minlength=size)
        total = np.bincount(lab, weights=z.ravel(), minlength=size)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[s] = (total / count).reshape(-1, n_compartments)
    return out


def compartment_com_height_of(traj, n_compartments: int = N_COMPARTMENTS,
                              frame: str = "lab") -> np.ndarray:
    """``compartment_com_height`` of a ``Trajectory`` [m], (F, N_c)."""
    return compartment_com_height(traj.position, traj.config.width, traj.container_z,
                                  n_compartments=n_compartments, frame=frame)


def granular_temperature(velocity, position_x, width: float,
                         n_compartments: int = N_COMPARTMENTS, min_count: int = 2) -> np.ndarray:
    """The paper's granular temperature per strip, T_j = sum_i ``|v_i - vbar_j|^2`` / N_j [m^2/s^2].

    All velocity components are summed (2 T_kin / m in 2D; see the module docstring). Computed
    in two passes (strip means, then squared deviations), so a rigidly moving strip gives 0 to
    round-off instead of the cancellation error of <v^2> - <v>^2.

    Parameters
    ----------
    velocity : (F, N, D) array
        Particle velocities at the frames (post-step), D = 2 for (v_x, v_z) [m/s].
    position_x : (F, N) array
        Particle x at the same frames [m] (the strip of each particle).
    width : float
        Container width L_x [m].
    n_compartments : int
        N_c [-] (paper: 50).
    min_count : int
        Strips with fewer particles get NaN [-] (default 2: one particle has T_j = 0 by
        definition, which would bias T_bar low).

    Returns
    -------
    (F, N_c) float64 [m^2/s^2], NaN where N_j < min_count.
    """
    v = np.asarray(velocity)
    x = np.asarray(position_x)
    if v.ndim == 2:
        v = v[..., None]
    if v.ndim != 3 or x.shape != v.shape[:2]:
        raise ValueError(f"velocity {np.shape(velocity)} and position_x {x.shape} must be"
                         " (F, N, D) and (F, N).")
    if min_count < 1:
        raise ValueError(f"min_count = {min_count!r} is invalid: it must be >= 1.")
    n_frames, n_particles, n_dim = v.shape
    out = np.empty((n_frames, n_compartments), dtype=np.float64)
    for s in _chunks(n_frames, n_particles * n_dim):
        lab = _labels(x[s], width, n_compartments)
        size = out[s].size
        vs = v[s].astype(np.float64).reshape(-1, n_dim)
        count = np.bincount(lab, minlength=size)
        safe = np.maximum(count, 1)
        dev2 = np.zeros(lab.shape[0], dtype=np.float64)
        for k in range(n_dim):
            mean_k = np.bincount(lab, weights=vs[:, k], minlength=size) / safe
            dev2 += (vs[:, k] - mean_k[lab]) ** 2
        t = np.bincount(lab, weights=dev2, minlength=size) / safe
        t[count < min_count] = np.nan
        out[s] = t.reshape(-1, n_compartments)
    return out


def mean_temperature(velocity, position_x, width: float, n_compartments: int = N_COMPARTMENTS,
                     min_count: int = 2) -> np.ndarray:
    """T_bar per frame: unweighted mean of T_j over strips with N_j >= min_count [m^2/s^2].

    NaN for a frame with no such strip.
    """
    t = granular_temperature(velocity, position_x, width, n_compartments, min_count)
    valid = np.isfinite(t)
    n_valid = valid.sum(axis=1)
    total = np.where(valid, t, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n_valid > 0, total / np.maximum(n_valid, 1), np.nan)


def rescaled_temperature(velocity, position_x, width: float, peak_velocity: float,
                         n_compartments: int = N_COMPARTMENTS, min_count: int = 2) -> np.ndarray:
    """T~ = T_bar / v0^2 per frame [-] (paper, section 4, Fig. 6).

    ``peak_velocity`` is v0 = Gamma g / (2 pi f) [m/s] (``SimulationConfig.peak_velocity``).
    """
    if not peak_velocity > 0:
        raise ValueError(f"peak_velocity = {peak_velocity!r} m/s is invalid: T~ = T_bar / v0^2"
                         " needs v0 > 0 (a driven container, gamma > 0).")
    return mean_temperature(velocity, position_x, width, n_compartments,
                            min_count) / peak_velocity**2


def rescaled_temperature_of(traj, n_compartments: int = N_COMPARTMENTS,
                            min_count: int = 2) -> np.ndarray:
    """``rescaled_temperature`` of a ``Trajectory`` per frame [-]."""
    return rescaled_temperature(traj.velocity, traj.position[..., 0], traj.config.width,
                                traj.config.peak_velocity, n_compartments, min_count)
