"""Adaptive sweeps: find where the period class changes along one axis instead of gridding it.

``adaptive_sweep(base, out, along="gamma", lo=5.0, hi=40.0, resolution=2.5, frequency=[...])``
treats every combination of the other keys (``frequency=[30.0, 50.0]``, ...) as one *line* along
``along`` and, per line, runs a coarse grid of the lattice ``lo + k * resolution``, refines
every change of the period class between neighbouring finished points down to the tolerance
(bisection; the continued strategies also look for the bands of the neighbouring lines), and
runs extra seeds where the class flickers. Its parts:

* ``refinement_plan``: the lines, the numbering of the runs in the full lattice grid, and the
  class of a run;
* ``refinement_rules``: which runs the finished ones call for, round by round: the strategies
  continuation (the default), staggered and bisect, the flicker seeds, the hints, and what they
  cost replayed on the Fig. 3 tables;
* ``adaptive_arguments``: the arguments checked, the lattice and the coarse-step defaults;
* ``adaptive_result``: ``AdaptiveResult`` (the table read back) and ``band_edges``.

This module runs the rounds. A round holds all points the finished ones call for, on all lines
together, cut into batches of at most ``batch_size`` systems per engine, of nearly equal size
(as ``tg.sweep`` does), so every core has work. The schedule is replayed from round 0 on the
stored results and the first round with missing points is the one that runs, so a killed and
restarted adaptive sweep runs exactly the points an uninterrupted one would have, loses none and
recomputes none.

Output is a ``tg.sweep`` table (``taichi_grains.sweep.SWEEP_KIND``; ``<out>.npz``, ``<out>.csv``,
``<out>.points/``, ``<out>.lock``, strict JSON, atomic rewrites after every batch) of the full
lattice grid ``{line keys..., along: lattice, "seed": seeds + flicker_seeds}`` that holds only the
runs the refinement asked for: ``tg.SweepResult.load`` reads it, ``SweepResult.series``/``config``
work by point index. The adaptive options are stored in the table's options (``"adaptive"``), so
``tg.sweep`` refuses to resume into an adaptive table and ``adaptive_sweep`` into a full-grid one.
Rows carry two extra columns: ``adaptive_round`` (the round that ran the point) and
``adaptive_role``: ``"coarse"`` (the coarse grid), ``"refine"`` (a bisection midpoint),
``"hint"`` (a neighbouring line's band looked for), ``"end"`` (the deferred upper range end of a
staggered line) or ``"flicker"`` (an extra seed).

This module imports no Taichi (the default runner, ``sweep.run_batch``, imports it when it runs).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence

from ..config import SimulationConfig
from ..errors import ConfigError
from ..jsonutil import dumps
from ..progress import progress_bar
from .adaptive_arguments import DEFAULT_COARSE_FACTOR, check_arguments, check_run_options
from .adaptive_result import AdaptiveResult, band_edges, grid_runs
from .batches import geometry_batches, run_batches
from .reduce import run_batch
from .refinement_plan import CONTINUED, OTHER, STRATEGIES, RefinementPlan
from .refinement_rules import ADAPTIVE_VERSION, plan_rounds
from .table import (
    meta_hash,
    resumed_rows,
    table_lock,
    table_meta,
    table_stem,
    write_series,
    write_tables,
)
from .values import column_value, point_values, python_scalar

# Besides adaptive_sweep and RUNNER_CONTRACT, the names of its parts that were defined here
# before they were split off, so imports from taichi_grains.adaptive keep working.
__all__ = ["ADAPTIVE_VERSION", "CONTINUED", "DEFAULT_COARSE_FACTOR", "OTHER", "RUNNER_CONTRACT",
           "STRATEGIES", "AdaptiveResult", "adaptive_sweep", "band_edges", "grid_runs",
           "plan_rounds"]


def adaptive_sweep(base_config: SimulationConfig, out: str | os.PathLike, *,
                   along: str = "gamma", lo: float = 5.0, hi: float = 40.0,
                   coarse_step: float | None = None, resolution: float = 2.5,
                   seeds: Sequence[int] = (1,), flicker_seeds: Sequence[int] = (2, 3),
                   classes: Sequence[int] | None = None, strategy: str = "continuation",
                   tolerance: float | None = None,
                   neighbour_keys: str | Sequence[str] | None = None, batch_size: int | None = None,
                   progress: bool | Callable | None = None, executor=None,
                   runner: Callable | None = None, transient: float | None = None,
                   criterion: Mapping | None = None, height_stride: int | None = None,
                   n_compartments: int = 50, reuse=None, **lines) -> AdaptiveResult:
    """Find where the period class changes along ``along`` on every line; resumable.

    Parameters
    ----------
    base_config : SimulationConfig
        Every field not swept (``duration`` included).
    out : path
        Output stem (``<out>.npz``, ``.csv``, ``.points/``, ``.lock``), as for ``tg.sweep``. An
        adaptive sweep there with the same arguments is resumed.
    along : str
        The swept SimulationConfig field (default "gamma").
    lo, hi : float
        Range of ``along``; ``hi - lo`` must be a whole number of ``resolution`` steps.
    coarse_step : float or None
        Step of the first, coarse grid, a whole multiple of ``resolution``; None: per strategy,
        ceil(K / 2) * resolution for continuation and staggered (the range ends and the middle;
        K = (hi - lo) / resolution) and ``DEFAULT_COARSE_FACTOR * resolution`` for bisect. A
        band narrower than the coarse step can fall between two coarse points of the same
        class and go unseen (continuation looks for it where the neighbouring lines have it).
    resolution : float
        The lattice step: the refinement stops when neighbours of different classes are this far
        apart; every point is ``lo + k * resolution``.
    seeds : tuple of int
        Seeds run at every point (majority class over them).
    flicker_seeds : tuple of int
        Extra seeds run where the class flickers (``refinement_rules``); () to switch off.
    classes : tuple of int or None
        None: every period (and 0 for a failed run) is its own class. A tuple of periods, e.g.
        (2, 3): only those are told apart, every other outcome is one class (-1).
    strategy : str
        "continuation" (default): coarse grid of the range ends and middle (coarse_step None),
        a bracket is bisected while wider than 2 * tolerance / resolution + 1 lattice steps,
        neighbouring lines' bands probed ("hint" runs). "staggered": the same with the upper
        end dropped from the coarse grid of every other line (run later, role "end", under a
        band or where the neighbours do not vouch for its class);
        replayed on Fig. 3: 35 / 37 runs of 105 (stated / closure) vs 38 / 39, 14 / 14 edges.
        "bisect": per-line bisection to one step on a ``DEFAULT_COARSE_FACTOR`` coarse grid.
        Failure mode of the continued strategies: a narrow band missed by every coarse point
        and moving 1-2 lattice steps per line can be lost.
    tolerance : float or None
        How far a reported edge (``band_edges`` lower_edge / upper_edge) may lie from the
        lattice's edge, a whole multiple of resolution; None: one resolution for continuation
        and staggered, 0 (exact bracket) for bisect. Holds when the class changes once in the
        final bracket.
    neighbour_keys : str, sequence of str or None
        The line keys along which bands are continued from line to line (hints, and the
        staggered parity); None (default): all line keys; () none (each line alone). A name
        that is not a line key, a repeat or a non-string is a ConfigError, and so is any
        value but None with strategy="bisect" (it has no effect there). Neighbours along a
        numeric key are the next values up and down (its list need not be sorted); along any
        other key (laws, text, None) the next list positions. Stored in the table only when
        given.
    batch_size, progress, executor, transient, criterion, height_stride, n_compartments
        As for ``tg.sweep``. A progress callable gets ``(done, total, elapsed_s, eta_s)`` with
        ``total`` = the runs known so far (it grows with every round).
    runner : callable or None
        ``runner(configs, transient=, criterion=, height_stride=, n_compartments=)`` returning
        one ``{"row": {...}, "series": {...}}`` per config, as ``sweep.run_batch`` (the
        default) does; ``row`` needs at least ``status`` and ``period`` (integers; a record
        without them is a ConfigError naming this contract). With an executor it is submitted
        with the configs as dicts. Tests and replays inject a fake one.
    reuse : path, sequence of paths or None
        As for ``tg.sweep``: a point already run in another sweep table (same config, analysis
        options and engine revision) is copied instead of run. The rounds are the same (a copy
        is the same run); only the runs made here are fewer.
    **lines
        The other SimulationConfig fields, each a 1-D list of values (every combination is one
        line), e.g. ``frequency=[30.0, 50.0, 70.0]``.

    Returns
    -------
    AdaptiveResult (also ``AdaptiveResult.load(out)``); ``band_edges(result, ...)`` reads the
    band edges from it.

    Raises
    ------
    ConfigError
        Invalid arguments (naming the parameter, its value, the rule and a fix); a different
        sweep (or a full-grid sweep) already in ``out``; another sweep running into ``out``.
    """
    plan, grid, adaptive = check_arguments(base_config, along, lo, hi, coarse_step,
                                           resolution, seeds, flicker_seeds, classes, lines,
                                           strategy, tolerance, neighbour_keys)
    task_options, batch_size = check_run_options(criterion, transient, batch_size, executor,
                                                 height_stride, runner, n_compartments)
    options = dict(task_options, adaptive=adaptive)
    stem = table_stem(out)
    meta = json.loads(dumps(table_meta(base_config, grid, options)))
    digest = meta_hash(meta)
    configs = _lattice_configs(base_config, grid, plan, transient)

    from .reuse import reuse_index

    sources = reuse_index(reuse, task_options, exclude=stem)
    lock = table_lock(stem)
    try:
        return _run_locked(stem, meta, digest, grid, plan, configs, batch_size, progress,
                           executor, runner or run_batch, task_options, sources)
    finally:
        lock.release()


def _lattice_configs(base_config: SimulationConfig, grid: Mapping, plan: RefinementPlan,
                     transient: float | None) -> dict[int, SimulationConfig]:
    """The config of every run of the full lattice grid, by index: built (and so validated)
    before anything runs, so a bad point fails the sweep before it starts."""
    from ..analysis.steady import default_transient

    configs: dict[int, SimulationConfig] = {}
    n_seeds = len(plan.all_seeds)
    for line in range(plan.n_lines):
        for k in range(plan.n_k):
            for s in range(n_seeds):
                index = plan.index(line, k, s)
                values = point_values(grid, index)
                try:
                    c = base_config.replace(**values)
                except ConfigError as err:
                    raise ConfigError(f"adaptive_sweep point {index} ({values}): {err}") from None
                skip = default_transient(c.frequency) if transient is None else transient
                if skip >= c.duration:
                    raise ConfigError(f"adaptive_sweep point {index} ({values}): transient"
                                      f" {skip:g} s is not shorter than duration"
                                      f" {c.duration:g} s, so nothing is left to analyse. Use a"
                                      " longer duration or pass a shorter transient=.")
                configs[index] = c
    return configs


def _run_locked(stem, meta, digest, grid, plan, configs, batch_size, progress, executor,
                runner, task_options, sources=None) -> AdaptiveResult:
    """The body of ``adaptive_sweep`` once it holds ``<stem>.lock``."""

    def adaptive_only(old):
        if "adaptive" not in old.get("options", {}):
            raise ConfigError(f"adaptive_sweep(out={stem!r}): {stem}.npz holds a full-grid"
                              " tg.sweep table, and resuming would mix it with adaptive runs."
                              " Use another out path for the adaptive sweep.")

    exists, rows = resumed_rows(stem, meta, "adaptive_sweep", adaptive_only)
    if not exists:
        write_tables(stem, meta, digest, rows)
    finished = {r["index"]: plan.label(r) for r in rows}

    from .reuse import copy_finished

    while True:
        rounds, done = plan_rounds(plan, finished)
        if done:
            break
        number = len(rounds) - 1
        pending = [(i, role) for i, role in rounds[-1] if i not in finished]
        known = len(finished) + len(pending)
        with progress_bar(known, progress, unit="run", desc=f"adaptive round {number}",
                          initial=len(finished)) as bar:
            bar.update_to(len(finished))

            def finish(batch, records, number=number, bar=bar):
                if len(records) != len(batch):
                    raise ConfigError(f"adaptive_sweep: the runner returned {len(records)}"
                                      f" records for {len(batch)} configs; it must return one"
                                      " per config, in order.")
                for (i, _), rec in zip(batch, records):
                    _check_record(i, point_values(grid, i), rec)
                for (i, role), rec in zip(batch, records):
                    write_series(stem, i, configs[i], rec.get("series", {}))
                    row = {"index": i}
                    row.update({k: column_value(v) for k, v in point_values(grid, i).items()})
                    row.update(rec["row"])
                    row.update(adaptive_round=number, adaptive_role=role)
                    rows.append(row)
                    finished[i] = plan.label(row)
                write_tables(stem, meta, digest, rows)
                bar.update_to(len(finished))

            # Points other tables ran (reuse=) are copied; the rest run, in batches.
            left = copy_finished(sources, pending, lambda item: configs[item[0]], batch_size,
                                 finish)
            batches = geometry_batches(left, lambda item: configs[item[0]], batch_size)
            run_batches(batches, lambda batch: [configs[i] for i, _ in batch], runner,
                        task_options, executor, finish)
    return AdaptiveResult.load(stem)


RUNNER_CONTRACT = ("runner(configs, transient=, criterion=, height_stride=, n_compartments=)"
                   " must return one {'row': {'status': int (0: ok), 'period': int, ...},"
                   " 'series': {name: array}} per config, in order, as sweep.run_batch does")


def _check_record(index: int, values: Mapping, record) -> None:
    """Refuse a runner record without the row columns the refinement reads."""
    row = record.get("row") if isinstance(record, Mapping) else None
    if not isinstance(row, Mapping):
        what = ("no 'row' mapping" if not isinstance(record, Mapping) or "row" not in record
                else f"a 'row' that is a {type(row).__name__}, not a mapping")
        raise ConfigError(f"adaptive_sweep: the runner's record for point {index}"
                          f" ({values}) has {what}; the runner"
                          f" contract: {RUNNER_CONTRACT}.")
    missing = [k for k in ("status", "period") if k not in row]
    if missing:
        raise ConfigError(f"adaptive_sweep: the runner's row for point {index} ({values}) has no"
                          f" {missing} (it has {sorted(row)}); the runner contract:"
                          f" {RUNNER_CONTRACT}.")
    for key in ("status", "period"):
        value = python_scalar(row[key])
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"adaptive_sweep: the runner's row for point {index} has"
                              f" {key}={row[key]!r}, not an integer; the runner contract:"
                              f" {RUNNER_CONTRACT}.")
