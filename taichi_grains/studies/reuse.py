"""Reuse finished runs across sweep tables: a point another table already ran is copied.

The engine is bitwise deterministic, and a system's trajectory does not depend on the batch it
runs in (``tests/test_reuse.py`` checks both through ``tg.sweep``). So a sweep point whose
``SimulationConfig`` equals, field for field, that of a finished point of another sweep table,
with the same analysis options (``transient``, ``criterion``, ``height_stride``,
``n_compartments``) and the same engine revision, would produce that point's row and series bit
for bit. ``tg.sweep(..., reuse=[...])`` and ``tg.adaptive_sweep(..., reuse=[...])`` copy such
points instead of running them.

The paper's sweeps overlap a lot (docs/performance.md#reuse-and-batches): Fig. 4 (a)'s wet
line at 70 Hz, (b)'s N = 700, (c)'s St_c = 40 and (d)'s e_inf = 0.91 are one configuration (39
of the 312 Fig. 4 runs); Fig. 3's lines at f >= 50 Hz, Gamma >= 10 are Fig. 4 (a)'s wet lines;
the kink scan's seed 1 is Fig. 3's 70 Hz line.

A copied row keeps every column of the source row except ``wall_seconds``, which is 0.0: the
time this table spent on the point (the source table keeps the run's time). Its series file is
written from the source's, so ``SweepResult.series`` works on it as on a run point.

What counts as a source: each ``reuse`` entry is a sweep table (its stem, ``.npz`` or ``.csv``)
or a folder, searched recursively for sweep tables (``*.npz``, and ``*.csv`` without an
``.npz``; files in ``.points`` folders and files that are not sweep tables, such as
trajectories, are skipped). A source row is used only when

* its columns are exactly those a run gives now (a table of an older version with other
  columns is not copied from);
* its series file is present and holds the same config (a table rewritten since the index
  was built is not trusted);
* it follows from that series with today's analysis code: the period class, its spectral fits
  and the T~ statistics are recomputed from the stored z_cm(t) and T~(t), and the kink columns
  too where the stored heights are the ones they come from (``height_stride = KINK_STRIDE``).
  This catches a row written before a change of ``classify_period``'s defaults or of the
  transient rule, which the engine revision does not cover. It costs ~60 ms per copy.

Everything else runs. Copies are written through the sweep's own writer, ``batch_size`` at a
time, so at most that many series are in memory.

Not checked: the backend. The tables do not record it, and bitwise determinism holds on one
backend (the CPU here); do not give a table computed on a GPU backend as a source for a CPU
sweep, or the other way round.

This module imports no Taichi.
"""

from __future__ import annotations

import glob
import math
import os
from collections.abc import Callable, Mapping, Sequence

from ..config import SimulationConfig
from ..errors import ConfigError

__all__ = ["ReuseIndex", "copy_finished", "reuse_index"]

# Options that change a row or a series (the adaptive options only change which points run).
ANALYSIS_OPTIONS = ("transient", "criterion", "height_stride", "n_compartments")
# Columns a copied row does not take from its source: the point's place in its own table.
_PLACE_COLUMNS = ("index", "adaptive_round", "adaptive_role")


def _run_columns(criterion: Mapping) -> frozenset:
    """The data columns of a row run now with ``criterion`` (``sweep._reduce_point``'s, plus
    ``wall_seconds``), found without a simulation: a failed, empty run gives the same keys."""
    import numpy as np

    from .reduce import reduce_point

    empty = np.zeros(0)
    rec = reduce_point(SimulationConfig(), {"status": 1, "message": "", "frames": 0,
                                             "steps": 0}, empty, empty, None, None, None,
                        dict(criterion))
    return frozenset(rec["row"]) | {"wall_seconds"}


def _table_stems(entry) -> list[str]:
    """Sweep-table stems named by one ``reuse`` entry (a table or a folder)."""
    from .table import table_stem

    path = os.fspath(entry)
    if os.path.isdir(path):
        found = set()
        for ext in ("npz", "csv"):
            pattern = os.path.join(glob.escape(path), "**", f"*.{ext}")
            for name in glob.glob(pattern, recursive=True):
                if any(part.endswith(".points") for part in name.split(os.sep)):
                    continue
                found.add(table_stem(name))
        return sorted(found)
    stem = table_stem(path)
    if not (os.path.exists(stem + ".npz") or os.path.exists(stem + ".csv")):
        raise ConfigError(f"reuse={entry!r} is invalid: there is no sweep table ({stem}.npz or"
                          f" {stem}.csv) and no folder at that path. Give the stem of a finished"
                          " tg.sweep table or a folder holding such tables.")
    return [stem]


class ReuseIndex:
    """Finished points of other sweep tables, by config, that a new sweep may copy.

    Built by ``reuse_index``. ``holds(config)`` says whether it may serve a point (no file
    read); ``record(config)`` reads and checks one copy; ``copied`` counts the copies handed
    out over the index's life. ``copy_finished`` drives both for a sweep.
    """

    def __init__(self, points: Mapping[str, tuple], columns: frozenset, options: Mapping):
        self._points = dict(points)  # config JSON -> (stem, index in that table, row)
        self._columns = columns
        self._options = dict(options)
        self.copied = 0

    def __len__(self) -> int:
        return len(self._points)

    def holds(self, config: SimulationConfig) -> bool:
        """Whether some source table has finished a point with ``config`` (no file read)."""
        return config.to_json() in self._points

    def record(self, config: SimulationConfig) -> dict | None:
        """``{"row": ..., "series": ...}`` of a finished point with ``config``, or None when
        there is none, its series file is missing or unreadable, holds another config (the
        table was rewritten since the index was built), or the row does not follow from the
        series with today's analysis code (``_consistent``)."""
        from .table import read_series

        hit = self._points.get(config.to_json())
        if hit is None:
            return None
        stem, index, row = hit
        try:
            series = read_series(stem, index, config)
        except ConfigError:
            return None
        data = {k: v for k, v in row.items() if k in self._columns}
        if not _consistent(config, data, series, self._options):
            return None
        data["wall_seconds"] = 0.0
        self.copied += 1
        return {"row": data, "series": series}


def copy_finished(sources: ReuseIndex | None, items: Sequence, config_of: Callable,
                  chunk: int, finish: Callable) -> list:
    """Copy what ``sources`` holds of ``items`` (``config_of(item)`` is an item's config),
    ``chunk`` points at a time through ``finish(items, records)`` (the sweep's own writer, so
    the table is rewritten after each chunk and at most ``chunk`` series are in memory).
    Returns the items left to run, in order: those no source holds, and those whose copy
    failed its checks (``ReuseIndex.record``)."""
    items = list(items)
    if sources is None:
        return items
    wanted = [k for k, item in enumerate(items) if sources.holds(config_of(item))]
    copied: set = set()
    for start in range(0, len(wanted), max(1, int(chunk))):
        done = []
        for k in wanted[start:start + chunk]:
            rec = sources.record(config_of(items[k]))
            if rec is not None:
                done.append((k, rec))
        if done:
            finish([items[k] for k, _ in done], [rec for _, rec in done])
            copied.update(k for k, _ in done)
    return [item for k, item in enumerate(items) if k not in copied]


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _consistent(config: SimulationConfig, row: Mapping, series: Mapping,
                options: Mapping) -> bool:
    """Does ``row`` follow from ``series`` with the analysis code of today? The period class,
    its spectral fits and the T~ statistics are recomputed from the stored z_cm(t) and T~(t)
    (``sweep._reduce_point``), and so are the kink columns where the stored heights are the
    ones they are computed from (``height_stride == KINK_STRIDE``). A row written by an older
    analysis (another ``classify_period`` default, another transient rule) is not copied."""
    from .reduce import KINK_STRIDE, reduce_point

    if "zcm" not in series or "T_rescaled" not in series:
        return False
    heights = series.get("compartment_height")
    frames = series.get("compartment_frames")
    shared = options.get("height_stride") == KINK_STRIDE and heights is not None
    info = {"status": row["status"], "message": row["message"], "frames": row["n_frames"],
            "steps": row["steps"]}
    again = reduce_point(config, info, series["zcm"], series["T_rescaled"], heights, frames,
                          options.get("transient"), dict(options.get("criterion") or {}),
                          heights if shared else None, frames if shared else None)["row"]
    return all(_same(row[k], again[k]) for k in again
               if shared or not k.startswith("kink_"))


def _read_source(stem: str):
    """``(grid, base config, analysis options, the engine revision it records, the one its
    points would run on now, rows)`` of a sweep table;
    raises ``ConfigError`` (a damaged table, one from another version) or ``OSError``."""
    from .table import read_table, sweep_revision

    meta, rows = read_table(stem)
    try:
        grid = {k: v for k, v in meta["grid"]}
        base = SimulationConfig.from_dict(meta["base_config"])
        options = dict(meta["options"])
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise ConfigError(f"{stem}: its stored config, grid or options cannot be read"
                          f" ({type(err).__name__}: {err})") from None
    return grid, base, {k: options.get(k) for k in ANALYSIS_OPTIONS}, \
        meta.get("engine_revision"), sweep_revision(base, grid), rows


def reuse_index(reuse, options: Mapping, exclude: str | None = None) -> ReuseIndex | None:
    """The finished points of the tables named by ``reuse`` that a sweep with the analysis
    ``options`` may copy; None when ``reuse`` is None or empty.

    ``reuse``: a path or a sequence of paths (sweep-table stems or folders, see the module
    docstring). ``exclude``: the stem of the sweep being run (its own rows resume instead).
    A source table must have the same engine revision and the same analysis options; its
    other tables are left alone. A table named directly that cannot be read is a
    ``ConfigError``; in a folder such files are skipped. The first table (in sorted path order)
    holding a config wins; every copy of a config is the same run, so which one is copied does
    not matter.
    """
    from .table import table_stem
    from .values import point_values

    if reuse is None:
        return None
    entries = [reuse] if isinstance(reuse, (str, os.PathLike)) else list(reuse)
    if not entries:
        return None
    for entry in entries:
        if not isinstance(entry, (str, os.PathLike)):
            raise ConfigError(f"reuse={reuse!r} is invalid: {entry!r} is not a path. Give a path"
                              " or a list of paths (sweep-table stems or folders), or None.")
    wanted = {k: options.get(k) for k in ANALYSIS_OPTIONS}
    columns = _run_columns(wanted.get("criterion") or {})
    skip = os.path.realpath(table_stem(exclude)) if exclude is not None else None
    points: dict = {}
    for entry in entries:
        explicit = not os.path.isdir(os.fspath(entry))
        for stem in _table_stems(entry):
            if skip is not None and os.path.realpath(stem) == skip:
                continue
            try:
                grid, base, theirs, revision, current, rows = _read_source(stem)
                if revision != current or theirs != wanted:
                    continue
                found = []
                for row in rows:
                    if set(row) - set(_PLACE_COLUMNS) - set(grid) != columns:
                        continue
                    index = int(row["index"])
                    found.append((base.replace(**point_values(grid, index)).to_json(),
                                  (stem, index, row)))
            except (ConfigError, OSError, KeyError, TypeError, ValueError, IndexError) as err:
                if explicit:
                    raise ConfigError(f"reuse={os.fspath(entry)!r} is invalid: {stem} is not a"
                                      f" readable sweep table ({err}). Give the stem of a"
                                      " finished tg.sweep table, or leave it out of reuse=.")\
                        from None
                continue  # a folder's file that is not a sweep table (a trajectory, ...)
            for key, hit in found:
                points.setdefault(key, hit)
    return ReuseIndex(points, columns, wanted)
