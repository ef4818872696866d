"""Cost of the cell list's build per particle as N grows at a fixed density (engine/cell_list.py).

A wide three-dimensional layer, periodic in x and y between a bottom and a lid 6 d apart, with
spheres of d = 0.8 mm placed at random at the solid fraction ``--fraction`` (overlaps allowed:
the search does not care), is binned and searched for the pairs closer than 1.5 d, for N from
10^3 to 10^5 (the box's x-y area grows with N). Prints, per N, the median wall time of a build
over ``--repeats`` builds, per particle, and the pairs found; a flat column is what the design
promises (a sweep and prune along x would grow like N^(1/2) per particle in such a layer).

    python benchmarks/cell_list_scaling.py [--sizes 1000 10000 100000] [--repeats 7] [--sorted]

``--sorted`` numbers the particles in cell order first (x fastest within y within z, as
HOOMD-blue and JAX-MD reorder theirs): neighbours are then near in memory too, which tells how
much of the cost at large N is cache misses rather than the search.

One thread (the engine runs one system per thread). Times include passing the positions from
NumPy to the kernel.
"""

import argparse
import math
import time

import numpy as np

D = 0.8e-3  # [m]
HEIGHT = 6 * D  # [m]


def layer(n: int, fraction: float, rng):
    """Random positions of n spheres in a square periodic layer of height HEIGHT."""
    volume = n * math.pi * D**3 / 6 / fraction
    side = math.sqrt(volume / HEIGHT)
    lengths = (side, side, HEIGHT)
    return rng.uniform(0.0, 1.0, (n, 3)) * np.array(lengths), lengths


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[1000, 3000, 10000, 30000, 100000])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--fraction", type=float, default=0.3, help="solid volume fraction")
    p.add_argument("--sorted", action="store_true", help="number the particles in cell order")
    args = p.parse_args(argv)

    from taichi_grains.engine import init
    from taichi_grains.engine.cell_list import CellList

    init(threads=1)
    rng = np.random.default_rng(1)
    print("| N | box [d] | cells | build [ms] (median) | per particle [ns] | pairs per particle |")
    print("|---|---|---|---|---|---|")
    for n in args.sizes:
        pos, lengths = layer(n, args.fraction, rng)
        if args.sorted:
            cell = np.floor(pos / (1.5 * D)).astype(np.int64)
            pos = pos[np.lexsort((cell[:, 0], cell[:, 1], cell[:, 2]))]
        cells = CellList(n, lengths, (True, True, False), 1.5 * D, max_pairs=16 * n)
        assert cells.build(pos) == 0, "overflow: raise max_pairs"
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            cells.build(pos)
            n_pairs = int(cells.n_pairs[0])  # waits for the kernel
            times.append(time.perf_counter() - t0)
        t = float(np.median(times))
        box = " × ".join(f"{L / D:.0f}" for L in lengths)
        print(f"| {n} | {box} | {cells.n_cells} | {1e3 * t:.2f} | {1e9 * t / n:.0f} |"
              f" {n_pairs / n:.2f} |")


if __name__ == "__main__":
    main()
