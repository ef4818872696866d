"""The sweep table format, shared by ``sweep``, ``adaptive_sweep`` and ``reuse``.

A sweep into ``out`` writes ``<out>.npz`` (kind-tagged: base config, grid, options, engine
revision, a hash of them, and the rows as strict JSON), ``<out>.csv`` (the same rows, typed) and
one series file per finished point in ``<out>.points/``; every file is written atomically, and a
file lock on ``<out>.lock`` keeps a second sweep out. ``SweepResult`` holds a table read back.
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
import time as _time
from collections.abc import Mapping

import filelock
import numpy as np

from ..config import SimulationConfig
from ..errors import ConfigError
from ..io.atomic import atomic_write
from ..io.npz import READ_ERRORS as NPZ_READ_ERRORS
from ..jsonutil import dumps
from ..revisions import engine_revision
from .csv_table import column_type, csv_rows, csv_text, read_csv_table
from .table_format import (
    EXPECTED_TABLE,
    FORMAT_VERSION,
    READABLE_VERSIONS,
    STALE_TMP_SECONDS,
    SWEEP_KIND,
    TRAJECTORY_KIND,
    MissingTable,
)
from .values import decode_value, encode_value, point_values, row_from_json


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
        return point_values(self.grid, index)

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
        stem = table_stem(path)
        meta, rows = read_table(stem)
        try:
            grid = {k: [decode_value(v) for v in vals] for k, vals in meta["grid"]}
            base = SimulationConfig.from_dict(meta["base_config"])
            options = meta["options"]
        except (KeyError, TypeError, ValueError) as err:
            # Name the file read: the .npz, or the .csv where it is kept alone.
            source = stem + (".npz" if os.path.exists(stem + ".npz") else ".csv")
            if isinstance(err, ConfigError):
                raise ConfigError(f"{source}: the sweep's stored config cannot be read by"
                                  f" this version of taichi_grains: {err}") from None
            raise ConfigError(f"{source}: the sweep table's meta_json is incomplete"
                              f" ({type(err).__name__}: {err}); expected a table written by"
                              " tg.sweep.") from None
        return cls(stem, base, grid, options, rows)

def read_series(stem: str, index: int, expected: SimulationConfig) -> dict:
    """The series arrays of point ``index`` of the table ``stem``, whose config must be
    ``expected`` (``SweepResult.series``, and ``reuse`` for the copies it makes). A missing,
    unreadable or foreign point file is a ``ConfigError`` that says so."""
    path = series_path(stem, index)
    if not os.path.exists(path):
        raise ConfigError(f"{path}: no series for point {index} of the sweep {stem}"
                          " (not finished yet, or the .points folder was moved): rerun the"
                          " sweep with the same arguments to compute it.")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except NPZ_READ_ERRORS as err:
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
        why = config_changes(stored.to_dict(), expected.to_dict())
    if stored != expected:
        raise ConfigError(
            f"{path} holds the series of a different config than point {index} of the table"
            f" {stem}.npz: {why or 'the configs differ'}. Another sweep wrote into this"
            " .points folder (two grids into one out?). Rerun the sweep into a new out path.")
    return arrays

def read_table(stem: str) -> tuple[dict, list]:
    """``(meta, rows)`` of the table ``<stem>.npz``; ``ConfigError`` for anything else."""
    path = stem + ".npz"
    if not os.path.exists(path) and os.path.exists(stem + ".csv"):
        return read_csv_table(stem + ".csv")
    if not os.path.exists(path):
        raise MissingTable(f"{path}: no such file; expected {EXPECTED_TABLE}.")
    try:
        with open(path, "rb") as handle:
            magic = handle.read(4)
        if magic not in (b"PK\x03\x04", b"PK\x05\x06"):
            raise ConfigError(f"{path} is not an .npz (zip) file; expected {EXPECTED_TABLE}.")
        with np.load(path, allow_pickle=False) as data:
            files = set(data.files)
            kind = str(data["kind"]) if "kind" in files else None
            if kind is None and {"config_json", "position"} <= files:
                kind = TRAJECTORY_KIND
            if kind == TRAJECTORY_KIND:
                raise ConfigError(f"{path} is a trajectory file (kind {TRAJECTORY_KIND!r}), not"
                                  " a sweep table: read it with tg.Trajectory.load; expected"
                                  f" {EXPECTED_TABLE}.")
            if kind is not None and kind != SWEEP_KIND:
                raise ConfigError(f"{path} has kind {kind!r}; expected {EXPECTED_TABLE}.")
            if kind is None and not {"meta_json", "rows_json"} <= files:
                raise ConfigError(f"{path} has no kind tag and no sweep meta_json (arrays:"
                                  f" {sorted(files)}); expected {EXPECTED_TABLE}.")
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
    except NPZ_READ_ERRORS as err:
        raise ConfigError(f"{path} cannot be read as a sweep table ({type(err).__name__}:"
                          f" {err}); the file is truncated or damaged; expected"
                          f" {EXPECTED_TABLE}.") from None
    if (not isinstance(meta, dict) or not isinstance(rows, list)
            or not all(isinstance(r, dict) for r in rows)):
        raise ConfigError(f"{path}: meta_json/rows_json are not a sweep's; expected"
                          f" {EXPECTED_TABLE}.")
    return meta, [row_from_json(r) for r in rows]

def table_stem(path) -> str:
    path = os.fspath(path)
    root, ext = os.path.splitext(path)
    return root if ext in (".npz", ".csv") else path

def series_path(stem: str, index: int) -> str:
    return os.path.join(stem + ".points", f"{index:06d}.npz")

def sweep_revision(base: SimulationConfig, grid: Mapping):
    """The engine revision a sweep's points run on (``SimulationConfig.engine_revision``), or
    the sorted list of both engines' when the grid's ``depth`` values put points on each."""
    revisions = {engine_revision(depth) for depth in grid.get("depth", [base.depth])}
    return revisions.pop() if len(revisions) == 1 else sorted(revisions, key=str)


def table_meta(base: SimulationConfig, grid: Mapping, options: Mapping) -> dict:
    return {"base_config": base.to_dict(),
            "engine_revision": sweep_revision(base, grid),
            # A list of pairs: the key order (the product's order) survives sort_keys.
            "grid": [[k, [encode_value(v) for v in vals]] for k, vals in grid.items()],
            "options": dict(options)}

def meta_hash(meta: Mapping) -> str:
    return hashlib.sha256(dumps(meta, sort_keys=True).encode()).hexdigest()[:16]

def config_changes(old: Mapping, new: Mapping, prefix: str = "") -> str:
    """``"key: old -> new; ..."`` for the keys where two config dicts differ."""
    return "; ".join(f"{prefix}{key}: {old.get(key)!r} -> {new.get(key)!r}"
                     for key in sorted(set(new) | set(old)) if new.get(key) != old.get(key))

def check_resume(stem: str, meta: dict, old: dict) -> None:
    """Refuse to mix points of a different sweep into ``stem``; say what changed."""
    changes = []
    base_changes = config_changes(old["base_config"], meta["base_config"], "base_config.")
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

def write_tables(stem: str, meta: dict, digest: str, rows: list) -> None:
    rows = sorted(rows, key=lambda r: r["index"])
    if not rows and os.path.exists(stem + ".csv") and csv_rows(stem + ".csv"):
        raise ConfigError(f"{stem}.csv holds {csv_rows(stem + '.csv')} finished rows, and"
                          " writing this sweep's empty table would erase them: resume from it"
                          " (the same arguments) or use another out path.")
    arrays = {"kind": np.array(SWEEP_KIND),
              "meta_json": np.array(dumps(meta, sort_keys=True)),
              "rows_json": np.array(dumps(rows)),
              "hash": np.array(digest), "format_version": np.array(FORMAT_VERSION),
              "base_config_json": np.array(dumps(meta["base_config"], sort_keys=True))}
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
    text.write(f"# base_config: {dumps(meta['base_config'], sort_keys=True)}\n")
    text.write(f"# grid: {dumps(meta['grid'], sort_keys=True)}\n")
    text.write(f"# options: {dumps(meta['options'], sort_keys=True)}\n")
    text.write(f"# engine_revision: {dumps(meta.get('engine_revision'))}\n")
    if rows:
        names = list(rows[0])
        types = {name: column_type([r.get(name) for r in rows]) for name in names}
        text.write(f"# types: {dumps(types)}\n")
        writer = csv.DictWriter(text, fieldnames=names, lineterminator="\n")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: csv_text(r[k], types[k]) for k in names if k in r})
    atomic_write(stem + ".csv", lambda h: h.write(text.getvalue().encode()))

def write_series(stem: str, index: int, config: SimulationConfig, series: Mapping) -> None:
    arrays = dict(series)
    arrays["config_json"] = np.array(config.to_json())
    atomic_write(series_path(stem, index), lambda h: np.savez(h, **arrays))

def table_lock(stem: str) -> filelock.BaseFileLock:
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

def remove_stale_temporaries(stem: str, now: float | None = None) -> list[str]:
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

def resumed_rows(stem: str, meta: dict, caller: str, check=None) -> tuple[bool, list]:
    """With the lock held: clean stale temporaries, then read the finished rows of an existing
    table at ``stem`` after checking it (``check(old_meta)`` first, then ``check_resume``).
    Returns (a table existed, its rows)."""
    remove_stale_temporaries(stem)
    # A table kept as its .csv alone (e.g. committed without the .npz) is resumed from the
    # CSV's rows; the next write recreates the .npz.
    if not os.path.exists(stem + ".npz") and not os.path.exists(stem + ".csv"):
        return False, []
    try:
        old, rows = read_table(stem)
    except ConfigError as err:
        raise ConfigError(f"{caller}(out={stem!r}) cannot resume: {err} Use another out"
                          " path.") from None
    if check is not None:
        check(old)
    check_resume(stem, meta, old)
    return True, rows
