"""Do traveling kinks emerge where the layer triples its period? The wet Gamma scan at 70 Hz.

The paper's main claim (abstract, section 4): kink wave fronts emerge in the period-tripling
regime and are more pronounced in wet layers. This scene runs the wet layer at f = 70 Hz over
Gamma = 5 ... 40 (step 2.5), in the stated model and in the closure (``SimulationConfig.paper``),
two seeds each, as a resumable ``tg.sweep`` whose table carries the period class and the kink
columns (``analysis.detect_kinks``, docs/kinks.md). It writes ``renders/kink_scan.md`` and
``renders/kink_scan.png``: per Gamma, the period class and the fraction of analysis windows with
a persistent kink, for both models.

    python scenes/kink_scan.py            # 2 models x 15 Gamma x 2 seeds x 7 s (~10 min, 2 cores)
    python scenes/kink_scan.py --quick    # smoke test into renders/quick/
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
from _common import add_reuse_argument, reuse_from
from taichi_grains.trajectory import atomic_write

import taichi_grains as tg
from taichi_grains.render.metadata import new_figure, save_figure

RENDERS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "renders")
MODELS = ("stated", "closure")


def scan(model: str, out_dir: str, quick: bool, seeds, reuse=None):
    if quick:
        base = tg.SimulationConfig.paper("wet", model, n_particles=100, width=0.16 / 7,
                                         duration=0.6)
        gammas, transient = [20.0, 30.0], 0.2
    else:
        base = tg.SimulationConfig.paper("wet", model)
        gammas, transient = [5.0 + 2.5 * k for k in range(15)], None
    return tg.sweep(base, out=os.path.join(out_dir, "kink_scan", f"wet70_{model}"),
                    gamma=gammas, seed=list(seeds), progress=True, transient=transient,
                    reuse=reuse)


def per_gamma(result) -> dict:
    """{Gamma: {"periods": [...], "kink_fraction": [...], "traveling": [...]}} over seeds."""
    out: dict = {}
    for row in result.rows:
        g = out.setdefault(float(row["gamma"]), {"periods": [], "kink_fraction": [],
                                                 "traveling": [], "fd3_passed": []})
        g["periods"].append(int(row["period"]))
        g["fd3_passed"].append(bool(row["fd3_passed"]))
        g["kink_fraction"].append(float(row["kink_fraction"]))
        g["traveling"].append(int(row["kink_traveling"]))
    return dict(sorted(out.items()))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out-dir", default=None,
                   help="outputs (default renders/, or renders/quick/ with --quick)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    add_reuse_argument(p)
    args = p.parse_args(argv)
    out_dir = args.out_dir or (os.path.join(RENDERS, "quick") if args.quick else RENDERS)
    seeds = args.seeds[:1] if args.quick else args.seeds
    results = {m: scan(m, out_dir, args.quick, seeds, reuse_from(args, out_dir))
               for m in MODELS}
    data = {m: per_gamma(r) for m, r in results.items()}

    fig = new_figure(figsize=(8.0, 4.6))
    axes = fig.subplots(2, 1, sharex=True)
    for k, (model, by_gamma) in enumerate(data.items()):
        g = np.array(list(by_gamma))
        frac = np.array([np.mean(f) if np.all(np.isfinite(f := v["kink_fraction"])) else np.nan
                         for v in by_gamma.values()])
        p3 = np.array([np.mean([q == 3 for q in v["periods"]]) for v in by_gamma.values()])
        offset = (k - 0.5) * 0.5
        axes[0].bar(g + offset, p3, width=0.5, label=f"{model} model",
                    color=("0.4", "#cb181d")[k])
        axes[1].plot(g, np.nan_to_num(frac), "o-", label=f"{model} model",
                     color=("0.4", "#cb181d")[k])
    axes[0].set_ylabel("fraction of seeds\nwith period 3")
    axes[1].set_ylabel("windows with a\npersistent kink")
    axes[1].set_xlabel(r"$\Gamma$")
    axes[0].legend(fontsize=8, frameon=False)
    for ax in axes:
        ax.set_ylim(-0.05, 1.05)
        ax.grid(True, alpha=0.3)
    fig.suptitle("Wet layer, f = 70 Hz: period tripling and kinks against Γ"
                 + (" (QUICK)" if args.quick else ""), fontsize=10)
    png = save_figure(fig, os.path.join(out_dir, "kink_scan.png"),
                      sources=[r.base_config for r in results.values()], labels=list(MODELS))

    lines = ["# Period tripling and kinks along Gamma, wet, f = 70 Hz", "",
             f"Written by `python scenes/kink_scan.py`{' --quick' if args.quick else ''}; seeds"
             f" {seeds}, 7 s per run unless quick. Per seed: period class, fraction of analysis"
             " windows with a persistent kink, traveling fronts (docs/kinks.md).", "",
             "| Γ | " + " | ".join(f"{m}: periods | kink windows | traveling" for m in MODELS)
             + " |", "|---|" + "---|---|---|" * len(MODELS)]
    for g in sorted(set().union(*[set(d) for d in data.values()])):
        cells = []
        for m in MODELS:
            v = data[m].get(g)
            if v is None:
                cells.append("– | – | –")
                continue
            cells.append(f"{', '.join(map(str, v['periods']))} |"
                         f" {', '.join(f'{x:.2f}' for x in v['kink_fraction'])} |"
                         f" {', '.join(map(str, v['traveling']))}")
        lines.append(f"| {g:g} | " + " | ".join(cells) + " |")
    md = os.path.join(out_dir, "kink_scan.md")
    atomic_write(md, lambda fh: fh.write(("\n".join(lines) + "\n").encode()))
    print(f"wrote {os.path.relpath(md)}\nwrote {os.path.relpath(png)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
