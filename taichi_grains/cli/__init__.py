"""Command line: ``python -m taichi_grains {simulate,sweep,analyse,render} ...`` (or the
``taichi-grains`` script; see ``--help``).

One module per command, each with ``add_command(subparsers)`` and ``run(args) -> exit code``:

* ``simulate --out run.h5`` (``simulate``): run one system, streamed to ``.h5`` (an
  interrupted or failed run keeps its frames) or kept in memory and written to ``.npz``.
* ``sweep --grid gamma=10,20 --out table`` (``sweep``): a resumable grid of runs around a base
  config, written to ``<out>.csv`` and ``<out>.npz``.
* ``analyse run.h5`` (``analyse``; alias ``analyze``): the period classification of the c.m.
  height, the steady T~ mean and standard deviation, the kink summary, and a spectrum PNG.
* ``render run.h5`` (``render``): a snapshot PNG and a time-space PNG.

``config_flags`` holds the flags that make a ``SimulationConfig`` (``--config``, one flag per
scalar field, the laws and friction; shared by simulate and sweep), ``common`` the exit codes
and what the commands that read a saved run share. ``analyse`` and ``render`` do not import
Taichi.

Exit codes: 0 done; 1 the run stopped on an invalid state (``SimulationError``) or its output
could not be written (the frames made are kept); 2 a ``ConfigError`` (bad flag, bad file: one
line on stderr, no traceback) or a flag argparse refuses; 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import sys

from ..errors import ConfigError
from . import analyse, render, simulate, sweep
from .common import EXIT_CONFIG_ERROR, EXIT_INTERRUPTED

__all__ = ["build_parser", "main"]

COMMANDS = (simulate, sweep, analyse, render)
"""The command modules, in the order ``--help`` lists them."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m taichi_grains``: ``--version`` and the subcommands,
    each of which sets ``handler`` to the function that runs it (docs/cli.md is generated from
    it)."""
    from .. import __version__

    parser = argparse.ArgumentParser(prog="python -m taichi_grains",
                                     description="Vibrated dry and wet granular layers.")
    parser.add_argument("--version", action="version", version=f"taichi_grains {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_command(sub)
    return parser


def main(argv=None) -> int:
    """Run the command line on ``argv`` (default: ``sys.argv[1:]``) and return its exit code; a
    ConfigError anywhere prints its one-line message and exits 2, Ctrl-C exits 130."""
    try:
        args = build_parser().parse_args(argv)
        return args.handler(args)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_CONFIG_ERROR
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
