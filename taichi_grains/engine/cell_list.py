"""Contact search by a cell list: particles binned into cells, pairs from neighbouring cells.

For layers that are wide in two directions (spheres in three dimensions, engine/spheres/),
where the sweep and prune along x of engine/neighbours.py meets a whole cross-section of the
layer per particle. The box (2 or 3 axes, each periodic or between walls) is cut into cells at
least ``reach`` [m] wide along every axis, so a pair closer than ``reach`` lies in the same or
in adjacent cells: each particle meets the 3^dim cells around its own, and the cost per
particle stays flat as N grows at a fixed density (``benchmarks/cell_list_scaling.py``).

Fixed capacity, reported overflow (the way JAX-MD and HOOMD-blue keep their cell lists static):
each cell holds at most ``cell_capacity`` particles and a system's list at most ``max_pairs``
pairs. A particle that finds its cell full, or a pair that finds the list full, is counted in
``overflow`` instead of being stored, and the caller must refuse the result (``build`` returns
the count; the sphere engine stops the system with a status). The order of the pairs is
deterministic: a system's particles are binned and searched in index order on its thread, each
in its own cell and half of the cells around it (the other half finds it).

One ``CellList`` serves ``n_systems`` systems of a batch: ``build_system`` is the ``@ti.func``
the engine calls inside its systems loop; ``build`` is the host entry for one set of positions.

Positions are in [0, L) along periodic axes and in [0, L] between walls; a position outside
is binned in the nearest cell of a wall axis (the engine's checks catch escapes), and along a
periodic axis one outside [-L, 2L) in the nearest end cell.
"""


import math

import numpy as np
import taichi as ti

from .geometry import min_image


def cells_along(length: float, reach: float, periodic: bool) -> int:
    """Cells along one axis of ``length`` [m], each at least ``reach`` [m] wide.

    A periodic axis needs 3 cells or more, so that the 3 cells around a particle are distinct;
    a shorter periodic axis is refused (``ValueError`` naming the rule)."""
    if not (length > 0.0 and reach > 0.0 and math.isfinite(length) and math.isfinite(reach)):
        raise ValueError(f"cell list: length={length!r} and reach={reach!r} must be finite and"
                         " > 0 [m].")
    n = max(1, int(length // reach))
    if periodic and n < 3:
        raise ValueError(f"cell list: a periodic axis of length {length!r} m holds {n} cell(s)"
                         f" of at least reach={reach!r} m; it needs 3 or more (length >="
                         " 3 reach). Use the pair list of engine/neighbours.py for such a"
                         " narrow axis.")
    return n


@ti.data_oriented
class CellList:
    """A cell list for ``n_systems`` systems of up to ``n_max`` particles in a box of
    ``lengths`` [m] (2 or 3 axes) with ``periodic`` flags per axis, listing the pairs closer
    than ``reach`` [m].

    ``builder``: a ``ti.FieldsBuilder`` to place the fields in (the engine frees them with its
    state); None places them in Taichi's default tree, with a positions field for ``build``.
    """

    def __init__(self, n_max: int, lengths, periodic, reach: float, cell_capacity: int = 16,
                 max_pairs: int | None = None, n_systems: int = 1, builder=None):
        self.dim = len(lengths)
        if self.dim not in (2, 3) or len(periodic) != self.dim:
            raise ValueError(f"cell list: lengths={lengths!r} and periodic={periodic!r} must"
                             " both have 2 or 3 entries, one per axis.")
        if cell_capacity < 1 or n_max < 1 or n_systems < 1:
            raise ValueError(f"cell list: n_max={n_max!r}, cell_capacity={cell_capacity!r} and"
                             f" n_systems={n_systems!r} must be >= 1.")
        self.lengths = tuple(float(v) for v in lengths)
        self.periodic = tuple(bool(p) for p in periodic)
        self.reach = float(reach)
        self.shape = tuple(cells_along(L, self.reach, p)
                           for L, p in zip(self.lengths, self.periodic))
        self.width = tuple(L / n for L, n in zip(self.lengths, self.shape))  # [m], >= reach
        self.n_cells = math.prod(self.shape)
        self.cell_capacity = int(cell_capacity)
        self.n_max = int(n_max)
        self.max_pairs = int(max_pairs if max_pairs is not None else 8 * n_max)
        self.B = int(n_systems)
        B = self.B

        def place(dtype, shape):
            f = ti.field(dtype)
            (builder.dense if builder is not None else ti.root.dense)(
                ti.ij if len(shape) == 2 else ti.ijk, shape).place(f)
            return f

        # Per cell, its own index and the flat indices of its "forward" half of neighbours
        # (-1 outside a wall): a table made once here, so a build does no index arithmetic.
        table = self.half_shell_table()
        self.n_half = table.shape[1]
        self.around = place(ti.i32, table.shape)
        self._table = table
        self.cell_of = place(ti.i32, (B, self.n_max))
        self.count = place(ti.i32, (B, self.n_cells))
        self.members = place(ti.i32, (B, self.n_cells, self.cell_capacity))
        # One spare slot past the capacity, for the branch-free compaction of build_system.
        self.pair_p = place(ti.i32, (B, self.max_pairs + 1))
        self.pair_q = place(ti.i32, (B, self.max_pairs + 1))
        self.n_pairs = ti.field(ti.i32)
        self.overflow = ti.field(ti.i32)
        for f in (self.n_pairs, self.overflow):
            (builder.dense if builder is not None else ti.root.dense)(ti.i, B).place(f)
        self._host_pos = None
        if builder is None:
            self._host_pos = ti.Vector.field(self.dim, ti.f64, (B, self.n_max))
            self.load_table()

    def half_shell_table(self) -> np.ndarray:
        """(n_cells, n_half) int32: for each cell (flat, x fastest) its own index first, then
        the cells at the offsets whose base-3 code lies above the centre's, -1 where an offset
        leaves the box across a wall. Along an axis one cell long only offset 0 is used."""
        axes = [range(-1, 2) if n > 1 else range(0, 1) for n in self.shape]
        offsets = [tuple(o) for o in np.array(np.meshgrid(*axes, indexing="ij")).reshape(
            self.dim, -1).T[:, ::-1]]
        # Order the offsets by their code (x the fastest digit), keep the centre and above.
        offsets.sort(key=lambda o: sum((v + 1) * 3**a for a, v in enumerate(o)))
        centre = offsets.index((0,) * self.dim)
        offsets = offsets[centre:]
        cells = np.array(np.meshgrid(*[range(n) for n in self.shape], indexing="ij")).reshape(
            self.dim, -1).T
        table = np.full((self.n_cells, len(offsets)), -1, dtype=np.int32)
        for c in cells:
            own = sum(int(c[a]) * math.prod(self.shape[:a]) for a in range(self.dim))
            for k, o in enumerate(offsets):
                nb = np.array(c) + np.array(o)
                ok = True
                for a in range(self.dim):
                    if self.periodic[a]:
                        nb[a] %= self.shape[a]
                    elif not 0 <= nb[a] < self.shape[a]:
                        ok = False
                if ok:
                    table[own, k] = sum(int(nb[a]) * math.prod(self.shape[:a])
                                        for a in range(self.dim))
        return table

    def load_table(self):
        """Put the half-shell table into its field (once, before the first build)."""
        self.around.from_numpy(self._table)

    @ti.func
    def cell_index(self, p):
        """The integer cell coordinates of position ``p`` [m] (a ``dim``-vector)."""
        c = ti.Vector([0] * self.dim)
        for a in ti.static(range(self.dim)):
            k = ti.cast(ti.floor(p[a] / self.width[a]), ti.i32)
            if ti.static(self.periodic[a]):
                # Along a periodic axis p lies in [0, L) (every move wraps it), so k is in
                # [0, n] up to rounding, where one conditional step is the modulo, bit for bit
                # (an integer % cost a third of a build); the clamp keeps anything else (a
                # NaN, which stops the system) inside the table.
                if k >= self.shape[a]:
                    k -= self.shape[a]
                elif k < 0:
                    k += self.shape[a]
            k = ti.min(ti.max(k, 0), self.shape[a] - 1)
            c[a] = k
        return c

    @ti.func
    def flat(self, c):
        """Flat index of cell coordinates ``c`` (x fastest)."""
        f = 0
        for a in ti.static(list(reversed(range(self.dim)))):
            f = f * self.shape[a] + c[a]
        return f

    @ti.func
    def separation(self, p, q):
        """p - q [m] with the minimum image along the periodic axes."""
        d = p - q
        for a in ti.static(range(self.dim)):
            if ti.static(self.periodic[a]):
                d[a] = min_image(d[a], self.lengths[a])
        return d

    @ti.func
    def build_system(self, b, n, pos: ti.template(), origin):
        """Bin system ``b``'s ``n`` positions ``pos[b, i]`` [m] (``dim``-vectors), less
        ``origin`` [m] (the moving container's bottom: cells are in its frame), and list its
        pairs closer than ``reach``; returns the overflow count."""
        for c in range(self.n_cells):
            self.count[b, c] = 0
        n_pairs = 0
        overflow = 0
        for i in range(n):
            f = self.flat(self.cell_index(pos[b, i] - origin))
            self.cell_of[b, i] = f
            k = self.count[b, f]
            if k < self.cell_capacity:
                self.members[b, f, k] = i
                self.count[b, f] = k + 1
            else:
                overflow += 1
        r2 = self.reach * self.reach
        for i in range(n):
            p = pos[b, i]
            own = self.cell_of[b, i]
            for k in range(self.n_half):
                f = self.around[own, k]
                if f >= 0:
                    for m in range(self.count[b, f]):
                        j = self.members[b, f, m]
                        d = self.separation(p, pos[b, j])
                        # In its own cell a pair is met twice: keep it once, j > i.
                        hit = (d.dot(d) < r2) & ((j > i) | (k > 0))
                        # Branch-free compaction (hits are unpredictable): every candidate
                        # is written to the next free slot, the spare slot max_pairs taking
                        # those past the capacity, and kept if a hit; the list is that of
                        # storing the hits in order, the first max_pairs on an overflow.
                        slot = ti.min(n_pairs, self.max_pairs)
                        self.pair_p[b, slot] = ti.min(i, j)
                        self.pair_q[b, slot] = ti.max(i, j)
                        n_pairs += ti.select(hit, 1, 0)
        overflow += ti.max(n_pairs - self.max_pairs, 0)
        self.n_pairs[b] = ti.min(n_pairs, self.max_pairs)
        self.overflow[b] = overflow
        return overflow

    @ti.kernel
    def _build(self, pos: ti.types.ndarray(), n: ti.i32):
        ti.loop_config(serialize=True)
        for i in range(n):
            for a in ti.static(range(self.dim)):
                self._host_pos[0, i][a] = pos[i, a]
        ti.loop_config(serialize=True)
        for b in range(1):
            self.build_system(b, n, self._host_pos, ti.Vector([0.0] * self.dim))

    def build(self, positions) -> int:
        """Bin ``positions`` [m], an (n, dim) float64 array, as system 0, and list the pairs
        closer than ``reach``; returns the overflow count (0: every particle binned, every
        pair listed)."""
        if self._host_pos is None:
            raise ValueError("cell list: build() is for a list made without a builder; an"
                             " engine's list is built by its kernels (build_system).")
        pos = np.ascontiguousarray(positions, dtype=np.float64)
        n_max = self.n_max
        if pos.ndim != 2 or pos.shape[1] != self.dim or pos.shape[0] > n_max:
            raise ValueError(f"cell list: positions of shape {pos.shape} must be (n, {self.dim})"
                             f" with n <= n_max = {n_max}.")
        self._build(pos, pos.shape[0])
        return int(self.overflow[0])

    def pairs(self, b: int = 0):
        """System ``b``'s listed pairs (i, j), i < j, as an (n_pairs, 2) int array, in list
        order."""
        n = int(self.n_pairs[b])
        return np.stack([self.pair_p.to_numpy()[b, :n], self.pair_q.to_numpy()[b, :n]], axis=1)
