"""Closure study: which of the paper's unstated model choices reproduce its reference state?

The paper's stated model (smooth spheres, e = 1 - 0.1 v^(1/5) dry, the wet Stokes law with
St_c = 40, e_inf = 0.91, eta = 1 mPa s) gives a hot gas at f = 70 Hz, Gamma = 30, where the
paper has dense, period-tripling layers with kink wave fronts (docs/closure.md). This scene runs
a family of closures, every member a choice a physicist could have made (docs/closure.md lists
the sources), scores each at the reference point against the paper's observables, and then
predicts, out of sample, the trends of Figs. 3 and 4 with the best closure fixed.

The family (no continuous parameter is fitted to the paper's two temperatures):

* tangential: smooth (e_t = 1, the stated model); a constant tangential restitution
  e_t in {0.9, 0.5} without spin; rough spheres, Coulomb friction with rotation, mu in
  {0.1, 0.3, 0.5, 1.0} x beta0 in {0, 0.35};
* the dry law's velocity unit: SI (kappa = 0.1) or mm/s (kappa_SI = 0.1 x 1000^(1/5) = 0.398);
* the wet law: the paper's Stokes number for pairs, the two-body one (St_pp = 2 St), or the
  viscosity read as 1 Pa s (every wet impact below St_c: plastic);
* one choice added here: the moment of inertia of a disk, q = 1/2, for rough grains simulated in
  2D (mu = 0.5, beta0 = 0.35), instead of the solid sphere's 2/5.

A closure is (tangential, dry unit, wet law); its dry and wet runs share the tangential member.
Stage 1 runs 24 dry and 36 wet members x 3 seeds x 7 s (180 runs) as three resumable sweeps;
stage 2 scores the 72 closures; stage 3 fixes the best one, and the best one in the paper's
stated units, and predicts for each a coarse Fig. 3 (f = 30...90 step 20, Gamma = 5...40 step
5), the dry band at 70 and 90 Hz (Fig. 4 a) and the St_c and e_inf dependence (Fig. 4 c, d).

Outputs: ``renders/model_closure.md`` and ``.json`` (the scores), ``renders/
model_closure_temperatures.png`` (T~_dry vs T~_wet of every closure with seed error bars, and
the paper's point) and ``renders/model_closure_predictions.png``; the sweeps live in
``renders/model_closure/`` (not committed; rerunning resumes them).

    python scenes/model_closure.py            # ~40 min on 2 cores
    python scenes/model_closure.py --quick    # smoke test into renders/quick/
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np
from _common import add_reuse_argument, reuse_from
from taichi_grains.trajectory import atomic_write

import taichi_grains as tg
from taichi_grains import analysis
from taichi_grains.jsonutil import jsonable
from taichi_grains.render.metadata import new_figure, save_figure

HERE = os.path.dirname(os.path.abspath(__file__))
RENDERS = os.path.join(os.path.dirname(HERE), "renders")

PAPER = {"T_dry": 0.061, "T_wet": 0.039, "ratio": 0.061 / 0.039}
T_TOLERANCE = 0.30  # docs/validation.md V15: T~ within +-30 % (e_t, 2D, collapse cure unknown)
RATIO_RANGE = (1.2, 2.0)  # V15
KAPPA_MM = 0.1 * 1000.0 ** 0.2  # kappa with v in mm/s, in SI units [(s/m)^(1/5)]

SMOOTH_TANGENTIAL = {"smooth": 1.0, "e_t=0.9": 0.9, "e_t=0.5": 0.5}
ROUGH_TANGENTIAL = {f"mu={mu:g},beta0={b:g}": tg.CoulombFriction(mu=mu, beta0=b)
                    for b in (0.0, 0.35) for mu in (0.1, 0.3, 0.5, 1.0)}
DRY_LAWS = {"kappa SI": tg.DryRestitution(kappa=0.1),
            "kappa mm/s": tg.DryRestitution(kappa=KAPPA_MM)}
WET_LAWS = {"St paper": tg.WetRestitution(),
            "St two-body": tg.WetRestitution(stokes_convention="two_body"),
            "eta 1 Pa s": tg.WetRestitution(viscosity=1.0)}

# Kinks (analysis.detect_kinks, docs/kinks.md): "persistent" means a kink present in at least
# half of the analysis windows; "none persistent" in at most a tenth of them.
KINK_PRESENT = 0.5
KINK_ABSENT = 0.1


def law_label(law) -> str:
    for table in (DRY_LAWS, WET_LAWS):
        for label, member in table.items():
            if member == law:
                return label
    return law.describe()


DISK_Q = 0.5  # the extra member: rough disks, I = m a^2 / 2


def tangential_label(config: tg.SimulationConfig) -> str:
    if config.friction is not None:
        f = config.friction
        disk = ",q=1/2" if config.inertia_factor == DISK_Q else ""
        return f"mu={f.mu:g},beta0={f.beta0:g}{disk}"
    for label, e_t in SMOOTH_TANGENTIAL.items():
        if config.tangential_restitution == e_t:
            return label
    return f"e_t={config.tangential_restitution:g}"


# ----------------------------------------------------------------------------- stage 1: runs
def run_family(out_dir: str, base: tg.SimulationConfig, seeds, quick: bool, transient,
               reuse=None):
    """The two sweeps of the family; returns their SweepResults."""
    laws = list(DRY_LAWS.values()) + list(WET_LAWS.values())
    smooth = list(SMOOTH_TANGENTIAL.values())
    rough = list(ROUGH_TANGENTIAL.values())
    if quick:
        laws = [DRY_LAWS["kappa SI"], WET_LAWS["eta 1 Pa s"]]
        smooth, rough = [1.0], [ROUGH_TANGENTIAL["mu=0.5,beta0=0.35"]]
    # Compartment heights every 2nd frame (1750 Hz at 70 Hz): enough for the f_d/3 lock-in.
    options = dict(height_stride=2, progress=True, transient=transient, reuse=reuse)
    results = []
    disk = base.replace(inertia_factor=DISK_Q)
    families = [("rough", base, "friction", rough),
                ("smooth", base, "tangential_restitution", smooth)]
    if not quick:
        families.append(("disk", disk, "friction", [ROUGH_TANGENTIAL["mu=0.5,beta0=0.35"]]))
    for name, family_base, key, values in families:
        t0 = time.perf_counter()
        print(f"stage 1: {name} family, {len(values)} x {len(laws)} laws x {len(seeds)} seeds",
              flush=True)
        results.append(tg.sweep(family_base, out=os.path.join(out_dir, f"family_{name}"),
                                restitution=laws, seed=list(seeds), **{key: values},
                                **options))
        print(f"stage 1: {name} family done in {time.perf_counter() - t0:.0f} s", flush=True)
    return results


# ----------------------------------------------------------------------------- stage 2: scores
def point_record(result, row, transient: float) -> dict:
    """What one run contributes: T~ (mean and sd in time), the f_d/3 test, and the kinks."""
    config = result.config(row["index"])
    series = result.series(row["index"])
    rec = {"seed": config.seed, "status": row["status"], "T_mean": row["T_mean"],
           "T_std": row["T_std"], "fd3_passed": bool(row["fd3_passed"]),
           "period": int(row["period"])}
    heights = series["compartment_height"]
    frames = series["compartment_frames"]
    time_s = frames * config.frame_interval
    keep = time_s >= transient
    kinks = analysis.detect_kinks(heights[keep], time_s[keep], config.frequency, config.width,
                                  period=3)
    rec["kinks"] = {"has_period": bool(kinks.has_period),
                    "mean_count": float(kinks.mean_count),
                    "fraction_with_kinks": float(kinks.fraction_with_kinks),
                    "n_fronts": int(kinks.n_fronts),
                    "n_traveling": len(kinks.traveling_fronts),
                    "front_speed": float(kinks.front_speed),
                    "median_lifetime": (float(np.median(kinks.lifetimes))
                                        if len(kinks.lifetimes) else math.nan)}
    return rec


def spread(values) -> dict:
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    if v.size == 0:
        return {"mean": math.nan, "sd": math.nan, "n": 0}
    return {"mean": float(v.mean()), "sd": float(v.std(ddof=1)) if v.size > 1 else math.nan,
            "n": int(v.size)}


def member_summary(records) -> dict:
    ok = [r for r in records if r["status"] == 0]
    return {
        "T": spread([r["T_mean"] for r in ok]),
        "T_std_in_time": spread([r["T_std"] for r in ok]),
        "fd3_pass": sum(r["fd3_passed"] for r in ok), "runs": len(records),
        "failed": len(records) - len(ok),
        "kink_fraction": spread([r["kinks"]["fraction_with_kinks"] for r in ok]),
        "kink_count": spread([r["kinks"]["mean_count"] for r in ok]),
        "traveling_runs": sum(r["kinks"]["n_traveling"] > 0 for r in ok),
        "persistent_runs": sum(r["kinks"]["fraction_with_kinks"] >= KINK_PRESENT for r in ok),
        "kink_free_runs": sum(r["kinks"]["fraction_with_kinks"] <= KINK_ABSENT for r in ok),
        "front_speed": spread([r["kinks"]["front_speed"] for r in ok]),
        "seeds": [r["seed"] for r in records],
    }


def members(results, transient: float) -> dict:
    """{(tangential, law label): summary} over every run of the family."""
    groups: dict = {}
    for result in results:
        for row in result.rows:
            c = result.config(row["index"])
            key = (tangential_label(c), law_label(c.restitution))
            groups.setdefault(key, []).append(point_record(result, row, transient))
    return {key: {"records": recs, **member_summary(recs)} for key, recs in groups.items()}


def majority(k: int, n: int) -> bool:
    return n > 0 and 2 * k > n


def score_closure(dry: dict, wet: dict) -> dict:
    """The paper's reference-point observables for one closure (docs/closure.md table)."""
    t_dry, t_wet = dry["T"]["mean"], wet["T"]["mean"]
    ratio = t_dry / t_wet if t_wet > 0 else math.nan
    checks = {
        "T_dry within 30 %": abs(t_dry / PAPER["T_dry"] - 1) <= T_TOLERANCE,
        "T_wet within 30 %": abs(t_wet / PAPER["T_wet"] - 1) <= T_TOLERANCE,
        "ratio in [1.2, 2]": RATIO_RANGE[0] <= ratio <= RATIO_RANGE[1],
        "sd in time dry > wet": dry["T_std_in_time"]["mean"] > wet["T_std_in_time"]["mean"],
        "period 3 dry": majority(dry["fd3_pass"], dry["runs"]),
        "period 3 wet": majority(wet["fd3_pass"], wet["runs"]),
        "persistent kinks in wet": majority(wet["persistent_runs"], wet["runs"]),
        "a traveling front in wet": majority(wet["traveling_runs"], wet["runs"]),
        "no persistent kinks in dry": majority(dry["kink_free_runs"], dry["runs"]),
    }
    distance = math.hypot(math.log(t_dry / PAPER["T_dry"]), math.log(t_wet / PAPER["T_wet"]))
    return {"T_dry": dry["T"], "T_wet": wet["T"], "ratio": ratio, "checks": checks,
            "passed": int(sum(checks.values())), "of": len(checks),
            "log_distance": distance}


def closures(table: dict) -> list[dict]:
    out = []
    tangentials = sorted({k[0] for k in table})
    for tang in tangentials:
        for dry in DRY_LAWS:
            for wet in WET_LAWS:
                if (tang, dry) in table and (tang, wet) in table:
                    s = score_closure(table[(tang, dry)], table[(tang, wet)])
                    out.append({"tangential": tang, "dry": dry, "wet": wet, **s})
    # Rank: most observables reproduced, then the smallest distance in log T~.
    out.sort(key=lambda c: (-c["passed"], c["log_distance"]))
    return out


# ----------------------------------------------------------------------------- stage 3: predict
def closure_config(best: dict, base: tg.SimulationConfig, law: str) -> tg.SimulationConfig:
    tang = best["tangential"]
    changes = {"restitution": DRY_LAWS[best["dry"]] if law == "dry" else WET_LAWS[best["wet"]]}
    if tang.endswith(",q=1/2"):
        changes["friction"] = ROUGH_TANGENTIAL[tang.removesuffix(",q=1/2")]
        changes["inertia_factor"] = DISK_Q
    elif tang in ROUGH_TANGENTIAL:
        changes["friction"] = ROUGH_TANGENTIAL[tang]
    else:
        changes["tangential_restitution"] = SMOOTH_TANGENTIAL[tang]
    return base.replace(**changes)


def predict(out_dir: str, best: dict, base: tg.SimulationConfig, quick: bool,
            reuse=None) -> dict:
    """Fig. 3 coarse grid (wet), the dry band at 70/90 Hz, and the St_c / e_inf dependence."""
    gammas = [5.0 * k for k in range(1, 9)] if not quick else [20.0, 30.0]
    freqs = [30.0, 50.0, 70.0, 90.0] if not quick else [70.0]
    wet = closure_config(best, base, "wet").replace(seed=1)
    dry = closure_config(best, base, "dry").replace(seed=1)
    tag = f"predict_{best['tangential']}_{best['dry']}_{best['wet']}".replace(" ", "_")
    tag = tag.replace("/", "_").replace(",", "_").replace("=", "")
    print(f"stage 3: predictions with the closure {best['tangential']} | {best['dry']} |"
          f" {best['wet']}", flush=True)
    fig3 = tg.sweep(wet, out=os.path.join(out_dir, tag + "_fig3_wet"), frequency=freqs,
                    gamma=gammas, progress=True, reuse=reuse)
    dry_band = tg.sweep(dry, out=os.path.join(out_dir, tag + "_dry"),
                        frequency=[70.0, 90.0] if not quick else [70.0], gamma=gammas,
                        progress=True, reuse=reuse)
    out = {"closure": {k: best[k] for k in ("tangential", "dry", "wet")},
           "fig3_wet": bands(fig3, "frequency"), "dry": bands(dry_band, "frequency")}
    wet_law = wet.restitution
    plastic = wet_law.critical_velocity(diameter=wet.diameter, density=wet.density, pair=True)
    if plastic > 10 * wet.max_relative_speed:
        # Every impact is below St_c whatever St_c and e_inf are: e = 0 identically. Check that
        # the engine agrees (same trajectory bit for bit), rather than scanning.
        short = wet.replace(duration=0.3 if not quick else 0.1)
        variants = [short.replace(restitution=tg.WetRestitution(st_c=s, e_inf=e, viscosity=1.0))
                    for s, e in ((40.0, 0.91), (15.0, 0.91), (90.0, 0.91), (40.0, 0.6),
                                 (40.0, 0.98))]
        runs = tg.simulate_many(variants)
        same = [bool(np.array_equal(r.final_position, runs[0].final_position)) for r in runs]
        out["st_c_e_inf"] = {
            "mode": "identical by construction",
            "critical_velocity_m_s": plastic, "max_impact_speed_m_s": wet.max_relative_speed,
            "variants": [v.restitution.describe() for v in variants],
            "final_state_identical": same}
    else:
        scan = tg.sweep(wet.replace(frequency=70.0), out=os.path.join(out_dir, tag + "_st_c"),
                        restitution=[tg.WetRestitution(st_c=s, e_inf=e, viscosity=wet_law.viscosity,
                                                       stokes_convention=wet_law.stokes_convention)
                                     for s, e in ((15.0, 0.91), (40.0, 0.91), (90.0, 0.91),
                                                  (40.0, 0.6), (40.0, 0.98))],
                        gamma=gammas, progress=True, reuse=reuse)
        out["st_c_e_inf"] = {"mode": "scanned", "bands": bands(scan, "restitution")}
    return out


def bands(result, key: str) -> dict:
    """{key value: {gamma: period}} of a prediction sweep."""
    out: dict = {}
    for row in result.rows:
        out.setdefault(str(row[key]), {})[float(row["gamma"])] = {
            "period": int(row["period"]), "T_mean": row["T_mean"],
            "fd3_passed": bool(row["fd3_passed"])}
    return out


def tripling_range(by_gamma: dict):
    hits = sorted(g for g, v in by_gamma.items() if v["period"] == 3)
    return (hits[0], hits[-1]) if hits else (math.nan, math.nan)


# ----------------------------------------------------------------------------- figures
TANGENTIAL_COLOURS = {
    "smooth": "black", "e_t=0.9": "0.45", "e_t=0.5": "0.7",
    **{f"mu={mu:g},beta0=0": c for mu, c in zip((0.1, 0.3, 0.5, 1.0),
                                                 ("#9ecae1", "#4292c6", "#2171b5", "#08306b"))},
    **{f"mu={mu:g},beta0=0.35": c for mu, c in zip((0.1, 0.3, 0.5, 1.0),
                                                    ("#fcbba1", "#fb6a4a", "#cb181d", "#67000d"))},
    "mu=0.5,beta0=0.35,q=1/2": "#31a354",
}
UNIT_MARKERS = {("kappa SI", "St paper"): "o", ("kappa SI", "St two-body"): "s",
                ("kappa SI", "eta 1 Pa s"): "D", ("kappa mm/s", "St paper"): "^",
                ("kappa mm/s", "St two-body"): "v", ("kappa mm/s", "eta 1 Pa s"): "*"}


def plot_plane(scored: list[dict], path: str, configs, quick: bool) -> str:
    from matplotlib.lines import Line2D

    fig = new_figure(figsize=(9.0, 5.6))
    ax = fig.add_subplot(1, 1, 1)
    for c in scored:
        ax.errorbar(c["T_dry"]["mean"], c["T_wet"]["mean"],
                    xerr=np.nan_to_num(c["T_dry"]["sd"]), yerr=np.nan_to_num(c["T_wet"]["sd"]),
                    fmt=UNIT_MARKERS[(c["dry"], c["wet"])],
                    color=TANGENTIAL_COLOURS.get(c["tangential"], "green"), ms=6, lw=0.8,
                    alpha=0.85, mec="none")
    ax.plot(PAPER["T_dry"], PAPER["T_wet"], marker="P", color="gold", ms=16, mec="black",
            ls="none", zorder=5)
    ax.annotate("paper", (PAPER["T_dry"], PAPER["T_wet"]), xytext=(8, -14),
                textcoords="offset points", fontsize=9)
    box_x = PAPER["T_dry"] * np.array([1 - T_TOLERANCE, 1 + T_TOLERANCE])
    box_y = PAPER["T_wet"] * np.array([1 - T_TOLERANCE, 1 + T_TOLERANCE])
    ax.fill_between(box_x, box_y[0], box_y[1], color="gold", alpha=0.25, lw=0)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\tilde T_\mathrm{dry}$ (mean over seeds, bars: seed sd)")
    ax.set_ylabel(r"$\tilde T_\mathrm{wet}$")
    title = ("Closures at f = 70 Hz, $\\Gamma$ = 30: rescaled temperatures"
             + (" (QUICK smoke test)" if quick else ""))
    ax.set_title(title, fontsize=10)
    handles = [Line2D([], [], color=col, marker="o", ls="none", label=name)
               for name, col in TANGENTIAL_COLOURS.items()]
    handles += [Line2D([], [], color="0.3", marker=m, ls="none", label=f"{d} | {w}")
                for (d, w), m in UNIT_MARKERS.items()]
    handles.append(Line2D([], [], color="gold", marker="s", ls="none", alpha=0.5,
                          label="paper $\\pm$30 %"))
    ax.legend(handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5),
              frameon=False)
    ax.grid(True, which="both", alpha=0.2)
    return save_figure(fig, path, sources=configs, labels=["dry base", "wet base"])


def plot_predictions(preds: list, path: str, base, quick: bool) -> str:
    """Period class against Gamma per f (wet, Fig. 3) and the dry band (Fig. 4 a), one panel
    per predicted closure: where period 3 lies, out of sample."""
    from matplotlib.patches import Patch

    fig = new_figure(figsize=(8.0, 1.2 + 2.3 * len(preds)))
    axes = fig.subplots(len(preds), 1, squeeze=False, sharex=True)[:, 0]
    colours = {1: "0.85", 2: "#6baed6", 3: "#e6550d", 4: "#31a354", 0: "white"}
    for ax, pred in zip(axes, preds):
        rows = [(f"wet {float(f):g} Hz", v) for f, v in pred["fig3_wet"].items()]
        rows += [(f"dry {float(f):g} Hz", v) for f, v in pred["dry"].items()]
        for y, (_, by_gamma) in enumerate(rows):
            for g, v in by_gamma.items():
                ax.scatter(g, y, s=110, marker="s", color=colours.get(v["period"], "purple"),
                           edgecolor="0.3", lw=0.5)
        ax.set_yticks(range(len(rows)), [r[0] for r in rows])
        ax.set_ylim(-0.7, len(rows) - 0.3)
        cl = pred["closure"]
        ax.set_title(f"{cl['tangential']} | {cl['dry']} | {cl['wet']}", fontsize=9, loc="left")
        ax.grid(True, axis="x", alpha=0.3)
    axes[-1].set_xlabel(r"$\Gamma$")
    handles = [Patch(color=colours[n], label=f"period {n}") for n in (1, 2, 3, 4)]
    fig.legend(handles=handles, loc="outside upper right", ncols=4, fontsize=8, frameon=False)
    fig.suptitle("Closures out of sample: period class against $\\Gamma$"
                 + (" (QUICK)" if quick else ""), fontsize=10, x=0.02, ha="left")
    return save_figure(fig, path, sources=[base], labels=["base"])


# ----------------------------------------------------------------------------- report
def fmt(s: dict, digits: int = 3) -> str:
    if not s or not np.isfinite(s.get("mean", math.nan)):
        return "–"
    sd = s.get("sd", math.nan)
    return f"{s['mean']:.{digits}f}" + (f" ± {sd:.{digits}f}" if np.isfinite(sd) else "")


def write_report(md_path: str, scored, table, preds, meta) -> None:
    lines = ["# Closure study at the paper's reference point", "",
             "Written by `python scenes/model_closure.py` "
             f"({'QUICK smoke test' if meta['quick'] else 'full length'}; "
             f"{meta['duration']:g} s per run, transient {meta['transient']:g} s, seeds "
             f"{meta['seeds']}, engine revision {meta['engine_revision']}; {meta['runs']} runs"
             f" ({meta.get('copied', 0)} of them copied from another table, reuse=)"
             f" in {meta['run_seconds_2_cores']:.0f} s on 2 cores, this invocation"
             f" {meta['wall_seconds']:.0f} s). The paper: T~_dry = 0.061, T~_wet = "
             "0.039, ratio ≈ 1.56, dry fluctuating more, period 3 dry and wet, persistent "
             "traveling kinks in wet, none in dry. A check passes by majority over seeds; "
             "kinks are `analysis.detect_kinks` (docs/kinks.md): persistent = present in ≥ 50 %"
             " of the windows, none = ≤ 10 %.", "",
             "## Members (one per tangential rule and law; mean ± seed sd)", "",
             "| tangential | law | T~ | sd of T~ in time | f_d/3 passes | kink windows |"
             " runs with traveling fronts | front speed [m/s] |",
             "|---|---|---|---|---|---|---|---|"]
    for (tang, law), m in sorted(table.items()):
        lines.append(f"| {tang} | {law} | {fmt(m['T'])} | {fmt(m['T_std_in_time'])} |"
                     f" {m['fd3_pass']}/{m['runs']} | {fmt(m['kink_fraction'], 2)} |"
                     f" {m['traveling_runs']}/{m['runs']} | {fmt(m['front_speed'], 4)} |")
    names = list(scored[0]["checks"]) if scored else []
    lines += ["", "## Closures, ranked (observables reproduced, then distance in log T~)", "",
              "| rank | tangential | dry | wet | T~_dry | T~_wet | ratio | passed | "
              + " | ".join(names) + " |",
              "|---|---|---|---|---|---|---|---|" + "---|" * len(names)]
    for k, c in enumerate(scored, 1):
        marks = " | ".join("✔" if c["checks"][n] else "✘" for n in names)
        lines.append(f"| {k} | {c['tangential']} | {c['dry']} | {c['wet']} | {fmt(c['T_dry'])}"
                     f" | {fmt(c['T_wet'])} | {c['ratio']:.2f} | {c['passed']}/{c['of']} |"
                     f" {marks} |")
    for number, pred in enumerate(preds):
        cl = pred["closure"]
        which = "the best closure" if number == 0 else "the best closure in the stated units"
        lines += ["", f"## Out-of-sample predictions of {which} ({cl['tangential']} |"
                  f" {cl['dry']} | {cl['wet']}), seed 1", "",
                  "| set | f [Hz] | Gamma with period 3 | period per Gamma |", "|---|---|---|---|"]
        for name in ("fig3_wet", "dry"):
            for f, by_gamma in sorted(pred[name].items(), key=lambda kv: float(kv[0])):
                lo, hi = tripling_range(by_gamma)
                rng = "none" if not np.isfinite(lo) else f"{lo:g}–{hi:g}"
                per = ", ".join(f"{g:g}:{v['period']}" for g, v in sorted(by_gamma.items()))
                lines.append(f"| {name} | {float(f):g} | {rng} | {per} |")
        sc = pred["st_c_e_inf"]
        lines += ["", f"St_c and e_inf (Fig. 4 c, d): {sc['mode']}."]
        if sc["mode"] == "identical by construction":
            lines.append(f"v_c = {sc['critical_velocity_m_s']:.3g} m/s exceeds every impact"
                         f" speed (≤ {sc['max_impact_speed_m_s']:.3g} m/s), and the final states"
                         f" of {', '.join(sc['variants'])} are bit for bit identical:"
                         f" {sc['final_state_identical']}.")
        else:
            for law, by_gamma in sc["bands"].items():
                lo, hi = tripling_range(by_gamma)
                rng = "none" if not np.isfinite(lo) else f"{lo:g}–{hi:g}"
                lines.append(f"- {law}: period 3 at Gamma {rng}")
    atomic_write(md_path, lambda h: h.write(("\n".join(lines) + "\n").encode()))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="smoke test: 4 members, 0.6 s, 1 seed")
    p.add_argument("--out-dir", default=None,
                   help="outputs (default renders/, or renders/quick/ with --quick)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--no-predict", action="store_true", help="stop after scoring")
    add_reuse_argument(p)
    args = p.parse_args(argv)
    out_dir = args.out_dir or (os.path.join(RENDERS, "quick") if args.quick else RENDERS)
    data_dir = os.path.join(out_dir, "model_closure")
    os.makedirs(data_dir, exist_ok=True)
    tg.init("cpu", threads=os.cpu_count() or 1)
    duration = 0.6 if args.quick else 7.0
    transient = 0.2 if args.quick else analysis.default_transient(70.0)
    seeds = args.seeds[:1] if args.quick else args.seeds
    base = tg.SimulationConfig(duration=duration)  # the paper's reference point
    if args.quick:
        base = base.replace(n_particles=100, width=0.16 / 7, frames_per_cycle=50)
    t0 = time.perf_counter()
    results = run_family(data_dir, base, seeds, args.quick, transient, reuse_from(args, out_dir))
    table = members(results, transient)
    scored = closures(table)
    preds = []
    if not args.no_predict and scored:
        # The best closure, and the best one that keeps the paper's stated units (kappa in SI,
        # eta = 1 mPa s): unit readings are not physics, so both are predicted.
        chosen = [scored[0]]
        stated_units = [c for c in scored if c["dry"] == "kappa SI" and c["wet"] != "eta 1 Pa s"]
        if stated_units and stated_units[0] is not scored[0]:
            chosen.append(stated_units[0])
        for closure in chosen:
            preds.append(predict(data_dir, closure, base, args.quick, reuse_from(args, out_dir)))
    # Engine time of every run made (each sweep row's share of its batch), also when resumed.
    rows = [r for f in sorted(os.listdir(data_dir)) if f.endswith(".npz")
            for r in tg.SweepResult.load(os.path.join(data_dir, f)).rows]
    compute = sum(r.get("wall_seconds", 0.0) for r in rows)
    runs = len(rows)
    # Points copied from another table (reuse=) took no time here: wall_seconds 0.
    copied = sum(r.get("wall_seconds") == 0.0 for r in rows)
    meta = {"quick": args.quick, "duration": duration, "transient": transient,
            "seeds": seeds, "engine_revision": tg.config.ENGINE_REVISION,
            "wall_seconds": time.perf_counter() - t0, "runs": runs, "copied": copied,
            "run_seconds_2_cores": compute}
    md = os.path.join(out_dir, "model_closure.md")
    write_report(md, scored, table, preds, meta)
    doc = {"meta": meta, "paper": PAPER,
           "members": [{"tangential": k[0], "law": k[1], **v} for k, v in table.items()],
           "closures": scored, "predictions": preds}
    js = os.path.join(out_dir, "model_closure.json")
    atomic_write(js, lambda h: h.write(json.dumps(jsonable(doc), indent=1,
                                                  allow_nan=False).encode()))
    written = [md, js, plot_plane(scored, os.path.join(out_dir, "model_closure_temperatures.png"),
                                  [base.replace(restitution=DRY_LAWS["kappa SI"]), base],
                                  args.quick)]
    if preds:
        written.append(plot_predictions(preds, os.path.join(out_dir,
                                                            "model_closure_predictions.png"),
                                        base, args.quick))
    for path in written:
        print(f"wrote {os.path.relpath(path)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
