"""Paper Fig. 6: rescaled granular temperature T~ = T_bar / v0^2 against time, dry and wet, in the
steady state, with dashed lines at the means (paper: T~_dry = 0.061, T~_wet = 0.039).

Reference point, every seed of ``--seeds`` for both laws in one batched ``tg.stream`` call (only
T~ per frame is kept). The figure shows the first seed; the script prints the per-seed means and
their mean and spread over the seeds.

    python scenes/fig6_temperature.py --seeds 1 2 3
    python scenes/fig6_temperature.py --quick
"""

from __future__ import annotations

import _common as C
import numpy as np

from taichi_grains.render import render_temperature


def main(argv=None):
    p = C.parser(__doc__.split("\n\n")[0])
    args = C.parse(p, argv)
    print(C.describe_run(args), flush=True)
    with C.Timer("fig6_temperature"):
        configs = [C.paper_config(kind, duration=args.duration, seed=s, model=args.model)
                   for kind in ("dry", "wet") for s in args.seeds]
        reduced = C.run_reduced(configs, heights=False, temperature=True)
        n = len(args.seeds)
        dry, wet = reduced[:n], reduced[n:]
        means = {}
        for kind, runs, paper in (("dry", dry, C.PAPER_T_DRY), ("wet", wet, C.PAPER_T_WET)):
            per_seed = [r.temperature_stats(args.transient) for r in runs if r.ok]
            m = np.array([s["mean"] for s in per_seed])
            means[kind] = m
            sd = f" ± {m.std(ddof=1):.4f} (sd over {m.size} seeds)" if m.size > 1 else ""
            print(f"T~_{kind}: mean {m.mean():.4f}{sd}; per seed "
                  + ", ".join(f"{s['mean']:.4f} (time std {s['std']:.4f})" for s in per_seed)
                  + f"; paper {paper}", flush=True)
        print(f"T~_dry / T~_wet = {means['dry'].mean() / means['wet'].mean():.3f}"
              f" (paper {C.PAPER_T_DRY / C.PAPER_T_WET:.2f})", flush=True)
        path = C.output_name(args, "fig6_temperature.png")
        c = configs[0]
        render_temperature(
            [dry[0].time[:dry[0].frames], wet[0].time[:wet[0].frames]],
            [dry[0].temperature[:dry[0].frames], wet[0].temperature[:wet[0].frames]], path,
            labels=("dry", "wet"), transient=args.transient,
            sources=[dry[0].config, wet[0].config],
            title=(f"Fig. 6: T~ = T_bar/v0², N = {c.n_particles}, f = {c.frequency:g} Hz,"
                   f" Γ = {c.gamma:g}, seed {args.seeds[0]} (paper: dry 0.061, wet 0.039)"))
    C.report_written([path])


if __name__ == "__main__":
    main()
