"""Contact search by a cell list: particles binned into cells, pairs from neighbouring cells.

For layers that are wide in two directions (spheres in three dimensions, engine/spheres/),
where the sweep and prune along x of engine/neighbours.py meets a whole cross-section of the
layer per particle. The box (2 or 3 axes, each periodic or between walls) is cut into cells at
least ``reach`` [m] wide along every axis, so a pair closer than ``reach`` lies in the same or
in adjacent cells: each particle meets the 3^dim cells around its own, and the cost per
particle stays flat as N grows at a fixed density (``benchmarks/cell_list_scaling.py``).

Particles are sorted by cell (a counting sort, stable in particle index), with copies of their
positions in that order, so the particles of consecutive cells are contiguous. The forward
half of the cells around a cell falls into a few runs of cells that are consecutive along x
(the flat index runs x fastest): the cell and the one after it, then the rows of three above
it; each particle scans those runs as contiguous stretches of the sorted copy, with no
per-cell loop and no minimum-image test (each run carries the periodic image it lies at).
A particle meets the rest of its own cell after it and the other runs whole, so each pair is
met once, and the pairs come in cell order (bottom first, as the 2D list's rows).

Fixed memory, reported overflow (the way JAX-MD and HOOMD-blue keep their lists static): the
sort needs no per-cell capacity (its arrays hold every particle whatever the cells), and a
system's pair list holds at most ``max_pairs`` pairs; the pairs past it are counted in
``overflow`` instead of being stored, and the caller must refuse the result (``build``
returns the count; the sphere engine stops the system with a status). The order of the pairs
is deterministic: it depends only on the positions and the particle indices.

One ``CellList`` serves ``n_systems`` systems of a batch: ``build_system`` is the ``@ti.func``
the engine calls inside its systems loop; ``build`` is the host entry for one set of positions.

Positions are in [0, L) along periodic axes (every move of the engine wraps them) up to the
rounding of their storage, and in [0, L] between walls; a position outside is binned in the
nearest end cell (the engine's checks catch escapes), where the table's periodic images, which
spare a minimum-image test per candidate, expect it.
"""


import itertools
import math

import numpy as np
import taichi as ti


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
    than ``reach`` [m], at most ``max_pairs`` per system.

    ``builder``: a ``ti.FieldsBuilder`` to place the fields in (the engine frees them with its
    state); None places them in Taichi's default tree, with a positions field for ``build``.
    """

    def __init__(self, n_max: int, lengths, periodic, reach: float,
                 max_pairs: int | None = None, n_systems: int = 1, builder=None):
        self.dim = len(lengths)
        if self.dim not in (2, 3) or len(periodic) != self.dim:
            raise ValueError(f"cell list: lengths={lengths!r} and periodic={periodic!r} must"
                             " both have 2 or 3 entries, one per axis.")
        if n_max < 1 or n_systems < 1 or (max_pairs is not None and max_pairs < 1):
            raise ValueError(f"cell list: n_max={n_max!r}, n_systems={n_systems!r} and"
                             f" max_pairs={max_pairs!r} must be >= 1.")
        self.lengths = tuple(float(v) for v in lengths)
        self.periodic = tuple(bool(p) for p in periodic)
        self.reach = float(reach)
        self.shape = tuple(cells_along(L, self.reach, p)
                           for L, p in zip(self.lengths, self.periodic))
        self.width = tuple(L / n for L, n in zip(self.lengths, self.shape))  # [m], >= reach
        self.n_cells = math.prod(self.shape)
        self.n_max = int(n_max)
        self.max_pairs = int(max_pairs if max_pairs is not None else 8 * n_max)
        self.B = int(n_systems)
        B = self.B

        def place(dtype, shape, n=None):
            f = ti.field(dtype) if n is None else ti.Vector.field(n, dtype)
            axes = (ti.i, ti.ij, ti.ijk)[len(shape) - 1]
            (builder.dense if builder is not None else ti.root.dense)(axes, shape).place(f)
            return f

        # Per cell, the runs of its forward half of neighbours (made once here, so a build does
        # no index arithmetic): first cell, number of cells, periodic image.
        first, length, image = self.run_table()
        self.n_runs = first.shape[1]
        self.run_first = place(ti.i32, first.shape)
        self.run_cells = place(ti.i32, length.shape)
        self.run_image = place(ti.f64, image.shape)
        self._tables = (first, length, image)
        self.cell_of = place(ti.i32, (B, self.n_max))
        self.cursor = place(ti.i32, (B, self.n_cells))  # counts, then the next free slot
        self.start = place(ti.i32, (B, self.n_cells + 1))  # cell c's slots: [start c, start c+1)
        self.sorted_id = place(ti.i32, (B, self.n_max))
        self.sorted_pos = place(ti.f64, (B, self.n_max), n=self.dim)
        # One spare slot past the capacity, for the branch-free compaction of build_system.
        self.pair_p = place(ti.i32, (B, self.max_pairs + 1))
        self.pair_q = place(ti.i32, (B, self.max_pairs + 1))
        self.n_pairs = place(ti.i32, (B,))
        self.overflow = place(ti.i32, (B,))
        self._host_pos = None
        if builder is None:
            self._host_pos = ti.Vector.field(self.dim, ti.f64, (B, self.n_max))
            self.load_table()

    def half_shell(self) -> list[tuple]:
        """The forward half of the offsets around a cell: the centre, then those whose base-3
        code (x the fastest digit) lies above it, so each pair of neighbouring cells is met
        from one side only. Along an axis one cell long only offset 0 is used."""
        axes = [range(-1, 2) if n > 1 else range(0, 1) for n in self.shape]
        offsets = [tuple(int(v) for v in o) for o in itertools.product(*axes)]
        offsets.sort(key=lambda o: sum((v + 1) * 3**a for a, v in enumerate(o)))
        return offsets[offsets.index((0,) * self.dim):]

    def run_table(self):
        """Per cell (flat, x fastest), its forward half-shell as runs of cells consecutive in
        flat index: ``first`` (n_cells, R) int32 (-1: no run), ``length`` (n_cells, R) int32
        cells, ``image`` (n_cells, R, dim) float64 [m], the shift (0 or -+L per periodic
        axis) that takes the run's particles next to the cell. Run 0 starts at the cell itself.
        Cells across a wall are left out; a run ends where x wraps across the seam."""
        offsets = self.half_shell()
        stride = [math.prod(self.shape[:a]) for a in range(self.dim)]
        per_cell = [None] * self.n_cells
        for c in np.array(np.meshgrid(*[range(n) for n in self.shape], indexing="ij")).reshape(
                self.dim, -1).T:
            runs = []  # [first flat, cells, image, last flat]
            for o in offsets:
                nb = [int(c[a]) + o[a] for a in range(self.dim)]
                img = [0.0] * self.dim
                ok = True
                for a in range(self.dim):
                    if self.periodic[a]:
                        # Across the seam the neighbour's particles sit one period away.
                        img[a] = self.lengths[a] * (nb[a] // self.shape[a])
                        nb[a] %= self.shape[a]
                    elif not 0 <= nb[a] < self.shape[a]:
                        ok = False
                if not ok:
                    continue
                f = sum(nb[a] * stride[a] for a in range(self.dim))
                last = runs[-1] if runs else None
                if last is not None and f == last[3] + 1 and img == last[2] and (
                        nb[0] > 0 or self.shape[0] == 1):
                    last[1] += 1
                    last[3] = f
                else:
                    runs.append([f, 1, img, f])
            per_cell[sum(int(c[a]) * stride[a] for a in range(self.dim))] = runs
        width = max(len(r) for r in per_cell)
        first = np.full((self.n_cells, width), -1, dtype=np.int32)
        length = np.zeros((self.n_cells, width), dtype=np.int32)
        image = np.zeros((self.n_cells, width, self.dim))
        for k, runs in enumerate(per_cell):
            for r, (f, n, img, _) in enumerate(runs):
                first[k, r], length[k, r], image[k, r] = f, n, img
        return first, length, image

    def load_table(self):
        """Put the run tables into their fields (once, before the first build)."""
        for field, table in zip((self.run_first, self.run_cells, self.run_image), self._tables):
            field.from_numpy(table)

    @ti.func
    def cell_index(self, p):
        """The integer cell coordinates of position ``p`` [m] (a ``dim``-vector)."""
        c = ti.Vector([0] * self.dim)
        for a in ti.static(range(self.dim)):
            # An axis one cell across (a thin cell's depth) is always cell 0: no division.
            if ti.static(self.shape[a] > 1):
                # Clamped, also along a periodic axis: a position there lies in [0, L) up to
                # the rounding of its storage (an f32 x just below L may be stored as L), and
                # an end cell is where the run table's periodic images expect such a position;
                # wrapping it into the cell at the other end would put it a period away from
                # its neighbours. The clamp also keeps a NaN (which stops the system) inside.
                k = ti.cast(ti.floor(p[a] / self.width[a]), ti.i32)
                c[a] = ti.min(ti.max(k, 0), self.shape[a] - 1)
        return c

    @ti.func
    def flat(self, c):
        """Flat index of cell coordinates ``c`` (x fastest)."""
        f = 0
        for a in ti.static(list(reversed(range(self.dim)))):
            f = f * self.shape[a] + c[a]
        return f

    @ti.func
    def build_system(self, b, n, pos: ti.template(), origin):
        """Sort system ``b``'s ``n`` positions ``pos[b, i]`` [m] (``dim``-vectors), less
        ``origin`` [m] (the moving container's bottom: cells are in its frame), by cell and
        list its pairs closer than ``reach``; returns the overflow count."""
        NC = self.n_cells
        for c in range(NC):
            self.cursor[b, c] = 0
        for i in range(n):
            f = self.flat(self.cell_index(pos[b, i] - origin))
            self.cell_of[b, i] = f
            self.cursor[b, f] = self.cursor[b, f] + 1
        begin = 0
        for c in range(NC):
            k = self.cursor[b, c]
            self.start[b, c] = begin
            self.cursor[b, c] = begin
            begin += k
        self.start[b, NC] = begin
        for i in range(n):  # in index order: stable within a cell
            f = self.cell_of[b, i]
            a = self.cursor[b, f]
            self.cursor[b, f] = a + 1
            self.sorted_id[b, a] = i
            self.sorted_pos[b, a] = ti.cast(pos[b, i], ti.f64)
        r2 = self.reach * self.reach
        n_pairs = 0
        for a in range(n):
            i = self.sorted_id[b, a]
            p = self.sorted_pos[b, a]
            own = self.cell_of[b, i]
            for r in range(self.n_runs):
                f = self.run_first[own, r]
                if f >= 0:
                    lo = self.start[b, f]
                    if r == 0:
                        lo = a + 1  # run 0 starts at the own cell: the rest of it after a
                    hi = self.start[b, f + self.run_cells[own, r]]
                    # p less the run's periodic image: p - (q + image) = p_r - q.
                    p_r = p
                    for ax in ti.static(range(self.dim)):
                        if ti.static(self.periodic[ax]):
                            p_r[ax] = p[ax] - self.run_image[own, r, ax]
                    for t in range(lo, hi):
                        d = p_r - self.sorted_pos[b, t]
                        j = self.sorted_id[b, t]
                        # Branch-free compaction (hits are unpredictable): every candidate
                        # is written to the next free slot, the spare slot max_pairs taking
                        # those past the capacity, and kept if a hit; the list is that of
                        # storing the hits in order, the first max_pairs on an overflow.
                        slot = ti.min(n_pairs, self.max_pairs)
                        self.pair_p[b, slot] = ti.min(i, j)
                        self.pair_q[b, slot] = ti.max(i, j)
                        n_pairs += ti.select(d.dot(d) < r2, 1, 0)
        overflow = ti.max(n_pairs - self.max_pairs, 0)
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
