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
from taichi_grains.studies.reduce import reduce_point
from taichi_grains.studies.table_format import TIMING_COLUMNS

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
LONG = BASE.replace(duration=2.0)  # synthetic runs only: long enough to classify period 3


def _synthetic_record(c, transient, criterion) -> dict:
    """What sweep.run_batch would give for a synthetic z_cm(t) (no simulation): a drive-frequency
    oscillation, with an f_d/3 component where Gamma is 20-25 (a period-3 band), reduced by the
    sweep's own reduce_point, so the row follows from the series as a real one does."""
    t = np.arange(c.n_frames) * c.frame_interval
    third = 0.5 if 20.0 <= c.gamma <= 25.0 else 0.0
    zcm = 1e-3 * (np.cos(2 * np.pi * c.frequency * t)
                  + third * np.cos(2 * np.pi * c.frequency / 3 * t))
    tt = np.full(c.n_frames, 0.1 + 0.01 * c.gamma)
    info = {"status": 0, "message": "", "frames": c.n_frames, "steps": 0}
    rec = reduce_point(c, info, zcm, tt, None, None, transient, dict(criterion))
    rec["row"]["wall_seconds"] = 1.0
    return rec


def test_adaptive_sweep_copies_and_keeps_its_rounds(tmp_path):
    calls = []

    def runner(configs, transient=None, criterion=None, **_):
        calls.extend(configs)
        return [_synthetic_record(c, transient, criterion) for c in configs]

    args = dict(lo=10.0, hi=40.0, resolution=2.5, frequency=[50.0, 70.0], progress=False,
                transient=0.1, flicker_seeds=())
    first = tg.adaptive_sweep(LONG, tmp_path / "first", runner=runner, **args)
    n_first = len(calls)
    assert n_first > 6  # the coarse grid and some refinement: more than one round to copy

    def refuse(configs, **_):
        raise AssertionError(f"ran {len(configs)} configs that the first table holds")

    second = tg.adaptive_sweep(LONG, tmp_path / "second", runner=refuse, reuse=tmp_path / "first",
                               **args)
    assert n_first == len(first.rows) == len(second.rows)
    for a, b in zip(first.rows, second.rows):
        assert a["index"] == b["index"] and a["adaptive_role"] == b["adaptive_role"]
        assert a["adaptive_round"] == b["adaptive_round"] and b["wall_seconds"] == 0.0
        np.testing.assert_array_equal(first.series(a["index"])["zcm"],
                                      second.series(b["index"])["zcm"])

    # A row whose columns are not a run's (an older table's) is never copied.
    def short(configs, **_):
        return [{"row": {"status": 0, "period": 1}, "series": {}} for c in configs]

    tg.adaptive_sweep(LONG, tmp_path / "old" / "t", runner=short, **args)
    calls.clear()
    tg.adaptive_sweep(LONG, tmp_path / "third", runner=runner, reuse=tmp_path / "old", **args)
    assert len(calls) == n_first


def test_a_copy_must_follow_from_its_series_and_hold_the_same_config(tmp_path):
    """Rows that today's analysis would not give from their stored series (an older analysis)
    are run again, and so is a point whose series file now holds another config (the source
    was rewritten after the index was built) or is missing (a table kept as its CSV)."""
    from taichi_grains.reuse import reuse_index

    from taichi_grains.studies.table import series_path

    def runner(configs, transient=None, criterion=None, **_):
        return [_synthetic_record(c, transient, criterion) for c in configs]

    args = dict(lo=10.0, hi=40.0, resolution=2.5, frequency=[50.0], progress=False,
                transient=0.1, flicker_seeds=())
    src = tg.adaptive_sweep(LONG, tmp_path / "src", runner=runner, **args)
    options = {"transient": 0.1, "criterion": {"max_period": 4}, "height_stride": None,
               "n_compartments": 50}
    rows = sorted(src.rows, key=lambda r: r["index"])
    configs = {r["index"]: src.config(r["index"]) for r in rows}
    index = reuse_index(tmp_path / "src", options)
    first, second, third = (configs[r["index"]] for r in rows[:3])
    assert index.record(first) is not None  # a faithful copy
    # The stored T~ mean no longer follows from the series (as after an analysis change).
    index._points[first.to_json()][2]["T_mean"] += 1e-9
    assert index.record(first) is None
    # The series file of another point put in place of this one's.
    a, b = series_path(src.path, rows[1]["index"]), series_path(src.path, rows[2]["index"])
    with open(b, "rb") as handle:
        other = handle.read()
    with open(a, "wb") as handle:
        handle.write(other)
    assert index.record(second) is None
    # No series file at all.
    import os

    os.remove(b)
    assert index.record(third) is None
    assert index.copied == 1


def test_a_folder_with_junk_is_searched_around_it(tmp_path):
    from taichi_grains.reuse import reuse_index

    (tmp_path / "dir.csv").mkdir()  # a folder that looks like a table
    np.savez(tmp_path / "trajectory.npz", a=np.zeros(3))  # not a sweep table
    (tmp_path / "broken.npz").write_bytes(b"PK\x03\x04 truncated")
    (tmp_path / "runs[1]").mkdir()  # glob characters in a folder name
    options = {"transient": 0.1, "criterion": {"max_period": 4}, "height_stride": None,
               "n_compartments": 50}
    assert len(reuse_index(tmp_path, options)) == 0
    assert len(reuse_index(tmp_path / "runs[1]", options)) == 0
    with pytest.raises(tg.ConfigError, match=r"reuse=.*broken.*not a readable sweep table"):
        reuse_index(tmp_path / "broken", options)


def test_each_engine_reuses_only_results_of_its_own_revision(tables, monkeypatch, tmp_path):
    """The engines count their revisions apart (taichi_grains/revisions.py): a new sphere
    revision leaves the 2D tables reusable, a new 2D revision does not."""
    from taichi_grains import revisions

    root = tables[0]
    assert BASE.engine_revision == revisions.ENGINE_REVISION
    assert BASE.replace(depth=1.25 * D).engine_revision == (
        f"spheres-{revisions.SPHERE_ENGINE_REVISION}")
    assert BASE.resolved()["engine_revision"] == BASE.engine_revision

    def copied(name):
        table = tg.sweep(BASE, out=tmp_path / name, reuse=[root / "source"], gamma=[10.0],
                         frequency=[50.0], **OPTIONS)
        return [r["wall_seconds"] == 0.0 for r in table.rows]

    monkeypatch.setattr(revisions, "SPHERE_ENGINE_REVISION", revisions.SPHERE_ENGINE_REVISION + 1)
    assert copied("after_a_sphere_revision") == [True]
    monkeypatch.setattr(revisions, "ENGINE_REVISION", revisions.ENGINE_REVISION + 1)
    assert copied("after_a_2d_revision") == [False]


def test_a_sweep_over_depths_records_both_engines_revisions():
    """A grid whose depths put points on both engines records the revision of each, so a new
    revision of either makes its table stale; one engine's grid records its own alone."""
    from taichi_grains import revisions
    from taichi_grains.studies.table import sweep_revision

    sphere = f"spheres-{revisions.SPHERE_ENGINE_REVISION}"
    assert sweep_revision(BASE, {"gamma": [10.0, 20.0]}) == revisions.ENGINE_REVISION
    assert sweep_revision(BASE, {"depth": [1.1 * D, 1.25 * D]}) == sphere
    assert sweep_revision(BASE.replace(depth=D), {"gamma": [10.0]}) == sphere
    assert sweep_revision(BASE, {"depth": [None, 1.25 * D]}) == sorted(
        [revisions.ENGINE_REVISION, sphere], key=str)
