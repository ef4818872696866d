"""Paper Fig. 2: normalised power spectra of the wet layer's c.m. height for several Gamma around
the lower (a) and upper (b) boundary of the period-tripling regime at f = 70 Hz, the inset of (a)
showing the Gaussian fit at f_d/3; prints ``classify_period`` for every Gamma.

The paper does not list its Gamma values. Defaults bracket the boundaries of the single-particle
map (docs/single_particle.md: lid contact from Gamma ~ 17.5-19.5, period-3 with lid ~ 20.5-28 (h =
10.8 d)
or 23.75-34 (h = 13 d) at 70 Hz): lower 18, 20, 22, 24; upper 28, 32, 36, 40. All runs are wet
(St_c = 40, e_inf = 0.91), N = 700, batched in one ``tg.stream`` call (only z_cm is kept).

    python scenes/fig2_spectra.py
    python scenes/fig2_spectra.py --lower 20 22 --upper 34 38 --quick
"""

from __future__ import annotations

import _common as C

from taichi_grains.render import render_spectra


def main(argv=None):
    p = C.parser(__doc__.split("\n\n")[0])
    p.add_argument("--lower", type=float, nargs="+", default=[18.0, 20.0, 22.0, 24.0],
                   help="Gamma values around the lower boundary (panel a)")
    p.add_argument("--upper", type=float, nargs="+", default=[28.0, 32.0, 36.0, 40.0],
                   help="Gamma values around the upper boundary (panel b)")
    args = C.parse(p, argv)
    print(C.describe_run(args), flush=True)
    seed = args.seeds[0]
    gammas = list(args.lower) + list(args.upper)
    paths = []
    with C.Timer("fig2_spectra"):
        configs = [C.paper_config("wet", duration=args.duration, seed=seed, gamma=g,
                                   model=args.model)
                   for g in gammas]
        reduced = C.run_reduced(configs, heights=False, temperature=False)
        results = {}
        for g, r in zip(gammas, reduced):
            if not r.ok:
                print(f"Γ = {g:g}: run failed ({r.info['message']})", flush=True)
                continue
            results[g] = (r.spectrum(args.transient), r.period(args.transient))
            print(f"--- Γ = {g:g} (wet, seed {seed}):\n{results[g][1].summary()}", flush=True)
        for panel, values in (("a", args.lower), ("b", args.upper)):
            values = [g for g in values if g in results]
            if not values:
                continue
            spectra = [results[g][0] for g in values]
            # Inset: of the Gammas whose f_d/3 peak passes the criterion, the one with the
            # clearest peak (largest height over noise); if none passes, the last one.
            passing = [k for k, g in enumerate(values) if 3 in results[g][1].passing]
            inset = (max(passing, key=lambda k: results[values[k]][1].tests[3].snr)
                     if passing else len(values) - 1)
            labels = [f"Γ = {g:g}: period {results[g][1].period}"
                      f"{' (f_d/3 passes)' if 3 in results[g][1].passing else ''}"
                      for g in values]
            name = "lower" if panel == "a" else "upper"
            path = C.output_name(args, f"fig2{panel}_spectra_{name}.png")
            render_spectra(
                spectra, path, configs[0].frequency, labels,
                inset_index=inset if panel == "a" else None,
                inset_fit=results[values[inset]][1].tests[3].fit if panel == "a" else None,
                sources=[configs[gammas.index(g)] for g in values],
                title=(f"Fig. 2({panel}): wet, {name} boundary of period tripling,"
                       f" f = 70 Hz, N = 700, seed {seed}"))
            paths.append(path)
    C.report_written(paths)


if __name__ == "__main__":
    main()
