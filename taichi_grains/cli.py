"""Command line: ``python -m taichi_grains {simulate,analyse,render} ...`` (see ``--help``).

* ``simulate --out run.h5``: run one system. Every scalar ``SimulationConfig`` field has a flag
  named after it (``--n-particles``, ``--gamma``, ``--periodic-z``, ...; derived from the
  dataclass, with its default and the first sentence of its documentation as help); the laws
  have their own flags (``--law`` and its parameters, ``--mu``/``--beta0`` for rough spheres).
  ``--config file.json`` starts from a JSON file in ``SimulationConfig.to_dict()`` form (fields
  it leaves out keep their defaults), or from the config of a saved run (``.npz``/``.h5``);
  flags given on the command line override it.

  Output: ``.h5``/``.hdf5`` streams the frames into HDF5 as they are made
  (``simulation.to_file.simulate_to_file``): memory stays at one chunk, and whatever stops the run
  (Ctrl-C, an invalid state, a failed write, a kill) leaves the file with every frame written so
  far, marked ``complete = false`` with the reason in its metadata. This is the recommended
  output. ``.npz`` keeps the whole run in memory and writes it at the end (as before); if the
  run stops on an invalid state or Ctrl-C, the frames so far go to ``<out>.partial.npz``, and
  if the final save fails the run is written to the temporary folder instead.

* ``analyse run.h5``: the period classification of the c.m. height, the steady T~ mean and
  standard deviation, the kink summary, and a spectrum PNG.
* ``render run.h5``: a snapshot PNG and a time-space PNG.

Exit codes: 0 done; 1 the run stopped on an invalid state (``SimulationError``) or its output
could not be written (the frames made are kept, see above); 2 a ``ConfigError`` (bad flag, bad
file: one line on stderr, no traceback); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import sys
import tempfile
import time
import types
import typing

import numpy as np

from .config import OVERLAP_CORRECTIONS, PLACEMENTS, PRECISIONS, SimulationConfig
from .errors import ConfigError, SimulationError
from .laws import (
    ConstantRestitution,
    CoulombFriction,
    DryRestitution,
    WetRestitution,
    law_by_name,
)

# Fields with flags of their own (laws), and fields whose values come from a fixed list.
_LAW_FIELDS = ("restitution", "wall_restitution", "friction", "wall_friction")
_CHOICES = {"overlap_correction": OVERLAP_CORRECTIONS, "precision": PRECISIONS,
            "placement": PLACEMENTS}
# Older spellings kept working.
_ALIASES = {"tangential_restitution": ("--e-t",)}
_FIELD_DEST = "field_"

# --law NAME and the flags of its parameters (dest "law_<field>").
_LAWS = {"wet": WetRestitution, "dry": DryRestitution, "constant": ConstantRestitution}
_LAW_PARAMS = {name: tuple(f.name for f in dataclasses.fields(cls)) for name, cls in _LAWS.items()}
_LAW_HELP = {"st_c": "wet: St_c [-]", "e_inf": "wet: e_inf [-]",
             "viscosity": "wet: eta [Pa s]", "stokes_convention": "wet: Stokes convention",
             "kappa": "dry: kappa [(s/m)^(1/5)]", "e": "constant: e [-]"}

_OUTPUT_FORMATS = {".h5": "hdf5", ".hdf5": "hdf5", ".npz": "npz"}


# ----------------------------------------------------------------------------- flag helpers
def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _optional(kind):
    """An argparse type: ``kind``, or None for "none"."""
    def parse(text: str):
        if text.strip().lower() == "none":
            return None
        return kind(text)

    parse.__name__ = kind.__name__  # argparse names the type in its error message
    return parse


def _frames(text: str):
    """``START:STOP[:STEP]`` or one index -> a slice or an int (for ``Trajectory.load``)."""
    try:
        if ":" not in text:
            return int(text)
        parts = [int(p) if p.strip() else None for p in text.split(":")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not START:STOP[:STEP] or an index (e.g."
                                         " 1000:2000, ::10, -1)") from None
    if len(parts) > 3:
        raise argparse.ArgumentTypeError(f"{text!r} has more than START:STOP:STEP")
    return slice(*parts)


def _field_docs() -> dict:
    """First sentence of each field's entry in the SimulationConfig docstring."""
    docs: dict = {}
    name, text = None, []
    for line in (SimulationConfig.__doc__ or "").splitlines():
        match = re.match(r"^    (\w+) : ", line)
        if match:
            if name:
                docs[name] = " ".join(text)
            name, text = match.group(1), []
        elif name and line.startswith("        "):
            text.append(line.strip())
        elif name and line.strip() and not line.startswith(" " * 8):
            docs[name] = " ".join(text)
            name = None
    if name:
        docs[name] = " ".join(text)
    return {k: re.split(r"(?<=\.)\s", v.replace("``", ""), maxsplit=1)[0].rstrip(".")
            for k, v in docs.items()}


def _scalar_fields():
    """(field, base type, optional) for every SimulationConfig field a flag can set."""
    hints = typing.get_type_hints(SimulationConfig)
    for f in dataclasses.fields(SimulationConfig):
        if f.name in _LAW_FIELDS:
            continue
        hint = hints.get(f.name)
        args = typing.get_args(hint) if isinstance(hint, types.UnionType) or (
            typing.get_origin(hint) is typing.Union) else ()
        optional = type(None) in args
        kinds = [a for a in args if a is not type(None)] if args else [hint]
        if len(kinds) != 1 or kinds[0] not in (int, float, str, bool):
            continue  # no flag for it; --config can still set it
        yield f.name, kinds[0], optional


def _add_field_flags(p) -> None:
    defaults = SimulationConfig()
    docs = _field_docs()
    group = p.add_argument_group("config fields (SimulationConfig; default: the paper's wet"
                                 " scene)")
    for name, kind, optional in _scalar_fields():
        default = getattr(defaults, name)
        help_text = docs.get(name, name).replace("%", "%%")
        shown = "none" if default is None else default
        help_text += f" (default: {shown}{'; none: automatic' if optional else ''})"
        flags = (_flag(name), *_ALIASES.get(name, ()))
        if kind is bool:
            group.add_argument(*flags, dest=_FIELD_DEST + name,
                               action=argparse.BooleanOptionalAction,
                               default=argparse.SUPPRESS, help=help_text)
            continue
        group.add_argument(*flags, dest=_FIELD_DEST + name, default=argparse.SUPPRESS,
                           type=_optional(kind) if optional else kind,
                           choices=_CHOICES.get(name), help=help_text,
                           metavar=None if name in _CHOICES else
                           kind.__name__.upper() + ("|none" if optional else ""))


def _simulate_parser(sub):
    p = sub.add_parser(
        "simulate", help="run one system and save its trajectory (.h5 streamed, or .npz)",
        description="Run one system. Flags override --config; unset fields keep their"
                    " defaults. Output .h5 is streamed to disk as frames are made (recommended:"
                    " an interrupted or failed run keeps its frames); .npz is written at the end.")
    _add_config_flags(p)
    run = p.add_argument_group("run")
    run.add_argument("--arch", default="cpu", help="Taichi backend (cpu, cuda, ...)")
    run.add_argument("--threads", type=int, default=None,
                     help="CPU threads (default: all cores; one system runs on one thread)")
    run.add_argument("--out", required=True,
                     help="output file: .h5 (streamed to disk, recommended) or .npz (in memory)")
    run.add_argument("--compression", choices=["gzip", "none"], default=None,
                     help=".h5 only: gzip (default; about a quarter smaller, ~40 MB/s of frames"
                          " of CPU time) or none")
    run.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(handler=_cmd_simulate)
    return p


def _add_config_flags(p) -> None:
    """--config, one flag per scalar SimulationConfig field, and the law and friction flags
    (shared by simulate and sweep)."""
    p.add_argument("--config", default=None, metavar="FILE",
                   help="start from this JSON file (SimulationConfig.to_dict() form; missing"
                        " fields keep their defaults) or the config of a saved run"
                        " (.npz/.h5)")
    _add_field_flags(p)
    laws = p.add_argument_group("laws")
    laws.add_argument("--law", choices=sorted(_LAWS), default=argparse.SUPPRESS,
                      help="normal restitution law (default: wet, or the --config file's)")
    for name in ("st_c", "e_inf", "viscosity", "stokes_convention", "kappa", "e"):
        extra = {"choices": ["paper", "two_body"]} if name == "stokes_convention" else {
            "type": float, "metavar": "FLOAT"}
        owner = next(cls for n, cls in _LAWS.items() if name in _LAW_PARAMS[n])
        default = next(f.default for f in dataclasses.fields(owner) if f.name == name)
        laws.add_argument(_flag(name), dest="law_" + name, default=argparse.SUPPRESS,
                          help=f"{_LAW_HELP[name]} (default {default})", **extra)
    for prefix, who in (("", "rough spheres"), ("wall_", "walls")):
        laws.add_argument(_flag(prefix + "mu"), dest=prefix + "mu", type=_optional(float),
                          default=argparse.SUPPRESS, metavar="FLOAT|none",
                          help=f"{who}: Coulomb friction mu [-] (spin on; 'none': "
                               f"{'smooth' if not prefix else 'the rule of pairs'}; default:"
                               f" {'smooth' if not prefix else 'the rule of pairs'})")
        laws.add_argument(_flag(prefix + "beta0"), dest=prefix + "beta0", type=float,
                          default=argparse.SUPPRESS, metavar="FLOAT",
                          help=f"{who}: tangential restitution of a sticking contact [-]"
                               f" (default {CoulombFriction().beta0})")


# ----------------------------------------------------------------------------- sweep
def _sweep_parser(sub):
    p = sub.add_parser(
        "sweep", help="a resumable grid of runs around a base config (tg.sweep)",
        description="Run the cartesian product of the grid around the base config (--config"
                    " and the field flags) and write a resumable CSV/NPZ table with the period"
                    " class, T~ and the kink columns of every point. Rerunning the same command"
                    " resumes it.")
    _add_config_flags(p)
    g = p.add_argument_group("grid")
    g.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2,...",
                   help="a SimulationConfig field and its values, e.g. --grid gamma=10,20,30"
                        " (repeat for more fields; 'none' for None)")
    g.add_argument("--grid-file", default=None, metavar="FILE",
                   help="a JSON or TOML file mapping fields to lists of values, e.g."
                        " {\"gamma\": [10, 20], \"seed\": [1, 2]}")
    run = p.add_argument_group("run")
    run.add_argument("--out", required=True, help="output stem (writes <out>.csv, <out>.npz)")
    run.add_argument("--batch-size", type=int, default=None,
                     help="systems per engine (default: the CPU cores)")
    run.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    run.add_argument("--transient", type=float, default=None,
                     help="time skipped before the analysis [s] (default: max(0.5 s, 35"
                          " cycles))")
    run.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(handler=_cmd_sweep)
    return p


def _grid_value(field: str, text: str):
    kinds = {name: (kind, optional) for name, kind, optional in _scalar_fields()}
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


def _grid_from_args(a) -> dict:
    grid: dict = {}
    if a.grid_file:
        path = a.grid_file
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
        for field, values in data.items():
            grid[field] = [_grid_value(field, str(v)) if not isinstance(v, (int, float))
                           or isinstance(v, bool) else v for v in values]
    for item in a.grid:
        field, sep, values = item.partition("=")
        if not sep or not values:
            raise ConfigError(f"--grid {item!r} is invalid: write FIELD=V1,V2,... e.g."
                              " --grid gamma=10,20,30.")
        grid[field.strip()] = [_grid_value(field.strip(), v) for v in values.split(",")]
    if not grid:
        raise ConfigError("sweep needs a grid: --grid FIELD=V1,V2,... or --grid-file FILE.")
    return grid


def _cmd_sweep(args) -> int:
    from .simulation import driver
    from .studies.sweep import sweep

    base = _config_from_args(args)
    grid = _grid_from_args(args)
    try:
        driver.init(threads=args.threads)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    result = sweep(base, out=args.out, batch_size=args.batch_size,
                   progress=not args.no_progress, transient=args.transient, **grid)
    keys = list(grid)
    print(" ".join(f"{k:>12}" for k in keys) + "  period   T~_mean  kink windows")
    for row in result.rows:
        print(" ".join(f"{row[k]!s:>12}" for k in keys)
              + f"  {row['period']:>6}  {row['T_mean']:8.4f}  {row.get('kink_fraction', 0):.2f}")
    print(f"wrote {result.path}.csv and {result.path}.npz ({len(result.rows)} points)")
    return 0


# ----------------------------------------------------------------------------- config
def _read_config_file(path: str) -> SimulationConfig:
    expected = ("a JSON file of SimulationConfig.to_dict() form, e.g. {\"n_particles\": 300,"
                " \"gamma\": 25.0}, or a saved run (.npz/.h5)")
    if not os.path.exists(path):
        raise ConfigError(f"--config {path}: no such file; expected {expected}.")
    try:
        with open(path, "rb") as handle:
            head = handle.read(8)
    except OSError as err:
        raise ConfigError(f"--config {path} cannot be opened ({err}); expected"
                          f" {expected}.") from None
    if head[:2] == b"PK" or head.startswith(b"\x89HDF"):
        from .io.files import file_info

        return file_info(path)["config"]
    try:
        with open(path, encoding="utf-8") as handle:
            data = json.load(handle)
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ConfigError(f"--config {path} cannot be read as JSON ({err}); expected"
                          f" {expected}.") from None
    if not isinstance(data, dict):
        raise ConfigError(f"--config {path} holds a JSON {type(data).__name__}, not an object;"
                          f" expected {expected}.")
    merged = SimulationConfig().to_dict()
    merged.update(data)
    try:
        return SimulationConfig.from_dict(merged)
    except ConfigError as err:
        raise ConfigError(f"--config {path}: {err}") from None
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(f"--config {path}: {type(err).__name__}: {err}; expected"
                          f" {expected}.") from None


def _law_name(law) -> str | None:
    for name, cls in _LAWS.items():
        if isinstance(law, cls):
            return name
    return None


def _restitution(a, base):
    given = {k[len("law_"):]: v for k, v in vars(a).items() if k.startswith("law_")}
    name = getattr(a, "law", None)
    current = _law_name(base)
    target = name or current
    wrong = [k for k in given if k not in _LAW_PARAMS.get(target, ())]
    if wrong:
        owners = {k: next(n for n, ps in _LAW_PARAMS.items() if k in ps) for k in wrong}
        flags = ", ".join(f"{_flag(k)} ({owners[k]} law)" for k in wrong)
        if name:
            raise ConfigError(f"{flags} do not apply to --law {name} (its parameters:"
                              f" {', '.join(_flag(k) for k in _LAW_PARAMS[name])}).")
        raise ConfigError(f"{flags} do not apply to the restitution {base.describe()}: add"
                          f" --law {owners[wrong[0]]}.")
    if target == current:
        return dataclasses.replace(base, **given) if given else base
    return law_by_name(name, **given)


def _friction(a, base, prefix: str):
    mu = getattr(a, prefix + "mu", ...)
    beta0 = getattr(a, prefix + "beta0", None)
    flag = "--" + prefix.replace("_", "-")
    if mu is ...:
        if beta0 is None:
            return base
        if base is None:
            raise ConfigError(f"{flag}beta0 = {beta0} needs {flag}mu: beta0 only acts on rough"
                              f" spheres. Add {flag}mu (e.g. 0.5).")
        return dataclasses.replace(base, beta0=beta0)
    if mu is None:
        if beta0 is not None:
            raise ConfigError(f"{flag}beta0 = {beta0} with {flag}mu none: beta0 needs a"
                              f" {flag}mu to go with. Drop {flag}beta0 or give {flag}mu a value.")
        return None
    if beta0 is None:
        beta0 = base.beta0 if base is not None else CoulombFriction().beta0
    return CoulombFriction(mu=mu, beta0=beta0)


def _config_from_args(a) -> SimulationConfig:
    """The config of ``simulate``: ``--config`` (or the defaults), then the flags given."""
    base = _read_config_file(a.config) if getattr(a, "config", None) else SimulationConfig()
    changes = {k[len(_FIELD_DEST):]: v for k, v in vars(a).items() if k.startswith(_FIELD_DEST)}
    changes["restitution"] = _restitution(a, base.restitution)
    changes["friction"] = _friction(a, base.friction, "")
    changes["wall_friction"] = _friction(a, base.wall_friction, "wall_")
    return base.replace(**changes)


# ----------------------------------------------------------------------------- simulate
def _output_format(out: str) -> str:
    ext = os.path.splitext(out)[1].lower()
    if ext not in _OUTPUT_FORMATS:
        raise ConfigError(f"--out {out!r}: use a .h5 file (frames streamed to disk as they are"
                          " made; recommended) or an .npz (kept in memory, written at the end).")
    return _OUTPUT_FORMATS[ext]


def _stat(path):
    try:
        s = os.stat(path)
    except OSError:
        return None
    return (s.st_ino, s.st_mtime_ns, s.st_size)


def _kept(out: str, before) -> str:
    """What the streamed output holds after a stop."""
    if not os.path.exists(out):
        return "no frame was recorded, so nothing was written"
    if _stat(out) == before:
        return f"no frame was recorded; {out} is unchanged"
    from .io.files import file_info

    try:
        info = file_info(out)
    except ConfigError as err:
        return f"{out} cannot be read back: {err}"
    return (f"kept the {info['n_frames']} frames written before in {out} (marked complete ="
            f" false; status {info['status']})")


def _strip_kept(message: str) -> str:
    """The driver's message without its pointer to ``error.trajectory`` (the CLI says where
    the frames went instead)."""
    from .simulation.to_file import KEPT_SENTENCE

    return message.replace(KEPT_SENTENCE, "")


def _save_or_fallback(traj, path: str) -> tuple[str, str]:
    """Save ``traj`` to ``path``, or to the temporary folder if that fails: (where, note)."""
    try:
        traj.save(path)
        return path, ""
    except OSError as err:
        fallback = os.path.join(tempfile.gettempdir(),
                                f"taichi_grains-{os.getpid()}-{os.path.basename(path)}")
        try:
            traj.save(fallback)
        except OSError as err2:
            raise OSError(f"could not write {path} ({err}) nor {fallback} ({err2}); the"
                          f" {traj.n_frames} frames are lost") from None
        return fallback, f"could not write {path} ({err}); "


def _report(n_frames, config, out, start) -> None:
    print(f"wrote {out}: {n_frames} frames of {config.n_particles} particles,"
          f" {config.duration:g} s simulated in {time.perf_counter() - start:.1f} s")


def _simulate_h5(config, out, args, start) -> int:
    from .simulation import to_file

    options = {"compression": None} if args.compression == "none" else {}
    before = _stat(out)
    try:
        to_file.simulate_to_file(config, out, progress=not args.no_progress, **options)
    except SimulationError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"interrupted: {_kept(out, before)}", file=sys.stderr)
        return 130
    except OSError as err:
        print(f"error: writing {out} failed ({err}); {_kept(out, before)}", file=sys.stderr)
        return 1
    _report(config.n_frames, config, out, start)
    return 0


def _simulate_npz(config, out, args, start) -> int:
    from .io import format as io_format
    from .io.recorder import FrameRecorder
    from .simulation import driver
    from .simulation.to_file import deferred_interrupt

    recorder = FrameRecorder(config)
    partial = out[:-len(".npz")] + ".partial.npz"
    def on_chunk(*chunk):
        recorder(*chunk)
        interrupt.check()  # a Ctrl-C stops the run here, between chunks

    try:
        with deferred_interrupt() as interrupt:
            info = driver.stream([config], on_chunk, progress=not args.no_progress,
                                 with_spin=True)[0]
    except KeyboardInterrupt:
        traj = recorder.trajectory({
            "complete": False, "status": io_format.STATUS_INTERRUPTED,
            "frames": recorder.n_frames, "resolved": config.resolved(),
            "message": f"interrupted (KeyboardInterrupt, e.g. Ctrl-C) after"
                       f" {recorder.n_frames} of {config.n_frames} frames"})
        if traj is None:
            print("interrupted: no frame was recorded, so nothing was written", file=sys.stderr)
            return 130
        try:
            where, note = _save_or_fallback(traj, partial)
        except OSError as err:
            print(f"interrupted: {err}", file=sys.stderr)
            return 130
        print(f"interrupted: {note}wrote the {traj.n_frames} frames recorded so far to {where}",
              file=sys.stderr)
        return 130
    except Exception as err:  # a failure in the host side (memory, a bug): say so, keep frames
        traj = recorder.trajectory({
            "complete": False, "status": io_format.STATUS_FAILED,
            "frames": recorder.n_frames, "resolved": config.resolved(),
            "message": f"stopped by {type(err).__name__}: {err}"})
        if traj is not None and not isinstance(err, ConfigError):
            where, note = _save_or_fallback(traj, partial)
            print(f"error: {type(err).__name__}: {err}\n{note}wrote the {traj.n_frames} frames"
                  f" recorded so far to {where}", file=sys.stderr)
        raise
    ok = info["status"] == 0
    meta = driver.run_metadata(config, info)
    meta.update(complete=ok, frames=recorder.n_frames)
    traj = recorder.trajectory(meta, info)
    try:
        where, note = _save_or_fallback(traj, out if ok else partial)
    except OSError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    if not ok:
        print(f"error: {_strip_kept(info['message'])}\n{note}wrote the {traj.n_frames} frames"
              f" recorded so far to {where}", file=sys.stderr)
        return 1
    if note:
        print(f"error: {note}wrote the whole run ({traj.n_frames} frames) to {where} instead",
              file=sys.stderr)
        return 1
    _report(traj.n_frames, config, out, start)
    return 0


def _cmd_simulate(args) -> int:
    config = _config_from_args(args)
    fmt = _output_format(args.out)
    if args.compression is not None and fmt != "hdf5":
        raise ConfigError(f"--compression applies to .h5 outputs, not {args.out!r}.")
    if fmt == "hdf5":
        from .io.hdf5 import check_free

        check_free(args.out)
    from .simulation import driver

    try:
        driver.init(arch=args.arch, threads=args.threads)
    except ValueError as err:  # a bad --threads or --arch: the init message names the fix
        raise ConfigError(str(err)) from None
    start = time.perf_counter()
    if fmt == "hdf5":
        return _simulate_h5(config, args.out, args, start)
    return _simulate_npz(config, args.out, args, start)


# ----------------------------------------------------------------------------- analyse, render
def _load(args):
    from .io.trajectory import Trajectory

    traj = Trajectory.load(args.path, frames=args.frames)
    if traj.n_frames < 2:
        raise ConfigError(f"{args.path}: {traj.n_frames} frame(s) selected; need at least 2.")
    return traj


def _describe(path, traj) -> str:
    c = traj.config
    meta = traj.metadata
    state = "complete" if meta.get("complete", True) else (
        f"PARTIAL (complete = false, status {meta.get('status')}: {meta.get('message', '')})")
    return (f"{path}: N = {c.n_particles}, {traj.n_frames} frames, t = {traj.time[0]:.4g} .."
            f" {traj.time[-1]:.4g} s, f = {c.frequency:g} Hz, Gamma = {c.gamma:g},"
            f" {c.restitution.describe()}; {state}")


def _default_output(path: str, what: str) -> str:
    root = os.path.splitext(path)[0]
    return f"{root}.{what}.png"


def _cmd_analyse(args) -> int:
    from . import analysis, render

    traj = _load(args)
    c = traj.config
    transient = (analysis.default_transient(c.frequency) if args.transient is None
                 else args.transient)
    print(_describe(args.path, traj))
    try:
        start = analysis.steady_state_start(traj.time, transient)
    except ValueError as err:
        raise ConfigError(f"{args.path}: {err} (--transient)") from None
    print(f"\nsteady state: t >= {transient:g} s ({traj.n_frames - start} frames)")
    period = None
    try:
        result = analysis.classify_trajectory(traj, transient=transient)
        period = result.period
        print("\nperiod of the c.m. height:")
        print(result.summary())
    except ValueError as err:
        print(f"\nperiod: not classified ({err})")
    tt = analysis.rescaled_temperature_of(traj)[start:]
    if np.any(np.isfinite(tt)):
        print(f"\nT~ = T_bar / v0^2 (steady): mean {np.nanmean(tt):.4g}, sd {np.nanstd(tt):.4g}"
              f" ({np.count_nonzero(np.isfinite(tt))} frames)")
    else:
        print("\nT~ = T_bar / v0^2: undefined (v0 = 0, or no compartment with 2 particles)")
    kink_period = args.kink_period or (period if period and period >= 2 else 3)
    print()
    try:
        kinks = analysis.detect_kinks_of(traj, period=kink_period, transient=transient)
        print(kinks.summary())
    except ValueError as err:
        print(f"kinks of the f_d/{kink_period} component: not computed ({err})")
    spectrum = args.spectrum or _default_output(args.path, "spectrum")
    try:
        render.render_spectra_of([traj], spectrum, transient=transient)
    except ValueError as err:
        print(f"\nspectrum: not drawn ({err})")
    else:
        print(f"\nwrote {spectrum}")
    return 0


def _cmd_render(args) -> int:
    from . import render

    traj = _load(args)
    print(_describe(args.path, traj))
    n = traj.n_frames
    if not -n <= args.frame < n:
        raise ConfigError(f"--frame {args.frame} is out of range: {n} frames are loaded (0.."
                          f"{n - 1}, or negative from the end).")
    snapshot = args.snapshot or _default_output(args.path, "snapshot")
    render.render_snapshot(traj, args.frame, snapshot)
    print(f"wrote {snapshot}")
    time_space = args.time_space or _default_output(args.path, "time_space")
    render.render_time_space_of([traj], time_space, labels=None)
    print(f"wrote {time_space}")
    return 0


def _file_parser(sub, name, help_text, handler, **kwargs):
    p = sub.add_parser(name, help=help_text, description=help_text, **kwargs)
    p.add_argument("path", help="a trajectory file (.h5 or .npz)")
    p.add_argument("--frames", type=_frames, default=None, metavar="START:STOP[:STEP]",
                   help="read only these frames (from .h5 only their chunks are read)")
    p.set_defaults(handler=handler)
    return p


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(prog="python -m taichi_grains",
                                     description="Vibrated dry and wet granular layers.")
    parser.add_argument("--version", action="version", version=f"taichi_grains {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _simulate_parser(sub)
    _sweep_parser(sub)
    p = _file_parser(sub, "analyse", "period, steady T~ and kinks of a saved run; spectrum PNG",
                     _cmd_analyse, aliases=["analyze"])
    p.add_argument("--transient", type=float, default=None,
                   help="time skipped before the analysis [s] (default: max(0.5 s, 35 cycles))")
    p.add_argument("--kink-period", type=int, default=None,
                   help="n of the f_d/n component for kinks (default: the period found if >= 2,"
                        " else 3)")
    p.add_argument("--spectrum", default=None, help="spectrum PNG (default: <run>.spectrum.png)")
    p = _file_parser(sub, "render", "snapshot and time-space PNGs of a saved run", _cmd_render)
    p.add_argument("--frame", type=int, default=-1,
                   help="frame of the snapshot, among those read (default: the last)")
    p.add_argument("--snapshot", default=None, help="snapshot PNG (default: <run>.snapshot.png)")
    p.add_argument("--time-space", default=None,
                   help="time-space PNG (default: <run>.time_space.png)")
    return parser


def main(argv=None) -> int:
    """Run the command line; a ConfigError anywhere prints its one-line message and exits 2,
    Ctrl-C exits 130."""
    try:
        return _main(argv)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def _main(argv=None) -> int:
    args = _parser().parse_args(argv)
    return args.handler(args)

