"""How many spheres the initial placement can put into a container: the one rule that both
``SimulationConfig`` (at construction) and ``simulation.placement`` (when it places them) use.

Plain arithmetic on the container's size, no NumPy. ``placement="random"`` is random sequential
addition, which jams near an area fraction of 0.547 in 2D, so it is limited to
``RANDOM_PLACEMENT_LIMIT``; ``placement="lattice"`` puts triangular rows from the bottom, and
holds ``per_row * rows`` spheres (``lattice_rows``).
"""

from __future__ import annotations

import math

__all__ = ["PLACEMENT_GAP", "RANDOM_PLACEMENT_LIMIT", "capacity_error", "lattice_rows"]

# Random sequential addition jams near an area fraction of 0.547 in 2D; stay clear of it.
RANDOM_PLACEMENT_LIMIT = 0.45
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


def capacity_error(n: int, diameter: float, width: float, height: float,
                   placement: str) -> str | None:
    """The ``ConfigError`` message if ``n`` spheres cannot be placed by ``placement`` in the
    container (None if they can): field, value, rule and fix."""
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
