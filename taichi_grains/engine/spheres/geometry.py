"""The three-dimensional cell: L_x x depth x L_z, periodic in x, walls or periodic in y and z.

Spheres of diameter d move in a box periodic in x (L_x), between a front and a back wall at
y = 0 and y = depth (or periodic in y with ``periodic_y``), and between the bottom z_c(t)
and the lid z_c(t) + L_z that move together as in two dimensions (engine/geometry.py; with
``periodic_z`` there is no container, for the gas checks);
docs/model.md#spheres-in-three-dimensions.

Sizes are compile-time constants of the kernels, as in the 2D engine.
"""


import taichi as ti


@ti.data_oriented
class CellGeometry:
    """Compile-time geometry: d [m], L_x [m], depth L_y [m], L_z [m], ``periodic_y``,
    ``periodic_z``; positions are (x, y, z)."""

    dim = 3

    def __init__(self, diameter: float, width: float, depth: float, height: float,
                 periodic_y: bool, periodic_z: bool):
        self.d = float(diameter)
        self.r = 0.5 * self.d
        self.Lx = float(width)
        self.Ly = float(depth)
        self.Lz = float(height)
        self.periodic_y = bool(periodic_y)
        self.periodic_z = bool(periodic_z)
        self.lengths = (self.Lx, self.Ly, self.Lz)
        self.periodic = (True, self.periodic_y, self.periodic_z)

    @ti.func
    def wrap(self, p):
        """``p`` [m] back into the box along its periodic axes (a step moves far less than one
        period): engine/geometry.wrap's rule by selects, so the drift's loop has no branch
        (the compiler may then round the moved and wrapped sum differently: round-off only)."""
        for a in ti.static(range(3)):
            if ti.static(self.periodic[a]):
                L = self.lengths[a]
                p[a] = ti.select(p[a] >= L, p[a] - L, ti.select(p[a] < 0.0, p[a] + L, p[a]))
        return p

    @ti.func
    def min_image(self, dr):
        """The minimum-image separation [m] of a difference ``dr`` [m]: engine/geometry's
        min_image rule, by selects."""
        for a in ti.static(range(3)):
            if ti.static(self.periodic[a]):
                L = self.lengths[a]
                dr[a] = ti.select(dr[a] > 0.5 * L, dr[a] - L,
                                  ti.select(dr[a] < -0.5 * L, dr[a] + L, dr[a]))
        return dr
