"""Free flights of the event-driven ball: the gap to each wall and its first root.

In the dimensionless units of docs/single_particle.md (tau = omega t, lengths in g/omega^2,
velocities in g/omega) a flight that starts at phase phi with height Z0 and velocity U0 is the
parabola Z(s) = Z0 + U0 s - s^2/2, s = tau - phi, while the bottom is at Gamma sin(phi + s) and
the lid H = h omega^2/g above it. The only numerical step of the solver is the first root of
"gap = 0": bracketed on a grid of step ``grid_step`` in tau (docs/single_particle.md: 1e-3),
with a closer look at shallow minima so that grazing contacts are not missed, and refined by
Brent's method.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize_scalar

TWO_PI = 2.0 * math.pi

FLIGHT, BOTTOM, LID = 0, 1, 2
WALL_NAMES = {BOTTOM: "bottom", LID: "lid"}

# Flight-root bracketing grid in tau (docs/single_particle.md uses 1e-3).
DEFAULT_GRID_STEP = 1.0e-3
# brentq absolute tolerance in tau; its default relative tolerance (4 eps) dominates for s > 1e-3.
_XTOL = 1.0e-15


def _q(s, sp, cp, u0, gamma):
    """Secant slope of the particle's height relative to the bottom, (Z(s) - Z_b(s) - gap0)/s.

    Written with sinc so that it is exact and smooth at s = 0, where it equals the relative
    velocity U0 - Gamma cos(phi): a contact at s = 0 then needs no special case.
    """
    return u0 - 0.5 * s - gamma * (cp * np.sinc(s / math.pi)
                                   - sp * np.sin(0.5 * s) * np.sinc(s / TWO_PI))


class Flight:
    """Gap functions of one free flight starting at phase ``phi`` (Z0, U0 dimensionless)."""

    def __init__(self, phi, z0, u0, gamma, free_z, start_wall):
        self.sp, self.cp = math.sin(phi), math.cos(phi)
        self.u0, self.gamma, self.start = u0, gamma, start_wall
        # Gaps at s = 0; a flight starting on a wall has exactly zero gap there.
        self.gap_b = 0.0 if start_wall == BOTTOM else z0 - gamma * self.sp
        self.gap_l = None if free_z is None else (
            0.0 if start_wall == LID else free_z + gamma * self.sp - z0)

    def bottom(self, s):
        q = _q(s, self.sp, self.cp, self.u0, self.gamma)
        # From the bottom the trivial root s = 0 is divided out.
        return q if self.start == BOTTOM else self.gap_b + s * q

    def lid(self, s):
        q = _q(s, self.sp, self.cp, self.u0, self.gamma)
        return -q if self.start == LID else self.gap_l - s * q


def _first_root(func, s_left, f_left, s_grid, f_grid, threshold):
    """First root of ``func`` on [s_left, s_grid[-1]] from sampled values, or None."""
    s_all = np.concatenate(([s_left], s_grid))
    f_all = np.concatenate(([f_left], f_grid))
    neg = np.nonzero(f_all[1:] <= 0.0)[0]
    i_neg = neg[0] + 1 if neg.size else len(f_all)
    # Grazing contacts: a dip below zero between two positive samples. Its depth is bounded by
    # the curvature (<~ (1 + Gamma) ds^2), so only shallow discrete minima need a closer look.
    interior = np.arange(1, min(i_neg, len(f_all) - 1))
    if interior.size:
        f_mid = f_all[interior]
        cand = interior[(f_mid <= f_all[interior - 1]) & (f_mid <= f_all[interior + 1])
                        & (f_mid < threshold)]
        for i in cand:
            res = minimize_scalar(func, bounds=(s_all[i - 1], s_all[i + 1]), method="bounded",
                                  options={"xatol": 1e-14})
            if res.fun <= 0.0:
                return brentq(func, s_all[i - 1], res.x, xtol=_XTOL)
    if not neg.size:
        return None
    a, b = s_all[i_neg - 1], s_all[i_neg]
    if f_all[i_neg - 1] <= 0.0:
        # Only possible in the first cell of a flight that starts on a wall with zero relative
        # velocity (e.g. leaving at once): halve towards the start until the particle is off it.
        c = b
        for _ in range(60):
            prev, c = c, a + 0.5 * (c - a)
            if func(c) > 0.0:
                return brentq(func, c, prev, xtol=_XTOL)
        return a
    return brentq(func, a, b, xtol=_XTOL)


def next_impact(flight: Flight, grid_step, s_max):
    """(s, wall) of the first impact of ``flight``, s > 0 in tau units."""
    threshold = 2.0 * (1.0 + flight.gamma) * grid_step**2
    funcs = [(BOTTOM, flight.bottom)]
    if flight.gap_l is not None:
        funcs.append((LID, flight.lid))
    s_left = 0.0
    f_left = {wall: float(func(0.0)) for wall, func in funcs}
    n = 256
    while s_left < s_max:
        s_grid = s_left + grid_step * np.arange(1, n + 1)
        best = None
        for wall, func in funcs:
            f_grid = func(s_grid)
            root = _first_root(func, s_left, f_left[wall], s_grid, f_grid, threshold)
            if root is not None and (best is None or root < best[0]):
                best = (root, wall)
            # Overlap chunks by one cell so that a grazing minimum at a chunk edge is seen.
            f_left[wall] = float(f_grid[-2])
        if best is not None:
            return best
        s_left = float(s_grid[-2])
        n = min(4 * n, 16384)
    raise RuntimeError(f"no impact found within {s_max:g} rad of flight; the particle escapes.")
