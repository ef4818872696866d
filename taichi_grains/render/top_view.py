"""Wide three-dimensional layers seen from above: the spheres over the floor, and the map of the
f_d/n phase phi(x, y) where kink lines show (``analysis.layer_map``).

Axes are x and y in diameters; the phase uses a cyclic colour map (``twilight``), so a kink line,
a jump of 2 pi/n, is a sharp change of colour across the layer and a smooth phase gradient is a
smooth one. NumPy and matplotlib only.
"""

from __future__ import annotations

import math

import numpy as np


def draw_top_view(ax, position, width: float, depth: float, diameter: float,
                  container_z: float = 0.0, z_range=None):
    """The spheres of one frame seen from above, coloured by their height above the bottom.

    ``position`` (N, 3) [m]; ``container_z`` the bottom z_c at that frame [m]; ``z_range``
    (lo, hi) of the colour scale [d] (default: the frame's). Returns the scatter artist.
    """
    p = np.asarray(position, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"position has shape {p.shape}: expected (N, 3) centres (x, y, z).")
    x = np.mod(p[:, 0], width) / diameter
    y = np.mod(p[:, 1], depth) / diameter
    h = (p[:, 2] - container_z) / diameter
    order = np.argsort(h)  # the highest spheres on top, as seen from above
    lo, hi = z_range if z_range is not None else (float(h.min()), float(h.max()))
    # Marker size: a sphere's diameter in points, from the axes' width in points.
    fig = ax.figure
    width_pt = ax.get_position().width * fig.get_figwidth() * 72.0
    size = (width_pt / (width / diameter)) ** 2
    art = ax.scatter(x[order], y[order], c=h[order], s=size, cmap="viridis", vmin=lo, vmax=hi,
                     linewidths=0)
    ax.set_xlim(0, width / diameter)
    ax.set_ylim(0, depth / diameter)
    ax.set_aspect("equal")
    ax.set_xlabel("x / d")
    ax.set_ylabel("y / d")
    return art


def draw_phase_map(ax, phase, width: float, depth: float, diameter: float, period: int = 3):
    """The f_d/``period`` phase of one window over the floor, ``phase`` (N_x, N_y) [rad] (NaN:
    no significant phase, drawn white). Returns the image artist."""
    phase = np.asarray(phase, dtype=np.float64)
    if phase.ndim != 2:
        raise ValueError(f"phase has shape {phase.shape}: expected (N_x, N_y).")
    art = ax.imshow(phase.T, origin="lower", cmap="twilight", vmin=-math.pi, vmax=math.pi,
                    extent=(0, width / diameter, 0, depth / diameter), interpolation="nearest",
                    aspect="equal")
    ax.set_xlabel("x / d")
    ax.set_ylabel("y / d")
    return art
