"""The neighbour list: a Verlet pair list built by sweep and prune along x, and its rebuild test.

The list holds every pair closer than (1 + SKIN) d (docs/model.md#neighbour-list). It is built
by sweep and prune along x: the particles are kept sorted by x (an insertion sort, O(N) on the
nearly sorted order of the last build), and each particle meets only those within (1 + SKIN) d
ahead of it, wrapping at x = L_x. The pairs are then ordered bottom row first (rows of
(1 + SKIN) d in the container frame, then x), which fixes the collision order of the
Gauss-Seidel sweep.

The list is built on positions at the present step: the flights are rebased first
(engine/flight.py), so the stored intercepts are the positions. When to build again is decided
by the rebuild bound (engine/skin_bound.py).
"""


import taichi as ti

from .checks import STATUS_PAIR_OVERFLOW
from .state import Counter

# Verlet skin [diameters]: pairs closer than d (1 + SKIN) are listed.
SKIN = 0.5
# Pair-list capacity per particle: non-overlapping disks have at most 9 neighbours within
# 1.5 d (4.5 pairs per particle), so only a broken-down, massively overlapping state overflows.
PAIRS_PER_PARTICLE = 8


@ti.data_oriented
class PairList:
    """The pair list of one engine's systems (``state``: ``SystemState``; ``geometry``)."""

    def __init__(self, state, geometry):
        self.s = state
        self.g = geometry
        self.list_r2 = geometry.reach ** 2  # [m^2]

    @ti.func
    def _pair_row(self, b, k):
        # Row of candidate pair k: that of its lower partner (kept in scratch_row).
        s = self.s
        p = s.scratch_p[b, k]
        q = s.scratch_q[b, k]
        dz = self.g.min_image_z(s.z[b, q] - s.z[b, p])
        r = ti.select(dz < 0.0, s.row_of[b, q], s.row_of[b, p])
        s.scratch_row[b, k] = r
        return r

    @ti.func
    def _sort_by_x(self, b, n):
        # The sort and the scan read contiguous sorted copies (xs, zs) of the coordinates:
        # indirect loads x[x_order[k]] in the inner loops cost more than the comparisons.
        s = self.s
        if s.n_pairs[b] < 0:
            for i in range(n):
                s.x_order[b, i] = i
        for a in range(n):
            s.xs[b, a] = s.x[b, s.x_order[b, a]]
        for a in range(1, n):
            key = s.x_order[b, a]
            xk = s.xs[b, a]
            j = a - 1
            while j >= 0 and s.xs[b, j] > xk:
                s.x_order[b, j + 1] = s.x_order[b, j]
                s.xs[b, j + 1] = s.xs[b, j]
                j -= 1
            s.x_order[b, j + 1] = key
            s.xs[b, j + 1] = xk
        for a in range(n):
            s.zs[b, a] = s.z[b, s.x_order[b, a]]

    @ti.func
    def _assign_rows(self, b, n, zw):
        # Each particle's row; a pair goes into the row of its lower partner, so the list is
        # ordered bottom row first (zw = 0 for a periodic z).
        s = self.s
        for i in range(n):
            row = ti.cast(ti.floor((ti.cast(s.z[b, i], ti.f64) - zw) / self.g.row_h), ti.i32)
            s.row_of[b, i] = ti.min(ti.max(row, 0), self.g.n_rows - 1)

    @ti.func
    def _add_ghosts(self, b, n):
        # Entries n + g repeat the first particles at x + L_x, up to and including the first
        # one at x >= reach (or a stop value), so every scan ends before it.
        s = self.s
        reach = self.g.reach
        g = 0
        while g < n:
            s.xs[b, n + g] = s.xs[b, g] + self.g.Lx
            s.zs[b, n + g] = s.zs[b, g]
            s.x_order[b, n + g] = s.x_order[b, g]
            if s.xs[b, g] >= reach:
                break
            g += 1
        if g == n:
            s.xs[b, 2 * n] = 2.0 * self.g.Lx + reach

    @ti.func
    def _scan(self, b, n):
        # L_x >= 2 reach, so no particle meets its own ghost or a pair twice. Returns the number
        # of pairs found (more than the capacity on an overflow).
        s = self.s
        PM = s.PM
        reach = self.g.reach
        m = 0
        for a in range(n):
            xp = s.xs[b, a]
            zp = s.zs[b, a]
            p = s.x_order[b, a]
            k = a + 1
            while True:
                dx = s.xs[b, k] - xp
                if dx >= reach:
                    break
                dz = self.g.min_image_z(s.zs[b, k] - zp)
                # Branch-free compaction: many candidates are hits, so a branch on the
                # distance would mispredict often. Each candidate is written to the next
                # free slot (the spare last slot, PM, takes any overflow), kept if a hit.
                slot = ti.min(m, PM)
                s.scratch_p[b, slot] = p
                s.scratch_q[b, slot] = s.x_order[b, k]
                m += ti.select(dx * dx + dz * dz < self.list_r2, 1, 0)
                k += 1
        return m

    @ti.func
    def _sort_by_row(self, b, m):
        # Stable counting sort of the pairs by row (x order within a row). The list is cut in
        # two halves, [0, h) and [h, m), counted and placed side by side: in a row, the second
        # half's pairs go after the first half's.
        s = self.s
        NR = self.g.n_rows
        h = m // 2
        for r in range(NR):
            s.row_cursor1[b, r] = 0
            s.row_cursor2[b, r] = 0
        for k in range(h):
            r1 = self._pair_row(b, k)
            r2 = self._pair_row(b, h + k)
            s.row_cursor1[b, r1] = s.row_cursor1[b, r1] + 1
            s.row_cursor2[b, r2] = s.row_cursor2[b, r2] + 1
        if m > 2 * h:
            r2 = self._pair_row(b, m - 1)
            s.row_cursor2[b, r2] = s.row_cursor2[b, r2] + 1
        begin = 0
        for r in range(NR):
            n1 = s.row_cursor1[b, r]
            n2 = s.row_cursor2[b, r]
            s.row_cursor1[b, r] = begin
            s.row_cursor2[b, r] = begin + n1
            begin += n1 + n2
        for k in range(h):
            r1 = s.scratch_row[b, k]
            r2 = s.scratch_row[b, h + k]
            s1 = s.row_cursor1[b, r1]
            s2 = s.row_cursor2[b, r2]
            s.pair_p[b, s1] = s.scratch_p[b, k]
            s.pair_q[b, s1] = s.scratch_q[b, k]
            s.pair_p[b, s2] = s.scratch_p[b, h + k]
            s.pair_q[b, s2] = s.scratch_q[b, h + k]
            s.row_cursor1[b, r1] = s1 + 1
            s.row_cursor2[b, r2] = s2 + 1
        if m > 2 * h:
            r2 = s.scratch_row[b, m - 1]
            s2 = s.row_cursor2[b, r2]
            s.pair_p[b, s2] = s.scratch_p[b, m - 1]
            s.pair_q[b, s2] = s.scratch_q[b, m - 1]

    @ti.func
    def build(self, b, n, zw):
        """Build system ``b``'s pair list (container bottom ``zw`` [m]) from the stored
        positions, which must be those of the present step (``Flight.rebase``); an overflow
        stops the system with STATUS_PAIR_OVERFLOW and keeps the first ``capacity`` pairs."""
        s = self.s
        self._sort_by_x(b, n)
        self._assign_rows(b, n, zw)
        self._add_ghosts(b, n)
        m = self._scan(b, n)
        if m > s.PM:
            s.status[b] = STATUS_PAIR_OVERFLOW
            s.status_value[b] = m
            m = s.PM
        self._sort_by_row(b, m)
        s.n_pairs[b] = m
        s.bump(b, Counter.LIST_REBUILDS, 1.0)
