"""benchmarks/compare_tables.py: what moved between two runs of the same tables (no engine)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

import taichi_grains as tg
from taichi_grains import jsonutil
from taichi_grains.studies import table as table_module

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "benchmarks", "compare_tables.py")
BASE = tg.SimulationConfig(n_particles=60, width=40 * 0.8e-3, duration=0.3)
GRID = {"gamma": [10.0, 20.0, 30.0, 40.0]}


def _table(stem, rows):
    """A table with the rows given as (gamma, period, T_mean, kink fronts)."""
    meta = json.loads(jsonutil.dumps(table_module.table_meta(BASE, GRID, {"transient": 0.1})))
    full = [{"index": i, "gamma": g, "status": 0, "message": "", "period": period,
             "T_mean": t, "T_std": 0.1, "kink_fronts": fronts, "wall_seconds": 2.0}
            for i, (g, period, t, fronts) in enumerate(rows)]
    table_module.write_tables(stem, meta, table_module.meta_hash(meta), full)


def test_points_are_matched_by_their_grid_values_and_classes_counted(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir()
    new.mkdir()
    _table(str(old / "t"), [(10.0, 1, 2.0, 0), (20.0, 3, 1.0, 2), (30.0, 3, 0.5, 1),
                            (40.0, 2, 0.25, 0)])
    # Another order, one point missing (an adaptive sweep), one class and one T~ changed.
    _table(str(new / "t"), [(30.0, 3, 0.55, 4), (10.0, 2, 2.0, 0), (20.0, 3, 1.0, 2)])
    sys.path.insert(0, os.path.dirname(SCRIPT))
    try:
        import compare_tables
    finally:
        sys.path.pop(0)
    c = compare_tables.compare(compare_tables.Table(str(old / "t")),
                               compare_tables.Table(str(new / "t")))
    assert c["both"] == 3 and c["kept"] == 2
    np.testing.assert_allclose(sorted(c["ratios"]), [1.0, 1.0, 1.1])
    assert c["fronts"] == [3, 6] and c["seconds"] == [6.0, 6.0]
    out = subprocess.run([sys.executable, SCRIPT, str(old), str(new)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    row = out.stdout.strip().splitlines()[-1]
    assert row.startswith("| t | ") and "| 3 | 2 | 1.000 (1.00–1.09) | 3 → 6 |" in row
