"""Adaptive sweeps: band edges found by bisection, run counts, flicker seeds, resume, errors.

Every test but the last injects a fake runner (the class of each point is a known function, so
edges and run counts are exact); the last runs one tiny real batch of two systems through the
default runner (``sweep.run_batch``), the kernel shape of tests/test_sweep.py.
"""

from __future__ import annotations

import concurrent.futures
import importlib
import math

import filelock
import numpy as np
import pytest
from taichi_grains.adaptive import AdaptiveResult, band_edges, grid_runs, plan_rounds
from taichi_grains.sweep import SWEEP_KIND, SweepResult

import taichi_grains as tg

sweep_module = importlib.import_module("taichi_grains.sweep")

D = 0.8e-3
# The configs are only built and validated, never simulated (the fake runner answers).
BASE = tg.SimulationConfig(n_particles=60, width=40 * D, duration=0.3)
RANGE = {"lo": 5.0, "hi": 40.0, "resolution": 2.5, "transient": 0.1}
GAMMAS = [5.0 + 2.5 * k for k in range(15)]


def bands_truth(frequency, gamma, seed):
    """Period 3 for 17.5 <= Gamma <= 25 at 70 Hz, none at 30 Hz, two bands at 50 Hz."""
    if frequency == 70.0 and 17.5 <= gamma <= 25.0:
        return 3
    if frequency == 50.0 and (10.0 <= gamma <= 15.0 or 30.0 <= gamma <= 35.0):
        return 3
    return 1


class FakeRunner:
    """Answers ``run_batch``'s contract from ``truth(frequency, gamma, seed) -> period``; logs
    every run and can raise at its ``fail_at``-th batch (1-based) to stand for a kill."""

    def __init__(self, truth=bands_truth, fail_at=None):
        self.truth, self.fail_at = truth, fail_at
        self.batches: list[list[tuple]] = []

    def __call__(self, configs, **options):
        assert set(options) == {"transient", "criterion", "height_stride", "n_compartments"}
        configs = [c if isinstance(c, tg.SimulationConfig) else tg.SimulationConfig.from_dict(c)
                   for c in configs]
        if self.fail_at is not None and len(self.batches) + 1 == self.fail_at:
            raise RuntimeError("killed")
        keys = [(c.frequency, c.gamma, c.seed) for c in configs]
        self.batches.append(keys)
        records = []
        for c in configs:
            period = self.truth(c.frequency, c.gamma, c.seed)
            row = {"status": 0, "message": "", "period": period,
                   "T_mean": math.nan if period == 3 else 0.1 * c.gamma,
                   "fd3_snr": 20.0 if period == 3 else 1.0, "fd3_passed": period == 3}
            records.append({"row": row, "series": {"zcm": np.full(4, c.gamma)}})
        return records

    @property
    def runs(self) -> list[tuple]:
        return [k for batch in self.batches for k in batch]


def _run(out, runner, **kw):
    args = dict(RANGE, frequency=[30.0, 50.0, 70.0], coarse_step=10.0, batch_size=4,
                progress=False, runner=runner, strategy="bisect")
    args.update(kw)
    return tg.adaptive_sweep(BASE, out, **args)


def _gammas(result, frequency):
    return sorted({r["gamma"] for r in result.rows if r["frequency"] == frequency})


def test_band_edges_and_run_count(tmp_path):
    runner = FakeRunner()
    result = _run(tmp_path / "a", runner)
    edges = band_edges(result, "frequency", period=3)
    # Deterministic classes: the edges are exact (the truth within +-0 of the lattice).
    assert edges[70.0]["lower"] == 17.5 and edges[70.0]["upper"] == 25.0
    assert edges[70.0]["bands"] == [(17.5, 25.0)]
    assert (edges[70.0]["lower_below"], edges[70.0]["upper_above"]) == (15.0, 27.5)
    assert edges[70.0]["resolution"] == 2.5
    assert edges[50.0]["bands"] == [(10.0, 15.0), (30.0, 35.0)]
    assert math.isnan(edges[30.0]["lower"]) and edges[30.0]["bands"] == []
    # Coarse points k = 0, 4, 8, 12, 14 (5, 15, 25, 35, 40); each edge inside a coarse interval
    # of 4 lattice steps costs 2 bisections, the one in the last interval (2 steps) 1.
    assert _gammas(result, 30.0) == [5.0, 15.0, 25.0, 35.0, 40.0]
    assert _gammas(result, 70.0) == [5.0, 15.0, 17.5, 20.0, 25.0, 27.5, 30.0, 35.0, 40.0]
    assert _gammas(result, 50.0) == [5.0, 7.5, 10.0, 15.0, 17.5, 20.0, 25.0, 27.5, 30.0, 35.0,
                                     37.5, 40.0]
    assert {f: e["runs"] for f, e in edges.items()} == {30.0: 5, 50.0: 12, 70.0: 9}
    assert result.n_runs == 26 and grid_runs(result) == 45
    # No point ran twice; no flicker seed ran (no point flickers); three rounds.
    assert len(runner.runs) == len(set(runner.runs)) == 26
    assert {seed for _, _, seed in runner.runs} == {1}
    assert sorted({r["adaptive_round"] for r in result.rows}) == [0, 1, 2]
    # Round 0 is the 15 coarse points of all lines together: batches of 4, 4, 4, 3.
    assert [len(b) for b in runner.batches[:4]] == [4, 4, 4, 3]
    assert result.complete and result.pending == []


def test_odd_coarse_intervals_bisect_at_the_lower_middle(tmp_path):
    # coarse_step 7.5 = 3 lattice steps: coarse 5, 12.5, 20, 27.5, 35, 40 (1, 1, 3, 1, 1, 1).
    # (12.5, 20) -> 15 (k = (3 + 6) // 2 = 4) -> 1, then 17.5 -> 3; (20, 27.5) -> 22.5 -> 3,
    # then 25 -> 3: 6 + 4 runs over three rounds.
    runner = FakeRunner()
    result = _run(tmp_path / "odd", runner, frequency=[70.0], coarse_step=7.5)
    assert [sorted(g for _, g, _ in b) for b in runner.batches] == [
        [5.0, 12.5, 20.0], [27.5, 35.0, 40.0], [15.0, 22.5], [17.5, 25.0]]  # 6 at <= 4: 3 + 3
    assert band_edges(result, "frequency")[70.0]["bands"] == [(17.5, 25.0)]
    assert result.n_runs == 10


def test_table_is_a_sweep_table_on_the_full_lattice(tmp_path):
    result = _run(tmp_path / "t", FakeRunner())
    with np.load(str(tmp_path / "t.npz")) as data:
        assert str(data["kind"]) == SWEEP_KIND
    table = SweepResult.load(tmp_path / "t.csv")
    assert table.rows == result.rows and not table.complete  # a partial full-lattice grid
    assert table.grid["gamma"] == GAMMAS and table.grid["seed"] == [1, 2, 3]
    assert list(table.grid) == ["frequency", "gamma", "seed"]
    for r in result.rows:
        assert r["gamma"] in GAMMAS  # every point on the lattice lo + k * resolution
        assert result.config(r["index"]) == BASE.replace(frequency=r["frequency"],
                                                         gamma=r["gamma"], seed=r["seed"])
        np.testing.assert_array_equal(result.series(r["index"])["zcm"], np.full(4, r["gamma"]))
        assert r["adaptive_role"] in ("coarse", "refine")
    assert (tmp_path / "t.csv").read_text().startswith(f"# taichi_grains sweep, kind {SWEEP_KIND}")
    assert AdaptiveResult.load(tmp_path / "t").rows == result.rows


def _flicker_truth(frequency, gamma, seed):
    # 70 Hz, the band 17.5-25 with three flickers: Gamma = 20 is period 1 for seed 1 only (the
    # band wins 2:1), Gamma = 35 period 3 for seeds 1 and 3 (it stays, 2:1), Gamma = 10 period 3
    # for seed 1 only (period 1 wins 2:1).
    if frequency != 70.0:
        return 1
    if gamma == 20.0:
        return 1 if seed == 1 else 3
    if gamma == 35.0:
        return 3 if seed in (1, 3) else 1
    if gamma == 10.0:
        return 3 if seed == 1 else 1
    return 3 if 17.5 <= gamma <= 25.0 else 1


def test_flickering_points_get_extra_seeds_and_the_majority_wins(tmp_path):
    runner = FakeRunner(_flicker_truth)
    result = _run(tmp_path / "f", runner, frequency=[70.0], coarse_step=2.5)
    points = {p["gamma"]: p for p in result.points()}
    # Isolated for seed 1 at the finest resolution (both neighbours differ): 10, 17.5 (seed 1
    # sees 15 -> 1, 17.5 -> 3, 20 -> 1), 20 and 35.
    flickered = sorted(g for g, p in points.items() if p["flicker"])
    assert flickered == [10.0, 17.5, 20.0, 35.0]
    assert points[17.5]["seed_classes"] == {1: 3, 2: 3, 3: 3}
    assert points[20.0]["seed_classes"] == {1: 1, 2: 3, 3: 3} and points[20.0]["class"] == 3
    assert points[10.0]["seed_classes"] == {1: 3, 2: 1, 3: 1} and points[10.0]["class"] == 1
    assert points[35.0]["seed_classes"] == {1: 3, 2: 1, 3: 3} and points[35.0]["class"] == 3
    assert points[25.0]["seed_classes"] == {1: 3}
    edges = band_edges(result, "frequency")[70.0]
    assert edges["bands"] == [(17.5, 25.0), (35.0, 35.0)]
    assert result.n_runs == 15 + 4 * 2 == len(set(runner.runs)) == len(runner.runs)
    assert {r["adaptive_role"] for r in result.rows if r["seed"] != 1} == {"flicker"}


def test_non_monotone_bracket_gets_extra_seeds(tmp_path):
    # Coarse 5 (p1) and 15 (p3); the bisection finds 10 -> p2, 7.5 -> p1, 12.5 -> p1: the
    # sequence 1 1 2 1 3 inside one coarse interval is not monotone, so every point at a class
    # change there (7.5, 10, 12.5, 15) gets the flicker seeds. They say 10 is period 1.
    def truth(frequency, gamma, seed):
        if gamma == 10.0:
            return 2 if seed == 1 else 1
        return 3 if gamma >= 15.0 else 1

    runner = FakeRunner(truth)
    result = _run(tmp_path / "m", runner, frequency=[70.0], lo=5.0, hi=25.0, coarse_step=10.0)
    points = {p["gamma"]: p for p in result.points()}
    assert sorted(g for g, p in points.items() if p["flicker"]) == [7.5, 10.0, 12.5, 15.0]
    assert points[10.0]["class"] == 1
    assert band_edges(result, "frequency")[70.0]["lower"] == 15.0
    assert math.isnan(band_edges(result, "frequency", period=2)[70.0]["lower"])
    assert result.n_runs == 3 + 3 + 4 * 2 == len(set(runner.runs)) == len(runner.runs)


def test_without_flicker_seeds_the_primary_class_stands(tmp_path):
    result = _run(tmp_path / "n", FakeRunner(_flicker_truth), frequency=[70.0],
                  coarse_step=2.5, flicker_seeds=())
    assert result.n_runs == 15
    assert band_edges(result, "frequency")[70.0]["bands"] == [(10.0, 10.0), (17.5, 17.5),
                                                            (22.5, 25.0), (35.0, 35.0)]


@pytest.mark.parametrize("fail_at", [1, 3, 5, 6, 8])
def test_resume_after_interruption_runs_every_point_once(tmp_path, fail_at):
    reference = _run(tmp_path / "ref", FakeRunner())
    first = FakeRunner(fail_at=fail_at)
    out = tmp_path / "killed"
    with pytest.raises(RuntimeError, match="killed"):
        _run(out, first)
    partial = AdaptiveResult.load(out)
    assert len(partial.rows) == len(first.runs) and not partial.complete
    assert len(partial.pending) > 0
    second = FakeRunner()
    resumed = _run(out, second)
    # The rows finished before the interruption stay as they were; nothing ran twice.
    assert all(r in resumed.rows for r in partial.rows)
    assert not set(first.runs) & set(second.runs)
    assert len(first.runs) + len(second.runs) == reference.n_runs
    # Same final table as the uninterrupted sweep (rounds and roles included).
    assert resumed.rows == reference.rows
    # A finished sweep resumes without running anything.
    third = FakeRunner()
    assert _run(out, third).rows == reference.rows and third.runs == []


def test_interrupted_inside_a_refinement_round_resumes_that_round(tmp_path):
    # Batches 1-4 are round 0 (15 points: 4, 4, 4, 3); round 1's 6 points are batches 5-6
    # (3 + 3), so the failure at batch 6 leaves 15 + 3 rows.
    first = FakeRunner(fail_at=6)
    with pytest.raises(RuntimeError):
        _run(tmp_path / "r", first)
    partial = AdaptiveResult.load(tmp_path / "r")
    assert len(partial.rows) == 18
    rounds, done = plan_rounds(partial._plan, partial._finished())
    assert not done and len(rounds) == 2  # round 1 is the one with missing runs
    assert len(partial.pending) == 3
    second = FakeRunner()
    result = _run(tmp_path / "r", second)
    # It first finishes round 1 (the 3 runs left), then runs round 2 (5 runs: 3 + 2).
    assert [len(b) for b in second.batches] == [3, 3, 2]
    assert {r["adaptive_round"] for r in result.rows
            if (r["frequency"], r["gamma"], r["seed"]) in second.runs[:3]} == {1}


def test_executor_gives_the_same_table(tmp_path):
    reference = _run(tmp_path / "ref", FakeRunner())
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        result = _run(tmp_path / "pool", FakeRunner(), executor=pool)
    assert result.rows == reference.rows


def test_progress_callable_counts_runs(tmp_path):
    calls = []
    result = _run(tmp_path / "p", FakeRunner(), progress=lambda *a: calls.append(a))
    assert calls[-1][0] == calls[-1][1] == result.n_runs
    totals = [c[1] for c in calls]
    assert totals == sorted(totals) and totals[0] == 15


def test_classes_lump_other_periods(tmp_path):
    # Period 4 at 30-40 is not told apart from period 1 with classes=(3,): no bisection there.
    def truth(frequency, gamma, seed):
        return 4 if gamma >= 30.0 else bands_truth(70.0, gamma, seed)

    all_classes = _run(tmp_path / "all", FakeRunner(truth), frequency=[70.0])
    lumped = _run(tmp_path / "lumped", FakeRunner(truth), frequency=[70.0], classes=(3,))
    assert band_edges(lumped, "frequency")[70.0]["bands"] == [(17.5, 25.0)]
    assert lumped.n_runs == 9 and all_classes.n_runs == 11
    with pytest.raises(tg.ConfigError, match=r"period=2.*classes=\(3,\).*give one of \[3\]"):
        band_edges(lumped, "frequency", period=2)


def test_lock_is_held_and_released(tmp_path):
    out = tmp_path / "busy"
    with filelock.FileLock(str(out) + ".lock", timeout=0):
        with pytest.raises(tg.ConfigError, match=r"another sweep is running into .*busy\.npz"):
            _run(out, FakeRunner())
    assert not (tmp_path / "busy.npz").exists()
    _run(out, FakeRunner())
    with filelock.FileLock(str(out) + ".lock", timeout=0):
        pass


def test_wrong_files_and_other_sweeps_are_refused(tmp_path, monkeypatch):
    text = tmp_path / "text.npz"
    text.write_text("not a table")
    with pytest.raises(tg.ConfigError, match=r"cannot resume: .*text\.npz is not an \.npz"):
        _run(tmp_path / "text", FakeRunner())
    # A full-grid tg.sweep table (written here with a fake run_batch) is not resumed, and
    # tg.sweep does not resume an adaptive table.
    fake = FakeRunner()
    monkeypatch.setattr(sweep_module, "run_batch", fake)
    full = tg.sweep(BASE, out=tmp_path / "full", progress=False, transient=0.1,
                    frequency=[70.0], gamma=[5.0, 10.0])
    assert len(full.rows) == 2
    with pytest.raises(tg.ConfigError, match=r"full-grid tg\.sweep table.*another out path"):
        _run(tmp_path / "full", FakeRunner())
    with pytest.raises(tg.ConfigError, match=r"not an adaptive sweep's.*SweepResult\.load"):
        AdaptiveResult.load(tmp_path / "full")
    adaptive = _run(tmp_path / "ad", FakeRunner(), frequency=[70.0])
    with pytest.raises(tg.ConfigError, match=r"already holds a different sweep.*option adaptive"):
        tg.sweep(BASE, out=adaptive.path, progress=False, transient=0.1, frequency=[70.0],
                 gamma=GAMMAS, seed=[1, 2, 3])
    # Changed refinement options are refused too (the finished points were chosen by others).
    with pytest.raises(tg.ConfigError, match=r"already holds a different sweep.*option adaptive"
                                             r".*'coarse_step': 10\.0.*'coarse_step': 5\.0"):
        _run(adaptive.path, FakeRunner(), frequency=[70.0], coarse_step=5.0)
    with pytest.raises(tg.ConfigError, match=r"band_edges\(result=SweepResult\)"):
        band_edges(full, "frequency")


@pytest.mark.parametrize("changes, pattern", [
    ({"lo": 40.0, "hi": 5.0}, r"lo=40\.0, hi=5\.0\) is invalid: lo must be below hi.*swap"),
    ({"lo": 5.0, "hi": 5.0}, r"lo=5\.0, hi=5\.0\) is invalid: lo must be below hi"),
    ({"resolution": 0.0}, r"resolution=0\.0\) is invalid: it must be > 0.*resolution=2\.5"),
    ({"resolution": -2.5}, r"resolution=-2\.5\) is invalid: it must be > 0"),
    ({"resolution": math.nan}, r"resolution=nan\) is invalid: it must be a finite number"),
    ({"coarse_step": 6.0}, r"coarse_step=6\.0\) is invalid: it must be a positive whole"
                           r" multiple of resolution = 2\.5.*use e\.g\. coarse_step=5 or 7\.5"),
    ({"coarse_step": 0.0}, r"coarse_step=0\.0\) is invalid: it must be a positive whole"),
    ({"hi": 41.0}, r"hi=41\.0\) is invalid: hi - lo = 36 must be a whole number of resolution"
                   r" = 2\.5 steps.*use hi = 40 or 42\.5"),
    ({"frequnecy": [70.0]}, r"unknown key frequnecy=\[70\.0\].*SimulationConfig field.*"
                            r"'frequency'"),
    ({"gamma": [10.0]}, r"gamma=\.\.\. as a line key and along='gamma'.*remove gamma"),
    ({"seed": [1, 2]}, r"seed=\.\.\. as a line key.*seeds=\(\.\.\.\).*remove seed"),
    ({"along": "colour"}, r"along='colour'\) is invalid: it must be a numeric SimulationConfig"
                          r" field.*along='gamma'"),
    ({"seeds": ()}, r"seeds=\(\)\) is invalid: it needs at least one seed.*seeds=\(1,\)"),
    ({"seeds": (1, -1)}, r"seeds=\(1, -1\)\) is invalid: every seed must be an integer >= 0"),
    ({"flicker_seeds": (1, 2)}, r"flicker_seeds=\(1, 2\)\) is invalid: seed\(s\) \[1\] are"
                                r" already in seeds = \(1,\).*not in seeds"),
    ({"classes": ()}, r"classes=\(\)\) is invalid: it must be None.*classes=\(2, 3\)"),
    ({"batch_size": 0}, r"batch_size=0\) is invalid: it must be an integer >= 1"),
    ({"runner": 3}, r"runner=3\) is invalid: it must be a callable"),
    ({"frequency": [70.0, 70.0]}, r"frequency has repeated values"),
])
def test_bad_arguments_name_parameter_value_rule_and_fix(tmp_path, changes, pattern):
    runner, changes = FakeRunner(), dict(changes)
    with pytest.raises(tg.ConfigError, match=pattern):
        _run(tmp_path / "bad", changes.pop("runner", runner), **changes)
    assert runner.runs == [] and not list(tmp_path.iterdir())


def test_band_edges_needs_the_other_line_keys_fixed(tmp_path):
    result = _run(tmp_path / "two", FakeRunner(), frequency=[50.0, 70.0], n_particles=[50, 60])
    with pytest.raises(tg.ConfigError, match=r"line_key=None\) is ambiguous.*\['frequency',"
                                             r" 'n_particles'\]"):
        band_edges(result)
    with pytest.raises(tg.ConfigError, match=r"where=\{\}\) is invalid.*missing \['n_particles'\]"):
        band_edges(result, "frequency")
    edges = band_edges(result, "frequency", where={"n_particles": 60})
    assert edges[70.0]["bands"] == [(17.5, 25.0)] and edges[50.0]["lower"] == 10.0
    assert result.line_keys == ["frequency", "n_particles"]


def test_one_tiny_real_batch_through_run_batch(tmp_path):
    """The default runner: two real 0.3 s systems (N = 60) in one batch, both lattice points
    coarse, no refinement possible (they are one step apart)."""
    result = tg.adaptive_sweep(BASE, tmp_path / "real", lo=10.0, hi=20.0, resolution=10.0,
                               coarse_step=10.0, flicker_seeds=(), frequency=[50.0],
                               batch_size=2, transient=0.1, progress=False)
    assert result.complete and result.n_runs == 2
    assert [r["gamma"] for r in result.rows] == [10.0, 20.0]
    for r in result.rows:
        assert r["status"] == 0 and r["period"] >= 1 and "fd3_snr" in r
    index = result.rows[0]["index"]
    assert result.series(index)["zcm"].shape == (result.config(index).n_frames,)


# ----------------------------------------------------------------------------- continuation
FREQS = [30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0]


def _table_truth(table):
    """A truth function from ``{frequency: {gamma: period}}`` (period 1 elsewhere)."""
    return lambda frequency, gamma, seed: table.get(frequency, {}).get(gamma, 1)


def _edges_of(table, frequency, period):
    """The grid's lowest and highest Gamma of ``period`` on a line (NaN, NaN if none)."""
    gs = sorted(g for g, p in table.get(frequency, {}).items() if p == period)
    return (gs[0], gs[-1]) if gs else (math.nan, math.nan)


def _continued(out, truth, **kw):
    runner = FakeRunner(truth)
    args = dict(RANGE, frequency=FREQS, batch_size=4, progress=False, runner=runner,
                flicker_seeds=())
    args.update(kw)
    return tg.adaptive_sweep(BASE, out, **args), runner


def _assert_edges_within_one_step(result, table, periods=(2, 3)):
    for period in periods:
        edges = band_edges(result, "frequency", period=period)
        for f in FREQS:
            lower, upper = _edges_of(table, f, period)
            e = edges[f]
            for want, got in ((lower, e["lower_edge"]), (upper, e["upper_edge"])):
                if math.isnan(want):
                    assert math.isnan(got), (f, period, e)
                else:
                    assert abs(got - want) <= 2.5, (f, period, want, got)


# Classes of the committed full-grid Fig. 3 (stated model), read off renders/fig3_stability:
# one-point period-3 bands at 50 and 60 Hz, an isolated period-2 point at 50 Hz / 17.5.
FIG3_LIKE = {30.0: {5.0: 2, 7.5: 2}, 40.0: {5.0: 2},
             50.0: {5.0: 2, 7.5: 2, 12.5: 3, 17.5: 2}, 60.0: {5.0: 2, 7.5: 2, 17.5: 3},
             70.0: {22.5: 3, 25.0: 3}, 80.0: {30.0: 3, 32.5: 3},
             90.0: {5.0: 2, 35.0: 3, 37.5: 3, 40.0: 3}}


def _class_changes(table, frequency) -> int:
    """True class changes between neighbouring lattice points of a line (E)."""
    classes = [table.get(frequency, {}).get(g, 1) for g in GAMMAS]
    return sum(a != b for a, b in zip(classes, classes[1:]))


def _hint_window_points(table, frequency, shift=4) -> set:
    """Lattice points (k) where a hint can fall on a line: a prediction of class c is built
    from a neighbouring line's band of c (a run of its finished points of c, so inside the
    extent [min, max] of that line's true points of c), shifted by at most ``shift`` lattice
    steps per edge (_max_shift: half the coarse interval of 7 steps, rounded up) or
    interpolated between two such bands; background class 1 (the table's majority)."""
    i = FREQS.index(frequency)
    out = set()
    for near in FREQS[max(i - 1, 0):i] + FREQS[i + 1:i + 2]:
        for c in set(table.get(near, {}).values()) - {1}:
            ks = [k for k, g in enumerate(GAMMAS) if table[near].get(g, 1) == c]
            out.update(range(max(min(ks) - shift, 0), min(max(ks) + shift, 14) + 1))
    return out


def _assert_within_the_design_bound(result, runner, table, coarse):
    """Run counts that follow from the rules (not measured ones):

    * coarse: ``coarse`` runs (continuation: k = 0, 7, 14 on each of the 7 lines);
    * refine: at most 2 per true class change E of the line. With deterministic classes every
      bracket of two finished points of different classes holds a true change; charge each
      bisection to the lowest change inside its bracket. The brackets holding a given change
      are nested (points are only added), the first one spans at most a coarse interval of 7
      steps, and only brackets wider than 2 * w + 1 = 3 steps are split, each split leaving
      at most ceil(7 / 2) = 4 steps, then 2: at most 2 splits are charged to each change;
    * hint / end: every hint lies in a window of ``_hint_window_points`` (a loose bound),
      every "end" is the upper end of a line without it in the coarse grid;
    * nothing runs twice.
    """
    roles = {}
    for r in result.rows:
        roles.setdefault(r["adaptive_role"], []).append(r)
    assert len(roles.get("coarse", [])) == coarse
    for f in FREQS:
        refine = [r for r in roles.get("refine", []) if r["frequency"] == f]
        assert len(refine) <= 2 * _class_changes(table, f), (f, refine)
        window = _hint_window_points(table, f)
        for r in roles.get("hint", []):
            if r["frequency"] == f:
                assert GAMMAS.index(r["gamma"]) in window, (f, r["gamma"])
    assert all(r["gamma"] == 40.0 for r in roles.get("end", []))
    assert set(roles) <= {"coarse", "refine", "hint", "end"}
    bound = (coarse + 2 * sum(_class_changes(table, f) for f in FREQS)
             + sum(len(_hint_window_points(table, f)) for f in FREQS) + len(roles.get("end", [])))
    assert result.n_runs == len(set(runner.runs)) <= min(bound, grid_runs(result))


def test_continuation_finds_one_point_bands_from_the_neighbours(tmp_path):
    result, runner = _continued(tmp_path / "c", _table_truth(FIG3_LIKE))
    _assert_edges_within_one_step(result, FIG3_LIKE)
    # 60 Hz / 17.5 is neither a coarse point (5, 22.5, 40) nor a bisection midpoint of 60 Hz's
    # brackets: the band was run because 50 Hz (12.5) and 70 Hz (22.5) predict it there.
    row = next(r for r in result.rows if (r["frequency"], r["gamma"]) == (60.0, 17.5))
    assert row["adaptive_role"] == "hint" and row["period"] == 3
    # Bounds from the rules (E = 16 class changes here: 21 coarse + <= 32 refine + the hint
    # windows); the replay of this table (benchmarks/adaptive_vs_grid.py) documents the cost.
    assert grid_runs(result) == 105
    _assert_within_the_design_bound(result, runner, FIG3_LIKE, coarse=3 * len(FREQS))


def test_band_on_one_line_only_is_found_and_not_continued(tmp_path):
    # A period-4 band 20-27.5 at 60 Hz only: the coarse point 22.5 sees it; the neighbours
    # probe where it would be and find period 1, so no band is invented there.
    table = {60.0: {20.0: 4, 22.5: 4, 25.0: 4, 27.5: 4}}
    result, _ = _continued(tmp_path / "one", _table_truth(table))
    edges = band_edges(result, "frequency", period=4)
    assert abs(edges[60.0]["lower_edge"] - 20.0) <= 2.5
    assert abs(edges[60.0]["upper_edge"] - 27.5) <= 2.5
    for f in FREQS:
        if f != 60.0:
            assert math.isnan(edges[f]["lower_edge"]) and edges[f]["bands"] == []
    # The neighbours' own coarse point at 22.5 already says period 1 where the band would be.
    assert not [r for r in result.rows if r["adaptive_role"] == "hint"]


_SLOW_BAND = pytest.mark.xfail(strict=True, reason="known gap: the prediction is probed only"
                               " over the neighbour's run-point extent, so a band moving by 1-2"
                               " steps past it is lost (probing +-tolerance more costs 0.49 of"
                               " the Fig. 3 grid)")


@pytest.mark.parametrize("shift", [pytest.param(1, marks=_SLOW_BAND),
                                   pytest.param(2, marks=_SLOW_BAND), 3])
def test_edges_moving_by_one_or_several_steps_per_line(tmp_path, shift):
    # A three-point period-3 band around the coarse point 22.5 at 70 Hz, moving up by `shift`
    # lattice steps per line (it leaves the range at the top or bottom for large shifts); the
    # other lines' coarse points miss it, so only continuation from 70 Hz finds it there.
    table = {}
    for i, f in enumerate(FREQS):
        start = 20.0 + 2.5 * shift * (i - 4)
        table[f] = {g: 3 for g in (start, start + 2.5, start + 5.0) if 5.0 <= g <= 40.0}
    result, runner = _continued(tmp_path / f"s{shift}", _table_truth(table))
    _assert_edges_within_one_step(result, table, periods=(3,))
    assert len(runner.runs) == len(set(runner.runs)) < 105


def test_edge_estimate_is_the_middle_of_the_bracket(tmp_path):
    # One line, coarse 5, 22.5, 40; period 3 at 15-22.5. Coarse 22.5 is period 3, the bracket
    # (5, 22.5) is bisected at 12.5 (period 1), then (12.5, 22.5) at 17.5 (period 3): the
    # lower bracket (12.5, 17.5) is 2 steps wide, final; the edge is 15 or 17.5 and the reported
    # 17.5 is within one step of both. Above, (22.5, 40) is bisected at 30 (period 1): the
    # bracket (22.5, 30) is 3 steps wide, final; the edge is 22.5, 25 or 27.5, reported 25.
    table = {70.0: {15.0: 3, 17.5: 3, 20.0: 3, 22.5: 3}}
    result, _ = _continued(tmp_path / "e", _table_truth(table), frequency=[70.0])
    assert _gammas(result, 70.0) == [5.0, 12.5, 17.5, 22.5, 30.0, 40.0]
    e = band_edges(result, "frequency")[70.0]
    assert (e["lower"], e["lower_below"], e["lower_edge"], e["lower_error"]) == (
        17.5, 12.5, 17.5, 2.5)
    assert (e["upper"], e["upper_above"], e["upper_edge"], e["upper_error"]) == (
        22.5, 30.0, 25.0, 2.5)


@pytest.mark.parametrize("fail_at", [1, 4, 7, 9])
def test_continuation_resumes_exactly_the_missing_points(tmp_path, fail_at):
    truth = _table_truth(FIG3_LIKE)
    reference, _ = _continued(tmp_path / "ref", truth)
    first = FakeRunner(truth, fail_at=fail_at)
    with pytest.raises(RuntimeError, match="killed"):
        _continued(tmp_path / "k", truth, runner=first)
    resumed, second = _continued(tmp_path / "k", truth)
    assert not set(first.runs) & set(second.runs)
    assert len(first.runs) + len(second.runs) == reference.n_runs
    assert resumed.rows == reference.rows


def test_bad_strategy_and_tolerance(tmp_path):
    with pytest.raises(tg.ConfigError, match=r"strategy='grid'\) is invalid: it must be one of"
                                             r" \('continuation', 'staggered', 'bisect'\)"):
        _continued(tmp_path / "b", bands_truth, strategy="grid")
    with pytest.raises(tg.ConfigError, match=r"tolerance=1\.0\) is invalid: it must be 0 or a"
                                             r" positive whole multiple of resolution = 2\.5"):
        _continued(tmp_path / "b", bands_truth, tolerance=1.0)


def test_csv_alone_loads_the_same_table(tmp_path):
    result, _ = _continued(tmp_path / "t", _table_truth(FIG3_LIKE))
    only = tmp_path / "only"
    only.mkdir()
    (only / "t.csv").write_text((tmp_path / "t.csv").read_text())
    table = SweepResult.load(only / "t")
    assert table.grid == result.grid and table.options == result.options
    assert [r["period"] for r in table.rows] == [r["period"] for r in result.rows]
    assert [r["gamma"] for r in table.rows] == [r["gamma"] for r in result.rows]


def test_staggered_drops_the_upper_end_on_odd_lines_and_finds_the_edges(tmp_path):
    result, runner = _continued(tmp_path / "st", _table_truth(FIG3_LIKE), strategy="staggered")
    _assert_edges_within_one_step(result, FIG3_LIKE)
    coarse_40 = {r["frequency"] for r in result.rows
                 if r["gamma"] == 40.0 and r["adaptive_role"] == "coarse"}
    assert coarse_40 == {30.0, 50.0, 70.0, 90.0}
    # Bounds from the rules: 3 coarse points on the 4 even lines, 2 on the 3 odd ones, at most
    # one "end" run per odd line, refine and hints as for continuation; nothing run twice.
    ends = [r for r in result.rows if r["adaptive_role"] == "end"]
    assert len(ends) <= 3 and {r["frequency"] for r in ends} <= {40.0, 60.0, 80.0}
    _assert_within_the_design_bound(result, runner, FIG3_LIKE, coarse=4 * 3 + 3 * 2)


def test_staggered_runs_the_upper_end_under_a_band_at_the_middle(tmp_path):
    # 60 Hz (odd line, no coarse 40) has period 4 at its middle point 22.5: its upper edge
    # needs a point above, so the upper end 40 is run and the edge 27.5 is bracketed.
    table = {60.0: {20.0: 4, 22.5: 4, 25.0: 4, 27.5: 4}}
    result, _ = _continued(tmp_path / "mid", _table_truth(table), strategy="staggered")
    e = band_edges(result, "frequency", period=4)[60.0]
    assert 40.0 in _gammas(result, 60.0)
    # The deferred upper end has its own role (not "hint").
    top = [r for r in result.rows if (r["frequency"], r["gamma"]) == (60.0, 40.0)]
    assert [r["adaptive_role"] for r in top] == ["end"]
    assert abs(e["upper_edge"] - 27.5) <= 2.5 and abs(e["lower_edge"] - 20.0) <= 2.5


def test_neighbour_keys_limit_the_hints_and_bad_values_are_refused(tmp_path):
    # With no neighbour axes, 60 Hz / 17.5 (found by the neighbours' hints) is never run.
    result, _ = _continued(tmp_path / "none", _table_truth(FIG3_LIKE), neighbour_keys=())
    assert not [r for r in result.rows if r["adaptive_role"] == "hint"]
    assert 17.5 not in _gammas(result, 60.0)
    assert result.adaptive["neighbour_keys"] == []
    same, _ = _continued(tmp_path / "all", _table_truth(FIG3_LIKE), neighbour_keys="frequency")
    default, _ = _continued(tmp_path / "default", _table_truth(FIG3_LIKE))
    # Naming the only line key is the default (all line keys): the same runs, in the same
    # rounds and roles; only the stored options differ.
    assert same.rows == default.rows and "neighbour_keys" in same.adaptive
    assert "neighbour_keys" not in default.adaptive
    for bad, rule in (("gamma", r"\['gamma'\] is not a line key"), ([1], "sequence of line key"),
                      (["frequency", "frequency"], "a key is repeated")):
        with pytest.raises(tg.ConfigError, match=rf"neighbour_keys=.*is invalid: .*{rule}"):
            _continued(tmp_path / "bad", _table_truth(FIG3_LIKE), neighbour_keys=bad)


# ----------------------------------------------------------------------------- review fixes
def test_staggered_runs_the_upper_end_under_a_band_reaching_the_range_end(tmp_path):
    # Period 3 from 20 to 40 on every line: on the odd lines (40, 60, 80 Hz, no coarse 40) the
    # highest finished point 22.5 is period 3, as is the neighbours' upper end; the band may
    # reach the range end, so the upper end is run there too (role "end") and the upper edge
    # is the range end, exactly.
    table = {f: {20.0 + 2.5 * i: 3 for i in range(9)} for f in FREQS}
    result, _ = _continued(tmp_path / "top", _table_truth(table), strategy="staggered")
    edges = band_edges(result, "frequency", period=3)
    for f in FREQS:
        assert 40.0 in _gammas(result, f), f
        assert (edges[f]["upper_edge"], edges[f]["upper_error"]) == (40.0, 0.0), (f, edges[f])
    roles = {r["frequency"]: r["adaptive_role"] for r in result.rows if r["gamma"] == 40.0}
    assert roles == {30.0: "coarse", 40.0: "end", 50.0: "coarse", 60.0: "end",
                     70.0: "coarse", 80.0: "end", 90.0: "coarse"}


def test_band_edges_reports_an_unrun_stretch_to_the_range_end_as_an_open_bracket(tmp_path):
    # Without a finished point above the band's highest point (22.5), the edge is any of the
    # lattice points 22.5 .. 40 (k = 7 .. 14, 8 points): reported at their middle (k = 10,
    # 30.0) with an error of 8 // 2 = 4 steps, never as 22.5 +- 0.
    table = {70.0: {g: 3 for g in GAMMAS if g >= 20.0}}
    result, _ = _continued(tmp_path / "open", _table_truth(table), frequency=[70.0])
    result.rows = [r for r in result.rows if r["gamma"] != 40.0]
    e = band_edges(result, "frequency")[70.0]
    assert e["upper"] == 22.5 and math.isnan(e["upper_above"])
    assert (e["upper_edge"], e["upper_error"]) == (30.0, 10.0)
    # The range end itself is exact.
    full = AdaptiveResult.load(result.path)
    assert band_edges(full, "frequency")[70.0]["upper_edge"] == 40.0
    assert band_edges(full, "frequency")[70.0]["upper_error"] == 0.0


@pytest.mark.parametrize("strategy", ["continuation", "staggered"])
def test_neighbours_follow_the_values_not_the_list_order(tmp_path, strategy):
    order = [90.0, 30.0, 70.0, 50.0, 80.0, 40.0, 60.0]
    truth = _table_truth(FIG3_LIKE)
    ascending, _ = _continued(tmp_path / "a", truth, strategy=strategy)
    shuffled, runner = _continued(tmp_path / "s", truth, strategy=strategy, frequency=order)
    _assert_edges_within_one_step(shuffled, FIG3_LIKE)
    # The same points ran (another list order numbers them differently).
    points = {(r["frequency"], r["gamma"], r["adaptive_role"]) for r in ascending.rows}
    assert {(r["frequency"], r["gamma"], r["adaptive_role"]) for r in shuffled.rows} == points
    assert len(runner.runs) == len(set(runner.runs))


def test_line_orders_sort_numeric_keys_and_keep_the_list_order_of_others():
    from taichi_grains.studies.refinement_plan import line_orders

    assert line_orders({"frequency": [70.0, 30.0, 50.0], "rest_velocity": [None, 0.01],
                        "restitution": ["wet", "dry"], "n_particles": [60, 40]}) == (
        (1, 2, 0), (0, 1), (0, 1), (1, 0))


def test_neighbour_keys_with_bisect_is_refused(tmp_path):
    with pytest.raises(tg.ConfigError, match=r"neighbour_keys='frequency'\) is invalid: it has"
                                             r" no effect with strategy='bisect'.*None"):
        _run(tmp_path / "b", FakeRunner(), neighbour_keys="frequency")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("record, what", [
    ({"series": {}}, r"has no 'row' mapping"),
    ({"row": {"status": 0, "T_mean": 1.0}, "series": {}}, r"has no \['period'\]"),
    ({"row": {"period": 1}, "series": {}}, r"has no \['status'\]"),
    ({"row": {"status": 0, "period": "3"}, "series": {}}, r"period='3', not an integer"),
])
def test_a_runner_breaking_the_contract_is_named(tmp_path, record, what):
    def runner(configs, **_):
        return [record for _ in configs]

    with pytest.raises(tg.ConfigError, match=r"adaptive_sweep: the runner's .*point 0 .*" + what
                                             + r".*runner contract: runner\(configs"):
        _run(tmp_path / "c", runner)
