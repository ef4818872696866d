"""The whole paper in one command: every figure scene at full length, timed.

Runs, in order, Figs. 1-6, the video, the paper comparison and the closure study (the scenes in
this folder, each as its own ``main``), with one progress bar over the parts, and writes
``renders/paper_timing.md`` (+ ``.json``): the wall time of each part and the total.

Fig. 3 runs as an adaptive sweep (``--adaptive`` of its scene, whose strategy is
``"staggered"``: the period-class changes along Gamma refined instead of the full grid), which,
replayed on the committed Fig. 3 tables, finds the full grid's 14 band edges within one Gamma
step with 35 of the stated table's 105 runs (1/3) and 39 of the closure table's; the
whole-paper run of 2026-12-18 ran those 35 and found the 14 edges
(``benchmarks/adaptive_vs_grid.py renders/fig3_stability --adaptive-table
renders/fig3_stability_adaptive``). Fig. 4 runs its full grid by default: its 13-point lines
hold one-point bands and bands that move by several Gamma steps per parameter value, and the
adaptive sweep missed some of them when replayed on the committed Fig. 4 result
(docs/performance.md#adaptive-sweeps); ``--adaptive-fig4`` runs it adaptively anyway.
``--full-grid`` runs both on their full grids. The two modes write different tables and the
same PNG.

The parts share their runs: every sweep copies a point that a table in the output folder
already holds with the same config and analysis options (``reuse=``, taichi_grains/studies/reuse.py:
bit for bit the same run), so Fig. 4 runs 250 of its 312 points (its panels share the 70 Hz,
N = 700 reference line, and Fig. 3's adaptive runs cover part of its wet lines) and the kink
scan copies its seed-1 points from Figs. 3, 4 and the closure study's predictions.

Resumable: a finished part is recorded in ``renders/paper_progress[_closure].json`` and skipped
on a restart (``--force`` reruns everything; a Fig. 3 or 4 part finished in the other mode,
adaptive or full grid, is run again); the sweeps inside Figs. 3 and 4 and the closure study
resume point by point on their own, so a killed run loses no finished point.

    python scenes/paper.py                     # stated model, full length (~1 h on 2 cores)
    python scenes/paper.py --model closure     # the closure model
    python scenes/paper.py --quick             # smoke test into renders/quick/
    python scenes/paper.py --only fig1 fig5    # some parts
    python scenes/paper.py --full-grid         # Fig. 3 on its full grid too
    python scenes/paper.py --adaptive-fig4     # Fig. 4 as an adaptive sweep (misses bands)
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import json
import os
import re
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from _common import repo_relative  # noqa: E402
from taichi_grains.trajectory import atomic_write  # noqa: E402

from taichi_grains.progress import progress_bar  # noqa: E402

RENDERS = os.path.join(os.path.dirname(HERE), "renders")

# (key, description, scene module, takes --model, output option name)
PARTS = (
    ("fig1", "Fig. 1 snapshots", "fig1_snapshots", True, "--out-dir"),
    ("fig2", "Fig. 2 spectra", "fig2_spectra", True, "--out-dir"),
    ("fig3", "Fig. 3 stability diagram (sweep)", "fig3_stability_diagram", True, "--out"),
    ("fig4", "Fig. 4 parameter study (sweeps)", "fig4_parameter_study", True, "--out"),
    ("fig5", "Fig. 5 time-space plots", "fig5_time_space", True, "--out-dir"),
    ("fig6", "Fig. 6 temperature", "fig6_temperature", True, "--out-dir"),
    ("video", "video of the wet layer", "video", True, "--out-dir"),
    ("comparison", "paper comparison", "paper_comparison", True, "--out-dir"),
    ("closure", "closure study", "model_closure", False, "--out-dir"),
    ("kinks", "period 3 and kinks along Gamma (both models)", "kink_scan", False, "--out-dir"),
)


OUTSIDE = "OUT"
"""How the reports name an output folder outside the repository (they say so)."""


def part_argv(key: str, takes_model: bool, out_option: str, args, out_dir=None) -> list[str]:
    """The part's scene arguments; ``out_dir`` (default ``args.out_dir``) as the reports show it."""
    argv = [out_option, out_dir or args.out_dir]
    if args.quick:
        argv.insert(0, "--quick")
    if takes_model and args.model != "stated":
        argv += ["--model", args.model]
    if key in ("fig1", "fig2", "fig5", "fig6", "video", "comparison") and not args.quick:
        argv += ["--threads", str(args.threads)]
    if key in adaptive_parts(args):
        argv.append("--adaptive")
    return argv


ADAPTIVE_PARTS = ("fig3", "fig4")
"""Parts whose scene takes ``--adaptive``."""


def adaptive_parts(args) -> tuple:
    """The parts run adaptively: Fig. 3 unless ``--full-grid``; Fig. 4 with ``--adaptive-fig4``."""
    parts = () if args.full_grid else ("fig3",)
    return parts + (("fig4",) if getattr(args, "adaptive_fig4", False) else ())


def finished_before(done: dict, key: str, scene_argv: list[str]) -> bool:
    """True if the part is recorded as finished in the same mode (adaptive or full grid)."""
    if key not in done:
        return False
    if key not in ADAPTIVE_PARTS:
        return True
    # A record without the mode's flag is a full-grid run (older records included).
    was_adaptive = "--adaptive" in done[key].get("command", "").split()
    return was_adaptive == ("--adaptive" in scene_argv)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", choices=("stated", "closure"), default="stated")
    p.add_argument("--quick", action="store_true", help="every scene in --quick mode")
    p.add_argument("--out-dir", default=None,
                   help="outputs (default renders/, or renders/quick/ with --quick)")
    p.add_argument("--only", nargs="+", choices=[k for k, *_ in PARTS], default=None)
    p.add_argument("--force", action="store_true", help="rerun parts recorded as finished")
    p.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                   help="CPU threads (default: all cores)")
    p.add_argument("--adaptive-fig4", action="store_true",
                   help="Fig. 4 as an adaptive sweep (default: its full grid; see the docstring)")
    p.add_argument("--full-grid", action="store_true",
                   help="Figs. 3 and 4 on their full grids (default: adaptive sweeps)")
    args = p.parse_args(argv)
    import taichi_grains as tg

    tg.init("cpu", threads=args.threads)  # one backend for every part (no re-initialisation)
    args.out_dir = args.out_dir or (os.path.join(RENDERS, "quick") if args.quick else RENDERS)
    os.makedirs(args.out_dir, exist_ok=True)
    tag = "" if args.model == "stated" else f"_{args.model}"
    progress_path = os.path.join(args.out_dir, f"paper_progress{tag}.json")
    done = {}
    if os.path.exists(progress_path) and not args.force:
        with open(progress_path) as fh:
            done = json.load(fh)
    parts = [p for p in PARTS if args.only is None or p[0] in args.only]
    if args.model == "closure":
        # The closure study and the kink scan cover both models already.
        parts = [p for p in parts if p[0] not in ("closure", "kinks")]
    shown_out = repo_relative(args.out_dir, OUTSIDE)
    start = time.perf_counter()
    with progress_bar(len(parts), True, unit="part", desc="paper") as bar:
        for n, (key, what, module, takes_model, out_option) in enumerate(parts):
            scene_argv = part_argv(key, takes_model, out_option, args)
            if finished_before(done, key, scene_argv):
                print(f"[{key}] {what}: finished before ({done[key]['seconds']:.0f} s), skipped",
                      flush=True)
                bar.update_to(n + 1)
                continue
            print(f"[{key}] {what}: python scenes/{module}.py {' '.join(scene_argv)}",
                  flush=True)
            t0 = time.perf_counter()
            log = io.StringIO()
            with contextlib.redirect_stdout(log):
                importlib.import_module(module).main(scene_argv)
            seconds = time.perf_counter() - t0
            tail = [line for line in log.getvalue().splitlines() if line.startswith("wrote")]
            shown_argv = part_argv(key, takes_model, out_option, args, shown_out)
            done[key] = {"what": what, "seconds": seconds, "command": f"scenes/{module}.py "
                         + " ".join(shown_argv), "outputs": [
                             shown_paths(line, args.out_dir, shown_out) for line in tail]}
            atomic_write(progress_path, lambda fh: fh.write(json.dumps(done, indent=1).encode()))
            print(f"[{key}] {what}: {seconds:.0f} s; " + "; ".join(tail), flush=True)
            bar.update_to(n + 1)
    total = time.perf_counter() - start
    write_timing(args, done, total, tag, shown_out)
    return 0


def shown_paths(line: str, out_dir: str, shown_out: str) -> str:
    """A scene's ``wrote ...`` line with each file it names in the output folder as the reports
    show it (``shown_out/<name>``); other words unchanged."""
    root = os.path.abspath(out_dir)

    def shown(match) -> str:
        path = os.path.abspath(match.group(0))
        try:
            inside = os.path.commonpath([path, root]) == root
        except ValueError:  # another drive (Windows)
            inside = False
        if not (inside and os.path.isfile(path)):
            return match.group(0)
        return f"{shown_out}/" + os.path.relpath(path, root).replace(os.sep, "/")

    return re.sub(r"[^\s,()]+", shown, line)


def write_timing(args, done: dict, total: float, tag: str, shown_out: str) -> None:
    rows = [(k, d) for k, *_ in PARTS if (d := done.get(k))]
    default_out = "renders/quick" if args.quick else "renders"
    lines = [f"# The whole paper, {args.model} model{' (QUICK smoke test)' if args.quick else ''}",
             "", "Written by `python scenes/paper.py"
             + (f" --model {args.model}" if args.model != "stated" else "")
             + (" --quick" if args.quick else "")
             + (" --full-grid" if args.full_grid else "")
             + (" --adaptive-fig4" if getattr(args, "adaptive_fig4", False) else "")
             + (f" --out-dir {shown_out}" if shown_out != default_out else "") + "` on "
             + time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()) + f", {os.cpu_count()} cores"
             + (f" ({OUTSIDE}: a folder outside the repository)" if shown_out == OUTSIDE else "")
             + ". A part finished in an earlier invocation keeps the time it took then.", "",
             "| part | wall time [s] | command |", "|---|---|---|"]
    lines += [f"| {d['what']} | {d['seconds']:.0f} | `{d['command']}` |" for _, d in rows]
    sum_parts = sum(d["seconds"] for _, d in rows)
    lines += [f"| **total of the parts** | **{sum_parts:.0f}** ({sum_parts / 60:.1f} min) | |",
              "", f"This invocation: {total:.0f} s."]
    path = os.path.join(args.out_dir, f"paper_timing{tag}.md")
    atomic_write(path, lambda fh: fh.write(("\n".join(lines) + "\n").encode()))
    atomic_write(path.removesuffix(".md") + ".json",
                 lambda fh: fh.write(json.dumps({"parts": done, "invocation_seconds": total},
                                                indent=1).encode()))
    print(f"wrote {os.path.relpath(path)}")


if __name__ == "__main__":
    sys.exit(main())
