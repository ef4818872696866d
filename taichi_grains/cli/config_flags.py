"""The flags that make a ``SimulationConfig`` (shared by ``simulate`` and ``sweep``).

* ``--config FILE``: start from a JSON file in ``SimulationConfig.to_dict()`` form (fields it
  leaves out keep their defaults), or from the config of a saved run (``.npz``/``.h5``).
* One flag per scalar ``SimulationConfig`` field (``--n-particles``, ``--gamma``,
  ``--periodic-z``, ...), derived from the dataclass, with its default and the first sentence of
  its documentation as help; ``none`` sets an optional field to None (automatic).
* The laws: ``--law {wet,dry,constant}`` and its parameters (``--st-c``, ``--kappa``, ...), and
  Coulomb friction of rough spheres (``--mu``/``--beta0``) and of the walls (``--wall-mu``/
  ``--wall-beta0``).

Flags given on the command line override the ``--config`` file. ``config_from_args`` turns the
parsed flags into the config; what does not fit (a law parameter of another law, ``--beta0``
without ``--mu``, a bad file) is a ``ConfigError`` naming the flag and the fix.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import types
import typing

from ..config import OVERLAP_CORRECTIONS, PLACEMENTS, PRECISIONS, SimulationConfig
from ..errors import ConfigError
from ..laws import (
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


def scalar_fields():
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


# ----------------------------------------------------------------------------- the flags
def add_config_flags(p) -> None:
    """--config, one flag per scalar SimulationConfig field, and the law and friction flags
    (shared by simulate and sweep)."""
    p.add_argument("--config", default=None, metavar="FILE",
                   help="start from this JSON file (SimulationConfig.to_dict() form; missing"
                        " fields keep their defaults) or the config of a saved run"
                        " (.npz/.h5)")
    _add_field_flags(p)
    laws = p.add_argument_group("laws")
    _add_law_flags(laws)
    _add_friction_flags(laws)


def _add_field_flags(p) -> None:
    defaults = SimulationConfig()
    docs = _field_docs()
    group = p.add_argument_group("config fields (SimulationConfig; default: the paper's wet"
                                 " scene)")
    for name, kind, optional in scalar_fields():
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


def _add_law_flags(laws) -> None:
    """--law and the parameters of each restitution law."""
    laws.add_argument("--law", choices=sorted(_LAWS), default=argparse.SUPPRESS,
                      help="normal restitution law (default: wet, or the --config file's)")
    for name in ("st_c", "e_inf", "viscosity", "stokes_convention", "kappa", "e"):
        extra = {"choices": ["paper", "two_body"]} if name == "stokes_convention" else {
            "type": float, "metavar": "FLOAT"}
        owner = next(cls for n, cls in _LAWS.items() if name in _LAW_PARAMS[n])
        default = next(f.default for f in dataclasses.fields(owner) if f.name == name)
        laws.add_argument(_flag(name), dest="law_" + name, default=argparse.SUPPRESS,
                          help=f"{_LAW_HELP[name]} (default {default})", **extra)


def _add_friction_flags(laws) -> None:
    """--mu/--beta0 (rough spheres) and --wall-mu/--wall-beta0 (walls)."""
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


# ----------------------------------------------------------------------------- the config
def config_from_args(a) -> SimulationConfig:
    """The config of ``simulate`` and ``sweep``: ``--config`` (or the defaults), then the flags
    given."""
    base = _read_config_file(a.config) if getattr(a, "config", None) else SimulationConfig()
    changes = {k[len(_FIELD_DEST):]: v for k, v in vars(a).items() if k.startswith(_FIELD_DEST)}
    changes["restitution"] = _restitution(a, base.restitution)
    changes["friction"] = _friction(a, base.friction, "")
    changes["wall_friction"] = _friction(a, base.wall_friction, "wall_")
    return base.replace(**changes)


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
        from ..io.files import file_info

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
