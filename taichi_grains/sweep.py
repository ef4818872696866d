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

import csv
import dataclasses
import glob
import hashlib
import io
import json
import math
import os
import re
import time as _time
import zipfile
import zlib
from collections.abc import Callable, Mapping, Sequence

import filelock
import numpy as np

from .config import ENGINE_REVISION, SimulationConfig
from .errors import ConfigError
from .jsonutil import dumps as _dumps
from .laws import LAW_CLASSES, law_from_dict, law_to_dict
from .progress import progress_bar
from .trajectory import atomic_write

__all__ = ["SWEEP_KIND", "TIMING_COLUMNS", "SweepResult", "period_bands", "run_batch", "sweep"]

# Version 2: the ``kind`` tag and strict JSON (null for non-finite floats). Version 1 tables
# (no tag, bare NaN in rows_json) are still read.
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)

SWEEP_KIND = "taichi_grains.sweep"
"""The ``kind`` tag of a sweep table (``<out>.npz``)."""

TRAJECTORY_KIND = "taichi_grains.trajectory"
"""The ``kind`` of a ``Trajectory.save`` file, recognised to give a helpful error."""

STALE_TMP_SECONDS = 600.0
"""Age [s] after which a ``.tmp-*.npz``/``.csv`` next to the stem counts as left by a killed
write and is removed when a sweep starts."""

# Columns that depend on the machine and the batching, not on the physics: excluded when two
# sweeps are compared for equality.
TIMING_COLUMNS = ("wall_seconds",)

_FIELDS = tuple(f.name for f in dataclasses.fields(SimulationConfig))


# ----------------------------------------------------------------------------- grid encoding






def _row_from_json(row: Mapping) -> dict:
    """A table row as stored (null for a non-finite float) -> with NaN. No row column holds a
    legitimate None (a None grid value is shown as "")."""
    return {k: (math.nan if v is None else v) for k, v in row.items()}


def _python_scalar(value):
    """NumPy scalars (np.int64, np.float32, np.bool_, np.str_) as the Python type."""
    if isinstance(value, np.generic):
        return value.item()
    return value


def _encode_value(value):
    """JSON form of a grid value (numbers, strings, None, bools, law objects)."""
    if type(value).__name__ in LAW_CLASSES:
        return {"law": law_to_dict(value)}
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise ConfigError(f"grid value {value!r} ({type(value).__name__}) cannot be swept: use"
                      " numbers, strings, None or law objects (restitution laws,"
                      " CoulombFriction).")


def _decode_value(value):
    if isinstance(value, dict) and "law" in value:
        return law_from_dict(value["law"])
    return value


def _column_value(value):
    """What a grid value looks like in the table: numbers as numbers, laws as text."""
    if type(value).__name__ in LAW_CLASSES:
        return value.describe()
    return "" if value is None else value


def _grid_values(key: str, values) -> list:
    """A 1-D array-like (list, tuple, range, NumPy array, ...) as a list of Python values."""
    shape = None
    # Strings are not lists of letters; sets and mappings have no order to index points by.
    if not isinstance(values, (str, bytes, Mapping, set, frozenset)):
        try:
            if not isinstance(values, np.ndarray):
                values = list(values)
            shape = np.shape(np.array(values, dtype=object))
        except (TypeError, ValueError):  # not iterable
            shape = None
    if shape is None or len(shape) == 0:
        raise ConfigError(f"sweep grid {key}={values!r} is invalid: give a list of values"
                          f" (a 1-D list, tuple, range or NumPy array), e.g. {key}=[...].")
    if len(shape) != 1:
        raise ConfigError(f"sweep grid {key} has shape {tuple(shape)}: give a 1-D list of values"
                          " (flatten it, or sweep each axis as its own grid key).")
    return [_python_scalar(v) for v in values]


def _check_grid(base: SimulationConfig, grid: Mapping) -> dict:
    if not isinstance(base, SimulationConfig):
        raise ConfigError(f"base_config = {base!r} is invalid: it must be a SimulationConfig.")
    if not grid:
        raise ConfigError("sweep() got no grid: give at least one SimulationConfig field with a"
                          " list of values, e.g. gamma=[10.0, 20.0].")
    checked = {}
    for key, values in grid.items():
        if key not in _FIELDS:
            raise ConfigError(f"sweep grid key {key!r} is not a SimulationConfig field: use one"
                              f" of {list(_FIELDS)}.")
        values = _grid_values(key, values)
        if not values:
            raise ConfigError(f"sweep grid {key}=[] is empty: give at least one value.")
        encoded = [json.dumps(_encode_value(v), sort_keys=True) for v in values]
        if len(set(encoded)) != len(encoded):
            raise ConfigError(f"sweep grid {key} has repeated values {values!r}: give each once.")
        checked[key] = values
    return checked


# ----------------------------------------------------------------------------- the worker
def _nan_fit() -> dict:
    return {"centre": math.nan, "sigma": math.nan, "height": math.nan, "snr": math.nan}


# Compartment heights for the kink columns: every 2nd frame (1750 Hz at 70 Hz, 25 samples per
# f_d/3 cycle), enough for the f_d/3 lock-in.
KINK_STRIDE = 2


def _kink_columns(config: SimulationConfig, heights, height_frames, start: int) -> dict:
    """Kink columns of one point (NaN where the run failed or is too short to analyse)."""
    from .analysis import detect_kinks

    cols = {"kink_has_period": False, "kink_mean_count": math.nan,
            "kink_fraction": math.nan, "kink_fronts": 0, "kink_traveling": 0,
            "kink_speed": math.nan}
    if heights is None:
        return cols
    # Frames of the steady state that were computed; a compartment that is empty in a frame
    # is NaN there, which the detector handles (a frame is not dropped for it).
    keep = (height_frames >= start) & np.any(np.isfinite(heights), axis=1)
    if keep.sum() < 2:
        return cols
    try:
        k = detect_kinks(heights[keep], height_frames[keep] * config.frame_interval,
                         config.frequency, config.width, period=3)
    except ConfigError:  # e.g. a steady state shorter than one analysis window
        return cols
    cols.update(kink_has_period=bool(k.has_period), kink_mean_count=float(k.mean_count),
                kink_fraction=float(k.fraction_with_kinks), kink_fronts=int(k.n_fronts),
                kink_traveling=len(k.traveling_fronts), kink_speed=float(k.front_speed))
    return cols


def _reduce_point(config: SimulationConfig, info: dict, zcm, tt, heights, height_frames,
                  transient, criterion: dict, kink_heights=None, kink_frames=None) -> dict:
    """Classify one finished system and pack its record (row values + series)."""
    from .analysis import classify_signal, steady_state_start

    max_period = int(criterion.get("max_period", 4))
    frames = int(info["frames"])
    zcm = zcm[:frames]
    tt = tt[:frames]
    time = np.arange(frames) * config.frame_interval
    row = {"status": int(info["status"]), "message": info["message"], "n_frames": frames,
           "steps": int(info["steps"])}
    fits = {n: _nan_fit() for n in range(1, max_period + 1)}
    passed = {n: False for n in range(2, max_period + 1)}
    period, passing, consistent, lcm = 0, (), False, 0
    start = frames
    t_mean = t_std = math.nan
    if info["status"] == 0:
        start = steady_state_start(time, transient, config.frequency)
        result = classify_signal(zcm, config.frames_per_cycle * config.frequency,
                                 config.frequency, transient_frames=start, **criterion)
        period, passing = result.period, result.passing
        consistent, lcm = result.consistent, result.lcm_period
        for test in (result.reference, *result.tests.values()):
            fits[test.n] = {"centre": test.fit.centre, "sigma": test.fit.sigma,
                            "height": test.fit.height, "snr": test.snr}
            if test.n >= 2:
                passed[test.n] = bool(result.reference_ok and test.passed)
        steady = tt[start:]
        if np.any(np.isfinite(steady)):
            t_mean = float(np.nanmean(steady))
            t_std = float(np.nanstd(steady))
    row.update(period=int(period), passing=" ".join(str(n) for n in passing),
               consistent=bool(consistent), lcm_period=int(lcm), steady_start=int(start),
               T_mean=t_mean, T_std=t_std)
    for n in range(1, max_period + 1):
        tag = "fd" if n == 1 else f"fd{n}"
        for name, value in fits[n].items():
            row[f"{tag}_{name}"] = float(value)
        if n >= 2:
            row[f"{tag}_passed"] = passed[n]
    row.update(_kink_columns(config, kink_heights, kink_frames, start)
               if info["status"] == 0 else _kink_columns(config, None, None, start))
    series = {"zcm": zcm, "T_rescaled": tt, "frame_interval": np.array(config.frame_interval)}
    if heights is not None:
        series["compartment_height"] = heights
        series["compartment_frames"] = height_frames
    return {"row": row, "series": series}


def run_batch(configs: Sequence, transient: float | None = None,
              criterion: Mapping | None = None, height_stride: int | None = None,
              n_compartments: int = 50) -> list[dict]:
    """Run ``configs`` together through ``tg.stream`` and reduce each one (the sweep's task).

    ``configs`` are ``SimulationConfig`` objects or their ``to_dict()`` forms. Returns one record
    per config, ``{"row": {...}, "series": {...}}`` (see the module docstring). Runs in any
    process: an executor's worker imports Taichi here, not at submission.
    """
    from .analysis import compartment_com_height, rescaled_temperature
    from .driver import stream

    configs = [c if isinstance(c, SimulationConfig) else SimulationConfig.from_dict(c)
               for c in configs]
    criterion = dict(criterion or {})
    zcm = [np.full(c.n_frames, np.nan) for c in configs]
    tt = [np.full(c.n_frames, np.nan) for c in configs]
    stride = int(height_stride) if height_stride else 0
    h_frames = [np.arange(0, c.n_frames, stride) if stride else None for c in configs]
    heights = [np.full((len(f), n_compartments), np.nan, np.float32) if stride else None
               for f in h_frames]
    # The kink columns' heights; the kept heights serve when they have the same stride.
    shared = stride == KINK_STRIDE
    k_frames = h_frames if shared else [np.arange(0, c.n_frames, KINK_STRIDE) for c in configs]
    k_heights = heights if shared else [np.full((len(f), n_compartments), np.nan, np.float32)
                                        for f in k_frames]

    def reduce(k, first, pos, vel):
        c = configs[k]
        m = len(pos)
        zcm[k][first:first + m] = pos[:, :, 1].mean(axis=1, dtype=np.float64)
        if c.peak_velocity > 0:
            tt[k][first:first + m] = rescaled_temperature(vel, pos[:, :, 0], c.width,
                                                          c.peak_velocity, n_compartments)
        local = np.arange(first, first + m)
        stores = ((stride, heights[k]),) if shared else (
            (stride, heights[k]), (KINK_STRIDE, k_heights[k]))
        for every, store in stores:
            if every and store is not None:
                keep = local % every == 0
                if np.any(keep):
                    store[local[keep] // every] = compartment_com_height(
                        pos[keep], c.width, n_compartments=n_compartments)

    t0 = _time.perf_counter()
    infos = stream(configs, reduce, progress=False)
    wall = (_time.perf_counter() - t0) / len(configs)
    records = []
    for k, c in enumerate(configs):
        rec = _reduce_point(c, infos[k], zcm[k], tt[k], heights[k], h_frames[k], transient,
                            criterion, k_heights[k], k_frames[k])
        rec["row"]["wall_seconds"] = wall
        records.append(rec)
    return records


# ----------------------------------------------------------------------------- results
@dataclasses.dataclass
class SweepResult:
    """A (possibly partial) sweep read from its ``out`` files; pure NumPy.

    Attributes
    ----------
    path : str
        The output stem (``<path>.npz``, ``<path>.csv``, ``<path>.points/``).
    base_config : SimulationConfig
    grid : dict key -> list of values (laws as law objects)
    options : dict
        transient, criterion, height_stride, n_compartments.
    rows : list of dict
        One row per finished point, in point order; ``row["index"]`` is the point's place in
        the cartesian product (last grid key fastest).
    """

    path: str
    base_config: SimulationConfig
    grid: dict
    options: dict
    rows: list

    @property
    def n_points(self) -> int:
        """Points in the whole grid [-]."""
        return math.prod(len(v) for v in self.grid.values())

    @property
    def complete(self) -> bool:
        return len(self.rows) == self.n_points

    @property
    def columns(self) -> list[str]:
        return list(self.rows[0]) if self.rows else []

    def column(self, name: str) -> np.ndarray:
        """One column over the finished points, as an array (NaN where a float was not finite:
        the table stores those as JSON null)."""
        return np.array([row[name] for row in self.rows])

    def point_values(self, index: int) -> dict:
        """Grid values (decoded: laws as law objects) of point ``index``."""
        return _point_values(self.grid, index)

    def config(self, index: int) -> SimulationConfig:
        """The SimulationConfig of point ``index``."""
        return self.base_config.replace(**self.point_values(index))

    def series(self, index: int) -> dict:
        """The per-point arrays of finished point ``index`` (z_cm, T~, optional heights).

        The config stored in the point file must equal ``config(index)``; otherwise the file
        belongs to another sweep (e.g. two grids written into one ``out``) and ``ConfigError``
        says so instead of returning the wrong series.
        """
        if not isinstance(index, (int, np.integer)) or not 0 <= int(index) < self.n_points:
            raise ConfigError(f"{self.path}: point index {index!r} is invalid: this sweep has"
                              f" points 0..{self.n_points - 1}.")
        return read_series(self.path, int(index), self.config(int(index)))

    @classmethod
    def load(cls, path: str | os.PathLike) -> SweepResult:
        """Read the table written by ``sweep`` at ``path`` (stem, ``.npz`` or ``.csv``).

        Raises ``ConfigError`` naming the file and what was expected for a missing file (also a
        ``FileNotFoundError``), a file that is not a sweep table (a trajectory, a text file) or a
        truncated one.
        """
        stem = _stem(path)
        meta, rows = _read_table(stem)
        try:
            grid = {k: [_decode_value(v) for v in vals] for k, vals in meta["grid"]}
            base = SimulationConfig.from_dict(meta["base_config"])
            options = meta["options"]
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, ConfigError):
                raise ConfigError(f"{stem}.npz: the sweep's stored config cannot be read by"
                                  f" this version of taichi_grains: {err}") from None
            raise ConfigError(f"{stem}.npz: the sweep table's meta_json is incomplete"
                              f" ({type(err).__name__}: {err}); expected a table written by"
                              " tg.sweep.") from None
        return cls(stem, base, grid, options, rows)


def read_series(stem: str, index: int, expected: SimulationConfig) -> dict:
    """The series arrays of point ``index`` of the table ``stem``, whose config must be
    ``expected`` (``SweepResult.series``, and ``reuse`` for the copies it makes). A missing,
    unreadable or foreign point file is a ``ConfigError`` that says so."""
    path = _series_path(stem, index)
    if not os.path.exists(path):
        raise ConfigError(f"{path}: no series for point {index} of the sweep {stem}"
                          " (not finished yet, or the .points folder was moved): rerun the"
                          " sweep with the same arguments to compute it.")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        raise ConfigError(f"{path}: cannot read the series of point {index} ({err}): the"
                          " file is truncated or not a sweep point file. Delete it and rerun"
                          " the sweep to recompute the point.") from None
    if "config_json" not in arrays:
        raise ConfigError(f"{path}: not a sweep point file (no config_json): delete it and"
                          " rerun the sweep to recompute the point.")
    try:
        stored = SimulationConfig.from_json(str(arrays.pop("config_json")))
    except (ConfigError, TypeError, KeyError, ValueError) as err:
        stored, why = None, f"its config cannot be read ({err})"
    else:
        why = _config_changes(stored.to_dict(), expected.to_dict())
    if stored != expected:
        raise ConfigError(
            f"{path} holds the series of a different config than point {index} of the table"
            f" {stem}.npz: {why or 'the configs differ'}. Another sweep wrote into this"
            " .points folder (two grids into one out?). Rerun the sweep into a new out path.")
    return arrays


class _MissingTable(ConfigError, FileNotFoundError):
    """No sweep table at the path (a ``ConfigError`` that is also a ``FileNotFoundError``)."""


_EXPECTED = f"a sweep table written by tg.sweep (an .npz with kind {SWEEP_KIND!r})"


def _read_table(stem: str) -> tuple[dict, list]:
    """``(meta, rows)`` of the table ``<stem>.npz``; ``ConfigError`` for anything else."""
    path = stem + ".npz"
    if not os.path.exists(path) and os.path.exists(stem + ".csv"):
        return _read_csv_table(stem + ".csv")
    if not os.path.exists(path):
        raise _MissingTable(f"{path}: no such file; expected {_EXPECTED}.")
    try:
        with open(path, "rb") as handle:
            magic = handle.read(4)
        if magic not in (b"PK\x03\x04", b"PK\x05\x06"):
            raise ConfigError(f"{path} is not an .npz (zip) file; expected {_EXPECTED}.")
        with np.load(path, allow_pickle=False) as data:
            files = set(data.files)
            kind = str(data["kind"]) if "kind" in files else None
            if kind is None and {"config_json", "position"} <= files:
                kind = TRAJECTORY_KIND
            if kind == TRAJECTORY_KIND:
                raise ConfigError(f"{path} is a trajectory file (kind {TRAJECTORY_KIND!r}), not"
                                  " a sweep table: read it with tg.Trajectory.load; expected"
                                  f" {_EXPECTED}.")
            if kind is not None and kind != SWEEP_KIND:
                raise ConfigError(f"{path} has kind {kind!r}; expected {_EXPECTED}.")
            if kind is None and not {"meta_json", "rows_json"} <= files:
                raise ConfigError(f"{path} has no kind tag and no sweep meta_json (arrays:"
                                  f" {sorted(files)}); expected {_EXPECTED}.")
            missing = {"format_version", "meta_json", "rows_json"} - files
            if missing:
                raise ConfigError(f"{path} is a sweep table without {sorted(missing)}: it is"
                                  " damaged; rerun the sweep into a new out path.")
            version = int(data["format_version"])
            if version not in READABLE_VERSIONS:
                raise ConfigError(f"{path}: sweep format_version = {version} is not supported"
                                  f" (this library reads {list(READABLE_VERSIONS)}).")
            meta_text, rows_text = str(data["meta_json"]), str(data["rows_json"])
        meta, rows = json.loads(meta_text), json.loads(rows_text)
    except ConfigError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as err:
        raise ConfigError(f"{path} cannot be read as a sweep table ({type(err).__name__}: {err});"
                          f" the file is truncated or damaged; expected {_EXPECTED}.") from None
    if (not isinstance(meta, dict) or not isinstance(rows, list)
            or not all(isinstance(r, dict) for r in rows)):
        raise ConfigError(f"{path}: meta_json/rows_json are not a sweep's; expected {_EXPECTED}.")
    return meta, [_row_from_json(r) for r in rows]


def _csv_cell(text: str):
    """A CSV cell of a table without a ``# types:`` line (written before it existed): int,
    float (repr, ``nan``), bool, or text."""
    if text in ("True", "False"):
        return text == "True"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _typed_cell(text: str, kind: str):
    """A CSV cell of a column of type ``kind`` (``CSV_TYPES``); ValueError if it is not one."""
    if kind == "str":
        return text
    if kind == "float":
        return float(text)
    if kind == "int":
        return int(text)
    if kind == "bool":
        if text not in ("True", "False"):
            raise ValueError(f"{text!r} is not True or False")
        return text == "True"
    value = json.loads(text)
    if value is None:
        return math.nan  # strict JSON: a non-finite float
    if isinstance(value, (list, dict)):
        raise ValueError(f"{text!r} is not a single value")
    return value


_CSV_FIX = ("restore the file (e.g. git checkout, or rewrite it from its .npz with"
            " SweepResult.load and sweep._write_tables) or rerun the sweep into a new out path")


def _read_csv_table(path: str) -> tuple[dict, list]:
    """``(meta, rows)`` from a table's ``.csv`` alone (its ``#`` header holds the base config,
    grid, options, engine revision and column types), for a table kept without its ``.npz``.
    Cells are read by the column types of the ``# types:`` line, so the rows equal the
    ``.npz``'s; a CSV without that line (written before it existed) infers them: a text column
    whose every value looks like a number comes back as numbers."""
    meta, body = {}, []
    with open(path, encoding="utf-8") as handle:
        first = handle.readline()
        if not first.startswith(f"# taichi_grains sweep, kind {SWEEP_KIND}"):
            raise ConfigError(f"{path} is not a sweep table's CSV (first line {first[:60]!r});"
                              f" expected {_EXPECTED} or its .csv.")
        found = re.search(r", format (\d+)(,|$)", first.rstrip("\n"))
        if found is None:
            raise ConfigError(f"{path}, line 1: no format version in {first.strip()[:100]!r}"
                              f" (expected '..., format {FORMAT_VERSION}, hash ...'); the file"
                              f" is damaged: {_CSV_FIX}.")
        version = int(found.group(1))
        if version not in READABLE_VERSIONS:
            raise ConfigError(f"{path}: sweep CSV format {version} is not supported (this"
                              f" library reads {list(READABLE_VERSIONS)}); read it with the"
                              " taichi_grains version that wrote it, or rerun the sweep.")
        for number, line in enumerate(handle, start=2):
            if not body and line.startswith("#"):
                key, sep, value = line[2:].partition(": ")
                try:
                    if not line.startswith("# ") or not sep or not key:
                        raise ValueError("it is not '# key: JSON'")
                    meta[key] = json.loads(value)
                except ValueError as err:
                    raise ConfigError(f"{path}, line {number}: the header line"
                                      f" {line.strip()[:80]!r} cannot be read ({err}); a"
                                      f" header line is '# key: JSON'. The file is damaged:"
                                      f" {_CSV_FIX}.") from None
            else:
                body.append(line)
    missing = {"base_config", "grid", "options"} - set(meta)
    if missing:
        raise ConfigError(f"{path}: the CSV header lacks {sorted(missing)}; expected a table"
                          " written by tg.sweep.")
    reader = csv.DictReader(body)
    names = list(reader.fieldnames or [])
    raw = list(reader)
    types = meta.pop("types", None)
    if types is not None:
        bad = ("it is not a mapping" if not isinstance(types, dict) else
               f"columns {sorted(set(names) ^ set(types))} are not in both it and the table"
               if set(types) != set(names) else
               f"unknown types {sorted({t for t in types.values() if t not in CSV_TYPES})}"
               if set(types.values()) - set(CSV_TYPES) else None)
        if bad:
            raise ConfigError(f"{path}: the '# types:' header line is invalid ({bad}; each"
                              f" column needs one of {list(CSV_TYPES)}). The file is damaged:"
                              f" {_CSV_FIX}.")
    columns: dict[str, list] = {}
    for name in names:
        if types is None:
            cells = [_csv_cell(r[name]) for r in raw]
            if any(isinstance(c, str) for c in cells):  # one text cell: the column is text
                cells = [r[name] for r in raw]
        else:
            cells = []
            for row_number, r in enumerate(raw, start=1):
                try:
                    cells.append(_typed_cell(r[name], types[name]))
                except (ValueError, TypeError) as err:
                    raise ConfigError(f"{path}: row {row_number}, column {name!r}: {r[name]!r}"
                                      f" is not a {types[name]} as the '# types:' line says"
                                      f" ({err}). The file is damaged: {_CSV_FIX}.") from None
        columns[name] = cells
    rows = [{name: columns[name][i] for name in columns} for i in range(len(raw))]
    return meta, rows


def _point_values(grid: Mapping, index: int) -> dict:
    sizes = [len(v) for v in grid.values()]
    values = {}
    for (key, vals), place in zip(grid.items(), np.unravel_index(index, sizes)):
        values[key] = _decode_value(vals[int(place)])
    return values


def _stem(path) -> str:
    path = os.fspath(path)
    root, ext = os.path.splitext(path)
    return root if ext in (".npz", ".csv") else path


def _series_path(stem: str, index: int) -> str:
    return os.path.join(stem + ".points", f"{index:06d}.npz")


def _meta(base: SimulationConfig, grid: Mapping, options: Mapping) -> dict:
    return {"base_config": base.to_dict(),
            "engine_revision": ENGINE_REVISION,
            # A list of pairs: the key order (the product's order) survives sort_keys.
            "grid": [[k, [_encode_value(v) for v in vals]] for k, vals in grid.items()],
            "options": dict(options)}


def _hash(meta: Mapping) -> str:
    return hashlib.sha256(_dumps(meta, sort_keys=True).encode()).hexdigest()[:16]


def _config_changes(old: Mapping, new: Mapping, prefix: str = "") -> str:
    """``"key: old -> new; ..."`` for the keys where two config dicts differ."""
    return "; ".join(f"{prefix}{key}: {old.get(key)!r} -> {new.get(key)!r}"
                     for key in sorted(set(new) | set(old)) if new.get(key) != old.get(key))


def _check_resume(stem: str, meta: dict, old: dict) -> None:
    """Refuse to mix points of a different sweep into ``stem``; say what changed."""
    changes = []
    base_changes = _config_changes(old["base_config"], meta["base_config"], "base_config.")
    if base_changes:
        changes.append(base_changes)
    new_grid, old_grid = dict(meta["grid"]), dict(old["grid"])
    if list(new_grid) != list(old_grid):
        changes.append(f"grid keys: {list(old_grid)} -> {list(new_grid)}")
    for key, values in new_grid.items():
        if key in old_grid and values != old_grid[key]:
            changes.append(f"grid {key}: {old_grid[key]!r} -> {values!r}")
    for key in sorted(set(meta["options"]) | set(old["options"])):
        if meta["options"].get(key) != old["options"].get(key):
            changes.append(f"option {key}: {old['options'].get(key)!r} ->"
                           f" {meta['options'].get(key)!r}")
    if "engine_revision" not in old:
        changes.append(f"engine_revision: not recorded (a CSV written before its header kept it)"
                       f" -> {meta.get('engine_revision')!r}, so the rows may come from another"
                       " engine")
    elif meta.get("engine_revision") != old.get("engine_revision"):
        changes.append(f"engine_revision: {old.get('engine_revision')!r} ->"
                       f" {meta.get('engine_revision')!r} (the engine changed)")
    if changes:
        raise ConfigError(
            f"sweep(out={stem!r}) already holds a different sweep, so resuming would mix results:"
            f" {'; '.join(changes)}. Use a new out path for the new sweep, or call sweep with the"
            " same base config, grid and options to resume the old one.")


CSV_TYPES = ("int", "float", "bool", "str", "json")
"""Column types of the CSV's ``# types:`` header line: int, float (``repr``; ``nan`` for every
non-finite float, which the ``.npz`` keeps as NaN too), bool (True/False), str (the text as is,
also when it looks like a number) and json (a column of mixed types, e.g. a grid key with a None
value, shown as "": every cell is strict JSON)."""


def _column_type(values: Sequence) -> str:
    kinds = {type(_python_scalar(v)) for v in values}
    for name, kind in (("bool", bool), ("int", int), ("float", float), ("str", str)):
        if kinds == {kind}:
            return name
    return "json"


def _csv_text(value, kind: str) -> str:
    """A cell of a column of type ``kind`` (``CSV_TYPES``): plain Python forms, never a repr of
    a NumPy scalar."""
    value = _python_scalar(value)
    if kind == "json":
        return _dumps(value)
    if kind == "float":
        return repr(float(value)) if math.isfinite(value) else "nan"
    if kind == "int":
        return str(int(value))
    return str(value)


def _csv_rows(path: str) -> int:
    """Data rows of an existing CSV table (0 if it cannot be read)."""
    try:
        with open(path, encoding="utf-8") as handle:
            lines = [line for line in handle if line.strip() and not line.startswith("#")]
    except OSError:
        return 0
    return max(0, len(lines) - 1)


def _write_tables(stem: str, meta: dict, digest: str, rows: list) -> None:
    rows = sorted(rows, key=lambda r: r["index"])
    if not rows and os.path.exists(stem + ".csv") and _csv_rows(stem + ".csv"):
        raise ConfigError(f"{stem}.csv holds {_csv_rows(stem + '.csv')} finished rows, and"
                          " writing this sweep's empty table would erase them: resume from it"
                          " (the same arguments) or use another out path.")
    arrays = {"kind": np.array(SWEEP_KIND),
              "meta_json": np.array(_dumps(meta, sort_keys=True)),
              "rows_json": np.array(_dumps(rows)),
              "hash": np.array(digest), "format_version": np.array(FORMAT_VERSION),
              "base_config_json": np.array(_dumps(meta["base_config"], sort_keys=True))}
    if rows:
        for name in rows[0]:
            values = [r[name] for r in rows]
            if all(isinstance(v, (bool, int, float)) for v in values):
                arrays[f"col_{name}"] = np.array(values)
            else:
                arrays[f"col_{name}"] = np.array([str(v) for v in values])
    atomic_write(stem + ".npz", lambda h: np.savez(h, **arrays))
    text = io.StringIO()
    text.write(f"# taichi_grains sweep, kind {SWEEP_KIND}, format {FORMAT_VERSION},"
               f" hash {digest}\n")
    text.write(f"# base_config: {_dumps(meta['base_config'], sort_keys=True)}\n")
    text.write(f"# grid: {_dumps(meta['grid'], sort_keys=True)}\n")
    text.write(f"# options: {_dumps(meta['options'], sort_keys=True)}\n")
    text.write(f"# engine_revision: {_dumps(meta.get('engine_revision'))}\n")
    if rows:
        names = list(rows[0])
        types = {name: _column_type([r.get(name) for r in rows]) for name in names}
        text.write(f"# types: {_dumps(types)}\n")
        writer = csv.DictWriter(text, fieldnames=names, lineterminator="\n")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: _csv_text(r[k], types[k]) for k in names if k in r})
    atomic_write(stem + ".csv", lambda h: h.write(text.getvalue().encode()))


def _write_series(stem: str, index: int, config: SimulationConfig, series: Mapping) -> None:
    arrays = dict(series)
    arrays["config_json"] = np.array(config.to_json())
    atomic_write(_series_path(stem, index), lambda h: np.savez(h, **arrays))


def _lock(stem: str) -> filelock.BaseFileLock:
    """Take the sweep lock ``<stem>.lock`` now, or raise ``ConfigError`` if another process
    (or another sweep in this one) holds it."""
    path = stem + ".lock"
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    lock = filelock.FileLock(path, timeout=0)
    try:
        lock.acquire()
    except filelock.Timeout:
        raise ConfigError(
            f"sweep(out={stem!r}): another sweep is running into {stem}.npz (it holds the lock"
            f" {path}), and two sweeps into one out would overwrite each other's rows. Wait for"
            " it to finish (then rerun this one to resume), or use another out path.") from None
    return lock


def _remove_stale_temporaries(stem: str, now: float | None = None) -> list[str]:
    """Remove temporary files left by a killed write (``trajectory.atomic_path``'s ``.tmp-*``).

    Call with the sweep lock held. Everything matching ``.tmp-*`` in ``<stem>.points/`` is ours
    and goes; ``.tmp-*.npz`` / ``.tmp-*.csv`` next to the stem go only when unmodified for
    ``STALE_TMP_SECONDS``, since that folder may hold other writers' temporaries. Returns the
    removed paths.
    """
    now = _time.time() if now is None else now
    folder = os.path.dirname(os.path.abspath(stem))
    candidates = [(p, 0.0) for p in glob.glob(os.path.join(glob.escape(stem + ".points"),
                                                           ".tmp-*"))]
    for ext in (".npz", ".csv"):
        candidates += [(p, STALE_TMP_SECONDS)
                       for p in glob.glob(os.path.join(glob.escape(folder), ".tmp-*" + ext))]
    removed = []
    for path, min_age in candidates:
        try:
            if now - os.stat(path).st_mtime >= min_age and os.path.isfile(path):
                os.unlink(path)
                removed.append(path)
        except FileNotFoundError:  # its writer renamed or removed it meanwhile
            pass
    return removed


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
    grid = _check_grid(base_config, grid)
    criterion = {k: _python_scalar(v) for k, v in dict(criterion or {}).items()}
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
    stem = _stem(out)
    # Through JSON, so tuples, numpy scalars and ints-as-floats compare as they are stored.
    meta = json.loads(_dumps(_meta(base_config, grid, options)))
    digest = _hash(meta)

    # Build (and so validate) every config before anything runs.
    n_points = math.prod(len(v) for v in grid.values())
    configs = []
    for index in range(n_points):
        values = _point_values(grid, index)
        try:
            configs.append(base_config.replace(**values))
        except ConfigError as err:
            raise ConfigError(f"sweep point {index} ({values}): {err}") from None
    from .analysis.steady import default_transient

    for index, c in enumerate(configs):
        skip = default_transient(c.frequency) if transient is None else transient
        if skip >= c.duration:
            raise ConfigError(f"sweep point {index}: transient {skip:g} s is not shorter than"
                              f" duration {c.duration:g} s, so nothing is left to analyse."
                              " Use a longer duration or pass a shorter transient=.")

    from .reuse import reuse_index

    sources = reuse_index(reuse, options, exclude=stem)
    lock = _lock(stem)
    try:
        return _run_locked(stem, meta, digest, grid, configs, n_points, batch_size, progress,
                           executor, options, sources)
    finally:
        lock.release()


def _resumed_rows(stem: str, meta: dict, caller: str, check=None) -> tuple[bool, list]:
    """With the lock held: clean stale temporaries, then read the finished rows of an existing
    table at ``stem`` after checking it (``check(old_meta)`` first, then ``_check_resume``).
    Returns (a table existed, its rows)."""
    _remove_stale_temporaries(stem)
    # A table kept as its .csv alone (e.g. committed without the .npz) is resumed from the
    # CSV's rows; the next write recreates the .npz.
    if not os.path.exists(stem + ".npz") and not os.path.exists(stem + ".csv"):
        return False, []
    try:
        old, rows = _read_table(stem)
    except ConfigError as err:
        raise ConfigError(f"{caller}(out={stem!r}) cannot resume: {err} Use another out"
                          " path.") from None
    if check is not None:
        check(old)
    _check_resume(stem, meta, old)
    return True, rows


def _run_locked(stem, meta, digest, grid, configs, n_points, batch_size, progress, executor,
                task_options, sources=None) -> SweepResult:
    """The body of ``sweep`` once it holds the ``<stem>.lock``."""
    exists, rows = _resumed_rows(stem, meta, "sweep")
    finished = {r["index"] for r in rows}
    pending = [i for i in range(n_points) if i not in finished]
    from .reuse import copy_finished

    with progress_bar(n_points, progress, unit="point", desc="sweep",
                      initial=len(rows)) as bar:
        if rows or not pending:
            bar.update_to(len(rows))

        def finish(batch, records):
            for i, rec in zip(batch, records):
                _write_series(stem, i, configs[i], rec["series"])
                row = {"index": i}
                row.update({k: _column_value(v) for k, v in _point_values(grid, i).items()})
                row.update(rec["row"])
                rows.append(row)
            _write_tables(stem, meta, digest, rows)
            bar.update_to(len(rows))

        if not exists:
            _write_tables(stem, meta, digest, rows)
        # Points other tables ran (reuse=) first, then batches in grid order, grouped by
        # geometry (one engine per geometry).
        pending = copy_finished(sources, pending, configs.__getitem__, batch_size, finish)
        batches = geometry_batches(pending, configs.__getitem__, batch_size)
        run_batches(batches, lambda batch: [configs[i] for i in batch], run_batch,
                    task_options, executor, finish)
    return SweepResult.load(stem)


BATCH_PER_CORE = 8
"""Default systems per engine per CPU core. The engine hands systems to threads dynamically
(one system per task, block_dim = 1), but every chunk of frames ends with all threads waiting
for the slowest system, so one system per core wastes the time the cheaper one waits. Measured
on 2 cores (16 Fig. 4 (a) points, 1.5 s each, two rounds): 2 systems per batch 14.9 / 15.0 s,
4: 14.0 / 13.9, 8: 12.9 / 12.8, 16: 12.3 / 12.1 (docs/performance.md#reuse-and-batches)."""


def default_batch_size(executor=None) -> int:
    """``sweep``'s and ``adaptive_sweep``'s default batch size [-]: ``BATCH_PER_CORE`` x the CPU
    cores when the batches run here, the CPU cores when an executor runs them (its workers
    share the batches out, so more tasks keep more of them busy)."""
    cores = os.cpu_count() or 1
    return cores if executor is not None else BATCH_PER_CORE * cores


def balanced_batches(members: Sequence, batch_size: int) -> list[list]:
    """``members`` cut, in order, into the fewest batches of at most ``batch_size``, of
    nearly equal size (sizes differ by at most one): 17 points at 16 per batch are 9 + 8,
    not 16 + 1, so no batch leaves a core idle for a whole batch."""
    members = list(members)
    if not members:
        return []
    count = -(-len(members) // batch_size)
    base, extra = divmod(len(members), count)
    out, start = [], 0
    for k in range(count):
        size = base + (k < extra)
        out.append(members[start:start + size])
        start += size
    return out


def geometry_batches(items: Sequence, config_of: Callable, batch_size: int) -> list[list]:
    """``items`` grouped by geometry (one engine per geometry: ``driver._geometry_key`` of
    ``config_of(item)``), in order, each group cut by ``balanced_batches``."""
    from .driver import _geometry_key

    groups: dict = {}
    for item in items:
        groups.setdefault(_geometry_key(config_of(item)), []).append(item)
    return [b for members in groups.values() for b in balanced_batches(members, batch_size)]


def run_batches(batches, configs_of: Callable, runner: Callable, options: Mapping, executor,
                finish: Callable) -> None:
    """Run every batch (``runner(configs_of(batch), **options)``) here, one after the other, or
    on ``executor`` (configs sent as dicts), and call ``finish(batch, records)`` as each one
    completes (in completion order with an executor)."""
    if executor is None:
        for batch in batches:
            finish(batch, runner(configs_of(batch), **options))
        return
    futures = [(batch, executor.submit(runner, [c.to_dict() for c in configs_of(batch)],
                                       **options)) for batch in batches]
    while futures:
        waiting = []
        for batch, fut in futures:
            if fut.done():
                finish(batch, fut.result())
            else:
                waiting.append((batch, fut))
        futures = waiting
        if futures:
            _time.sleep(0.05)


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
        key = _column_value(xv)
        hits = sorted(r[y] for r in result.rows
                      if r[x] == key and r["period"] == period
                      and all(r[k] == v for k, v in (where or {}).items()))
        bands[key] = {"lower": hits[0] if hits else math.nan,
                      "upper": hits[-1] if hits else math.nan, "values": hits, "step": step}
    return bands
