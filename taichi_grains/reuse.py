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
trajectories, are skipped). A source row is used only when its columns are exactly those a run
gives now (a table written by an older version with other columns is not copied from) and its
series file is present and holds the same config. Everything else runs.

This module imports no Taichi.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Mapping, Sequence

from .config import ENGINE_REVISION, SimulationConfig
from .errors import ConfigError

__all__ = ["ReuseIndex", "reuse_index"]

# Options that change a row or a series (the adaptive options only change which points run).
ANALYSIS_OPTIONS = ("transient", "criterion", "height_stride", "n_compartments")
# Columns a copied row does not take from its source: the point's place in its own table.
_PLACE_COLUMNS = ("index", "adaptive_round", "adaptive_role")


def _run_columns(criterion: Mapping) -> frozenset:
    """The data columns of a row run now with ``criterion`` (``sweep._reduce_point``'s, plus
    ``wall_seconds``), found without a simulation: a failed, empty run gives the same keys."""
    import numpy as np

    from .sweep import _reduce_point

    empty = np.zeros(0)
    rec = _reduce_point(SimulationConfig(), {"status": 1, "message": "", "frames": 0,
                                             "steps": 0}, empty, empty, None, None, None,
                        dict(criterion))
    return frozenset(rec["row"]) | {"wall_seconds"}


def _table_stems(entry) -> list[str]:
    """Sweep-table stems named by one ``reuse`` entry (a table or a folder)."""
    from .sweep import _stem

    path = os.fspath(entry)
    if os.path.isdir(path):
        found = set()
        for ext in ("npz", "csv"):
            for name in glob.glob(os.path.join(path, "**", f"*.{ext}"), recursive=True):
                if any(part.endswith(".points") for part in name.split(os.sep)):
                    continue
                found.add(_stem(name))
        return sorted(found)
    stem = _stem(path)
    if not (os.path.exists(stem + ".npz") or os.path.exists(stem + ".csv")):
        raise ConfigError(f"reuse={entry!r} is invalid: there is no sweep table ({stem}.npz or"
                          f" {stem}.csv) and no folder at that path. Give the stem of a finished"
                          " tg.sweep table or a folder holding such tables.")
    return [stem]


class ReuseIndex:
    """Finished points of other sweep tables, by config, that a new sweep may copy.

    Built by ``reuse_index``. ``records(indices, configs)`` gives the copied records of the
    points it can serve; ``copied`` counts them over the index's life.
    """

    def __init__(self, points: Mapping[str, tuple], columns: frozenset):
        self._points = dict(points)  # config JSON -> (stem, index in that table, row)
        self._columns = columns
        self._tables: dict = {}
        self.copied = 0

    def __len__(self) -> int:
        return len(self._points)

    def _series(self, stem: str, index: int):
        from .sweep import SweepResult

        if stem not in self._tables:
            self._tables[stem] = SweepResult.load(stem)
        try:
            return self._tables[stem].series(index)
        except ConfigError:  # no series file (a table kept as its CSV), or another config's
            return None

    def record(self, config: SimulationConfig) -> dict | None:
        """``{"row": ..., "series": ...}`` of a finished point with ``config``, or None."""
        hit = self._points.get(config.to_json())
        if hit is None:
            return None
        stem, index, row = hit
        series = self._series(stem, index)
        if series is None:
            return None
        data = {k: v for k, v in row.items() if k in self._columns}
        data["wall_seconds"] = 0.0
        return {"row": data, "series": series}

    def records(self, indices: Sequence[int], configs) -> dict[int, dict]:
        """``{index: record}`` for the points of ``indices`` (``configs[index]``) found here."""
        out = {}
        for i in indices:
            rec = self.record(configs[i])
            if rec is not None:
                out[i] = rec
        self.copied += len(out)
        return out


def reuse_index(reuse, options: Mapping, exclude: str | None = None) -> ReuseIndex | None:
    """The finished points of the tables named by ``reuse`` that a sweep with the analysis
    ``options`` may copy; None when ``reuse`` is None or empty.

    ``reuse``: a path or a sequence of paths (sweep-table stems or folders, see the module
    docstring). ``exclude``: the stem of the sweep being run (its own rows resume instead).
    A source table must have the same engine revision and the same analysis options; its
    other tables are left alone. The first table (in sorted path order) holding a config wins;
    every copy of a config is the same run, so which one is copied does not matter.
    """
    from .sweep import _point_values, _read_table, _stem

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
    skip = _stem(exclude) if exclude is not None else None
    points: dict = {}
    for entry in entries:
        explicit = not os.path.isdir(os.fspath(entry))
        for stem in _table_stems(entry):
            if skip is not None and os.path.abspath(stem) == os.path.abspath(skip):
                continue
            try:
                meta, rows = _read_table(stem)
                grid = {k: v for k, v in meta["grid"]}
                base = meta["base_config"]
                theirs = {k: meta["options"].get(k) for k in ANALYSIS_OPTIONS}
                revision = meta.get("engine_revision")
            except (ConfigError, KeyError, TypeError, ValueError):
                if explicit:
                    raise
                continue  # a folder's .npz that is not a sweep table (a trajectory, ...)
            if revision != ENGINE_REVISION or theirs != wanted:
                continue
            base_config = SimulationConfig.from_dict(base)
            for row in rows:
                if set(row) - set(_PLACE_COLUMNS) - set(grid) != columns:
                    continue
                values = _point_values(grid, int(row["index"]))
                key = base_config.replace(**values).to_json()
                points.setdefault(key, (stem, int(row["index"]), row))
    return ReuseIndex(points, columns)
