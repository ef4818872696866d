"""Free flight between impacts: the exact ballistic drift under gravity (step 1 of a step).

Over one step dt every particle moves on its parabola (docs/model.md#time-step),

    x' = x + v_x dt (wrapped into [0, L_x)),   z' = z + v_z dt - g dt^2 / 2,   v_z' = v_z - g dt.

The same pass measures what the neighbour list's rebuild test needs (engine/neighbours.py):
each particle's displacement since the last build, its deviation from the common shift, and
the two largest deviations. Fusing the test into the drift saves a second pass over all
particles; code added to this loop changes how the compiler orders its sums (Taichi compiles
with fast math), and with them the rebuild decisions and the trajectories, so it holds the
drift and the test's sums and nothing else.
"""


import taichi as ti

from .neighbours import exceeds_skin


@ti.data_oriented
class Drift:
    """The drift of one engine's systems (``state``: ``SystemState``; ``geometry``)."""

    def __init__(self, state, geometry, skin_length: float):
        self.s = state
        self.g = geometry
        self.skin_length = float(skin_length)  # [m]

    @ti.func
    def predicted_shift(self, b, dt, g):
        """The common shift (s_x, s_z) [m] since the last build, predicted for the end of this
        step from the last step's mean shift and mean velocity."""
        s = self.s
        drop = 0.5 * g * dt * dt
        sx = s.mean_shift[b, 0] + s.mean_v[b, 0] * dt
        sz = s.mean_shift[b, 1] + s.mean_v[b, 1] * dt - drop
        return sx, sz

    @ti.func
    def particle(self, b, i, dt, drop, g, sx, sz):
        """Drift particle ``i``; returns its displacement since the last build (dx, dz) [m] and
        the squared deviation of that from the common shift [m^2]."""
        s = self.s
        real = s.real
        xi = self.g.wrap_x(s.x[b, i] + s.vx[b, i] * dt)
        zi = s.z[b, i] + s.vz[b, i] * dt - drop
        if ti.static(self.g.periodic_z):
            zi = self.g.wrap_z(zi)
        s.x[b, i] = ti.cast(xi, real)
        s.z[b, i] = ti.cast(zi, real)
        s.vz[b, i] = ti.cast(s.vz[b, i] - g * dt, real)
        dxi = self.g.min_image_x(xi - s.x0[b, i])
        dzi = self.g.min_image_z(zi - s.z0[b, i])
        mx = dxi - sx
        mz = dzi - sz
        return dxi, dzi, mx * mx + mz * mz

    @ti.func
    def all(self, b, n, dt, g):
        """Drift every particle of system ``b``; returns 1 if the pair list must be rebuilt."""
        # A common shift s of all particles changes no pair distance, so the distance of a pair
        # can have shrunk by at most |dr_i - s| + |dr_j - s| since the last build, for any s
        # (docs/model.md#neighbour-list). s is the mean displacement since the build, predicted
        # from the last step's mean and mean velocity (one pass instead of two), so the layer's
        # collective flight and impacts cost no rebuilds.
        s = self.s
        drop = 0.5 * g * dt * dt
        sx, sz = self.predicted_shift(b, dt, g)
        tx = 0.0
        tz = 0.0
        # The two largest deviations, kept by four trackers (particles i mod 4) and merged:
        # four short dependency chains instead of one long one (one chain cost ~1.2 us of a
        # ~7 us dry step); the same two values.
        f0 = 0.0
        s0 = 0.0
        f1 = 0.0
        s1 = 0.0
        f2 = 0.0
        s2 = 0.0
        f3 = 0.0
        s3 = 0.0
        for h in range(n // 4):
            i = 4 * h
            dx0, dz0, m0 = self.particle(b, i, dt, drop, g, sx, sz)
            dx1, dz1, m1 = self.particle(b, i + 1, dt, drop, g, sx, sz)
            dx2, dz2, m2 = self.particle(b, i + 2, dt, drop, g, sx, sz)
            dx3, dz3, m3 = self.particle(b, i + 3, dt, drop, g, sx, sz)
            tx += dx0
            tz += dz0
            tx += dx1
            tz += dz1
            tx += dx2
            tz += dz2
            tx += dx3
            tz += dz3
            s0 = ti.max(s0, ti.min(f0, m0))
            f0 = ti.max(f0, m0)
            s1 = ti.max(s1, ti.min(f1, m1))
            f1 = ti.max(f1, m1)
            s2 = ti.max(s2, ti.min(f2, m2))
            f2 = ti.max(f2, m2)
            s3 = ti.max(s3, ti.min(f3, m3))
            f3 = ti.max(f3, m3)
        for i in range(4 * (n // 4), n):
            dxi, dzi, mi = self.particle(b, i, dt, drop, g, sx, sz)
            tx += dxi
            tz += dzi
            s0 = ti.max(s0, ti.min(f0, mi))
            f0 = ti.max(f0, mi)
        # Merge: the largest of the four maxima, and the largest of everything else.
        fa = ti.max(f0, f1)
        fb = ti.max(f2, f3)
        first2 = ti.max(fa, fb)
        second2 = ti.max(ti.max(ti.max(s0, s1), ti.max(s2, s3)),
                         ti.max(ti.min(f0, f1), ti.min(f2, f3)))
        second2 = ti.max(second2, ti.min(fa, fb))
        s.mean_shift[b, 0] = tx / n
        s.mean_shift[b, 1] = tz / n
        return exceeds_skin(first2, second2, self.skin_length)

    @ti.func
    def mean_velocity(self, b, n):
        """Mean velocity [m/s] after the step: predicts the next step's common shift."""
        s = self.s
        svx = 0.0
        svz = 0.0
        for i in range(n):
            svx += s.vx[b, i]
            svz += s.vz[b, i]
        s.mean_v[b, 0] = svx / n
        s.mean_v[b, 1] = svz / n
