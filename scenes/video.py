"""An MP4 of one run (``render_video``): by default the wet layer at the paper's reference point
(f = 70 Hz, Gamma = 30, N = 700, St_c = 40, e_inf = 0.91), every ``--every``-th frame.

Positions of only the frames that go into the video are kept (``tg.stream``), so a 7 s run at
every = 10 needs ~14 MB. At fps = 30 and every = 10 the video plays 70 / 30 ~ 2.3x slower than
real time (5 frames per driving cycle).

    python scenes/video.py                       # renders/video_wet.mp4
    python scenes/video.py --law dry --every 5
    python scenes/video.py --quick
"""

from __future__ import annotations

import _common as C
import numpy as np

from taichi_grains.render import render_video


def main(argv=None):
    p = C.parser(__doc__.split("\n\n")[0])
    p.add_argument("--law", choices=("wet", "dry"), default="wet")
    p.add_argument("--every", type=int, default=10, help="keep every n-th recorded frame")
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--width-px", type=int, default=1280)
    args = C.parse(p, argv)
    print(C.describe_run(args), flush=True)
    with C.Timer("video"):
        config = C.paper_config(args.law, duration=args.duration, seed=args.seeds[0],
                                model=args.model)
        (r,) = C.run_reduced([config], heights=False, temperature=False,
                             keep=lambda k, f: f % args.every == 0)
        frames = sorted(r.kept)
        position = np.stack([r.kept[f] for f in frames])
        path = C.output_name(args, f"video_{args.law}.mp4")
        path = render_video(position, path, fps=args.fps, width_px=args.width_px,
                            container_z=r.container_z[frames], config=config)
    print(f"{len(frames)} video frames, {len(frames) / args.fps:.1f} s at {args.fps:g} fps")
    C.report_written([path])


if __name__ == "__main__":
    main()
