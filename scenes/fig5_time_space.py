"""Paper Fig. 5: time-space plots of the compartment c.m. heights, wet (a, b) and dry (c, d),
whole run on top and a zoom of a few cycles below, one colour scale for all panels.

Reference point (f = 70 Hz, Gamma = 30, N = 700, St_c = 40, e_inf = 0.91, dry kappa = 0.1), same
seed for both laws, one batched ``tg.stream`` call; only the (F, 50) compartment heights are kept.
Heights are in the lab frame (the paper does not say; ``--frame container`` subtracts z_c(t)).

    python scenes/fig5_time_space.py           # 7 s, writes renders/fig5_time_space.png
    python scenes/fig5_time_space.py --quick
"""

from __future__ import annotations

import _common as C
import numpy as np

from taichi_grains.render import render_time_space


def main(argv=None):
    p = C.parser(__doc__.split("\n\n")[0])
    p.add_argument("--zoom-start", type=float, default=None,
                   help="start of the zoom window [s] (default: middle of the run)")
    p.add_argument("--zoom-cycles", type=float, default=6.0, help="length of the zoom [cycles]")
    p.add_argument("--frame", choices=("lab", "container"), default="lab")
    args = C.parse(p, argv)
    print(C.describe_run(args), flush=True)
    seed = args.seeds[0]
    with C.Timer("fig5_time_space"):
        configs = [C.paper_config("wet", duration=args.duration, seed=seed, model=args.model),
                   C.paper_config("dry", duration=args.duration, seed=seed, model=args.model)]
        wet, dry = C.run_reduced(configs, temperature=False)
        c = configs[0]
        heights = []
        for r in (wet, dry):
            h = r.heights.astype(np.float64)[:r.frames]
            if args.frame == "container":
                h = h - r.container_z[:r.frames, None]
            heights.append(h)
        zoom = None
        if args.zoom_start is not None:
            zoom = (args.zoom_start, args.zoom_start + args.zoom_cycles / c.frequency)
        kinks = [C.kinks_of(r, args.transient) for r in (wet, dry)]
        for name, k in zip(("wet", "dry"), kinks):
            if k is not None:
                print(f"kinks, {name}: {k.summary()}", flush=True)
        path = C.output_name(args, "fig5_time_space.png")
        render_time_space(
            heights, [wet.time[:wet.frames], dry.time[:dry.frames]], path,
            labels=(C.law_note(configs[0]), C.law_note(configs[1])),
            zoom=zoom,
            drive_frequency=c.frequency, zoom_cycles=args.zoom_cycles, width=c.width,
            sources=configs, kinks=kinks,
            title=(f"Fig. 5: N = {c.n_particles}, f = {c.frequency:g} Hz, Γ = {c.gamma:g},"
                   f" seed {seed}, {args.frame} frame; {C.MODEL_NOTES[args.model]}\nlines:"
                   " kink fronts (solid traveling, dashed standing)"))
    C.report_written([path])


if __name__ == "__main__":
    main()
