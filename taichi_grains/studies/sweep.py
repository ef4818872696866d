"""Parameter sweeps: ``sweep(base_config, out=..., **grid)`` runs a cartesian grid of configs.

Every grid point is ``base_config.replace(**values)`` and runs for the base duration. Points run
in batches (``batch_size`` systems share one engine and all cores, through ``stream``), and each
batch is reduced on the fly, so whole trajectories never sit in memory. Per point only what the
analysis and the figures need is kept:

* the c.m. height z_cm(t) per frame, lab frame [m] (float64);
* the rescaled temperature T~(t) = T_bar / v0^2 per frame [-] (docs/model.md#observables; NaN for
Gamma = 0);
* optionally the compartment c.m. heights z_j(t), every ``height_stride``-th frame [m];
* the kink wave fronts of the steady state (``analysis.detect_kinks`` at f_d/3 on the
  compartment heights of every ``KINK_STRIDE``-th frame, docs/kinks.md): mean kink count,
  fraction of windows with a kink, tracked fronts, traveling fronts and their mean speed;
* the ``classify_period`` outcome of z_cm in the steady state (period, passing n, and the fitted
  centre, sigma, height and SNR of the f_d reference and of every f_d/n peak);
* the steady-state mean and standard deviation of T~.

Output, for ``out = "renders/fig3"`` (a suffix such as ``.npz`` or ``.csv`` is dropped):

* ``renders/fig3.npz``: the results table (one row per finished point), the base config, the
  grid and the analysis options as JSON (``meta_json``), and their hash;
* ``renders/fig3.csv``: the same table, with the format version and hash (line 1), the base
  config, grid, options, engine revision and column types (``CSV_TYPES``) in ``# key: JSON``
  header lines. ``SweepResult.load`` reads a table kept as its ``.csv`` alone with the same
  rows (values and types) as the ``.npz``; a CSV without the types line (older) infers them;
  a damaged header line is a ``ConfigError`` naming the file, the line and the fix;
* ``renders/fig3.points/<index>.npz``: the per-point series (written once, before the row), with
  the point's config as JSON (``SweepResult.series`` checks it against the table);
* ``renders/fig3.lock``: the inter-process lock (``filelock``) held while a sweep runs. A second
  sweep into the same ``out`` fails at once with ``ConfigError`` instead of overwriting rows. The
  empty file stays after the sweep; its presence alone does not mean a sweep is running.

The ``.npz`` table carries ``kind = "taichi_grains.sweep"``; ``SweepResult.load`` of any other
file (a trajectory, a text file, a truncated table) raises ``ConfigError`` naming the path and
what was expected. All JSON (``rows_json``, ``meta_json``, the CSV header) is strict: non-finite
floats are stored as ``null`` and read back as NaN in the rows.

Both tables are rewritten atomically after every finished batch. Restarting with the same ``out``
skips finished points and never recomputes or drops them (also when only the ``.csv`` is there:
its rows are resumed and the ``.npz`` is written again; an empty table never overwrites a CSV
that holds rows); restarting with a different base
config, grid or analysis option raises ``ConfigError`` naming what changed. On start the sweep
removes temporary files (``.tmp-*``) left by a killed write: all of them in its ``.points``
folder (it holds the lock), and ``.tmp-*.npz`` / ``.tmp-*.csv`` next to the stem only when
untouched for ``STALE_TMP_SECONDS`` (the folder may be shared with other writers).

Points run in this process by default; any ``concurrent.futures``-style executor (``submit``
returning futures with ``done()`` and ``result()``, e.g. ``ProcessPoolExecutor`` or a
``dask.distributed.Client``) runs the batches in workers instead (``run_batch`` is the task).

This module imports no Taichi; the worker imports the driver when it runs.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping

import numpy as np

from ..config import SimulationConfig
from ..errors import ConfigError
from ..jsonutil import dumps
from ..progress import progress_bar
from .batches import (
    default_batch_size,
    geometry_batches,
    run_batches,
)
from .reduce import run_batch
from .table import (
    SweepResult,
    meta_hash,
    resumed_rows,
    table_lock,
    table_meta,
    table_stem,
    write_series,
    write_tables,
)
from .table_format import SWEEP_KIND, TIMING_COLUMNS
from .values import check_grid, column_value, point_values, python_scalar

__all__ = ["SWEEP_KIND", "TIMING_COLUMNS", "SweepResult", "period_bands", "run_batch", "sweep"]


# ----------------------------------------------------------------------------- sweep
def sweep(base_config: SimulationConfig, out: str | os.PathLike, *, executor=None,
          batch_size: int | None = None, progress: bool | Callable | None = None,
          transient: float | None = None, criterion: Mapping | None = None,
          height_stride: int | None = None, n_compartments: int = 50,
          reuse=None, **grid) -> SweepResult:
    """Run the cartesian product of ``grid`` around ``base_config``; resumable.

    Parameters
    ----------
    base_config : SimulationConfig
        Every field not in the grid, including ``duration`` (each point runs that long).
    out : path
        Output stem: writes ``<out>.npz``, ``<out>.csv`` and ``<out>.points/`` (a ``.npz`` or
        ``.csv`` suffix is dropped). An existing sweep there is resumed: its finished points are
        kept and skipped. A different base config, grid or option there raises ``ConfigError``.
    executor : concurrent.futures-style executor or None
        None runs the batches here, one after the other. Otherwise each batch is
        ``executor.submit(run_batch, ...)`` (``ProcessPoolExecutor``, ``dask.distributed.Client``,
        ...) and results are written as they finish.
    batch_size : int or None
        Most systems simulated together in one engine [-]; None: ``default_batch_size()``
        (``BATCH_PER_CORE`` x the CPU cores), or with an executor the number of CPU cores, so
        the workers get more, smaller tasks. Points sharing a geometry are batched together, in
        grid order, in batches of nearly equal size (``balanced_batches``).
    progress : bool, callable or None
        Show points done and the ETA on stderr (a tqdm bar, ``taichi_grains.progress``; None:
        when stderr is a terminal), or call ``progress(done, total, elapsed_s, eta_s)`` after
        every finished batch.
    transient : float or None
        Time skipped before the spectrum and the T~ mean [s]; None: max(0.5 s, 35 cycles) per
        point. It must be shorter than the duration.
    criterion : mapping or None
        Keywords of ``analysis.classify_period`` (``max_period`` default 4, ``min_snr``, ...).
    height_stride : int or None
        Keep the compartment c.m. heights every ``height_stride``-th frame (None: not kept).
    n_compartments : int
        N_c for T~ and the heights [-] (paper: 50).
    reuse : path, sequence of paths or None
        Other sweep tables (stems) or folders holding them: a point whose config, analysis
        options and engine revision equal a finished point there is copied (row and series, bit
        for bit the same run; ``wall_seconds`` 0.0) instead of run (``taichi_grains.reuse``).
        None (default): every point runs here.
    **grid
        SimulationConfig field names with 1-D lists of values (lists, tuples, ranges or NumPy
        arrays; NumPy numbers become Python ones), e.g. ``frequency=[40.0, 70.0],
        gamma=np.arange(10, 40, 2.5), restitution=[tg.DryRestitution(), tg.WetRestitution()],
        friction=[None, tg.CoulombFriction(mu=0.5, beta0=0.35)]``.

    Returns
    -------
    SweepResult with every point (also readable later with ``SweepResult.load(out)``).

    Raises
    ------
    ConfigError
        Invalid arguments; a different sweep already in ``out``; another sweep running into
        ``out`` right now (the ``<out>.lock`` is held); ``<out>.npz`` is not a sweep table.
    """
    grid = check_grid(base_config, grid)
    criterion = {k: python_scalar(v) for k, v in dict(criterion or {}).items()}
    criterion.setdefault("max_period", 4)
    for key, value in criterion.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"sweep(criterion={{{key!r}: {value!r}}}) is invalid: the sweep"
                              " table stores its options as strict JSON, which has no NaN or"
                              " infinity; give a finite number.")
    if transient is not None and not (isinstance(transient, (int, float)) and transient >= 0):
        raise ConfigError(f"sweep(transient={transient!r}) is invalid: give None or a time >= 0"
                          " [s].")
    if batch_size is None:
        batch_size = default_batch_size(executor)
    if not isinstance(batch_size, int) or batch_size < 1:
        raise ConfigError(f"sweep(batch_size={batch_size!r}) is invalid: it must be an integer"
                          " >= 1.")
    if height_stride is not None and (not isinstance(height_stride, int) or height_stride < 1):
        raise ConfigError(f"sweep(height_stride={height_stride!r}) is invalid: give None or an"
                          " integer >= 1.")
    options = {"transient": transient, "criterion": criterion, "height_stride": height_stride,
               "n_compartments": int(n_compartments)}
    stem = table_stem(out)
    # Through JSON, so tuples, numpy scalars and ints-as-floats compare as they are stored.
    meta = json.loads(dumps(table_meta(base_config, grid, options)))
    digest = meta_hash(meta)

    # Build (and so validate) every config before anything runs.
    n_points = math.prod(len(v) for v in grid.values())
    configs = []
    for index in range(n_points):
        values = point_values(grid, index)
        try:
            configs.append(base_config.replace(**values))
        except ConfigError as err:
            raise ConfigError(f"sweep point {index} ({values}): {err}") from None
    from ..analysis.steady import default_transient

    for index, c in enumerate(configs):
        skip = default_transient(c.frequency) if transient is None else transient
        if skip >= c.duration:
            raise ConfigError(f"sweep point {index}: transient {skip:g} s is not shorter than"
                              f" duration {c.duration:g} s, so nothing is left to analyse."
                              " Use a longer duration or pass a shorter transient=.")

    from .reuse import reuse_index

    sources = reuse_index(reuse, options, exclude=stem)
    lock = table_lock(stem)
    try:
        return _run_locked(stem, meta, digest, grid, configs, n_points, batch_size, progress,
                           executor, options, sources)
    finally:
        lock.release()

def _run_locked(stem, meta, digest, grid, configs, n_points, batch_size, progress, executor,
                task_options, sources=None) -> SweepResult:
    """The body of ``sweep`` once it holds the ``<stem>.lock``."""
    exists, rows = resumed_rows(stem, meta, "sweep")
    finished = {r["index"] for r in rows}
    pending = [i for i in range(n_points) if i not in finished]
    from .reuse import copy_finished

    with progress_bar(n_points, progress, unit="point", desc="sweep",
                      initial=len(rows)) as bar:
        if rows or not pending:
            bar.update_to(len(rows))

        def finish(batch, records):
            for i, rec in zip(batch, records):
                write_series(stem, i, configs[i], rec["series"])
                row = {"index": i}
                row.update({k: column_value(v) for k, v in point_values(grid, i).items()})
                row.update(rec["row"])
                rows.append(row)
            write_tables(stem, meta, digest, rows)
            bar.update_to(len(rows))

        if not exists:
            write_tables(stem, meta, digest, rows)
        # Points other tables ran (reuse=) first, then batches in grid order, grouped by
        # geometry (one engine per geometry).
        pending = copy_finished(sources, pending, configs.__getitem__, batch_size, finish)
        batches = geometry_batches(pending, configs.__getitem__, batch_size)
        run_batches(batches, lambda batch: [configs[i] for i in batch], run_batch,
                    task_options, executor, finish)
    return SweepResult.load(stem)

# ----------------------------------------------------------------------------- thresholds
def period_bands(result: SweepResult, x: str, y: str = "gamma", period: int = 3,
                 where: Mapping | None = None) -> dict:
    """For each value of grid key ``x``, the ``y`` values whose point has ``period``.

    Returns ``{x_value: {"lower": min y, "upper": max y, "values": [y, ...],
    "step": grid step of y}}``; x values without such a point map to lower = upper = NaN.
    ``where`` selects rows with fixed column values (e.g. ``{"restitution": "dry kappa=0.1"}``).
    """
    ys = sorted(result.grid[y])
    step = float(np.min(np.diff(ys))) if len(ys) > 1 else math.nan
    bands = {}
    for xv in result.grid[x]:
        key = column_value(xv)
        hits = sorted(r[y] for r in result.rows
                      if r[x] == key and r["period"] == period
                      and all(r[k] == v for k, v in (where or {}).items()))
        bands[key] = {"lower": hits[0] if hits else math.nan,
                      "upper": hits[-1] if hits else math.nan, "values": hits, "step": step}
    return bands
