"""Two checkouts side by side: whole paper runs, alternating, on one core; medians and ratio.

The machines this project runs on are shared virtual machines whose speed drifts by tens of
per cent within an hour and by more from day to day (docs/performance.md): the same engine
took 0.63-0.65 wall-s per simulated s for the dry paper run on 2026-12-15 and 1.03 on
2026-12-18. A speed-up is therefore only measured against the engine before it, in the same
sitting, with the two alternating. This script does that:

* each round starts one process per checkout, in alternating order (A B, then B A, ...), with
  ``PYTHONPATH`` set to the checkout, so ``import taichi_grains`` loads that checkout's code;
* each process prepares the kernel (a 0.01 s run), then times ``--runs`` whole runs of the
  paper scene with ``tg.simulate`` (``SimulationConfig(restitution=DryRestitution())`` or
  ``WetRestitution()``, the defaults being the paper's reference point: N = 700, 70 Hz,
  Gamma = 30, 7 s), one Taichi thread;
* it prints every run, the median per checkout, the ratio of the medians (B / A) and whether
  the two checkouts computed the same trajectory, judged by the run's step count, list builds,
  pair impacts and wall impacts (equal counters are necessary for bit-identical trajectories, not
  sufficient; ``tests/test_wall_candidates.py`` holds digests for that).

A checkout of another commit: ``git worktree add /tmp/old <commit>`` (remove it afterwards with
``git worktree remove /tmp/old``). Any commit whose ``taichi_grains`` has ``init``,
``simulate``, ``SimulationConfig``, ``DryRestitution`` and ``WetRestitution`` works, back to
the first engine.

    python benchmarks/ab_whole_runs.py --a /tmp/old --b . [--law dry] [--rounds 3] [--runs 3]
        [--duration 7] [--depth 1.25]

``--depth K`` runs both sides' sphere engine in the paper's thin cell, K d deep (N = 700
spheres at the same reference point).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CHILD = r"""
import json, sys, time
import taichi_grains as tg
law, duration, runs = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
depth = float(sys.argv[4]) if len(sys.argv) > 4 else None
tg.init(threads=1)
c = tg.SimulationConfig(restitution=tg.DryRestitution() if law == "dry" else tg.WetRestitution())
if depth is not None:  # the paper's thin cell: spheres between front and back walls
    c = c.replace(depth=depth * c.diameter)
tg.simulate(c.replace(duration=0.01))  # the kernel prepared
walls = []
for _ in range(runs):
    t0 = time.perf_counter()
    traj = tg.simulate(c.replace(duration=duration))
    walls.append(time.perf_counter() - t0)
    m = traj.metadata
    del traj
print(json.dumps({"walls": walls, "package": tg.__file__, "steps": m["steps"],
                  "builds": m["counters"]["list_rebuilds"],
                  "impacts": m["counters"]["pair_collisions"],
                  "wall_impacts": m["counters"]["wall_collisions"]}))
"""


def run_side(checkout: str, law: str, duration: float, runs: int,
             depth: float | None = None) -> dict:
    """One process of one checkout: its runs' wall times [s] and counters; ``depth`` [d] runs
    the sphere engine in a cell that deep."""
    env = dict(os.environ, PYTHONPATH=os.path.abspath(checkout))
    extra = [] if depth is None else [str(depth)]
    done = subprocess.run([sys.executable, "-c", CHILD, law, str(duration), str(runs), *extra],
                          env=env, capture_output=True, text=True, cwd="/")
    if done.returncode != 0:
        raise SystemExit(f"the run of checkout {checkout!r} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--a", required=True, help="the reference checkout (e.g. the engine before)")
    p.add_argument("--b", required=True, help="the checkout measured against it")
    p.add_argument("--law", choices=("dry", "wet"), default="dry")
    p.add_argument("--rounds", type=int, default=3, help="processes per checkout")
    p.add_argument("--runs", type=int, default=3, help="whole runs per process")
    p.add_argument("--duration", type=float, default=7.0, help="simulated time per run [s]")
    p.add_argument("--depth", type=float, default=None,
                   help="spheres in a cell this deep [d] (the sphere engine; both checkouts"
                        " must have it); default: the 2D engine")
    args = p.parse_args()
    if args.depth is not None and not args.depth >= 1.0:
        raise SystemExit(f"--depth = {args.depth} is invalid: a cell holds spheres only if it"
                         " is at least one diameter deep (>= 1)")
    for name in ("rounds", "runs"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name} = {getattr(args, name)} is invalid: it must be >= 1")
    if not args.duration > 0:
        raise SystemExit(f"--duration = {args.duration} is invalid: it must be > 0 [s]")
    sides = {"A": args.a, "B": args.b}
    for key, path in sides.items():
        if not os.path.isfile(os.path.join(path, "taichi_grains", "__init__.py")):
            raise SystemExit(f"--{key.lower()} {path!r} is not a checkout: it has no"
                             " taichi_grains/__init__.py")
    walls = {"A": [], "B": []}
    seen = {}
    where = "" if args.depth is None else f" in a cell {args.depth:g} d deep"
    print(f"{args.law} paper run{where}, {args.duration:g} s simulated, one thread; {args.rounds}"
          f" alternating rounds x {args.runs} runs per process")
    for r in range(args.rounds):
        for key in ("A", "B") if r % 2 == 0 else ("B", "A"):
            out = run_side(sides[key], args.law, args.duration, args.runs, args.depth)
            walls[key] += out["walls"]
            seen[key] = out
            print(f"  round {r + 1} {key} ({out['package']}): "
                  + " ".join(f"{w:.2f}" for w in out["walls"]) + " s", flush=True)
    med = {k: statistics.median(v) for k, v in walls.items()}
    for key in ("A", "B"):
        v = walls[key]
        print(f"{key}: median {med[key]:.2f} s ({min(v):.2f}-{max(v):.2f}, {len(v)} runs),"
              f" {med[key] / args.duration:.2f} wall-s per simulated s")
    print(f"B / A = {med['B'] / med['A']:.3f} (A / B = {med['A'] / med['B']:.3f})")
    keys = [k for k in ("steps", "builds", "impacts", "wall_impacts")
            if k in seen["A"] and k in seen["B"]]  # older checkouts print no wall impacts
    same = all(seen["A"][k] == seen["B"][k] for k in keys)
    print(f"counters ({', '.join(keys)}): "
          + ("the same" if same else
             f"DIFFER: A {[seen['A'][k] for k in keys]}, B {[seen['B'][k] for k in keys]}"))


if __name__ == "__main__":
    main()
