"""The numbers to compare with the paper at its reference point (docs/validation.md V15, §9).

* T~_dry and T~_wet (steady-state time mean of T~ = T_bar / v0^2), per seed and averaged over the
  seeds with their spread (paper: 0.061 and 0.039, ratio ~1.56);
* the f_d/3 period-tripling criterion (sigma(f_d/3) < 2 sigma(f_d), centre within 1 Hz, plus the
  library's height-above-noise test), dry and wet, with the fit values;
* the sensitivity of T~ to the tangential restitution e_t in {1, 0.9, 0.5} (the paper does not
  state e_t; 1 is the library default).

All runs go through one ``tg.stream`` call (one batch) and are reduced on the fly (c.m. series,
T~ per frame), so memory stays at a few MB per run. Writes ``paper_comparison.md`` and
``paper_comparison.json``.

    python scenes/paper_comparison.py            # 3 seeds x (dry, wet) x e_t {1, 0.9, 0.5}, 7 s
    python scenes/paper_comparison.py --quick    # smoke test
"""

from __future__ import annotations

import json
import math

import _common as C
import numpy as np

import taichi_grains as tg

E_T_VALUES = (1.0, 0.9, 0.5)


def spread(values) -> dict:
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"mean": math.nan, "std": math.nan, "sem": math.nan, "min": math.nan,
                "max": math.nan, "n": 0}
    std = float(v.std(ddof=1)) if v.size > 1 else math.nan
    return {"mean": float(v.mean()), "std": std,
            "sem": std / math.sqrt(v.size) if v.size > 1 else math.nan,
            "min": float(v.min()), "max": float(v.max()), "n": int(v.size)}


def peak_record(result) -> dict:
    t3 = result.tests[3]
    ref = result.reference
    return {
        "period": result.period, "passing": list(result.passing),
        "f_d3_passes": bool(3 in result.passing),
        "f_d": {"centre": ref.fit.centre, "sigma": ref.fit.sigma, "snr": ref.snr,
                "passed": ref.passed},
        "f_d3": {"centre": t3.fit.centre, "sigma": t3.fit.sigma, "height": t3.fit.height,
                 "snr": t3.snr, "sigma_ratio": t3.fit.sigma / ref.fit.sigma,
                 "passes_width": t3.passes_width, "passes_centre": t3.passes_centre,
                 "passes_height": t3.passes_height, "passed": t3.passed},
    }


# Model variants at e_t = 1: the two-body Stokes convention for wet pairs, and e = 0 for every
# impact (the limit the paper calls "extremely large St_c", where the layer should move as one).
VARIANTS = ("wet_two_body", "plastic")


def summarise(sel) -> dict:
    return {
        "T": spread([x["T_mean"] for x in sel]),
        "T_std_in_time": spread([x["T_std_in_time"] for x in sel]),
        "f_d3_pass": [x["spectrum"]["f_d3_passes"] for x in sel],
        "period": [x["spectrum"]["period"] for x in sel],
        "seeds": [x["seed"] for x in sel],
    }


def main(argv=None):
    p = C.parser(__doc__.split("\n\n")[0], default_seeds=(1, 2, 3))
    p.add_argument("--et-seeds", type=int, default=None,
                   help="how many of the seeds the e_t != 1 variants use (default: all)")
    args = C.parse(p, argv)
    print(C.describe_run(args), flush=True)
    et_seeds = args.seeds[:args.et_seeds] if args.et_seeds else args.seeds
    with C.Timer("paper_comparison") as timer:
        runs = []  # (kind, e_t, seed)
        # The closure has rough spheres (no e_t) and no stated-model variants.
        e_t_values = E_T_VALUES if args.model == "stated" else (1.0,)
        for e_t in e_t_values:
            for kind in ("dry", "wet"):
                for seed in (args.seeds if e_t == 1.0 else et_seeds):
                    runs.append((kind, e_t, seed))
        for kind in VARIANTS if args.model == "stated" else ():
            for seed in et_seeds:
                runs.append((kind, 1.0, seed))
        configs = [C.paper_config(kind, duration=args.duration, seed=seed, model=args.model,
                                  **({"tangential_restitution": e_t} if e_t != 1.0 else {}))
                   for kind, e_t, seed in runs]
        print(f"{len(configs)} runs in one batch: {configs[0].n_frames} frames each,"
              f" dt = {configs[0].time_step:.4g} s", flush=True)
        reduced = C.run_reduced(configs, heights=False, temperature=True)
        sim_time = timer.lap()

        per_run = []
        for (kind, e_t, seed), r in zip(runs, reduced):
            rec = {"law": kind, "e_t": e_t, "seed": seed, "status": r.info["status"],
                   "message": r.info["message"], "frames": r.frames}
            if r.ok:
                stats = r.temperature_stats(args.transient)
                rec["T_mean"] = stats["mean"]
                rec["T_std_in_time"] = stats["std"]
                result = r.period(args.transient)
                rec["spectrum"] = peak_record(result)
                print(f"--- {kind} e_t={e_t:g} seed {seed}: T~ = {stats['mean']:.4f}"
                      f" (std in time {stats['std']:.4f})\n{result.summary()}", flush=True)
            per_run.append(rec)

        def select(kind, e_t):
            return [x for x in per_run if x["law"] == kind and x["e_t"] == e_t and "T_mean" in x]

        summary = {}
        for e_t in e_t_values:
            for kind in ("dry", "wet"):
                sel = select(kind, e_t)
                summary[f"{kind}_et{e_t:g}"] = summarise(sel)
        for kind in VARIANTS if args.model == "stated" else ():
            summary[f"{kind}_et1"] = summarise(select(kind, 1.0))
        dry, wet = summary["dry_et1"]["T"], summary["wet_et1"]["T"]
        ratio = dry["mean"] / wet["mean"]
        # Spread of the ratio from the seed-to-seed standard errors (first order).
        rel = math.sqrt((dry["sem"] / dry["mean"]) ** 2 + (wet["sem"] / wet["mean"]) ** 2) \
            if dry["n"] > 1 and wet["n"] > 1 else math.nan
        per_seed_ratio = [d["T_mean"] / w["T_mean"] for d, w in
                          zip(select("dry", 1.0), select("wet", 1.0)) if d["seed"] == w["seed"]]
        doc = {
            "mode": "quick" if args.quick else "full", "model": args.model,
            "duration": args.duration, "transient": args.transient, "seeds": args.seeds,
            "paper": {"T_dry": C.PAPER_T_DRY, "T_wet": C.PAPER_T_WET,
                      "ratio": C.PAPER_T_DRY / C.PAPER_T_WET},
            "ratio": {"value": ratio, "sem": ratio * rel, "per_seed": per_seed_ratio},
            "summary": summary, "runs": per_run,
            "config_wet": configs[next(k for k, r in enumerate(runs) if r[0] == "wet")].to_dict(),
            "config_dry": configs[0].to_dict(),
            "resolved": configs[0].resolved(),
            "simulation_seconds": sim_time,
        }
        json_path = C.output_name(args, "paper_comparison.json")
        md_path = C.output_name(args, "paper_comparison.md")
        doc["wall_seconds"] = timer.lap()
        with open(json_path, "w") as fh:
            json.dump(doc, fh, indent=2, default=str)
        with open(md_path, "w") as fh:
            fh.write(markdown(doc, args))
    C.report_written([md_path, json_path])
    with open(md_path) as fh:
        print(fh.read())


def _pm(s: dict, digits: int = 4) -> str:
    if s["n"] == 0:
        return "n/a"
    if s["n"] == 1:
        return f"{s['mean']:.{digits}f} (1 seed)"
    return (f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f} (sd over {s['n']} seeds;"
            f" range {s['min']:.{digits}f}-{s['max']:.{digits}f})")


def markdown(doc: dict, args) -> str:
    s = doc["summary"]
    lines = [
        "# Paper comparison at the reference point",
        "",
        (f"Generated by `scenes/paper_comparison.py` ({doc['mode']} mode:"
        f" {doc['duration']:g} s simulated, transient {doc['transient']:g} s, seeds"
        f" {doc['seeds']}; {C.MODEL_NOTES[doc['model']]}). N = 700, f = 70 Hz, Γ = 30,"
        f" laws: {C.law_note(tg.SimulationConfig.from_dict(doc['config_wet']))},"
        f" {C.law_note(tg.SimulationConfig.from_dict(doc['config_dry']))};"
        f" M = 50 frames/cycle, dt = {doc['resolved']['time_step']:.4g} s,"
        f" N_c = 50, strips with < 2 particles skipped. Simulation wall time"
        f" {doc['simulation_seconds']:.0f} s."),
        "",
        ("## Rescaled granular temperature (e_t = 1, the library default)"
         if doc["model"] == "stated" else "## Rescaled granular temperature"),
        "",
        "| quantity | this code | paper |",
        "|---|---|---|",
        f"| T~_dry | {_pm(s['dry_et1']['T'])} | {doc['paper']['T_dry']} |",
        f"| T~_wet | {_pm(s['wet_et1']['T'])} | {doc['paper']['T_wet']} |",
        (f"| T~_dry / T~_wet | {doc['ratio']['value']:.3f} ± {doc['ratio']['sem']:.3f}"
        f" (per seed: {', '.join(f'{x:.3f}' for x in doc['ratio']['per_seed'])}) |"
        f" {doc['paper']['ratio']:.2f} |"),
        f"| std in time of T~, dry | {_pm(s['dry_et1']['T_std_in_time'])} | larger than wet |",
        f"| std in time of T~, wet | {_pm(s['wet_et1']['T_std_in_time'])} | |",
        "",
        "## f_d/3 peak (period-tripling criterion), e_t = 1",
        "",
        ("Criterion: σ(f_d/3) < 2 σ(f_d) and |centre − f_d/3| ≤ 1 Hz (paper), plus fitted height"
        " ≥ 15 × local noise (library). f_d/3 = 23.333 Hz."),
        "",
        ("| law | seed | period | f_d/3 passes | centre [Hz] | σ(f_d/3) [Hz] | σ(f_d) [Hz] |"
        " σ ratio | SNR | width / centre / height |"),
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for x in doc["runs"]:
        if x["e_t"] != 1.0:
            continue
        if "spectrum" not in x:
            lines.append(f"| {x['law']} | {x['seed']} | failed: {x['message']} |"
                         " | | | | | | |")
            continue
        sp, t3 = x["spectrum"], x["spectrum"]["f_d3"]
        lines.append(
            f"| {x['law']} | {x['seed']} | {sp['period']} | {'yes' if t3['passed'] else 'NO'} |"
            f" {t3['centre']:.3f} | {t3['sigma']:.3f} | {sp['f_d']['sigma']:.3f} |"
            f" {t3['sigma_ratio']:.2f} | {t3['snr']:.3g} | {t3['passes_width']} /"
            f" {t3['passes_centre']} / {t3['passes_height']} |")
    lines += [
        "",
        "## Sensitivity to the tangential restitution e_t (not stated in the paper)",
        "",
        "| e_t | T~_dry | T~_wet | ratio | f_d/3 passes dry | f_d/3 passes wet |",
        "|---|---|---|---|---|---|",
    ]
    for e_t in E_T_VALUES if doc["model"] == "stated" else ():
        d, w = s[f"dry_et{e_t:g}"], s[f"wet_et{e_t:g}"]
        r = d["T"]["mean"] / w["T"]["mean"] if w["T"]["n"] else math.nan
        lines.append(f"| {e_t:g} | {_pm(d['T'])} | {_pm(w['T'])} | {r:.3f} |"
                     f" {d['f_d3_pass']} | {w['f_d3_pass']} |")
    lines += [
        "",
        "## Model variants (e_t = 1)",
        "",
        "| variant | T~ | periods | f_d/3 passes |",
        "|---|---|---|---|",
    ]
    variants = (("wet_two_body", "wet, two-body Stokes number for pairs (St_pp = 2 St)"),
                ("plastic", "e = 0 for every impact (paper: 'extremely large St_c')"))
    for kind, label in variants if doc["model"] == "stated" else ():
        v = s[f"{kind}_et1"]
        lines.append(f"| {label} | {_pm(v['T'])} | {v['period']} | {v['f_d3_pass']} |")
    lines += ["", ("Spread: sample standard deviation over seeds (ddof = 1); the ratio's ± is"
                   " the first-order propagation of the standard errors of the two means."), ""]
    if doc["mode"] == "quick":
        lines += ["**Quick mode: these numbers are a smoke test, not a measurement.**", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
