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

    python scenes/fig4_parameter_study.py [--quick] [--out DIR] [--batch-size B] [--panels a b]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time

import taichi_grains as tg
from taichi_grains.render.diagram import threshold_panels
from taichi_grains.render.metadata import save_figure
from taichi_grains.sweep import period_bands

D = 0.8e-3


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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="20 points, N = 100, 0.5 s")
    parser.add_argument("--out", default=None,
                        help="output folder (default renders/, or renders/quick/ with --quick)")
    parser.add_argument("--model", choices=("stated", "closure"), default="stated",
                        help="the paper's stated model or the closure (SimulationConfig.paper)")
    parser.add_argument("--batch-size", type=int, default=None,
                        help="systems per engine (default: CPU cores)")
    parser.add_argument("--panels", nargs="+", default=["a", "b", "c", "d"],
                        choices=["a", "b", "c", "d"], help="panels to run")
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
    cores = os.cpu_count() or 1
    n_points = sum(len(gammas) * math.prod(len(v) for v in spec.values())
                   for k, spec in specs.items() if k in args.panels)
    print(f"fig4: {n_points} points in panels {args.panels}", flush=True)
    panels = []
    t0 = time.perf_counter()
    for key in args.panels:
        grid = specs[key]
        out = os.path.join(args.out, f"fig4_{key}{suffix}")
        batch = args.batch_size
        if batch is None and args.quick:  # one engine per panel: fewer setups
            batch = len(gammas) * math.prod(len(v) for v in grid.values())
        result = tg.sweep(base, out=out, batch_size=batch, progress=True,
                          transient=transient, gamma=gammas, **grid)
        panel = _panel_series(key, result, grid)
        panels.append(panel)
        for s in panel["series"]:
            print(f"panel {key} {s['label']}: x = {s['x']}, period-3 lower = {s['lower']},"
                  f" upper = {s['upper']}")
    elapsed = time.perf_counter() - t0
    print(f"fig4 sweeps: {n_points} points in {elapsed:.1f} s on {cores} cores")
    fig = threshold_panels(panels, ylim=(min(gammas), max(gammas)))
    path = os.path.join(args.out, f"fig4_parameter_study{suffix}.png")
    save_figure(fig, path, sources=base, labels=["base config"],
                extra={"panels": {k: {g: [str(v) for v in vals] for g, vals in specs[k].items()}
                                  for k in args.panels}, "gamma": gammas})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
