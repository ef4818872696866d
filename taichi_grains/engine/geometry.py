"""The container: periodic wrap and minimum image, and the sinusoidal motion of bottom and lid.

The cell is L_x wide (periodic in x) and L_z high between a bottom at z_c(t) and a lid at
z_c(t) + L_z that move together (paper, Methods; docs/model.md#container):

    z_c(t) = A sin(omega t),    v_c(t) = A omega cos(omega t),    z_c''(t) = -omega^2 z_c(t),

with A = Gamma g / omega^2. With ``periodic_z`` there are no walls and z is periodic too.

The sizes are compile-time constants of the kernels: runtime integers and lengths in index
arithmetic and wraps are slower (docs/performance.md#traps-of-taichi-on-a-cpu).
"""


import math

import taichi as ti


@ti.func
def wrap(v, period):
    """``v`` [m] back into [0, period); a step moves far less than one period."""
    if v >= period:
        v -= period
    elif v < 0.0:
        v += period
    return v


@ti.func
def min_image(dv, period):
    """The minimum-image separation [m] of a difference ``dv`` [m] along a periodic axis."""
    if dv > 0.5 * period:
        dv -= period
    elif dv < -0.5 * period:
        dv += period
    return dv


@ti.func
def container_z(amplitude, omega, t):
    """Height of the container bottom z_c(t) = A sin(omega t) [m] at time ``t`` [s]."""
    return amplitude * ti.sin(omega * t)


@ti.func
def container_v(amplitude, omega, t):
    """Velocity of bottom and lid v_c(t) = A omega cos(omega t) [m/s] at time ``t`` [s]."""
    w = omega
    return amplitude * w * ti.cos(w * t)


@ti.data_oriented
class Geometry:
    """Compile-time geometry of one engine: diameter d [m], width L_x [m], height L_z [m],
    ``periodic_z``, and the rows of height (1 + skin) d that order the pair list.

    ``dim`` is the number of space dimensions (2: disks in the x-z plane). The physics that is
    the same in two and three dimensions (the smooth pair impulse, the restitution laws, the
    wall's normal rebound) is written for vectors of ``dim`` components, so a third dimension
    adds components, not a second copy of that code.
    """

    dim = 2

    def __init__(self, diameter: float, width: float, height: float, periodic_z: bool,
                 skin: float):
        self.d = float(diameter)
        self.r = 0.5 * self.d
        self.Lx = float(width)
        self.Lz = float(height)
        self.periodic_z = bool(periodic_z)
        self.reach = self.d * (1.0 + skin)  # pair-list distance [m]
        if self.Lx < 2 * self.reach or (self.periodic_z and self.Lz < 2 * self.reach):
            raise ValueError("each periodic direction must be at least 2 (1 + SKIN) d long")
        # Rows of height (1 + skin) d order the pair list bottom row first.
        self.n_rows = max(1, int(math.floor(self.Lz / self.reach)))
        self.row_h = self.Lz / self.n_rows

    @ti.func
    def wrap_x(self, xv):
        return wrap(xv, self.Lx)

    @ti.func
    def wrap_z(self, zv):
        return wrap(zv, self.Lz)

    @ti.func
    def min_image_x(self, dx):
        return min_image(dx, self.Lx)

    @ti.func
    def min_image_z(self, dz):
        if ti.static(self.periodic_z):
            dz = min_image(dz, self.Lz)
        return dz
