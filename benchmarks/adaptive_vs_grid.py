"""Adaptive vs full grid: replay ``tg.adaptive_sweep`` on a finished ``tg.sweep`` table.

Given a full-grid sweep table (e.g. ``renders/fig3_stability``: frequency x gamma, gamma = 5,
7.5, ..., 40), the adaptive algorithm is replayed with the table's own classes as its runner (no
simulation: a run at a lattice point returns that point's row; flicker seeds get the same row,
so in a replay they cost runs but never change a class). The replay is the real
``adaptive_sweep`` (rounds, tables and resume logic included) writing into a scratch folder.

Per line it prints the grid's period-3 and period-2 edges (lowest and highest gamma of the
class), the adaptive ones, whether they agree within one grid step, and the runs each used;
then the totals against the issue's target: the same edges within one grid step with <= 1/3
of the grid's runs. ``--scan`` replays every coarse step (1 .. all grid steps) and names the
cheapest that meets the target, or says that none does.

    python benchmarks/adaptive_vs_grid.py renders/fig3_stability [--coarse-step 5.0]
        [--resolution 2.5] [--along gamma] [--classes 2 3] [--flicker-seeds 2 3] [--scan]
    python benchmarks/adaptive_vs_grid.py --synthetic /tmp/fig3_synthetic [--scan]
    python benchmarks/adaptive_vs_grid.py renders/fig4_a --other DIR/fig4_a_seed2
    python benchmarks/adaptive_vs_grid.py renders/fig3_stability \
        --adaptive-table renders/fig3_stability_adaptive [--other renders/fig3_stability_seed2]

``--other TABLE`` names the same full grid run with another seed (``scenes/fig4_parameter_study.py
--seed 2``): the report adds that grid's edges, whether the two grids agree within one grid step
(how far an edge moves with the realisation alone), and whether the adaptive edges agree with
it.

``--adaptive-table TABLE`` compares a finished adaptive sweep (a real one, e.g. what
``scenes/paper.py`` ran) with the grid instead of replaying: its edges, its runs and the verdict.

``--synthetic PATH`` first writes a full-grid table at PATH with the classes of the committed
``renders/fig3_stability.png`` as read off the figure (7 f x 15 Gamma; period-3 bands of 1-3
points, period 2 at low Gamma), through ``tg.sweep`` with a fake ``run_batch`` (no simulation),
then replays it. Use it to develop against; the real table is the measurement.
"""

from __future__ import annotations

import argparse
import importlib
import itertools
import math
import os
import sys
import tempfile

from taichi_grains.adaptive import (
    DEFAULT_COARSE_FACTOR,
    STRATEGIES,
    AdaptiveResult,
    adaptive_sweep,
    band_edges,
)
from taichi_grains.sweep import SweepResult

import taichi_grains as tg
from taichi_grains.studies.values import column_value

# The module (tg.sweep, and taichi_grains.sweep as an attribute, are the function).
sweep_module = importlib.import_module("taichi_grains.sweep")

TARGET = 1.0 / 3.0

# Classes of the committed renders/fig3_stability.png (engine revision 4, seed 1), read off the
# figure: {f: {gamma: period}}, period 1 elsewhere.
FIG3_PNG_CLASSES = {
    30.0: {5.0: 2, 7.5: 2},
    40.0: {5.0: 2},
    50.0: {5.0: 2, 7.5: 2, 12.5: 3, 17.5: 2},
    60.0: {5.0: 2, 7.5: 2, 17.5: 3},
    70.0: {22.5: 3, 25.0: 3},
    80.0: {30.0: 3, 32.5: 3},
    90.0: {5.0: 2, 35.0: 3, 37.5: 3, 40.0: 3},
}


def _fake_row(period: int) -> dict:
    nan = math.nan
    row = {"status": 0, "message": "synthetic", "n_frames": 0, "steps": 0, "period": period,
           "passing": str(period) if period > 1 else "", "T_mean": nan, "T_std": nan}
    for n in (1, 2, 3, 4):
        tag = "fd" if n == 1 else f"fd{n}"
        row.update({f"{tag}_centre": nan, f"{tag}_sigma": nan, f"{tag}_height": nan,
                    f"{tag}_snr": nan})
        if n >= 2:
            row[f"{tag}_passed"] = period == n
    row["wall_seconds"] = 0.0
    return row


def write_synthetic(path: str, classes: dict | None = None) -> SweepResult:
    """A full-grid tg.sweep table (7 f x 15 Gamma, no simulation) with ``classes``
    ({f: {gamma: period}}, period 1 elsewhere; default FIG3_PNG_CLASSES)."""
    classes = FIG3_PNG_CLASSES if classes is None else classes

    def fake_run_batch(configs, **_):
        return [{"row": _fake_row(classes[c.frequency].get(c.gamma, 1)), "series": {}}
                for c in configs]

    real = sweep_module.run_batch
    sweep_module.run_batch = fake_run_batch
    try:
        return tg.sweep(tg.SimulationConfig(), out=path, progress=False,
                        frequency=sorted(classes),
                        gamma=[5.0 + 2.5 * k for k in range(15)])
    finally:
        sweep_module.run_batch = real


def _key(value) -> object:
    return round(value, 9) if isinstance(value, float) else value


class TableRunner:
    """A runner that answers every config with the table's row at the same point."""

    def __init__(self, table: SweepResult, along: str, line_keys: list):
        self.along, self.line_keys = along, line_keys
        self.has_seed = "seed" in table.grid
        self.first_seed = table.grid["seed"][0] if self.has_seed else None
        skip = {"index", along, "seed", *line_keys}
        self.rows = {}
        for r in table.rows:
            key = self._key([r[k] for k in line_keys], r[along], r.get("seed"))
            self.rows[key] = {k: v for k, v in r.items() if k not in skip}
        self.calls = 0

    def _key(self, line, x, seed):
        return (tuple(_key(v) for v in line), _key(x), seed if self.has_seed else None)

    def __call__(self, configs, **_):
        self.calls += 1
        out = []
        for c in configs:
            line = [column_value(getattr(c, k)) for k in self.line_keys]
            x = getattr(c, self.along)
            row = self.rows.get(self._key(line, x, c.seed))
            if row is None and self.has_seed:
                row = self.rows.get(self._key(line, x, self.first_seed))
            if row is None:
                raise SystemExit(f"the table has no row at {dict(zip(self.line_keys, line))},"
                                 f" {self.along} = {x!r}: replay needs a complete grid.")
            out.append({"row": dict(row), "series": {}})
        return out


def lattice_of(values) -> tuple[float, float, float]:
    xs = sorted(float(v) for v in values)
    if len(xs) < 2:
        raise SystemExit(f"the along axis has {len(xs)} value(s): nothing to refine.")
    step = min(b - a for a, b in zip(xs, xs[1:]))
    for x in xs:
        k = (x - xs[0]) / step
        if abs(k - round(k)) > 1e-6:
            raise SystemExit(f"the along values {xs} are not evenly spaced: the replay needs a"
                             " grid lo + k * step.")
    if len(xs) != round((xs[-1] - xs[0]) / step) + 1:
        raise SystemExit(f"the along values {xs} skip lattice points of step {step:g}.")
    return xs[0], xs[-1], step


def _grid_edges(table, along, line_keys, line, period):
    xs = sorted(r[along] for r in table.rows
                if [r[k] for k in line_keys] == list(line) and r["status"] == 0
                and r["period"] == period)
    return (xs[0], xs[-1]) if xs else (math.nan, math.nan)


def _agree(a, b, step) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= step * (1 + 1e-9)


def _same_band(a, b, step) -> bool:
    """Both edges of band ``a`` within one grid step of band ``b``'s (no band: both none)."""
    return _agree(a[0], b[0], step) and _agree(a[1], b[1], step)


def replay(table, along, line_keys, coarse_step, resolution, classes, flicker_seeds, periods,
           strategy="continuation", tolerance=None, other=None):
    """Run the adaptive algorithm on the table; returns (per-line report, totals).

    ``other``: a full grid of the same lines and lattice run with another seed. Its edges are
    the yardstick of how far a band edge moves with the realisation alone: the report then
    also says whether the two grids agree within one grid step, and whether the adaptive
    edges agree with the other grid's."""
    lo, hi, _ = lattice_of(table.grid[along])
    runner = TableRunner(table, along, line_keys)
    with tempfile.TemporaryDirectory() as tmp:
        result = adaptive_sweep(
            table.base_config, os.path.join(tmp, "replay"), along=along, lo=lo, hi=hi,
            coarse_step=coarse_step, resolution=resolution, seeds=(table.base_config.seed,),
            flicker_seeds=flicker_seeds, classes=classes, runner=runner, progress=False,
            strategy=strategy, tolerance=tolerance,
            transient=table.options.get("transient"), criterion=table.options.get("criterion"),
            height_stride=table.options.get("height_stride"),
            n_compartments=table.options.get("n_compartments", 50),
            **{k: table.grid[k] for k in line_keys})
    lines, totals = compare(result, table, along, line_keys, periods, other)
    totals["batches"] = runner.calls
    return lines, totals


def compare(result, table, along, line_keys, periods, other=None):
    """Per line, the band edges of an adaptive ``result`` against the full grid ``table``'s
    (and ``other``'s); returns (per-line report, totals), as ``replay``."""
    step = lattice_of(table.grid[along])[2]
    rounds = 1 + max((r["adaptive_round"] for r in result.rows), default=-1)
    lines = []
    combos = list(itertools.product(*[[column_value(v) for v in table.grid[k]]
                                      for k in line_keys])) or [()]
    for line in combos:
        entry = {"line": dict(zip(line_keys, line)), "periods": {}}
        grid_runs = sum(1 for r in table.rows if [r[k] for k in line_keys] == list(line))
        runs = None
        for p in periods:
            if line_keys:
                where = dict(zip(line_keys[1:], line[1:]))
                e = band_edges(result, line_keys[0], period=p, where=where)[line[0]]
            else:
                e = band_edges(result, None, period=p)[None]
            g = _grid_edges(table, along, line_keys, line, p)
            a = (e["lower_edge"], e["upper_edge"])
            entry["periods"][p] = {"grid": g, "adaptive": a, "agree": _same_band(a, g, step)}
            if other is not None:
                g2 = _grid_edges(other, along, line_keys, line, p)
                entry["periods"][p].update(other=g2, grids_agree=_same_band(g, g2, step),
                                           other_agree=_same_band(a, g2, step))
            runs = e["runs"]
        entry["runs"], entry["grid_runs"] = runs, grid_runs
        lines.append(entry)
    totals = {"runs": result.n_runs, "grid_runs": len(table.rows), "rounds": rounds,
              "coarse_step": result.adaptive["coarse_step"],
              "tolerance": result.adaptive["tolerance"],
              "agree": sum(p["agree"] for e in lines for p in e["periods"].values()),
              "edges": sum(len(e["periods"]) for e in lines),
              "flicker_runs": sum(1 for r in result.rows if r["adaptive_role"] == "flicker")}
    if other is not None:
        for name in ("grids_agree", "other_agree"):
            totals[name] = sum(p[name] for e in lines for p in e["periods"].values())
    totals["fraction"] = totals["runs"] / totals["grid_runs"]
    totals["meets"] = totals["agree"] == totals["edges"] and totals["fraction"] <= TARGET + 1e-12
    return lines, totals


def _fmt(pair) -> str:
    a, b = pair
    return "-" if math.isnan(a) else f"{a:g}-{b:g}"


def print_report(lines, totals, strategy, resolution, step):
    print(f"strategy {strategy}, coarse_step = {totals['coarse_step']:g}, tolerance ="
          f" {totals['tolerance']:g}, resolution = {resolution:g} (grid step {step:g}); reported"
          " edges (band_edges lower_edge/upper_edge) compared with the grid's within one grid"
          " step")
    for e in lines:
        label = ", ".join(f"{k} = {v}" for k, v in e["line"].items()) or "(one line)"
        parts = []
        for p, d in e["periods"].items():
            part = (f"p{p} grid {_fmt(d['grid']):>9} adaptive {_fmt(d['adaptive']):>9}"
                    f" {'ok' if d['agree'] else 'DIFFER'}")
            if "other" in d:
                part += (f", other seed {_fmt(d['other']):>9}"
                         f" {'ok' if d['grids_agree'] else 'DIFFER'}")
            parts.append(part)
        print(f"  {label:>18}: " + " | ".join(parts)
              + f" | runs {e['runs']:>3} / {e['grid_runs']}")
    print(f"total: {totals['runs']} adaptive runs ({totals['flicker_runs']} of them flicker"
          f" seeds) vs {totals['grid_runs']} grid runs = {totals['fraction']:.2f} of the grid,"
          f" in {totals['rounds']} rounds; edges agree {totals['agree']}/{totals['edges']}")
    if "grids_agree" in totals:
        print(f"other seed's grid: agrees with this grid on {totals['grids_agree']}/"
              f"{totals['edges']} bands (both edges within one grid step), with the adaptive"
              f" edges on {totals['other_agree']}/{totals['edges']}")
    verdict = "MEETS" if totals["meets"] else "DOES NOT MEET"
    print(f"target (same edges within one grid step, <= 1/3 of the runs): {verdict} it")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("table", nargs="?", help="a finished tg.sweep table (stem or .npz)")
    parser.add_argument("--synthetic", metavar="PATH", default=None,
                        help="write a synthetic Fig.-3-like table at PATH first and replay it")
    parser.add_argument("--along", default="gamma", help="the refined axis (default gamma)")
    parser.add_argument("--resolution", type=float, default=None,
                        help="lattice step (default: the table's grid step)")
    parser.add_argument("--coarse-step", type=float, default=None,
                        help="coarse step (default: the strategy's; continuation/staggered: half"
                             f" the range, bisect: {DEFAULT_COARSE_FACTOR} x resolution)")
    parser.add_argument("--strategy", choices=STRATEGIES, default="continuation",
                        help="refinement strategy (default continuation, adaptive_sweep's)")
    parser.add_argument("--tolerance", type=float, default=None,
                        help="edge tolerance (default: the strategy's; continuation/staggered:"
                             " resolution step, bisect: 0)")
    parser.add_argument("--classes", type=int, nargs="+", default=None,
                        help="periods told apart (default: all)")
    parser.add_argument("--flicker-seeds", type=int, nargs="*", default=[2, 3],
                        help="extra seeds at flickering points (default 2 3; none: off)")
    parser.add_argument("--periods", type=int, nargs="+", default=[3, 2],
                        help="classes whose edges are compared (default 3 2)")
    parser.add_argument("--other", default=None, metavar="TABLE",
                        help="the same full grid run with another seed (e.g. fig4_a_seed2):"
                             " report how far the band edges move with the realisation")
    parser.add_argument("--scan", action="store_true",
                        help="replay every coarse step and name the cheapest meeting the target")
    parser.add_argument("--adaptive-table", default=None, metavar="TABLE",
                        help="a finished tg.adaptive_sweep table over the same lattice (e.g."
                             " renders/fig3_stability_adaptive): compare its edges and runs"
                             " with the grid's instead of replaying")
    args = parser.parse_args(argv)

    if args.synthetic:
        table = write_synthetic(args.synthetic)
        print(f"synthetic table (classes of renders/fig3_stability.png): {table.path}.npz")
    elif args.table:
        table = SweepResult.load(args.table)
    else:
        parser.error("give a TABLE or --synthetic PATH")
    if args.along not in table.grid:
        parser.error(f"--along {args.along!r} is not a grid key of the table"
                     f" ({list(table.grid)})")
    if not table.complete:
        print(f"warning: {table.path} is not complete ({len(table.rows)} of {table.n_points}"
              " points); the replay stops at the first missing point", file=sys.stderr)
    line_keys = [k for k in table.grid if k not in (args.along, "seed")]
    lo, hi, step = lattice_of(table.grid[args.along])
    resolution = args.resolution or step
    classes = tuple(args.classes) if args.classes else None
    flicker = tuple(args.flicker_seeds)
    print(f"{table.path}: {len(table.rows)} runs, lines over {line_keys or '(none)'},"
          f" {args.along} = {lo:g} .. {hi:g} step {step:g}; classes"
          f" {classes or 'all periods'}, flicker seeds {flicker or 'off'}")
    if args.scan:
        n = round((hi - lo) / resolution)
        best = None
        print(f"scan over coarse steps (resolution {resolution:g}):")
        for m in range(1, n + 1):
            _, totals = replay(table, args.along, line_keys, m * resolution, resolution,
                               classes, flicker, args.periods, args.strategy, args.tolerance)
            print(f"  coarse_step {m * resolution:>6g}: {totals['runs']:>4} runs ="
                  f" {totals['fraction']:.2f} of the grid, edges agree"
                  f" {totals['agree']}/{totals['edges']}, {totals['rounds']} rounds"
                  + ("  <- meets the target" if totals["meets"] else ""))
            if totals["meets"] and best is None:
                best = m * resolution
        if best is None:
            print("no coarse step meets the target on this table (same edges within one grid"
                  " step with <= 1/3 of the runs).")
        else:
            print(f"cheapest coarse step meeting the target: {best:g}")
    other = SweepResult.load(args.other) if args.other else None
    if other is not None and other.grid != table.grid:
        parser.error(f"--other {args.other!r}: its grid is not the table's (the same keys and"
                     " values, e.g. the same laws): give the same full grid run with another"
                     " seed")
    if args.adaptive_table:
        result = AdaptiveResult.load(args.adaptive_table)
        keys = [args.along, *line_keys]
        if ([result.along, *result.line_keys] != keys
                or any(list(result.grid[k]) != list(table.grid[k]) for k in keys)):
            parser.error(f"--adaptive-table {args.adaptive_table!r}: its lines and lattice are"
                         " not the table's (the same line keys and values, and the same"
                         f" {args.along} values): give an adaptive sweep over the table's grid")
        lines, totals = compare(result, table, args.along, line_keys, args.periods, other)
        print(f"the finished adaptive sweep {result.path} (not a replay):")
        print_report(lines, totals, result.adaptive["strategy"], resolution, step)
        return 0
    lines, totals = replay(table, args.along, line_keys, args.coarse_step, resolution, classes,
                           flicker, args.periods, args.strategy, args.tolerance, other=other)
    print_report(lines, totals, args.strategy, resolution, step)
    return 0


if __name__ == "__main__":
    sys.exit(main())
