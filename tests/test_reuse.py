"""Reuse across sweep tables (``reuse=``): a copied point equals a run one, bit for bit.

The claim ``taichi_grains.reuse`` rests on is checked here against the engine, not assumed: the
same point run in a batch of another composition (another table, another batch size) gives the
same row and series. Engine sweeps share test_sweep's kernel shape (B = 2, N = 60, 40 d, 0.3 s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import taichi_grains as tg
from taichi_grains.sweep import TIMING_COLUMNS, SweepResult, _reduce_point

D = 0.8e-3
BASE = tg.SimulationConfig(n_particles=60, width=40 * D, duration=0.3)
OPTIONS = {"batch_size": 2, "transient": 0.1, "progress": False}


def _same_physics(a: dict, b: dict) -> bool:
    for k in a:
        if k in TIMING_COLUMNS:
            continue
        x, y = a[k], b[k]
        if not (x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))):
            return False
    return a.keys() == b.keys()


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    """A source table (Gamma 10, 20 at 50 Hz), and the wider grid (Gamma 10, 15, 20 at 50 and
    70 Hz) run once reusing it and once alone."""
    root = tmp_path_factory.mktemp("reuse")
    source = tg.sweep(BASE, out=root / "source", gamma=[10.0, 20.0], frequency=[50.0],
                      **OPTIONS)
    grid = {"frequency": [50.0, 70.0], "gamma": [10.0, 15.0, 20.0]}
    reused = tg.sweep(BASE, out=root / "reused", reuse=[root / "source"], **grid, **OPTIONS)
    alone = tg.sweep(BASE, out=root / "alone", **grid, **OPTIONS)
    return root, source, reused, alone


def test_copied_points_equal_run_points(tables):
    _, source, reused, alone = tables
    assert reused.complete and alone.complete
    copied = [r for r in reused.rows if r["wall_seconds"] == 0.0]
    # Exactly the source's two points (50 Hz, Gamma 10 and 20) were copied; the rest ran.
    assert sorted((r["frequency"], r["gamma"]) for r in copied) == [(50.0, 10.0), (50.0, 20.0)]
    assert all(r["wall_seconds"] > 0 for r in reused.rows if r not in copied)
    # Every row and series equals the table that ran every point itself (other batches).
    for a, b in zip(reused.rows, alone.rows):
        assert a["index"] == b["index"] and _same_physics(a, b), (a, b)
        sa, sb = reused.series(a["index"]), alone.series(b["index"])
        assert sa.keys() == sb.keys()
        for k in sa:
            np.testing.assert_array_equal(sa[k], sb[k])
    # And the copies equal their sources.
    for r in copied:
        src = next(s for s in source.rows if s["gamma"] == r["gamma"])
        assert _same_physics({k: v for k, v in r.items() if k != "index"},
                             {k: v for k, v in src.items() if k != "index"})


def test_a_folder_is_searched_and_other_options_are_not_copied(tables):
    root, *_ = tables
    # A folder: the 'source', 'reused' and 'alone' tables are all candidates.
    again = tg.sweep(BASE, out=root / "sub" / "again", reuse=root, gamma=[10.0, 15.0],
                     frequency=[70.0], **OPTIONS)
    assert [r["wall_seconds"] for r in again.rows] == [0.0, 0.0]
    # Another analysis option changes the rows, so nothing may be copied.
    other = tg.sweep(BASE, out=root / "other", reuse=root, gamma=[10.0], frequency=[70.0],
                     **dict(OPTIONS, transient=0.15))
    assert other.rows[0]["wall_seconds"] > 0
    # Another config (a seed) neither.
    seed = tg.sweep(BASE.replace(seed=2), out=root / "seed2", reuse=root, gamma=[10.0],
                    frequency=[70.0], **OPTIONS)
    assert seed.rows[0]["wall_seconds"] > 0


def test_bad_reuse_paths_are_refused(tmp_path):
    with pytest.raises(tg.ConfigError, match=r"reuse=.*no sweep table .* and no folder"):
        tg.sweep(BASE, out=tmp_path / "x", reuse=tmp_path / "missing", gamma=[10.0],
                 **OPTIONS)
    with pytest.raises(tg.ConfigError, match=r"reuse=.* is not a path"):
        tg.sweep(BASE, out=tmp_path / "x", reuse=[3], gamma=[10.0], **OPTIONS)
    junk = tmp_path / "junk.npz"
    np.savez(junk, a=np.zeros(2))
    with pytest.raises(tg.ConfigError, match="junk.npz"):
        tg.sweep(BASE, out=tmp_path / "x", reuse=junk, gamma=[10.0], **OPTIONS)


# ----------------------------------------------------------------------------- adaptive
def _row(period: int) -> dict:
    """A row with exactly the columns of a real run (a failed empty run's keys), period set."""
    empty = np.zeros(0)
    row = _reduce_point(BASE, {"status": 1, "message": "fake", "frames": 0, "steps": 0},
                        empty, empty, None, None, None, {"max_period": 4})["row"]
    row.update(status=0, period=period, wall_seconds=1.0)
    return row


def _truth(c) -> int:
    return 3 if 20.0 <= c.gamma <= 25.0 else 1


def test_adaptive_sweep_copies_and_keeps_its_rounds(tmp_path):
    calls = []

    def runner(configs, **_):
        calls.extend(configs)
        return [{"row": _row(_truth(c)), "series": {"zcm": np.array([c.gamma])}}
                for c in configs]

    args = dict(lo=10.0, hi=40.0, resolution=2.5, frequency=[50.0, 70.0], progress=False,
                transient=0.1, flicker_seeds=())
    first = tg.adaptive_sweep(BASE, tmp_path / "first", runner=runner, **args)
    n_first = len(calls)

    def refuse(configs, **_):
        raise AssertionError(f"ran {len(configs)} configs that the first table holds")

    second = tg.adaptive_sweep(BASE, tmp_path / "second", runner=refuse, reuse=tmp_path / "first",
                               **args)
    assert n_first == len(first.rows) == len(second.rows)
    for a, b in zip(first.rows, second.rows):
        assert a["index"] == b["index"] and a["adaptive_role"] == b["adaptive_role"]
        assert a["adaptive_round"] == b["adaptive_round"] and b["wall_seconds"] == 0.0
        np.testing.assert_array_equal(first.series(a["index"])["zcm"],
                                      second.series(b["index"])["zcm"])
    # A row whose columns are not a run's (an older table's) is never copied.
    def short(configs, **_):
        return [{"row": {"status": 0, "period": _truth(c)}, "series": {}} for c in configs]

    tg.adaptive_sweep(BASE, tmp_path / "old", runner=short, **args)
    calls.clear()
    tg.adaptive_sweep(BASE, tmp_path / "third", runner=runner, reuse=tmp_path / "old", **args)
    assert len(calls) == n_first
    assert SweepResult.load(tmp_path / "third").complete is False  # adaptive: a part of the grid
