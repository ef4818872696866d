"""The sphere engine in the paper's thin cell against the 2D engine, side by side, one core.

Whole runs of the reference point (N = 700, f = 70 Hz, Gamma = 30) of ``--duration`` s, dry or
wet, in the 2D engine (``depth=None``) and in cells of the given depths, alternating in one
process (after one short run each that prepares the kernels): the wall time per simulated
second of each, the median per geometry, and its ratio to the 2D engine's median. The machines
are shared and drift (docs/performance.md): only ratios within one sitting mean anything.

    python benchmarks/thin_cell_speed.py [--law dry] [--depths 1 1.25 2] [--rounds 3]
        [--duration 2]
"""

from __future__ import annotations

import argparse
import statistics
import time


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--law", choices=("dry", "wet"), default="dry")
    p.add_argument("--depths", type=float, nargs="+", default=[1.0, 1.25, 2.0],
                   help="cell depths [d]")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--duration", type=float, default=2.0, help="simulated time per run [s]")
    p.add_argument("--model", choices=("stated", "closure"), default="stated")
    args = p.parse_args(argv)

    import taichi_grains as tg

    tg.init("cpu", threads=1)
    base = tg.SimulationConfig.paper(args.law, args.model, duration=args.duration)
    geometries = [("2D", base)] + [
        (f"{k:g} d", base.replace(depth=k * base.diameter,
                                  inertia_factor=0.4 if base.rough else base.inertia_factor))
        for k in args.depths]
    for _, c in geometries:
        tg.simulate(c.replace(duration=0.02))  # prepare the kernels
    times: dict = {name: [] for name, _ in geometries}
    for r in range(args.rounds):
        order = geometries if r % 2 == 0 else geometries[::-1]
        for name, c in order:
            t0 = time.perf_counter()
            traj = tg.simulate(c)
            wall = time.perf_counter() - t0
            times[name].append(wall / args.duration)
            print(f"round {r + 1} {name:>7}: {wall / args.duration:.3f} wall-s per simulated s"
                  f" ({traj.metadata['counters']['list_rebuilds']:.0f} list builds)", flush=True)
    ref = statistics.median(times["2D"])
    print(f"\n{args.law}, {args.model} model, {args.rounds} rounds x {args.duration:g} s,"
          " one core:")
    for name, _ in geometries:
        med = statistics.median(times[name])
        print(f"  {name:>7}: median {med:.3f} wall-s per simulated s, {med / ref:.2f}x the 2D"
              " engine")


if __name__ == "__main__":
    main()
