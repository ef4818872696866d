"""Paper Fig. 1: snapshots of a dry (upper panel) and a wet (lower panel) layer at the same
parameters (f = 70 Hz, N = 700, St_c = 40, e_inf = 0.91, Gamma = 30), gray crosses at the
compartment c.m. heights (N_c = 50).

Both runs use the same seed and are batched in one ``tg.stream`` call; only the last
``--window-cycles`` cycles of positions are kept. The frame shown is ``--time`` if given, else, in
that window, the frame where the wet layer's compartment c.m. heights spread most (the kink
between regions I and II is then most visible); both panels show the same frame and time.

    python scenes/fig1_snapshots.py            # 7 s runs, writes renders/fig1_snapshots.png
    python scenes/fig1_snapshots.py --quick    # a few seconds
"""

from __future__ import annotations

import _common as C
import numpy as np

import taichi_grains as tg
from taichi_grains.render import render_snapshots_stack


def main(argv=None):
    p = C.parser(__doc__.split("\n\n")[0])
    p.add_argument("--time", type=float, default=None,
                   help="time of the frame shown [s] (default: automatic, see the docstring)")
    p.add_argument("--window-cycles", type=float, default=3.0,
                   help="cycles at the end of the run kept for the automatic frame choice")
    args = C.parse(p, argv)
    print(C.describe_run(args), flush=True)
    seed = args.seeds[0]
    with C.Timer("fig1_snapshots"):
        configs = [C.paper_config("dry", duration=args.duration, seed=seed, model=args.model),
                   C.paper_config("wet", duration=args.duration, seed=seed, model=args.model)]
        c = configs[0]
        last = c.n_frames - 1
        if args.time is not None:
            wanted = {min(last, round(args.time / c.frame_interval))}
            def keep(k, f):
                return f in wanted
        else:
            first = max(0, last - round(args.window_cycles * c.frames_per_cycle))
            def keep(k, f):
                return f >= first
        dry, wet = C.run_reduced(configs, temperature=False, keep=keep)
        frames = sorted(set(dry.kept) & set(wet.kept))
        if not frames:
            raise SystemExit("no frame was recorded by both runs (did a run fail?)")
        if args.time is not None:
            frame = frames[0]
            rule = f"t = {args.time:g} s requested"
        else:
            spread = [np.nanstd(wet.heights[f]) for f in frames]
            frame = frames[int(np.nanargmax(spread))]
            rule = (f"frame of largest wet compartment-height spread in the last"
                    f" {args.window_cycles:g} cycles")
        print(f"frame {frame}, t = {frame * c.frame_interval:.4f} s ({rule})", flush=True)
        path = C.output_name(args, "fig1_snapshots.png")
        # One-frame Trajectories, so each panel is titled with (and records) its own config.
        sources = [tg.Trajectory(time=r.time[frame:frame + 1], position=r.kept[frame][None],
                                 velocity=np.zeros_like(r.kept[frame][None]),
                                 container_z=r.container_z[frame:frame + 1], config=r.config,
                                 metadata={"frame": frame, "stream_info": r.info})
                   for r in (dry, wet)]
        # Regions I, II, ...: the collision cycle of each part of the layer (the phase of its
        # f_d/3 component, analysis.detect_kinks), as the paper's caption labels them.
        kinks = [C.kinks_of(r, args.transient) for r in (dry, wet)]
        render_snapshots_stack(
            sources, 0, path, labels=["dry", "wet"], kinks=kinks,
            kink_time=frame * c.frame_interval,
            title=(f"Fig. 1: N = {c.n_particles}, f = {c.frequency:g} Hz, Γ = {c.gamma:g},"
                   f" seed {seed}; {C.MODEL_NOTES[args.model]}\ngray crosses: compartment c.m."
                   " (N_c = 50); I, II, III: regions of different collision cycle"))
    C.report_written([path])


if __name__ == "__main__":
    main()
