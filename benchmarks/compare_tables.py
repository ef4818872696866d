"""What moved between two runs of the same sweep tables (e.g. two engine revisions).

For each table name found in both folders (a full-grid ``tg.sweep`` table or an
``tg.adaptive_sweep`` one), the points both ran are matched by their grid values (not by row
index: adaptive sweeps run different points), and it prints, per table:

* the points both ran, and how many keep their period class (``period``, the steady period of
  the c.m. height; 0 = no period found);
* T~ (``T_mean``, the steady rescaled temperature) new over old: median and 5-95 % range;
* the wet and dry kink fronts (``kink_fronts`` summed over the matched points), old and new;
* the engine revision each table records, and the sum of ``wall_seconds`` of the matched
  points (time per run: only comparable when both ran on a quiet machine).

    python benchmarks/compare_tables.py OLD_DIR NEW_DIR [--tables fig3_stability_adaptive ...]

With no ``--tables``, every ``*.csv`` table in OLD_DIR that NEW_DIR also holds. Prints a
Markdown table (for docs/ and CHANGELOG.md); reads only, runs nothing.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

from taichi_grains.studies.table import read_table


class Table:
    """One sweep or adaptive table (they share the format of taichi_grains/studies/table.py)."""

    def __init__(self, stem: str):
        self.meta, self.rows = read_table(stem)
        self.grid = [name for name, _ in self.meta["grid"]]
        self.revision = self.meta.get("engine_revision", "?")


def point_key(table: Table, row) -> tuple:
    """The grid values of ``row``: what identifies a point across two runs."""
    return tuple(str(row[name]) for name in sorted(table.grid))


def finished_rows(table: Table) -> dict:
    """Rows that ran to the end (status 0), keyed by their grid values."""
    return {point_key(table, r): r for r in table.rows if r.get("status") == 0}


def compare(old, new) -> dict:
    """The numbers of one table pair (see the module docstring)."""
    a, b = finished_rows(old), finished_rows(new)
    both = sorted(set(a) & set(b))
    kept = sum(int(a[k]["period"]) == int(b[k]["period"]) for k in both)
    ratios = np.array([b[k]["T_mean"] / a[k]["T_mean"] for k in both
                       if math.isfinite(a[k]["T_mean"]) and math.isfinite(b[k]["T_mean"])
                       and a[k]["T_mean"] > 0])
    fronts = [sum(int(t[k].get("kink_fronts") or 0) for k in both) for t in (a, b)]
    seconds = [sum(float(t[k].get("wall_seconds") or 0.0) for k in both) for t in (a, b)]
    return {"both": len(both), "kept": kept, "ratios": ratios, "fronts": fronts,
            "seconds": seconds}


def markdown_row(name: str, old, new, c: dict) -> str:
    r = c["ratios"]
    t = (f"{np.median(r):.3f} ({np.percentile(r, 5):.2f}–{np.percentile(r, 95):.2f})"
         if r.size else "–")
    return (f"| {name} | {old.revision} → {new.revision} | {c['both']} | {c['kept']} | {t} | "
            f"{c['fronts'][0]} → {c['fronts'][1]} | {c['seconds'][0]:.0f} → "
            f"{c['seconds'][1]:.0f} |")


def table_names(old_dir: str, new_dir: str) -> list[str]:
    return sorted(name[:-4] for name in os.listdir(old_dir)
                  if name.endswith(".csv") and os.path.isfile(os.path.join(new_dir, name)))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("old_dir")
    p.add_argument("new_dir")
    p.add_argument("--tables", nargs="+", default=None, help="table names (no suffix)")
    args = p.parse_args(argv)
    names = args.tables or table_names(args.old_dir, args.new_dir)
    if not names:
        print(f"no table of {args.old_dir} is also in {args.new_dir}", file=sys.stderr)
        return 2
    print("| table | engine revision | points both ran | period class kept | T~ new/old: "
          "median (5–95 %) | kink fronts | wall s of those points |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        old = Table(os.path.join(args.old_dir, name))
        new = Table(os.path.join(args.new_dir, name))
        print(markdown_row(name, old, new, compare(old, new)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
