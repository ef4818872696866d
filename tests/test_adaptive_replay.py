"""benchmarks/adaptive_vs_grid.py: the replay's comparison of band edges between two grids.

The tables are written by ``tg.sweep`` with a fake runner (no simulation) and classes set by
hand, so every expected count below is read off the classes, not computed by the script.
"""

import importlib.util
import math
import os

import pytest

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks",
                     "adaptive_vs_grid.py")


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("adaptive_vs_grid", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _moved(classes: dict, f: float, new_band: dict) -> dict:
    """``classes`` with the band of frequency ``f`` replaced by ``new_band``."""
    out = {k: dict(v) for k, v in classes.items()}
    out[f] = new_band
    return out


def _replay(bench, table, other):
    line_keys = [k for k in table.grid if k not in ("gamma", "seed")]
    return bench.replay(table, "gamma", line_keys, None, 2.5, None, (), [3, 2], other=other)


def test_grids_that_differ_in_one_band_disagree_on_exactly_that_band(bench, tmp_path):
    base = bench.FIG3_PNG_CLASSES
    table = bench.write_synthetic(str(tmp_path / "seed1"), base)
    # 70 Hz: period 3 at 22.5-25 in the first grid; the second has it at 30-32.5, two grid
    # steps up (both edges move by 7.5 > one step of 2.5). 80 Hz: 30-32.5 becomes 32.5-35,
    # one step up, which still agrees. Period 2 is the same everywhere.
    moved = _moved(_moved(base, 70.0, {30.0: 3, 32.5: 3}), 80.0, {32.5: 3, 35.0: 3})
    other = bench.write_synthetic(str(tmp_path / "seed2"), moved)
    lines, totals = _replay(bench, table, other)
    assert totals["edges"] == 14  # 7 frequencies x periods 3 and 2
    assert totals["grids_agree"] == 13
    by_f = {e["line"]["frequency"]: e["periods"] for e in lines}
    assert not by_f[70.0][3]["grids_agree"]
    assert by_f[70.0][3]["other"] == (30.0, 32.5)
    assert by_f[80.0][3]["grids_agree"] and by_f[80.0][3]["other"] == (32.5, 35.0)
    assert all(p["grids_agree"] for f, ps in by_f.items() for n, p in ps.items()
               if (f, n) != (70.0, 3))


def test_a_band_the_other_grid_lacks_is_a_disagreement(bench, tmp_path):
    base = bench.FIG3_PNG_CLASSES
    table = bench.write_synthetic(str(tmp_path / "seed1"), base)
    # 60 Hz: the one-point period-3 band at 17.5 is absent from the second grid.
    other = bench.write_synthetic(str(tmp_path / "seed2"),
                                  _moved(base, 60.0, {5.0: 2, 7.5: 2}))
    lines, totals = _replay(bench, table, other)
    by_f = {e["line"]["frequency"]: e["periods"] for e in lines}
    assert all(math.isnan(v) for v in by_f[60.0][3]["other"])  # no band
    assert not by_f[60.0][3]["grids_agree"] and by_f[60.0][2]["grids_agree"]
    assert totals["grids_agree"] == 13
    # The same grid as its own "other" agrees everywhere, and then with the adaptive edges
    # exactly where the adaptive edges agree with the table.
    _, same = _replay(bench, table, table)
    assert same["grids_agree"] == same["edges"] == 14
    assert same["other_agree"] == same["agree"]


def _adaptive_table(bench, grid_table, stem):
    """A finished adaptive sweep on disk, run with ``grid_table``'s classes as its runner."""
    from taichi_grains.adaptive import adaptive_sweep

    runner = bench.TableRunner(grid_table, "gamma", ["frequency"])
    return adaptive_sweep(grid_table.base_config, str(stem), lo=5.0, hi=40.0, resolution=2.5,
                          seeds=(grid_table.base_config.seed,), flicker_seeds=(),
                          runner=runner, progress=False, strategy="staggered",
                          frequency=grid_table.grid["frequency"])


def test_a_finished_adaptive_table_is_compared_with_the_grid_without_a_replay(
        bench, tmp_path, capsys):
    base = bench.FIG3_PNG_CLASSES
    grid = bench.write_synthetic(str(tmp_path / "grid"), base)
    result = _adaptive_table(bench, grid, tmp_path / "adaptive")
    assert bench.main([grid.path, "--adaptive-table", result.path]) == 0
    out = capsys.readouterr().out
    assert "(not a replay)" in out and "strategy staggered" in out
    assert f"total: {result.n_runs} adaptive runs" in out and "edges agree 14/14" in out
    assert ("MEETS it" in out) == (result.n_runs <= 35)  # 1/3 of the 105 lattice points
    # The same table against a grid whose 70 Hz band sits two steps higher (30-32.5 instead
    # of 22.5-25): exactly that band disagrees.
    moved = bench.write_synthetic(str(tmp_path / "moved"),
                                  _moved(base, 70.0, {30.0: 3, 32.5: 3}))
    assert bench.main([moved.path, "--adaptive-table", result.path]) == 0
    out = capsys.readouterr().out
    assert "edges agree 13/14" in out and "DOES NOT MEET" in out
    line70 = next(line for line in out.splitlines() if "frequency = 70.0" in line)
    p3 = line70.split("|")[0]
    assert "grid   30-32.5" in p3 and "adaptive   22.5-25" in p3 and "DIFFER" in p3


def test_an_adaptive_table_over_another_lattice_is_refused(bench, tmp_path):
    base = bench.FIG3_PNG_CLASSES
    grid = bench.write_synthetic(str(tmp_path / "grid"), base)
    result = _adaptive_table(bench, grid, tmp_path / "adaptive")
    from taichi_grains.adaptive import adaptive_sweep

    narrow = adaptive_sweep(grid.base_config, str(tmp_path / "narrow"), lo=5.0, hi=20.0,
                            resolution=2.5, seeds=(grid.base_config.seed,), flicker_seeds=(),
                            runner=bench.TableRunner(grid, "gamma", ["frequency"]),
                            progress=False, frequency=grid.grid["frequency"])
    assert bench.main([grid.path, "--adaptive-table", result.path]) == 0
    with pytest.raises(SystemExit):
        bench.main([grid.path, "--adaptive-table", narrow.path])
