"""The paper's own geometry as a closure member: spheres in a thin cell at the reference point.

The paper simulates "N hard spheres ... confined in a quasi-two-dimensional container"; the rest
of taichi_grains (and every member of ``scenes/model_closure.py``) simulates disks in a plane. A
cell of depth L_y a little above d lets spheres leave the plane a little, collide off-centre, and
lose energy on the front and back walls (the wall law of bottom and lid). This scene runs the
reference point (f = 70 Hz, Gamma = 30, N = 700, 7 s) in cells of depth d, 1.1 d, 1.25 d, 1.5 d
and 2 d, smooth spheres and rough ones (mu = 0.5, beta0 = 0.35, solid spheres q = 2/5), in the
stated units (kappa = 0.1 with v in m/s; eta = 1 mPa s) and in the closure's (kappa with v in
mm/s; eta read as 1 Pa s), dry and wet, 3 seeds; scores every (tangential, depth, units) closure
on the closure study's nine observables (``model_closure.score_closure``) and adds them to its
ranking (``renders/model_closure.json``, the 2D members).

Outputs: ``renders/thin_cell.md`` and ``.json`` (members, the closures ranked, and the merged
ranking with the 2D closures), ``renders/thin_cell_temperatures.png`` (T~_dry and T~_wet
against the depth, with the paper's values and the 2D engine's); the sweeps live in
``renders/thin_cell/`` (not committed; rerunning resumes them).

    python scenes/thin_cell.py            # ~40 min on 2 cores
    python scenes/thin_cell.py --quick    # smoke test into renders/quick/
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import model_closure as mc
import numpy as np
from _common import add_reuse_argument, reuse_from
from taichi_grains.trajectory import atomic_write

import taichi_grains as tg
from taichi_grains import analysis
from taichi_grains.jsonutil import jsonable
from taichi_grains.render.metadata import new_figure, save_figure

D = 0.8e-3  # the paper's diameter [m]
DEPTHS = (1.0, 1.1, 1.25, 1.5, 2.0)  # [d]
ROUGH = tg.CoulombFriction(mu=0.5, beta0=0.35)
SPHERE_Q = 0.4
LAWS = {"kappa SI": mc.DRY_LAWS["kappa SI"], "St paper": mc.WET_LAWS["St paper"],
        "kappa mm/s": mc.DRY_LAWS["kappa mm/s"], "eta 1 Pa s": mc.WET_LAWS["eta 1 Pa s"]}
STATED_UNITS = ("kappa SI", "St paper")


def tangential_label(config: tg.SimulationConfig) -> str:
    """'smooth' or 'mu=0.5,beta0=0.35', and the depth in diameters: one closure member."""
    base = "smooth" if config.friction is None else mc.tangential_label(config)
    return f"{base}, depth {config.depth / config.diameter:g} d"


def run_family(out_dir: str, base: tg.SimulationConfig, depths, seeds, laws, transient,
               reuse=None):
    """The smooth and the rough sweep over depth x law x seed; returns their SweepResults."""
    options = dict(height_stride=2, progress=True, transient=transient, reuse=reuse)
    results = []
    for name, family in (("smooth", base), ("rough", base.replace(friction=ROUGH,
                                                                  inertia_factor=SPHERE_Q))):
        t0 = time.perf_counter()
        print(f"thin cell: {name}, {len(depths)} depths x {len(laws)} laws x {len(seeds)} seeds",
              flush=True)
        results.append(tg.sweep(family, out=os.path.join(out_dir, f"thin_cell_{name}"),
                                depth=[k * base.diameter for k in depths],
                                restitution=list(laws), seed=list(seeds), **options))
        print(f"thin cell: {name} done in {time.perf_counter() - t0:.0f} s", flush=True)
    return results


def members(results, transient: float) -> dict:
    """{(tangential and depth, law label): summary}, as ``model_closure.members``."""
    groups: dict = {}
    for result in results:
        for row in result.rows:
            c = result.config(row["index"])
            key = (tangential_label(c), mc.law_label(c.restitution))
            groups.setdefault(key, []).append(mc.point_record(result, row, transient))
    return {key: {"records": recs, **mc.member_summary(recs)} for key, recs in groups.items()}


def closures(table: dict) -> list[dict]:
    """The thin-cell closures, in the stated units and in the closure's: (kappa SI, St paper)
    and (kappa mm/s, eta 1 Pa s) per tangential member, ranked as the closure study ranks."""
    out = []
    for tang in sorted({k[0] for k in table}):
        for dry, wet in (STATED_UNITS, ("kappa mm/s", "eta 1 Pa s")):
            if (tang, dry) in table and (tang, wet) in table:
                s = mc.score_closure(table[(tang, dry)], table[(tang, wet)])
                out.append({"tangential": tang, "dry": dry, "wet": wet, "geometry": "3D cell",
                            **s})
    out.sort(key=lambda c: (-c["passed"], c["log_distance"]))
    return out


def merged_ranking(thin: list[dict], closure_json: str) -> tuple[list[dict], str]:
    """The thin-cell closures among the 2D closures of ``closure_json`` (if it exists)."""
    if not os.path.exists(closure_json):
        return list(thin), "no 2D ranking found (run scenes/model_closure.py)"
    doc = json.loads(open(closure_json).read())
    planar = [dict(c, geometry="2D disks") for c in doc["closures"]]
    note = (f"2D closures from {os.path.basename(closure_json)} (engine revision"
            f" {doc['meta'].get('engine_revision')}, {doc['meta'].get('duration')} s runs)")
    both = planar + list(thin)
    both.sort(key=lambda c: (-c["passed"], c["log_distance"]))
    return both, note


def planar_reference(closure_json: str) -> dict:
    """T~ of the 2D members with the same tangential rule and laws, for the plot's baseline."""
    if not os.path.exists(closure_json):
        return {}
    doc = json.loads(open(closure_json).read())
    out = {}
    for m in doc["members"]:
        if m["tangential"] in ("smooth", "mu=0.5,beta0=0.35"):
            out[(m["tangential"], m["law"])] = m["T"]
    return out


def plot_temperatures(table: dict, planar: dict, path: str, sources, quick: bool) -> str:
    """T~ against the depth: one panel per law, smooth and rough; the paper and the 2D disks."""
    fig = new_figure(figsize=(9.5, 6.4))
    axes = fig.subplots(2, 2, sharex=True).ravel()
    paper = {"kappa SI": mc.PAPER["T_dry"], "kappa mm/s": mc.PAPER["T_dry"],
             "St paper": mc.PAPER["T_wet"], "eta 1 Pa s": mc.PAPER["T_wet"]}
    titles = {"kappa SI": "dry, stated units", "St paper": "wet, stated units",
              "kappa mm/s": "dry, closure units (v in mm/s)",
              "eta 1 Pa s": "wet, closure units (eta = 1 Pa s)"}
    colours = {"smooth": "black", "mu=0.5,beta0=0.35": "#cb181d"}
    for ax, law in zip(axes, LAWS):
        for tang, colour in colours.items():
            pts = sorted((float(k[0].split("depth ")[1].rstrip(" d")), v["T"])
                         for k, v in table.items() if k[1] == law and k[0].startswith(tang + ","))
            if not pts:
                continue
            x = [p[0] for p in pts]
            ax.errorbar(x, [p[1]["mean"] for p in pts],
                        yerr=[np.nan_to_num(p[1]["sd"]) for p in pts], color=colour, marker="o",
                        ms=4, lw=1, capsize=2, label=f"{tang} spheres")
            ref = planar.get((tang, law))
            if ref:
                ax.axhline(ref["mean"], color=colour, ls=":", lw=1,
                           label=f"{tang} disks (2D)")
        ax.axhline(paper[law], color="goldenrod", lw=2, alpha=0.7, label="paper")
        ax.set_yscale("log")
        ax.set_title(titles[law], fontsize=9, loc="left")
        ax.grid(True, which="both", alpha=0.2)
    for ax in axes[2:]:
        ax.set_xlabel("cell depth $L_y / d$")
    for ax in axes[::2]:
        ax.set_ylabel(r"$\tilde T$ (mean over seeds)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=5, fontsize=8, frameon=False)
    fig.suptitle("Spheres in a thin cell at f = 70 Hz, $\\Gamma$ = 30: does the depth close the"
                 " gap?" + (" (QUICK)" if quick else ""), fontsize=10, x=0.02, ha="left")
    return save_figure(fig, path, sources=sources, labels=["dry smooth", "wet rough"])


def write_report(md_path: str, table, thin, merged, note, meta) -> None:
    names = list(thin[0]["checks"]) if thin else []
    lines = ["# Spheres in a thin cell: the paper's geometry as a closure member", "",
             "Written by `python scenes/thin_cell.py` "
             f"({'QUICK smoke test' if meta['quick'] else 'full length'}; "
             f"{meta['duration']:g} s per run, transient {meta['transient']:g} s, seeds "
             f"{meta['seeds']}, depths {meta['depths']} d, engine revision"
             f" {meta['engine_revision']}; {meta['runs']} runs in"
             f" {meta['run_seconds_2_cores']:.0f} s on 2 cores). Scored as in"
             " `scenes/model_closure.py` (docs/closure.md): the paper has T~_dry = 0.061,"
             " T~_wet = 0.039.", "",
             "## Members (mean ± seed sd)", "",
             "| tangential, depth | law | T~ | sd of T~ in time | f_d/3 passes | kink windows |"
             " runs with traveling fronts |", "|---|---|---|---|---|---|---|"]
    for (tang, law), m in sorted(table.items()):
        lines.append(f"| {tang} | {law} | {mc.fmt(m['T'])} | {mc.fmt(m['T_std_in_time'])} |"
                     f" {m['fd3_pass']}/{m['runs']} | {mc.fmt(m['kink_fraction'], 2)} |"
                     f" {m['traveling_runs']}/{m['runs']} |")

    def ranking(rows, limit=None):
        out = ["| rank | geometry | tangential | dry | wet | T~_dry | T~_wet | ratio | passed | "
               + " | ".join(names) + " |", "|---|---|---|---|---|---|---|---|---|"
               + "---|" * len(names)]
        for k, c in enumerate(rows, 1):
            if limit is not None and k > limit and c.get("geometry") != "3D cell":
                continue
            marks = " | ".join("✔" if c["checks"].get(n) else "✘" for n in names)
            out.append(f"| {k} | {c.get('geometry', '2D disks')} | {c['tangential']} |"
                       f" {c['dry']} | {c['wet']} | {mc.fmt(c['T_dry'])} | {mc.fmt(c['T_wet'])}"
                       f" | {c['ratio']:.2f} | {c['passed']}/{c['of']} | {marks} |")
        return out

    lines += ["", "## Thin-cell closures, ranked (observables reproduced, then distance in"
              " log T~)", ""] + ranking(thin)
    lines += ["", f"## Among the 2D closures ({note}; the first 10 and every thin-cell row)",
              ""] + ranking(merged, limit=10)
    atomic_write(md_path, lambda h: h.write(("\n".join(lines) + "\n").encode()))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true",
                   help="smoke test: 100 spheres, one depth, 0.45 s, 1 seed")
    p.add_argument("--out-dir", default=None,
                   help="outputs (default renders/, or renders/quick/ with --quick)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    add_reuse_argument(p)
    args = p.parse_args(argv)
    out_dir = args.out_dir or (os.path.join(mc.RENDERS, "quick") if args.quick else mc.RENDERS)
    data_dir = os.path.join(out_dir, "thin_cell")
    os.makedirs(data_dir, exist_ok=True)
    tg.init("cpu", threads=os.cpu_count() or 1)
    duration = 0.45 if args.quick else 7.0
    transient = 0.2 if args.quick else analysis.default_transient(70.0)
    seeds = args.seeds[:1] if args.quick else args.seeds
    depths = (1.25,) if args.quick else DEPTHS
    laws = list(LAWS.values())
    base = tg.SimulationConfig(duration=duration, depth=D)  # the reference point, in a cell
    if args.quick:
        base = base.replace(n_particles=100, width=0.16 / 7)
        laws = [LAWS["kappa SI"], LAWS["St paper"]]
    t0 = time.perf_counter()
    results = run_family(data_dir, base, depths, seeds, laws, transient,
                         reuse_from(args, out_dir))
    table = members(results, transient)
    thin = closures(table)
    closure_json = os.path.join(mc.RENDERS, "model_closure.json")
    merged, note = merged_ranking(thin, closure_json)
    rows = [r for res in results for r in res.rows]
    meta = {"quick": args.quick, "duration": duration, "transient": transient, "seeds": seeds,
            "depths": list(depths), "engine_revision": base.engine_revision,
            "wall_seconds": time.perf_counter() - t0, "runs": len(rows),
            "run_seconds_2_cores": sum(r.get("wall_seconds", 0.0) for r in rows)}
    md = os.path.join(out_dir, "thin_cell.md")
    write_report(md, table, thin, merged, note, meta)
    doc = {"meta": meta, "paper": mc.PAPER,
           "members": [{"tangential": k[0], "law": k[1], **v} for k, v in table.items()],
           "closures": thin, "merged_ranking": [
               {k: c[k] for k in ("geometry", "tangential", "dry", "wet", "passed",
                                  "log_distance")} for c in merged]}
    js = os.path.join(out_dir, "thin_cell.json")
    atomic_write(js, lambda h: h.write(json.dumps(jsonable(doc), indent=1,
                                                  allow_nan=False).encode()))
    png = plot_temperatures(table, planar_reference(closure_json),
                            os.path.join(out_dir, "thin_cell_temperatures.png"),
                            [base.replace(restitution=LAWS["kappa SI"]),
                             base.replace(friction=ROUGH, inertia_factor=SPHERE_Q)], args.quick)
    for path in (md, js, png):
        print(f"wrote {os.path.relpath(path)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
