"""Where the time of a step goes: each part of the engine's step timed alone, dry and wet.

For each law, a paper-scene state (N = 700, f = 70 Hz, Gamma = 30, default dt) is taken at
``--at`` seconds of a run; then each part of one step (``engine/step.py``, docstring steps 1-4)
runs ``--reps`` times in a row on that state, in one kernel launch per part
(``BatchEngine.profile_part``), and the median over ``--repeats`` launches is printed in us per
call:

* rebase: moving every flight's origin to the present (engine/flight.py), before each build;
* build: one pair-list build (sweep and prune, row sort; step 2) on an x order that is already
  sorted, so the insertion sort does no work: a lower bound of a build inside a run;
* pair sweep: one Gauss-Seidel sweep over the listed pairs (step 3) on an already resolved state
  (few approaching pairs), i.e. the scan of the list, not the impacts;
* walls: the bottom and lid test of the wall candidates (step 3);
* checks (step 4: NaN, escape, speed; every ``CHECK_EVERY`` steps and before each frame);
* step: whole steps, continuing the run from that state (impacts included).

Per step, a part costs its time per call times how often it runs: the rebase and the build
once every (steps / list builds) steps, the checks every ``CHECK_EVERY`` steps and once per
frame; the rest of a step (``step`` minus the sum) is what impacts and rebuild sorting cost.
The script then times whole runs of ``--duration`` s with ``tg.simulate`` and splits their wall
time into the kernel launches and the Python side (copying frames out, the progress bar,
status reads).

The parts are timed on a frozen state, so their sum is a model of a step, not a measurement of
one; the ``step`` row and the whole runs are the measurements. Timings on a shared machine
drift; compare rows of one run.

    python benchmarks/step_profile.py [--at 1.0] [--reps 2000] [--duration 3.0]
"""

from __future__ import annotations

import argparse
import statistics
import time


def part_times(config, at: float, reps: int, repeats: int) -> dict:
    """{part: median us per call} on the state of ``config`` after ``at`` seconds."""
    import taichi_grains as tg
    from taichi_grains import driver
    from taichi_grains.engine import BatchEngine
    from taichi_grains.engine.batch import PROFILE_PARTS

    traj = tg.simulate(config.replace(duration=at))
    eng = BatchEngine(1, config.n_particles, diameter=config.diameter, width=config.width,
                      height=config.height, periodic_z=False, precision=config.precision,
                      chunk_frames=2, rough=config.rough)
    system = driver._system_parameters(config, traj.final_position, traj.final_velocity,
                                       traj.final_angular_velocity,
                                       checkpoint=traj.metadata["checkpoint"],
                                       start=traj.metadata["checkpoint"]["step"])
    system["frames"] = 2
    out = {}
    for part in PROFILE_PARTS:
        walls = []
        for _ in range(repeats + 1):  # the first launch compiles
            eng.load([system])
            t0 = time.perf_counter()
            eng.profile_part(part, reps)
            walls.append((time.perf_counter() - t0) / reps * 1e6)
        out[part] = statistics.median(walls[1:])
    out["listed_pairs"] = int(eng.n_pairs.to_numpy()[0])
    eng.free()
    return out


def whole_run(config, duration: float) -> dict:
    """Wall time of a whole run split into kernel launches and the rest."""
    import taichi_grains as tg
    from taichi_grains.engine import BatchEngine

    tg.simulate(config.replace(duration=0.01))  # prepared kernel
    kernel = [0.0]
    original = BatchEngine.advance

    def timed(self, n_frames):
        t0 = time.perf_counter()
        try:
            return original(self, n_frames)
        finally:
            kernel[0] += time.perf_counter() - t0

    BatchEngine.advance = timed
    try:
        t0 = time.perf_counter()
        traj = tg.simulate(config.replace(duration=duration))
        wall = time.perf_counter() - t0
    finally:
        BatchEngine.advance = original
    m = traj.metadata
    return {"wall": wall, "kernel": kernel[0], "steps": m["steps"],
            "builds": m["counters"]["list_rebuilds"],
            "impacts": m["counters"]["pair_collisions"], "frames": len(traj.time)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--at", type=float, default=1.0, help="state after this many seconds [s]")
    p.add_argument("--reps", type=int, default=2000, help="calls per timed launch")
    p.add_argument("--repeats", type=int, default=5, help="timed launches per part (median)")
    p.add_argument("--duration", type=float, default=3.0, help="whole runs [s]")
    p.add_argument("--whole-only", action="store_true",
                   help="only the whole runs (also works on engines without profile_part)")
    args = p.parse_args()
    import taichi_grains as tg

    tg.init(threads=1)
    for law in ("dry", "wet"):
        c = tg.SimulationConfig.paper(law)
        run = whole_run(c, args.duration)
        steps = run["steps"]
        per_build = steps / max(run["builds"], 1)
        if not args.whole_only:
            print_parts(law, c, part_times(c, args.at, args.reps, args.repeats), per_build,
                        args)
        py = run["wall"] - run["kernel"]
        print(f"  {law}: whole {args.duration:g} s run: {run['wall']:.2f} s wall = kernel"
              f" {run['kernel']:.2f} s ({run['kernel'] / steps * 1e6:.2f} us/step) + Python"
              f" side {py:.2f} s ({py / run['wall']:.0%}); {run['impacts'] / steps:.1f} pair"
              f" impacts per step, a list build every {per_build:.1f} steps;"
              f" {run['wall'] / args.duration:.2f} wall-s per simulated s")


def print_parts(law: str, c, t: dict, per_build: float, args) -> None:
    """The per-part table: us per call, and per step given how often each part runs."""
    from taichi_grains.engine.batch import CHECK_EVERY

    checks = 1.0 / CHECK_EVERY + 1.0 / c.steps_per_frame
    model = {"rebase": t["rebase"] / per_build, "build": t["build"] / per_build,
             "pair sweep": t["pair sweep"], "walls": t["walls"],
             "checks": t["checks"] * checks}
    print(f"\n{law}: state at t = {args.at:g} s, {t['listed_pairs']} listed pairs; one core,"
          f" median of {args.repeats} launches of {args.reps} calls")
    print(f"  {'part':14} {'us/call':>8} {'us/step':>8}")
    for part, per_step in model.items():
        print(f"  {part:14} {t[part]:8.2f} {per_step:8.2f}")
    rest = t["step"] - sum(model.values())
    print(f"  {'sum of parts':14} {'':8} {sum(model.values()):8.2f}")
    print(f"  {'step (whole)':14} {'':8} {t['step']:8.2f}   -> impacts, sorting, rest:"
          f" {rest:.2f}")


if __name__ == "__main__":
    main()
