"""How many spheres the initial placement can put into a container: the one rule that both
``SimulationConfig`` (at construction) and ``simulation.placement`` (when it places them) use.

Plain arithmetic on the container's size, no NumPy. ``placement="random"`` is random sequential
addition, which jams near an area fraction of 0.547 in 2D, so it is limited to
``RANDOM_PLACEMENT_LIMIT``; ``placement="lattice"`` puts triangular rows from the bottom, and
holds ``per_row * rows`` spheres (``lattice_rows``).
"""

from __future__ import annotations

import math

__all__ = ["PLACEMENT_GAP", "RANDOM_PLACEMENT_LIMIT", "RANDOM_PLACEMENT_LIMIT_3D",
           "capacity_error", "depth_planes", "lattice_rows"]

# Random sequential addition jams near an area fraction of 0.547 in 2D; stay clear of it.
RANDOM_PLACEMENT_LIMIT = 0.45
# In 3D it jams near a volume fraction of 0.38 (Torquato, Uche & Stillinger 2006); a cell one
# diameter deep holds disks, and 0.30 there is the 2D limit 0.45 (volume = 2/3 d x area).
RANDOM_PLACEMENT_LIMIT_3D = 0.30
# Initial gaps, so that no pair or wall starts in contact (in diameters).
PLACEMENT_GAP = 1e-3


def area_fraction(n: int, diameter: float, width: float, height: float) -> float:
    """N pi d^2 / (4 L_x L_z) [-]."""
    return n * math.pi * diameter**2 / (4 * width * height)


def lattice_rows(diameter: float, width: float,
                 height: float) -> tuple[int, int, float, float, float]:
    """(spheres per row, rows that fit, row spacing in x [m], row distance in z [m], height of
    the first row [m]) of the triangular lattice placement, with ``PLACEMENT_GAP`` between
    neighbours and walls."""
    d = diameter
    gap = PLACEMENT_GAP * d
    per_row = int(width // (d + gap))
    spacing = width / per_row
    # Rows offset by half a spacing; the close-packed row distance keeps neighbours >= d + gap
    # apart whatever the jitter (at most half the spare room per row).
    row_h = (d + gap) * math.sqrt(3.0) / 2.0
    z0 = 0.5 * d + gap
    n_rows_fit = int((height - 0.5 * d - gap - z0) // row_h) + 1 if height > d + 2 * gap else 0
    return per_row, n_rows_fit, spacing, row_h, z0


def volume_fraction(n: int, diameter: float, width: float, depth: float, height: float) -> float:
    """N pi d^3 / (6 L_x L_y L_z) [-]."""
    return n * math.pi * diameter**3 / (6 * width * depth * height)


def depth_planes(diameter: float, depth: float, periodic_y: bool) -> tuple[int, float, float]:
    """(planes of the lattice placement across the depth, their spacing [m], the y of the
    first [m]): planes ``d + gap`` apart between the front and back walls (one plane in the
    middle of a cell less than d + 2 gap deep), or filling a periodic depth."""
    d = diameter
    gap = PLACEMENT_GAP * d
    if periodic_y:
        n_y = max(1, int(depth // (d + gap)))
        return n_y, depth / n_y, 0.5 * depth / n_y
    if depth < d + 2 * gap:
        return 1, 0.0, 0.5 * depth
    n_y = int((depth - d - 2 * gap) // (d + gap)) + 1
    spacing = (depth - d - 2 * gap) / (n_y - 1) if n_y > 1 else 0.0
    return n_y, spacing, 0.5 * d + gap if n_y > 1 else 0.5 * depth


def capacity_error(n: int, diameter: float, width: float, height: float,
                   placement: str, depth: float | None = None, periodic_y: bool = False,
                   periodic_z: bool = False) -> str | None:
    """The ``ConfigError`` message if ``n`` spheres cannot be placed by ``placement`` in the
    container, L_x x L_z, or L_x x depth x L_z in three dimensions (None if they can): field,
    value, rule and fix."""
    if depth is not None:
        return _capacity_error_3d(n, diameter, width, depth, height, placement, periodic_y,
                                  periodic_z)
    if placement == "random":
        phi = area_fraction(n, diameter, width, height)
        if phi > RANDOM_PLACEMENT_LIMIT:
            return (f"SimulationConfig.n_particles = {n} is invalid for placement='random': it"
                    f" fills an area fraction {phi:.3f} of the {width:g} m x {height:g} m"
                    " container, and random placement jams near 0.55 (limit"
                    f" {RANDOM_PLACEMENT_LIMIT}). Use placement='lattice', fewer particles, or a"
                    " larger container.")
        return None
    per_row, n_rows_fit, *_ = lattice_rows(diameter, width, height)
    if math.ceil(n / per_row) > n_rows_fit:
        return (f"SimulationConfig.n_particles = {n} is invalid: at most"
                f" {per_row * n_rows_fit} particles fit in triangular rows of {per_row} in the"
                f" {width:g} m x {height:g} m container. Use fewer particles or a larger"
                " container.")
    return None


def _capacity_error_3d(n, diameter, width, depth, height, placement, periodic_y, periodic_z):
    box = f"{width:g} m x {depth:g} m x {height:g} m"
    if placement == "random":
        phi = volume_fraction(n, diameter, width, depth, height)
        if phi > RANDOM_PLACEMENT_LIMIT_3D:
            return (f"SimulationConfig.n_particles = {n} is invalid for placement='random': it"
                    f" fills a volume fraction {phi:.3f} of the {box} cell, and random placement"
                    f" jams near 0.38 (limit {RANDOM_PLACEMENT_LIMIT_3D}). Use"
                    " placement='lattice', fewer particles, or a larger cell.")
        return None
    per_row, n_rows_fit, *_ = lattice_rows(diameter, width, height)
    n_y = depth_planes(diameter, depth, periodic_y)[0]
    if periodic_z:
        n_rows_fit = max(1, int(height // ((diameter * (1 + PLACEMENT_GAP)) * math.sqrt(3) / 2)))
    room = per_row * n_rows_fit * n_y
    if n > room:
        return (f"SimulationConfig.n_particles = {n} is invalid: at most {room} spheres fit in"
                f" the lattice placement ({n_y} plane(s) across the depth of {per_row} x"
                f" {n_rows_fit} spheres) of the {box} cell. Use fewer particles or a larger"
                " cell.")
    return None
