"""``sweep --grid gamma=10,20 --out table``: a resumable grid of runs around a base config.

The base config comes from ``--config`` and the field and law flags (``config_flags``); the grid
from ``--grid FIELD=V1,V2,...`` (repeatable) and ``--grid-file`` (a JSON or TOML table of
fields to lists). ``studies.sweep.sweep`` runs the cartesian product and writes ``<out>.csv``
and ``<out>.npz`` with the period class, T~ and the kink columns of every point; rerunning the
same command resumes it. Only scalar ``SimulationConfig`` fields can be swept from here (laws
and friction: ``tg.sweep`` from Python).

Exit codes: 0 done; 2 a ``ConfigError`` (bad flag, grid or file); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import json

from ..errors import ConfigError
from .common import EXIT_OK, add_no_progress_flag, add_transient_flag, init_engine
from .config_flags import add_config_flags, config_from_args, scalar_fields


def add_command(sub):
    """The ``sweep`` subcommand: the config flags, the grid and the run options."""
    p = sub.add_parser(
        "sweep", help="a resumable grid of runs around a base config (tg.sweep)",
        description="Run the cartesian product of the grid around the base config (--config"
                    " and the field flags) and write a resumable CSV/NPZ table with the period"
                    " class, T~ and the kink columns of every point. Rerunning the same command"
                    " resumes it.")
    add_config_flags(p)
    g = p.add_argument_group("grid")
    g.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2,...",
                   help="a SimulationConfig field and its values, e.g. --grid gamma=10,20,30"
                        " (repeat for more fields; 'none' for None)")
    g.add_argument("--grid-file", default=None, metavar="FILE",
                   help="a JSON or TOML file mapping fields to lists of values, e.g."
                        " {\"gamma\": [10, 20], \"seed\": [1, 2]}")
    group = p.add_argument_group("run")
    group.add_argument("--out", required=True, help="output stem (writes <out>.csv, <out>.npz)")
    group.add_argument("--batch-size", type=int, default=None,
                       help="systems per engine (default: the CPU cores)")
    group.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    add_transient_flag(group)
    add_no_progress_flag(group)
    p.set_defaults(handler=run)
    return p


def run(args) -> int:
    """Run ``sweep``: build the base config and the grid, run it, print the table."""
    from ..studies.sweep import sweep

    base = config_from_args(args)
    grid = _grid_from_args(args)
    from ..io.atomic import check_writable

    check_writable(f"{args.out}.csv", "--out")  # before the engine starts
    init_engine(threads=args.threads)
    result = sweep(base, out=args.out, batch_size=args.batch_size,
                   progress=not args.no_progress, transient=args.transient, **grid)
    keys = list(grid)
    print(" ".join(f"{k:>12}" for k in keys) + "  period   T~_mean  kink windows")
    for row in result.rows:
        print(" ".join(f"{row[k]!s:>12}" for k in keys)
              + f"  {row['period']:>6}  {row['T_mean']:8.4f}  {row.get('kink_fraction', 0):.2f}")
    print(f"wrote {result.path}.csv and {result.path}.npz ({len(result.rows)} points)")
    return EXIT_OK


def _grid_value(field: str, text: str):
    kinds = {name: (kind, optional) for name, kind, optional in scalar_fields()}
    if field not in kinds:
        raise ConfigError(f"--grid {field}=...: {field!r} is not a scalar SimulationConfig"
                          f" field; use one of {sorted(kinds)} (laws and friction: sweep them"
                          " from Python with tg.sweep).")
    kind, optional = kinds[field]
    if optional and text.strip().lower() == "none":
        return None
    try:
        if kind is bool:
            return {"true": True, "false": False}[text.strip().lower()]
        return kind(text)
    except (ValueError, KeyError):
        raise ConfigError(f"--grid {field}={text}: {text!r} is not a {kind.__name__}; give"
                          f" values like {field}=" + ("true,false" if kind is bool else
                                                       "10,20,30")) from None


def _read_grid_file(path: str) -> dict:
    """The table of ``--grid-file`` (JSON, or TOML for a ``.toml`` name): field -> values."""
    try:
        if path.endswith(".toml"):
            import tomllib

            with open(path, "rb") as handle:
                data = tomllib.load(handle)
        else:
            with open(path, encoding="utf-8") as handle:
                data = json.load(handle)
    except (OSError, ValueError) as err:
        raise ConfigError(f"--grid-file {path} cannot be read ({err}); expected a JSON or"
                          " TOML table of fields to lists, e.g. {\"gamma\": [10, 20]}.")\
            from None
    if not isinstance(data, dict) or not all(isinstance(v, list) for v in data.values()):
        raise ConfigError(f"--grid-file {path} must map each field to a list of values,"
                          " e.g. {\"gamma\": [10, 20]}.")
    return {field: [_grid_value(field, str(v)) if not isinstance(v, (int, float))
                    or isinstance(v, bool) else v for v in values]
            for field, values in data.items()}


def _grid_from_args(a) -> dict:
    grid: dict = _read_grid_file(a.grid_file) if a.grid_file else {}
    for item in a.grid:
        field, sep, values = item.partition("=")
        if not sep or not values:
            raise ConfigError(f"--grid {item!r} is invalid: write FIELD=V1,V2,... e.g."
                              " --grid gamma=10,20,30.")
        grid[field.strip()] = [_grid_value(field.strip(), v) for v in values.split(",")]
    if not grid:
        raise ConfigError("sweep needs a grid: --grid FIELD=V1,V2,... or --grid-file FILE.")
    return grid
