"""Paper Fig. 4: dependence of the period-tripling regime on the simulation parameters.

Four resumable ``tg.sweep`` runs, each over Gamma and one parameter, classified by the spectral
criterion (period 3 = tripling). Each panel shows, per parameter value, the lowest and highest
simulated Gamma with period 3 (error bars: half the Gamma step) and shades the band between:

(a) dry (kappa = 0.1) vs wet (St_c = 40, e_inf = 0.91) against f, N = 700;
(b) N at f = 70 Hz, wet;
(c) St_c = 15 ... 90 at f = 70 Hz, N = 700, e_inf = 0.91;
(d) e_inf at f = 70 Hz, N = 700, St_c = 40.

Full grids: Gamma = 10, 12.5, ..., 40 (13 values); (a) f = 50..90 Hz (5) x 2 laws = 130 points,
(b) N = 500..900 (5) = 65, (c) St_c = 15, 30, 40, 60, 90 = 65, (d) e_inf = 0.6, 0.75, 0.91, 0.98
= 52: 312 points of 7 s, roughly 25-50 s each on one core, i.e. about 1-2 h on 2 cores (the script
prints its own estimate). The panels resume independently, so the run can be split.

``--quick``: N = 100 in a 50 d wide container, 0.5 s, transient 0.2 s, two Gamma and two parameter
values per panel (20 points, < 60 s). Outputs: ``fig4_<panel>[_quick].csv/.npz`` and
``fig4_parameter_study[_quick].png`` in ``--out`` (default ``renders/``, ``renders/quick/``
with ``--quick``); ``--model closure`` adds a ``_closure`` suffix.

``--adaptive``: each panel is a ``tg.adaptive_sweep`` over the same Gamma lattice (10, 12.5, ...,
40), one line per parameter value, instead of the full grid; panel (a) runs one adaptive sweep
per law, so the frequencies of one law are neighbours only of each other. Each panel then shows
per parameter value the period-3 band between the reported edges of ``adaptive.band_edges``
(error bars: their ``lower_error``/``upper_error``, at most one Gamma step of 2.5 by default)
and small dots at the Gamma values actually run (filled: period 3). Tables:
``fig4_<panel>_adaptive[_quick][_closure].*``, panel (a) ``fig4_a_{dry,wet}_adaptive...``; the
PNG keeps its name. With ``--quick`` the lattice is the same and the parameter values the quick
ones.

``--seed N``: every point with placement seed N instead of 1; the tables and the PNG get the
suffix ``_seed<N>`` (e.g. ``fig4_a_seed2.csv``), so the committed seed-1 results stay.

    python scenes/fig4_parameter_study.py [--quick] [--adaptive] [--out DIR] [--batch-size B]
                                          [--panels a b] [--seed N]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time

from _common import add_reuse_argument, add_seed_argument, reuse_from, seed_suffix
from taichi_grains.adaptive import band_edges
from taichi_grains.sweep import period_bands

import taichi_grains as tg
from taichi_grains.render.diagram import (
    adaptive_points,
    adaptive_threshold_panels,
    threshold_panels,
)
from taichi_grains.render.metadata import save_figure

D = 0.8e-3
# The adaptive sweeps' Gamma lattice: the full grid's, 10, 12.5, ..., 40 (quick runs too).
LATTICE = {"lo": 10.0, "hi": 40.0, "resolution": 2.5}


def panel_specs(quick: bool, model: str = "stated") -> dict:
    """The panels' grids; the laws are those of ``model`` (SimulationConfig.paper)."""
    dry = tg.SimulationConfig.paper("dry", model).restitution
    wet = tg.SimulationConfig.paper("wet", model).restitution

    def wet_with(**changes):
        return dataclasses.replace(wet, **changes)

    if quick:
        gammas = [15.0, 25.0]
        return {
            "a": {"frequency": [50.0, 70.0], "restitution": [dry, wet]},
            "b": {"n_particles": [80, 100]},
            "c": {"restitution": [wet_with(st_c=15.0), wet_with(st_c=90.0)]},
            "d": {"restitution": [wet_with(e_inf=0.7), wet_with(e_inf=0.91)]},
        }, gammas
    gammas = [10.0 + 2.5 * k for k in range(13)]
    return {
        "a": {"frequency": [50.0, 60.0, 70.0, 80.0, 90.0], "restitution": [dry, wet]},
        "b": {"n_particles": [500, 600, 700, 800, 900]},
        "c": {"restitution": [wet_with(st_c=s) for s in (15.0, 30.0, 40.0, 60.0, 90.0)]},
        "d": {"restitution": [wet_with(e_inf=e) for e in (0.6, 0.75, 0.91, 0.98)]},
    }, gammas


TITLES = {"a": "(a) dry vs wet, N = {n}", "b": "(b) N, f = {f:g} Hz, wet",
          "c": "(c) St$_c$, f = {f:g} Hz, N = {n}", "d": "(d) $e_{{inf}}$, f = {f:g} Hz, N = {n}"}


def _panel_series(key: str, result, grid: dict) -> dict:
    base = result.base_config
    title = TITLES[key].format(n=base.n_particles, f=base.frequency)
    if key == "a":
        series = []
        for law in grid["restitution"]:
            bands = period_bands(result, "frequency", "gamma", period=3,
                                 where={"restitution": law.describe()})
            series.append({"label": "dry" if isinstance(law, tg.DryRestitution) else "wet",
                           "x": list(grid["frequency"]),
                           "lower": [b["lower"] for b in bands.values()],
                           "upper": [b["upper"] for b in bands.values()],
                           "step": next(iter(bands.values()))["step"]})
        return {"title": title, "xlabel": "f [Hz]", "series": series}
    axis = "n_particles" if key == "b" else "restitution"
    bands = period_bands(result, axis, "gamma", period=3)
    if key == "b":
        x, label = list(grid["n_particles"]), "N"
    elif key == "c":
        x, label = [law.st_c for law in grid["restitution"]], "St$_c$"
    else:
        x, label = [law.e_inf for law in grid["restitution"]], "$e_{inf}$"
    return {"title": title, "xlabel": label, "series": [{
        "label": "wet", "x": x, "lower": [b["lower"] for b in bands.values()],
        "upper": [b["upper"] for b in bands.values()],
        "step": next(iter(bands.values()))["step"]}]}


def gammas_of(lattice: dict) -> list[float]:
    """The lattice ``lo + k * resolution`` up to ``hi``."""
    n = round((lattice["hi"] - lattice["lo"]) / lattice["resolution"])
    return [lattice["lo"] + k * lattice["resolution"] for k in range(n + 1)]


def law_name(law) -> str:
    return "dry" if isinstance(law, tg.DryRestitution) else "wet"


def adaptive_runs(key: str, grid: dict, base, out_dir: str, suffix: str, **options) -> list:
    """The panel's adaptive sweeps: ``[(label, AdaptiveResult, line key, x values), ...]``.

    Panel (a) is one sweep per law (lines = frequencies), so a dry line is never taken as the
    neighbour of a wet one; the other panels are one sweep with one line per parameter value.
    """
    if key == "a":
        out = []
        for law in grid["restitution"]:
            stem = os.path.join(out_dir, f"fig4_a_{law_name(law)}_adaptive{suffix}")
            result = tg.adaptive_sweep(base.replace(restitution=law), stem,
                                       frequency=grid["frequency"], **LATTICE, **options)
            out.append((law_name(law), result, "frequency", list(grid["frequency"])))
        return out
    (line_key, values), = grid.items()
    x = {"b": lambda v: v, "c": lambda v: v.st_c, "d": lambda v: v.e_inf}[key]
    result = tg.adaptive_sweep(base, os.path.join(out_dir, f"fig4_{key}_adaptive{suffix}"),
                               **{line_key: values}, **LATTICE, **options)
    return [("wet", result, line_key, [x(v) for v in values])]


def _adaptive_series(label: str, result, line_key: str, x: list) -> dict:
    """One series of ``adaptive_threshold_panels``: edges, errors and the runs per line."""
    edges = band_edges(result, line_key, period=3)
    points = adaptive_points(result)
    runs = [[(p["gamma"], p["class"]) for p in points if p[line_key] == lv] for lv in edges]
    entries = list(edges.values())
    return {"label": label, "x": x, "runs": runs,
            **{k: [e[k] for e in entries] for k in ("lower_edge", "upper_edge",
                                                    "lower_error", "upper_error")},
            "lower": [e["lower_edge"] for e in entries],
            "upper": [e["upper_edge"] for e in entries], "n_runs": result.n_runs}


def adaptive_panel(key: str, runs: list, base) -> dict:
    title = TITLES[key].format(n=base.n_particles, f=base.frequency)
    xlabel = {"a": "f [Hz]", "b": "N", "c": "St$_c$", "d": "$e_{inf}$"}[key]
    series = [_adaptive_series(*r) for r in runs]
    n = sum(s["n_runs"] for s in series)
    return {"title": f"{title}; {n} runs", "xlabel": xlabel, "series": series}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="20 points, N = 100, 0.5 s")
    parser.add_argument("--out", default=None,
                        help="output folder (default renders/, or renders/quick/ with --quick)")
    parser.add_argument("--model", choices=("stated", "closure"), default="stated",
                        help="the paper's stated model or the closure (SimulationConfig.paper)")
    parser.add_argument("--batch-size", type=int, default=None,
                        help="most systems per engine (default: sweep.default_batch_size())")
    parser.add_argument("--panels", nargs="+", default=["a", "b", "c", "d"],
                        choices=["a", "b", "c", "d"], help="panels to run")
    parser.add_argument("--adaptive", action="store_true",
                        help="tg.adaptive_sweep per panel over the same Gamma lattice"
                             " (tables fig4_<panel>_adaptive...)")
    add_reuse_argument(parser)
    add_seed_argument(parser)
    args = parser.parse_args(argv)

    specs, gammas = panel_specs(args.quick, args.model)
    args.out = args.out or ("renders/quick" if args.quick else "renders")
    model = "" if args.model == "stated" else f"_{args.model}"
    if args.quick:
        base = tg.SimulationConfig.paper("wet", args.model, n_particles=100, width=50 * D,
                                         duration=0.5)
        transient, suffix = 0.2, "_quick" + model
    else:
        base = tg.SimulationConfig.paper("wet", args.model)  # wet, N = 700, f = 70 Hz, 7 s
        transient, suffix = None, model
    base = base.replace(seed=args.seed)
    suffix += seed_suffix(args.seed)
    cores = os.cpu_count() or 1
    n_points = sum(len(gammas) * math.prod(len(v) for v in spec.values())
                   for k, spec in specs.items() if k in args.panels)
    if args.adaptive:
        n_points = sum(len(gammas_of(LATTICE)) * math.prod(len(v) for v in spec.values())
                       for k, spec in specs.items() if k in args.panels)
    print(f"fig4: {n_points} points in panels {args.panels}"
          + (" in the full grid; the adaptive sweeps run a part of them" if args.adaptive
             else ""), flush=True)
    panels = []
    t0 = time.perf_counter()
    for key in args.panels:
        grid = specs[key]
        out = os.path.join(args.out, f"fig4_{key}{suffix}")
        batch = args.batch_size
        if batch is None and args.quick:  # one engine per panel: fewer setups
            n_gamma = len(gammas_of(LATTICE)) if args.adaptive else len(gammas)
            batch = n_gamma * math.prod(len(v) for v in grid.values())
        if args.adaptive:
            runs = adaptive_runs(key, grid, base, args.out, suffix, batch_size=batch,
                                 progress=True, transient=transient,
                                 reuse=reuse_from(args, args.out))
            panels.append(adaptive_panel(key, runs, base))
            continue
        result = tg.sweep(base, out=out, batch_size=batch, progress=True,
                          transient=transient, gamma=gammas, reuse=reuse_from(args, args.out),
                          **grid)
        panel = _panel_series(key, result, grid)
        panels.append(panel)
        for s in panel["series"]:
            print(f"panel {key} {s['label']}: x = {s['x']}, period-3 lower = {s['lower']},"
                  f" upper = {s['upper']}")
    elapsed = time.perf_counter() - t0
    if args.adaptive:
        n_runs = sum(s["n_runs"] for p in panels for s in p["series"])
        print(f"fig4 adaptive sweeps: {n_runs} runs in {elapsed:.1f} s on {cores} cores")
    else:
        print(f"fig4 sweeps: {n_points} points in {elapsed:.1f} s on {cores} cores")
    if args.adaptive:
        for key, panel in zip(args.panels, panels):
            for s in panel["series"]:
                print(f"panel {key} {s['label']}: x = {s['x']}, period-3 lower edge ="
                      f" {s['lower']} +- {s['lower_error']}, upper edge = {s['upper']} +-"
                      f" {s['upper_error']} ({s['n_runs']} runs)")
        fig = adaptive_threshold_panels(panels, ylim=(LATTICE["lo"], LATTICE["hi"]))
    else:
        fig = threshold_panels(panels, ylim=(min(gammas), max(gammas)))
    path = os.path.join(args.out, f"fig4_parameter_study{suffix}.png")
    save_figure(fig, path, sources=base, labels=["base config"],
                extra={"panels": {k: {g: [str(v) for v in vals] for g, vals in specs[k].items()}
                                  for k in args.panels},
                       "gamma": gammas_of(LATTICE) if args.adaptive else gammas,
                       "adaptive": LATTICE if args.adaptive else None})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
