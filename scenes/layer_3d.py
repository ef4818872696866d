"""Beyond the paper: a wide three-dimensional layer, where kink fronts become kink lines.

The experiment the paper compares with is a wide cylindrical container; its simulation, and the
rest of taichi_grains, is a thin cross-section. Here the reference point (f = 70 Hz,
Gamma = 30, L_x = 200 d, L_z = 14 d) is a layer 40 d deep, periodic in x and y, holding
N = 28 000 spheres: 3.5 per d^2 of floor, as the 2D layer holds 3.5 disks per d of floor. It runs
dry and wet, in the closure model by default (rough spheres mu = 0.5, beta0 = 0.35, solid
q = 2/5, the dry law with v in mm/s, eta read as 1 Pa s: the 2D closure that has period 3 and
traveling kinks; ``--model stated`` for the stated model).

The analysis is the paper's, strip by strip (``analysis.layer_map``): the floor is cut into
50 x 10 columns (4 d x 4 d, the paper's compartment width), the kink detector runs along x in
each of the 10 strips of fixed y, and the f_d/3 phases of all strips form a map phi(x, y) in
which a kink line shows as a sharp change of colour across the layer.

Outputs (``renders/``): ``layer_3d_{dry,wet}.png`` (top view of the last frame coloured by
height, and the phase map of the last analysis window), ``layer_3d.md`` and ``.json`` (T~, the
period test of the whole layer, the fronts per strip, their count and speed).

    python scenes/layer_3d.py                 # 2 runs x 2.5 s of 28 000 spheres, 2 cores
    python scenes/layer_3d.py --quick         # smoke test into renders/quick/
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
from _common import describe_run, parse, parser
from taichi_grains.trajectory import atomic_write

import taichi_grains as tg
from taichi_grains import analysis
from taichi_grains.jsonutil import jsonable
from taichi_grains.render import draw_phase_map, draw_top_view
from taichi_grains.render.metadata import new_figure, save_figure

D = 0.8e-3  # [m]
SPHERES_PER_D2 = 3.5  # the 2D layer's 700 disks per 200 d of floor
COLUMN = 4.0  # column side [d] (the paper's compartment width)
LAYER_DURATION = 2.5  # [s] (28 000 spheres: the paper's 7 s would take over an hour here)


def layer_config(law: str, model: str, quick: bool, duration: float, seed: int):
    width, depth = (30 * D, 8 * D) if quick else (200 * D, 40 * D)
    n = int(round(SPHERES_PER_D2 * (width / D) * (depth / D)))
    changes = dict(n_particles=n, width=width, depth=depth, periodic_y=True, duration=duration,
                   seed=seed)
    if model == "closure":
        changes["inertia_factor"] = 0.4  # spheres, not the 2D closure's disks
    return tg.SimulationConfig.paper(law, model, **changes)


class LayerReducer:
    """Per frame: the column heights (F, N_x, N_y) [m], T~ and z_cm; the last frame's
    positions (an ``on_chunk`` of ``tg.stream``)."""

    def __init__(self, configs):
        self.configs = configs
        self.heights = [[] for _ in configs]
        self.temperature = [[] for _ in configs]
        self.zcm = [[] for _ in configs]
        self.last = [None for _ in configs]
        self.last_frame = [0 for _ in configs]

    def __call__(self, k, first, position, velocity):
        c = self.configs[k]
        n_x, n_y = (int(round(L / (COLUMN * c.diameter))) for L in (c.width, c.depth))
        self.heights[k].append(analysis.column_com_height(position, c.width, c.depth, n_x,
                                                          n_y))
        self.temperature[k].append(analysis.rescaled_temperature(
            velocity, position[..., 0], c.width, c.peak_velocity))
        self.zcm[k].append(position[..., 2].mean(axis=1, dtype=np.float64))
        self.last[k] = np.array(position[-1], dtype=np.float64)
        self.last_frame[k] = first + len(position) - 1


def analyse(c, reducer: LayerReducer, k: int, transient: float) -> dict:
    heights = np.concatenate(reducer.heights[k])
    t = np.arange(len(heights)) * c.frame_interval
    keep = t >= transient
    strips = analysis.kinks_by_strip(heights[keep], t[keep], c.frequency, c.width, period=3)
    zcm = np.concatenate(reducer.zcm[k])
    period = analysis.classify_signal(zcm[keep], 1.0 / c.frame_interval, c.frequency)
    temperature = np.concatenate(reducer.temperature[k])[keep]
    return {"strips": strips, "heights": heights, "phase": analysis.phase_map(strips),
            "summary": {**analysis.kink_line_summary(strips),
                        "T_mean": float(np.nanmean(temperature)),
                        "T_std": float(np.nanstd(temperature)),
                        "period": int(period.period), "fd3_passed": 3 in period.passing}}


def plot_layer(c, result: dict, last, frame: int, path: str, law: str, quick: bool) -> str:
    fig = new_figure(figsize=(10.0, 4.8))
    top, bottom = fig.subplots(2, 1)
    z_c = c.amplitude * np.sin(c.angular_frequency * frame * c.frame_interval)
    dots = draw_top_view(top, last, c.width, c.depth, c.diameter, container_z=z_c)
    fig.colorbar(dots, ax=top, label="height above the bottom / d", shrink=0.9)
    top.set_title(f"top view at t = {frame * c.frame_interval:.2f} s", fontsize=9, loc="left")
    phase = result["phase"]
    image = draw_phase_map(bottom, phase[-1], c.width, c.depth, c.diameter)
    fig.colorbar(image, ax=bottom, label="phase of the $f_d/3$ component [rad]", shrink=0.9)
    s = result["summary"]
    window = result["strips"][0].window_time[-1] if len(phase) else float("nan")
    bottom.set_title(f"$f_d/3$ phase, window at t = {window:.2f} s: {s['fronts']} fronts in"
                     f" {s['strips']} strips, {s['traveling']} traveling (white: no"
                     " significant phase)", fontsize=9, loc="left")
    fig.suptitle(f"{law} layer of {c.n_particles} spheres, {c.width / c.diameter:g} d x"
                 f" {c.depth / c.diameter:g} d, f = {c.frequency:g} Hz, $\\Gamma$ ="
                 f" {c.gamma:g}" + (" (QUICK)" if quick else ""), fontsize=10, x=0.02,
                 ha="left")
    return save_figure(fig, path, sources=[c], labels=[law])


def main(argv=None) -> int:
    p = parser(__doc__.split("\n\n")[0])
    p.set_defaults(model="closure", threads=os.cpu_count() or 1)
    args = parse(p, argv)
    if "--duration" not in (argv if argv is not None else sys.argv[1:]) and not args.quick:
        args.duration = LAYER_DURATION
    print(f"layer_3d: {describe_run(args)}, model {args.model}", flush=True)
    configs = [layer_config(law, args.model, args.quick, args.duration, args.seeds[0])
               for law in ("dry", "wet")]
    reducer = LayerReducer(configs)
    t0 = time.perf_counter()
    infos = tg.stream(configs, reducer, progress=True)
    wall = time.perf_counter() - t0
    report = {"meta": {"quick": args.quick, "duration": args.duration,
                       "transient": args.transient, "model": args.model,
                       "seed": args.seeds[0], "wall_seconds_2_cores": wall,
                       "engine_revision": configs[0].engine_revision}, "runs": {}}
    written = []
    for k, (law, c) in enumerate(zip(("dry", "wet"), configs)):
        if infos[k]["status"] != 0:
            raise SystemExit(f"layer_3d: the {law} run failed: {infos[k]['message']}")
        result = analyse(c, reducer, k, args.transient)
        report["runs"][law] = {"config": c.to_dict(), **result["summary"],
                               "run_seconds": infos[k]["run_seconds"]}
        suffix = "" if args.model == "stated" else f"_{args.model}"
        written.append(plot_layer(c, result, reducer.last[k], reducer.last_frame[k],
                                  os.path.join(args.out_dir, f"layer_3d_{law}{suffix}.png"),
                                  law, args.quick))
    md = os.path.join(args.out_dir, "layer_3d.md")
    lines = ["# A wide three-dimensional layer at the reference point", "",
             f"Written by `python scenes/layer_3d.py` ({describe_run(args)}; model"
             f" {args.model}; both runs together {wall:.0f} s on 2 cores). Strips of 4 d along"
             " y, compartments of 4 d along x; kinks as in docs/kinks.md, strip by strip.", "",
             "| law | N | T~ (mean ± sd in time) | period of z_cm | strips with period 3 |"
             " fronts per strip and window | fronts | traveling | median speed [m/s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for law, r in report["runs"].items():
        lines.append(f"| {law} | {r['config']['n_particles']} | {r['T_mean']:.3f} ±"
                     f" {r['T_std']:.3f} | {r['period']} | {r['strips_with_period']}/"
                     f"{r['strips']} | {r['mean_fronts_per_strip']:.2f} | {r['fronts']} |"
                     f" {r['traveling']} | {r['median_speed']:.3g} |")
    atomic_write(md, lambda h: h.write(("\n".join(lines) + "\n").encode()))
    js = os.path.join(args.out_dir, "layer_3d.json")
    atomic_write(js, lambda h: h.write(json.dumps(jsonable(report), indent=1,
                                                  allow_nan=False).encode()))
    for path in [md, js, *written]:
        print(f"wrote {os.path.relpath(path)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
