"""Wide three-dimensional layers: local c.m. heights over the floor (x, y), their f_d/n phase,
and the kink lines, as the paper's compartments and kink detector applied strip by strip.

The paper's compartments are vertical strips along x (``compartments.py``). A layer that is also
wide in y is cut into N_x x N_y columns of the floor, each of area (L_x / N_x) x (L_y / N_y),
and z_jk(t) is the c.m. height of the spheres above column (j, k). Along each strip k of fixed y
the paper's analysis applies unchanged: ``detect_kinks`` on z_jk(t) over j gives that strip's
f_d/n phase per window and compartment, its kinks and its fronts (docs/kinks.md). Phases are
referred to t = 0 in every strip, so stacking them gives a map phi(x, y) per window in which a
kink line across the layer shows as a line where the phase jumps by 2 pi/n.

NumPy only (no Taichi).
"""

from __future__ import annotations

import numpy as np

from .centre_of_mass import check_frame
from .kinks import detect_kinks

_CHUNK_ELEMENTS = 1 << 21


def column_com_height(position, width: float, depth: float, n_x: int, n_y: int,
                      container_z=None, frame: str = "lab") -> np.ndarray:
    """Local c.m. height z_jk = sum_{i over column (j, k)} z_i / N_jk per frame [m].

    Parameters
    ----------
    position : (F, N, 3) array
        Sphere centres (x, y, z), lab frame [m]; x and y are wrapped into the layer.
    width, depth : float
        L_x and L_y [m].
    n_x, n_y : int
        Columns along x and y [-].
    container_z : (F,) array or None
        Bottom height z_c(t) [m]; needed for ``frame="container"``.
    frame : {"lab", "container"}

    Returns
    -------
    (F, n_x, n_y) float64 [m], NaN where a column is empty.
    """
    check_frame(frame)
    position = np.asarray(position)
    if position.ndim != 3 or position.shape[2] != 3:
        raise ValueError(f"position has shape {position.shape}: expected (F, N, 3) centres"
                         " (x, y, z) of spheres.")
    for name, value in (("width", width), ("depth", depth)):
        if not value > 0:
            raise ValueError(f"{name} = {value!r} m is invalid: it must be > 0.")
    for name, value in (("n_x", n_x), ("n_y", n_y)):
        if int(value) != value or value < 1:
            raise ValueError(f"{name} = {value!r} is invalid: it must be an integer >= 1.")
    n_frames, n_particles = position.shape[:2]
    if frame == "container":
        if container_z is None:
            raise ValueError("frame = 'container' needs container_z (the bottom height per"
                             " frame).")
        container_z = np.asarray(container_z, dtype=np.float64)
        if container_z.shape != (n_frames,):
            raise ValueError(f"container_z has shape {container_z.shape}, expected"
                             f" ({n_frames},).")
    n_cells = n_x * n_y
    out = np.empty((n_frames, n_cells), dtype=np.float64)
    step = max(1, _CHUNK_ELEMENTS // max(1, n_particles))
    for start in range(0, n_frames, step):
        s = slice(start, min(n_frames, start + step))
        p = position[s].astype(np.float64)
        j = np.clip(np.floor(np.mod(p[..., 0], width) * (n_x / width)), 0, n_x - 1)
        k = np.clip(np.floor(np.mod(p[..., 1], depth) * (n_y / depth)), 0, n_y - 1)
        f = p.shape[0]
        label = (np.arange(f)[:, None] * n_cells + j.astype(np.int64) * n_y
                 + k.astype(np.int64)).ravel()
        z = p[..., 2]
        if frame == "container":
            z = z - container_z[s, None]
        count = np.bincount(label, minlength=f * n_cells)
        total = np.bincount(label, weights=z.ravel(), minlength=f * n_cells)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[s] = (total / count).reshape(f, n_cells)
    return out.reshape(n_frames, n_x, n_y)


def kinks_by_strip(heights, time, drive_frequency: float, width: float, period: int = 3,
                   **options) -> tuple:
    """``detect_kinks`` along x in every strip k of ``heights`` (F, N_x, N_y) [m]; one
    ``KinkResult`` per strip (``options`` go to ``detect_kinks``)."""
    heights = np.asarray(heights)
    if heights.ndim != 3:
        raise ValueError(f"heights has shape {heights.shape}: expected (F, N_x, N_y) column"
                         " heights (column_com_height).")
    return tuple(detect_kinks(heights[:, :, k], time, drive_frequency, width, period,
                              **options) for k in range(heights.shape[2]))


def phase_map(strips) -> np.ndarray:
    """The f_d/n phase phi(window, x, y) [rad] of ``kinks_by_strip`` results, (W, N_x, N_y);
    NaN where a cell has no significant phase."""
    return np.stack([r.phase for r in strips], axis=-1)


def kink_line_summary(strips) -> dict:
    """Counts and speeds of the strips' fronts: strips with a period-n component, the mean
    number of fronts per strip and window, the fronts, the traveling ones, and their median
    |speed| [m/s] (NaN if none travel)."""
    fronts = [f for r in strips for f in r.fronts]
    traveling = [f for f in fronts if f.traveling]
    counts = np.array([np.mean(r.count) if len(r.count) else 0.0 for r in strips])
    return {
        "strips": len(strips),
        "strips_with_period": int(sum(r.has_period for r in strips)),
        "mean_fronts_per_strip": float(counts.mean()) if counts.size else 0.0,
        "fronts": len(fronts),
        "traveling": len(traveling),
        "median_speed": (float(np.median([abs(f.speed) for f in traveling])) if traveling
                         else float("nan")),
    }
