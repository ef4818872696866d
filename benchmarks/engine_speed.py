"""Engine speed on the paper scene (N = 700, f = 70 Hz, Gamma = 30), dry and wet.

Prints, per law: microseconds per step on one core, wall seconds per simulated second, and the
cost of a whole 7 s paper run at the default dt; the cost of the rough-sphere (spin) kernel
against the smooth one; then the ``simulate_many`` throughput of B systems on 1 and on 2
threads (separate processes: Taichi fixes the thread count at init).

Rough path: the rough kernel with mu = 0 computes exactly the smooth trajectory (tested bit for
bit), so timing both on the same warmed state, in alternating launches, isolates what the spin
and friction code costs per step; the rough kernel with mu = 0.5, beta0 = 0.35 is then timed on
a state of its own dynamics (per step and per pair impact).

Method: a state is warmed up for 0.3 s (the layer is fluidised), the kernel is compiled by one
launch, then ``repeats`` launches of ``frames`` frames each are timed with a wall clock; the
median is reported (the machines are shared and noisy). Compile time is reported separately.
These windows sample 0.3-0.55 s of the run; the cost of a step follows the number of impacts,
which varies along a run (the wet layer's dense clusters), so the script also times what a user
waits for: a whole 7 s paper run from a fresh start with ``tg.simulate`` (kernel already
prepared), the figure the speed target is about: the median of ``--full-repeats`` runs
(``--no-full-run`` skips them).

    python benchmarks/engine_speed.py            # full report (~2 min)
    python benchmarks/engine_speed.py --quick    # smaller, ~30 s
    python benchmarks/engine_speed.py --quick --lammps   # and the LAMMPS peer (~15 s more)

Peer (``--lammps``, optional): right after our dry measurement, the same dry scene is run in
LAMMPS's GRANULAR package (soft Hertz contacts with viscoelastic damping calibrated to the dry
law, stiffness softened 315x, dt = 1e-6 s, 2D, wiggled walls; ``benchmarks/lammps_peer.py``
documents the setting) on one MPI rank with OMP_NUM_THREADS=1: warmed up for ``--lammps-warm``
(default: ``--warm``) untimed, then ``--lammps-repeats`` consecutive runs of
``--lammps-duration`` simulated seconds, timed by LAMMPS's own "Loop time"; the median is
compared with ours. Needs the ``lmp`` executable: ``pip install "lammps[mpi]"`` (the wheel's
``lmp`` needs MPICH's libmpi.so.12, which plain ``pip install lammps`` does not bring). Without
it the benchmark prints one line saying LAMMPS was skipped and why, and carries on.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np


def paper_config(law: str, **changes):
    import taichi_grains as tg

    laws = {"dry": tg.DryRestitution(), "wet": tg.WetRestitution()}
    return tg.SimulationConfig(restitution=laws[law], **changes)


def warmed_state(config, warm: float):
    import taichi_grains as tg

    traj = tg.simulate(config.replace(duration=warm))
    return traj.final_position, traj.final_velocity


def time_engine(configs, states, frames: int, repeats: int):
    """Median wall seconds per launch of ``frames`` frames for a batch; compile time."""
    from taichi_grains import driver
    from taichi_grains.engine import BatchEngine

    c = configs[0]
    eng = BatchEngine(len(configs), c.n_particles, diameter=c.diameter, width=c.width,
                      height=c.height, periodic_z=False, precision=c.precision,
                      chunk_frames=frames, rough=c.rough)
    systems = []
    for cfg, (p, v) in zip(configs, states):
        s = driver._system_parameters(cfg, p, v)
        s["frames"] = frames * (repeats + 1)
        systems.append(s)
    eng.load(systems)
    t0 = time.perf_counter()
    eng.advance(frames)
    compile_and_first = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        eng.advance(frames)
        walls.append(time.perf_counter() - t0)
    status = eng.status.to_numpy()
    eng.free()
    if np.any(status != 0):
        raise RuntimeError(f"benchmark systems failed with status {status}")
    return statistics.median(walls), walls, compile_and_first


def single(args):
    import taichi_grains as tg

    tg.init(threads=1)
    rows = []
    for law in ("dry", "wet"):
        c = paper_config(law)
        state = warmed_state(c, args.warm)
        med, walls, first = time_engine([c], [state], args.frames, args.repeats)
        steps = args.frames * c.steps_per_frame
        us = med / steps * 1e6
        rows.append({
            "law": law, "dt": c.time_step, "us_per_step": us,
            "us_per_step_min": min(walls) / steps * 1e6,
            "us_per_step_max": max(walls) / steps * 1e6,
            "wall_s_per_sim_s": us * 1e-6 / c.time_step,
            "paper_run_7s_wall_s": us * 1e-6 * 7.0 / c.time_step,
            "first_launch_s": first,
        })
    return rows


def rough_cost(args):
    """Per law: us/step of the smooth kernel and of the rough kernel at mu = 0 on the same
    warmed state (alternating launches, median of the per-pair ratios), and of mu = 0.5."""
    import taichi_grains as tg
    from taichi_grains import driver
    from taichi_grains.engine import BatchEngine

    tg.init(threads=1)
    rows = []
    for law in ("dry", "wet"):
        smooth = paper_config(law)
        variants = {"smooth": smooth,
                    "rough mu=0": smooth.replace(friction=tg.CoulombFriction(0.0, 0.35)),
                    "rough mu=0.5": smooth.replace(friction=tg.CoulombFriction(0.5, 0.35))}
        shared = warmed_state(smooth, args.warm)
        own = warmed_state(variants["rough mu=0.5"], args.warm)
        engines = {}
        for name, c in variants.items():
            eng = BatchEngine(1, c.n_particles, diameter=c.diameter, width=c.width,
                              height=c.height, periodic_z=False, precision=c.precision,
                              chunk_frames=args.frames, rough=c.rough)
            p, v = own if name == "rough mu=0.5" else shared
            system = driver._system_parameters(c, p, v)
            system["frames"] = args.frames * (2 * args.repeats + 1)
            eng.load([system])
            eng.advance(args.frames)  # compile and first launch
            engines[name] = eng
        walls = {name: [] for name in engines}
        before = {name: eng.counter_values()[0]["pair_collisions"]
                  for name, eng in engines.items()}
        for _ in range(2 * args.repeats):
            for name, eng in engines.items():
                t0 = time.perf_counter()
                eng.advance(args.frames)
                walls[name].append(time.perf_counter() - t0)
        steps = args.frames * smooth.steps_per_frame
        row = {"law": law}
        for name, eng in engines.items():
            impacts = eng.counter_values()[0]["pair_collisions"] - before[name]
            row[name] = {"us_per_step": statistics.median(walls[name]) / steps * 1e6,
                         "impacts_per_step": impacts / (steps * len(walls[name]))}
            eng.free()
        ratios = [r / s for r, s in zip(walls["rough mu=0"], walls["smooth"])]
        row["same_state_ratio"] = statistics.median(ratios)
        row["same_state_ratios"] = ratios
        rows.append(row)
    return rows


def full_runs(duration: float = 7.0, repeats: int = 3):
    """Wall seconds of whole paper runs (``tg.simulate``, one thread, kernel prepared):
    median and all ``repeats`` runs, dry and wet alternating."""
    import taichi_grains as tg

    tg.init(threads=1)
    configs = {law: paper_config(law, duration=duration) for law in ("dry", "wet")}
    for c in configs.values():
        tg.simulate(c.replace(duration=0.01))  # compile (or load the cached kernel)
    walls = {law: [] for law in configs}
    last = {}
    for _ in range(repeats):
        for law, c in configs.items():
            t0 = time.perf_counter()
            last[law] = tg.simulate(c)
            walls[law].append(time.perf_counter() - t0)
    rows = []
    for law, traj in last.items():
        steps = traj.metadata["steps"]
        counters = traj.metadata["counters"]
        wall = statistics.median(walls[law])
        rows.append({"law": law, "wall_s": wall, "walls": walls[law],
                     "us_per_step": wall / steps * 1e6,
                     "impacts_per_step": counters["pair_collisions"] / steps,
                     "rebuilds_per_step": counters["list_rebuilds"] / steps})
    return rows


def lammps_peer(args, dry_row):
    """Times LAMMPS on the dry scene and prints it against ``dry_row`` (ours); returns the
    LAMMPS result, or None when skipped (one line says why)."""
    here = os.path.dirname(os.path.abspath(__file__))
    if here not in sys.path:
        sys.path.insert(0, here)
    import lammps_peer as lp

    path, why = lp.find_lmp()
    if path is None:
        print(f"\nLAMMPS peer: skipped ({why})")
        return None
    warm = args.warm if args.lammps_warm is None else args.lammps_warm
    repeats = args.lammps_repeats or (3 if args.lammps_duration <= 1.0 else 1)
    try:
        check = lp.measured_restitution(lp.CALIBRATION_SPEED, lmp=path)
        r = lp.run_lammps(args.lammps_duration, warm, repeats=repeats, lmp=path)
    except (RuntimeError, OSError) as exc:
        print(f"\nLAMMPS peer: skipped (the LAMMPS run failed: {exc})")
        return None
    s = r["sanity"]
    ours = dry_row["wall_s_per_sim_s"]
    runs = ", ".join(f"{w:.1f}" for w in r["wall_s_per_sim_s_all"])
    print(f"\nLAMMPS GRANULAR peer on the same dry scene ({path}; one MPI rank,"
          f" OMP_NUM_THREADS=1; {warm:g} s warm-up untimed, median of {repeats} consecutive"
          f" runs of {r['sim_s']:g} s):")
    print(lp.describe(r["setting"]))
    print(f"  e measured in LAMMPS at {check['v']:g} m/s: pair {check['pair']:.4f}, wall"
          f" {check['wall']:.4f} (dry law {check['law']:.4f})")
    print(f"  final state: {s['atoms']} atoms, {'inside' if s['contained'] else 'NOT inside'}"
          f" the container (closest gaps {s['min_gap_bottom_d']:+.3f} d bottom,"
          f" {s['min_gap_lid_d']:+.3f} d lid), mean height {s['mean_height_d']:.2f} d above the"
          f" bottom, rms v_x {s['rms_vx']:.2f} m/s, v_z {s['rms_vz']:.2f} m/s (v0 ="
          f" {s['v0']:.2f} m/s)")
    print(f"  LAMMPS  {r['wall_s_per_sim_s']:8.2f} wall-s per simulated s  ({r['us_per_step']:.1f}"
          f" us/step at dt = {r['dt']:g} s; runs {runs})")
    print(f"  ours    {ours:8.2f} wall-s per simulated s  ({dry_row['us_per_step']:.2f} us/step"
          f" at dt = {dry_row['dt']:.3g} s; dry, the timed launches above)")
    print(f"  LAMMPS / ours = {r['wall_s_per_sim_s'] / ours:.1f}x")
    r["ours_wall_s_per_sim_s"] = ours
    r["ratio"] = r["wall_s_per_sim_s"] / ours
    r["restitution_check"] = check
    return r


def batch(args):
    import taichi_grains as tg

    tg.init(threads=args.threads)
    gammas = np.linspace(20.0, 35.0, args.batch)
    configs = [paper_config(args.law, gamma=float(g), seed=k) for k, g in enumerate(gammas)]
    states = [warmed_state(c, args.warm) for c in configs]
    med, walls, first = time_engine(configs, states, args.frames, args.repeats)
    system_steps = sum(args.frames * c.steps_per_frame for c in configs)
    return {"threads": args.threads, "batch": args.batch, "law": args.law,
            "system_steps_per_s": system_steps / med,
            "us_per_system_step": med / system_steps * 1e6}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--frames", type=int, default=None, help="frames per timed launch")
    p.add_argument("--repeats", type=int, default=None)
    p.add_argument("--warm", type=float, default=0.3, help="warm-up before timing [s]")
    p.add_argument("--batch", type=int, default=8, help="systems for simulate_many")
    p.add_argument("--threads", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--law", default="dry", help=argparse.SUPPRESS)
    p.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--no-full-run", action="store_true", help="skip the whole 7 s paper runs")
    p.add_argument("--batch-rounds", type=int, default=None,
                   help="alternating 1-/2-thread rounds of simulate_many (default 3, --quick 1)")
    p.add_argument("--full-repeats", type=int, default=None,
                   help="whole runs per law (default 3, --quick 1)")
    p.add_argument("--lammps", action="store_true",
                   help="also time LAMMPS GRANULAR on the dry scene (needs `lmp`, optional)")
    p.add_argument("--lammps-duration", type=float, default=0.05,
                   help="simulated seconds per timed LAMMPS run [s] (default 0.05)")
    p.add_argument("--lammps-warm", type=float, default=None,
                   help="untimed LAMMPS warm-up [s] (default: --warm)")
    p.add_argument("--lammps-repeats", type=int, default=None,
                   help="timed LAMMPS runs, median reported (default 3; 1 above 1 s each)")
    args = p.parse_args()
    args.frames = args.frames or (35 if args.quick else 175)
    args.repeats = args.repeats or (3 if args.quick else 5)
    if args.threads is not None:  # child process of the batch measurement
        print(json.dumps(batch(args)))
        return
    rows = single(args)
    print("one system, one core (N = 700, f = 70 Hz, Gamma = 30; median of"
          f" {args.repeats} launches of {args.frames} frames)")
    print(f"{'law':4} {'dt [s]':>10} {'us/step':>8} {'(min-max)':>14} {'wall s/sim s':>13}"
          f" {'7 s run [s]':>12} {'compile+1st [s]':>16}")
    for r in rows:
        print(f"{r['law']:4} {r['dt']:10.3e} {r['us_per_step']:8.2f}"
              f" {r['us_per_step_min']:6.2f}-{r['us_per_step_max']:<6.2f}"
              f" {r['wall_s_per_sim_s']:13.2f} {r['paper_run_7s_wall_s']:12.1f}"
              f" {r['first_launch_s']:16.2f}")
    peer = lammps_peer(args, rows[0]) if args.lammps else None
    print("\nrough spheres (spin kernel), one core, median of"
          f" {2 * args.repeats} alternating launches of {args.frames} frames:")
    for r in rough_cost(args):
        s, z, m = r["smooth"], r["rough mu=0"], r["rough mu=0.5"]
        print(f"  {r['law']:4} smooth {s['us_per_step']:6.2f} us/step, rough mu=0 on the same"
              f" state {z['us_per_step']:6.2f} ({r['same_state_ratio']:.2f}x, launches"
              f" {min(r['same_state_ratios']):.2f}-{max(r['same_state_ratios']):.2f});"
              f" rough mu=0.5 on its own state {m['us_per_step']:6.2f} us/step with"
              f" {m['impacts_per_step']:.1f} pair impacts per step (smooth:"
              f" {s['impacts_per_step']:.1f})")
    if not args.no_full_run:
        duration = 1.0 if args.quick else 7.0
        repeats = args.full_repeats or (1 if args.quick else 3)
        print(f"\nwhole {duration:g} s paper runs from a fresh start (tg.simulate, one core;"
              f" median of {repeats}):")
        for r in full_runs(duration, repeats):
            runs = ", ".join(f"{w:.1f}" for w in r["walls"])
            print(f"  {r['law']:4} {r['wall_s']:6.1f} s wall  ({r['us_per_step']:.2f} us/step,"
                  f" {r['impacts_per_step']:.1f} pair impacts and {r['rebuilds_per_step']:.3f}"
                  f" list builds per step; runs: {runs} s)")
            if peer is not None and r["law"] == "dry":
                whole = r["wall_s"] / duration
                print(f"       = {whole:.2f} wall-s per simulated s; LAMMPS / this whole dry"
                      f" run = {peer['wall_s_per_sim_s'] / whole:.1f}x")
    # The 1- and 2-thread runs alternate over a few rounds (the machine's speed drifts); the
    # speed-up is the median of the per-round ratios.
    rounds = args.batch_rounds or (1 if args.quick else 3)
    results = {1: [], 2: []}
    for _ in range(rounds):
        for threads in (1, 2):
            cmd = [sys.executable, __file__, "--threads", str(threads), "--batch",
                   str(args.batch), "--frames", str(args.frames), "--repeats",
                   str(args.repeats), "--warm", str(args.warm)]
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            results[threads].append(json.loads(out.strip().splitlines()[-1]))
    ratios = [two["system_steps_per_s"] / one["system_steps_per_s"]
              for one, two in zip(results[1], results[2])]
    print(f"\nsimulate_many, B = {args.batch} dry systems (Gamma 20..35; median of {rounds}"
          " alternating rounds):")
    for threads, rs in results.items():
        rate = statistics.median(r["system_steps_per_s"] for r in rs)
        print(f"  {threads} thread(s): {rate / 1e3:8.1f} k system-steps/s"
              f"  ({1e6 / rate:.2f} us per system-step)")
    print(f"  speed-up 2 threads / 1 thread: {statistics.median(ratios):.2f}x"
          f"  (rounds: {', '.join(f'{r:.2f}' for r in ratios)})")

if __name__ == "__main__":
    main()
