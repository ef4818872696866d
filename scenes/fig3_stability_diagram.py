"""Paper Fig. 3: stability diagram of the wet layer in the (f, Gamma) plane.

Runs a resumable ``tg.sweep`` over f and Gamma (wet law St_c = 40, e_inf = 0.91, N = 700, 7 s,
the paper's container), classifies every point by the spectral period-n criterion
(``analysis.classify_period``: period 2 = doubling, 3 = tripling) and shades the regions, marks
the lowest Gamma of each regime per f, and overlays the completely inelastic single particle
(``reference.single_particle.orbit_period``) with the free height of the layer
(docs/single_particle.md).

Default (full) grid: f = 30, 40, ..., 90 Hz (7 values) x Gamma = 5, 7.5, ..., 40 (15 values) =
105 points. Cost estimate: a 7 s wet point is 0.7-1.6 M steps (dt shrinks as v0 = Gamma g / 2 pi f
grows), ~27 us/step at N = 700 on one core (measured over the whole grid), i.e. ~20-45 s per
point; 105 points on 2 cores took 1125 s (the script prints its own step-count estimate before it
starts).
Gamma steps of 2.5 resolve the tripling band edges to +-1.25; finer steps double the cost.

``--quick``: 2 x 3 points, N = 100 in a 50 d wide container, 0.5 s, transient 0.2 s (< 60 s).

``--adaptive``: ``tg.adaptive_sweep`` instead of the full grid, over the same lattice (Gamma =
5, 7.5, ..., 40; one line per f): the ends and the middle of each line first, then bisection
towards every change of period class, the bands of the neighbouring frequencies probed (role
"hint"), seeds 2 and 3 added where the class flickers (majority class). The figure shades the
points run by their class as the full grid's does, marks them by role (coarse / bisection /
hint / flicker), leaves the lattice points not run as faint dots and draws the period-2 and
period-3 band edges of ``adaptive.band_edges`` with their reported error. Its table is
``fig3_stability_adaptive[_quick][_closure].*`` (never mixed with a full-grid table); the PNG
keeps the full grid's name. With ``--quick``: f = 40, 70 Hz on the full Gamma lattice (N = 100,
0.5 s; about 10 s). ``--gamma`` with ``--adaptive`` must be evenly spaced (the lattice).
``--strategy`` picks ``adaptive_sweep``'s strategy; this scene's default is ``"staggered"``
(the library's is ``"continuation"``): replayed on the committed full-grid tables
(``benchmarks/adaptive_vs_grid.py``), both find all 14 period-2/3 edges within one Gamma step,
staggered with 35 of the stated table's 105 runs (1/3) and 39 of the closure table's, against
38 and 41 for continuation. On Fig. 4's 13-point lines continuation finds more bands (40 of
48 against 37), so it stays the library's default.

Outputs (in ``--out``, default ``renders/``, ``renders/quick/`` with ``--quick``):
``fig3_stability[_quick].csv/.npz`` (the sweep
table; rerunning resumes it), ``..._single_particle.npz`` and ``fig3_stability[_quick].png``;
``--model closure`` adds ``_closure``; ``--seed N`` runs every point with placement seed N
instead of 1 and adds ``_seed<N>`` (the committed seed-1 tables stay).

    python scenes/fig3_stability_diagram.py [--quick] [--adaptive] [--out DIR] [--batch-size B]
                                            [--dask SCHEDULER_ADDRESS] [--seed N]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np
from _common import (
    add_reuse_argument,
    add_seed_argument,
    repo_relative,
    reuse_from,
    seed_suffix,
)
from taichi_grains.adaptive import STRATEGIES, band_edges
from taichi_grains.sweep import period_bands
from taichi_grains.trajectory import atomic_write

import taichi_grains as tg
from taichi_grains.errors import ConfigError
from taichi_grains.laws import ConstantRestitution
from taichi_grains.reference import lid_touch_estimate, orbit_period
from taichi_grains.render.diagram import (
    adaptive_points,
    adaptive_stability_diagram,
    stability_diagram,
)
from taichi_grains.render.metadata import save_figure

D = 0.8e-3
# Engine cost for the estimate printed at the start: wet, N = 700, one core, averaged over the
# whole default grid (84 M steps in 1125 s on 2 cores, engine of session 3).
US_PER_STEP = 27.0

FULL = {"frequency": [30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0],
        "gamma": [5.0 + 2.5 * k for k in range(15)]}
QUICK = {"frequency": [40.0, 70.0], "gamma": [10.0, 20.0, 30.0]}
# --quick --adaptive: the full lattice (runs are cheap; the refinement has room to work).
QUICK_ADAPTIVE_GAMMA = FULL["gamma"]


def adaptive_stem(name: str) -> str:
    """Table stem of the adaptive sweep: its own, so it never resumes into a full-grid table
    (fig3_stability_quick -> fig3_stability_adaptive_quick; other names get _adaptive)."""
    if name.startswith("fig3_stability"):
        return "fig3_stability_adaptive" + name[len("fig3_stability"):]
    return name + "_adaptive"


def gamma_lattice(gammas) -> dict:
    """``lo``, ``hi``, ``resolution`` of an evenly spaced, increasing Gamma list (adaptive_sweep's
    lattice ``lo + k * resolution``)."""
    g = np.asarray(gammas, float)
    steps = np.diff(g)
    if g.size < 2 or np.any(steps <= 0) or not np.allclose(steps, steps[0], rtol=1e-9):
        raise ConfigError(f"--gamma {[float(v) for v in g]} is invalid with --adaptive: the"
                          " adaptive sweep runs on a lattice lo + k * step, so give two or more"
                          " increasing, evenly spaced values, e.g. --gamma 5 7.5 10 12.5 15.")
    return {"lo": float(g[0]), "hi": float(g[-1]), "resolution": float(steps[0])}


def free_height(config: tg.SimulationConfig) -> float:
    """h = L_z - d - layer thickness, the room the layer's top has to fly [m]
    (docs/single_particle.md).

    The layer is N d / L_x close-packed rows, (rows - 1) sqrt(3)/2 d thick between the centres of
    the bottom and top rows; N = 700 in 200 d gives h = 10.83 d (docs/model.md: 10.8 d).
    """
    rows = config.n_particles * config.diameter / config.width
    thickness = max(rows - 1.0, 0.0) * math.sqrt(3.0) / 2.0 * config.diameter
    return config.height - config.diameter - thickness


def single_particle_map(frequencies, gammas, h, quick: bool) -> dict:
    """orbit_period (P) of the completely inelastic ball with the lid at free height h."""
    law = ConstantRestitution(0.0)
    kw = {"n_transient": 40, "n_measure": 24} if quick else {}
    period = np.zeros((len(frequencies), len(gammas)), dtype=int)
    lid = np.zeros_like(period, dtype=bool)
    for i, f in enumerate(frequencies):
        for j, g in enumerate(gammas):
            r = orbit_period(f, g, law=law, free_height=h, **kw)
            period[i, j] = r.period or 0
            lid[i, j] = r.lid_contact
    return {"frequency": np.asarray(frequencies, float), "gamma": np.asarray(gammas, float),
            "period": period, "lid_contact": lid, "free_height": np.array(h)}


def estimate_seconds(configs, us_per_step: float, cores: int) -> float:
    steps = sum(c.steps_per_frame * (c.n_frames - 1) * c.n_particles / 700 for c in configs)
    return steps * us_per_step * 1e-6 / cores


FIG3_STRATEGY = "staggered"
"""The adaptive strategy of this scene (module docstring: the fewest runs on its tables)."""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="2 x 3 points, N = 100, 0.5 s")
    parser.add_argument("--out", default=None,
                        help="output folder (default renders/, or renders/quick/ with --quick)")
    parser.add_argument("--model", choices=("stated", "closure"), default="stated",
                        help="the paper's stated model or the closure (SimulationConfig.paper)")
    parser.add_argument("--batch-size", type=int, default=None,
                        help="most systems per engine (default: sweep.default_batch_size())")
    parser.add_argument("--dask", default=None, help="dask.distributed scheduler address")
    parser.add_argument("--frequency", type=float, nargs="+", default=None,
                        help="override the f grid [Hz] (use a new --name: a sweep resumes only"
                             " with its own grid)")
    parser.add_argument("--gamma", type=float, nargs="+", default=None,
                        help="override the Gamma grid")
    parser.add_argument("--name", default=None, help="output name (default fig3_stability)")
    parser.add_argument("--adaptive", action="store_true",
                        help="tg.adaptive_sweep over the same lattice (table <name>_adaptive)")
    parser.add_argument("--strategy", choices=STRATEGIES, default=FIG3_STRATEGY,
                        help=f"adaptive_sweep's strategy with --adaptive (default {FIG3_STRATEGY}:"
                             " the fewest runs for the committed tables' edges)")
    add_reuse_argument(parser)
    add_seed_argument(parser)
    args = parser.parse_args(argv)

    args.out = args.out or ("renders/quick" if args.quick else "renders")
    model = "" if args.model == "stated" else f"_{args.model}"
    if args.quick:
        base = tg.SimulationConfig.paper("wet", args.model, n_particles=100, width=50 * D,
                                         duration=0.5)
        grid, transient, name = QUICK, 0.2, "fig3_stability_quick" + model
        model_gammas = np.arange(5.0, 40.01, 5.0)
    else:
        # The paper's wet scene: N = 700, 200 d x 14 d, 7 s.
        base = tg.SimulationConfig.paper("wet", args.model)
        grid, transient, name = FULL, None, "fig3_stability" + model
        model_gammas = np.arange(5.0, 40.01, 1.0)
    if args.adaptive and args.quick:
        grid = dict(grid, gamma=QUICK_ADAPTIVE_GAMMA)
    grid = {"frequency": args.frequency or grid["frequency"], "gamma": args.gamma or grid["gamma"]}
    base = base.replace(seed=args.seed)
    name = args.name or name + seed_suffix(args.seed)
    png = os.path.join(args.out, name)
    out = os.path.join(args.out, adaptive_stem(name)) if args.adaptive else png
    if args.adaptive:
        try:
            lattice = gamma_lattice(grid["gamma"])
        except ConfigError as err:
            parser.error(str(err))
    cores = os.cpu_count() or 1
    configs = [base.replace(frequency=f, gamma=g) for g in grid["gamma"]
               for f in grid["frequency"]]
    minutes = estimate_seconds(configs, US_PER_STEP, cores) / 60
    print(f"{name}: {len(configs)} points, estimated {minutes:.1f} min of engine time on"
          f" {cores} cores ({US_PER_STEP:g} us/step at N = 700, wet)"
          + (" for the full grid; the adaptive sweep runs a part of them" if args.adaptive
             else ""), flush=True)

    executor = None
    if args.dask:
        from dask.distributed import Client

        executor = Client(args.dask)
    t0 = time.perf_counter()
    batch = args.batch_size
    if batch is None and args.quick:  # one engine for all points: fewer setups
        batch = len(configs)
    if args.adaptive:
        result = tg.adaptive_sweep(base, out, executor=executor, batch_size=batch,
                                   progress=True, transient=transient, strategy=args.strategy,
                                   reuse=reuse_from(args, args.out),
                                   frequency=grid["frequency"], **lattice)
        print(f"adaptive: {result.n_runs} runs of the full grid's {len(configs)} points")
    else:
        result = tg.sweep(base, out=out, executor=executor, batch_size=batch,
                          progress=True, transient=transient, gamma=grid["gamma"],
                          reuse=reuse_from(args, args.out), frequency=grid["frequency"])
    sweep_s = time.perf_counter() - t0
    if sweep_s > 1.0:
        # Points resumed from an earlier run are in the count but not in the time.
        print(f"sweep: {len(result.rows)} points in {sweep_s:.1f} s"
              f" ({len(result.rows) / sweep_s * 3600:.0f} points/hour unless some were resumed)")
    else:
        print(f"sweep: all {len(result.rows)} points resumed from {out}.csv")

    h = free_height(base)
    t1 = time.perf_counter()
    model = single_particle_map(grid["frequency"], model_gammas, h, args.quick)
    atomic_write(png + "_single_particle.npz", lambda fh: np.savez(fh, **model))
    print(f"single-particle map ({model['period'].size} orbits, h = {h / D:.2f} d):"
          f" {time.perf_counter() - t1:.1f} s")
    fs = np.linspace(min(grid["frequency"]), max(grid["frequency"]), 50)
    lid = {"frequency": fs, "gamma": [lid_touch_estimate(f, h) - 1.0 for f in fs]}
    title = (f"wet, {args.model} model, N = {base.n_particles}, {base.duration:g} s;"
             f" single particle h = {h / D:.2f} d")
    if args.adaptive:
        fig = adaptive_figure(result, model, lid, title, len(configs))
    else:
        fig = stability_diagram(result.rows, model=model, lid_touch=lid, title=title)
    # The table's path in the repository; outside it, its name (it lies beside the figure).
    save_figure(fig, png + ".png", sources=base, labels=["base config"],
                extra={"sweep": repo_relative(out + ".npz", os.path.basename(out) + ".npz"),
                       "grid": grid, "single_particle_h": h,
                       "adaptive": args.adaptive})
    print_bands(result, args.adaptive)
    for i, f in enumerate(model["frequency"]):
        g3 = model["gamma"][model["period"][i] == 3]
        print(f"single particle f = {f:g} Hz: period 3 at Gamma = {list(np.round(g3, 2))}")
    print(f"wrote {out}.csv, {out}.npz, {png}.png")
    return 0


def adaptive_figure(result, model: dict, lid: dict, title: str, n_grid: int):
    """The adaptive stability diagram: points run by role, lattice left out, band edges."""
    edges = {p: band_edges(result, "frequency", period=p) for p in (2, 3)}
    return adaptive_stability_diagram(
        adaptive_points(result), result.grid, edges=edges, model=model, lid_touch=lid,
        title=f"{title}\nadaptive sweep: {result.n_runs} runs of the grid's {n_grid} points")


def print_bands(result, adaptive: bool) -> None:
    """Per period 2 and 3 and per f: the Gamma values (full grid) or the reported edges."""
    for period in (2, 3):
        if adaptive:
            edges = band_edges(result, "frequency", period=period)
            print(f"period {period} edges per f: " + ", ".join(
                f"{f:g} Hz: " + ("-" if math.isnan(e["lower"]) else
                                 f"{e['lower_edge']:g}+-{e['lower_error']:g} .."
                                 f" {e['upper_edge']:g}+-{e['upper_error']:g}")
                for f, e in edges.items()))
        else:
            bands = period_bands(result, "frequency", "gamma", period=period)
            print(f"period {period} (simulated) per f: " + ", ".join(
                f"{f:g} Hz: {b['values'] or '-'}" for f, b in bands.items()))


if __name__ == "__main__":
    sys.exit(main())
