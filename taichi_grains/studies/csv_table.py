"""The CSV twin of a sweep table: typed cells written and read back exactly.

``<out>.csv`` holds the same rows as ``<out>.npz`` for people and spreadsheets; its header rows
carry each column's type (``CSV_TYPES``), so reading it back gives the same values.
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Sequence

from ..errors import ConfigError
from ..jsonutil import dumps
from .table_format import EXPECTED_TABLE, FORMAT_VERSION, READABLE_VERSIONS, SWEEP_KIND
from .values import python_scalar


def csv_cell(text: str):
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

def typed_cell(text: str, kind: str):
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

CSV_FIX = ("restore the file (e.g. git checkout, or rewrite it from its .npz with"
            " SweepResult.load and sweep._write_tables) or rerun the sweep into a new out path")

def read_csv_table(path: str) -> tuple[dict, list]:
    """``parse_csv_table``; a file that is not text (a damaged one: bytes that are not UTF-8,
    NUL bytes) is a ``ConfigError`` naming it too."""
    try:
        return parse_csv_table(path)
    except ConfigError:
        raise
    except (UnicodeDecodeError, csv.Error, OSError) as err:
        raise ConfigError(f"{path} cannot be read as a sweep table's CSV ({type(err).__name__}:"
                          f" {err}); the file is damaged; expected {EXPECTED_TABLE} or its"
                          " .csv.") from None


def parse_csv_table(path: str) -> tuple[dict, list]:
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
                              f" expected {EXPECTED_TABLE} or its .csv.")
        found = re.search(r", format (\d+)(,|$)", first.rstrip("\n"))
        if found is None:
            raise ConfigError(f"{path}, line 1: no format version in {first.strip()[:100]!r}"
                              f" (expected '..., format {FORMAT_VERSION}, hash ...'); the file"
                              f" is damaged: {CSV_FIX}.")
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
                                      f" {CSV_FIX}.") from None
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
                              f" {CSV_FIX}.")
    columns: dict[str, list] = {}
    for name in names:
        if types is None:
            cells = [csv_cell(r[name]) for r in raw]
            if any(isinstance(c, str) for c in cells):  # one text cell: the column is text
                cells = [r[name] for r in raw]
        else:
            cells = []
            for row_number, r in enumerate(raw, start=1):
                try:
                    cells.append(typed_cell(r[name], types[name]))
                except (ValueError, TypeError) as err:
                    raise ConfigError(f"{path}: row {row_number}, column {name!r}: {r[name]!r}"
                                      f" is not a {types[name]} as the '# types:' line says"
                                      f" ({err}). The file is damaged: {CSV_FIX}.") from None
        columns[name] = cells
    rows = [{name: columns[name][i] for name in columns} for i in range(len(raw))]
    return meta, rows

CSV_TYPES = ("int", "float", "bool", "str", "json")
"""Column types of the CSV's ``# types:`` header line: int, float (``repr``; ``nan`` for every
non-finite float, which the ``.npz`` keeps as NaN too), bool (True/False), str (the text as is,
also when it looks like a number) and json (a column of mixed types, e.g. a grid key with a None
value, shown as "": every cell is strict JSON)."""

def column_type(values: Sequence) -> str:
    kinds = {type(python_scalar(v)) for v in values}
    for name, kind in (("bool", bool), ("int", int), ("float", float), ("str", str)):
        if kinds == {kind}:
            return name
    return "json"

def csv_text(value, kind: str) -> str:
    """A cell of a column of type ``kind`` (``CSV_TYPES``): plain Python forms, never a repr of
    a NumPy scalar."""
    value = python_scalar(value)
    if kind == "json":
        return dumps(value)
    if kind == "float":
        return repr(float(value)) if math.isfinite(value) else "nan"
    if kind == "int":
        return str(int(value))
    return str(value)

def csv_rows(path: str) -> int:
    """Data rows of an existing CSV table (0 if it cannot be read)."""
    try:
        with open(path, encoding="utf-8") as handle:
            lines = [line for line in handle if line.strip() and not line.startswith("#")]
    except OSError:
        return 0
    return max(0, len(lines) - 1)
