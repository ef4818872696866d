"""Normal restitution laws e_n(v_n), host side (NumPy).

Each law is one frozen class. ``coefficient`` is the NumPy twin of the Taichi function in
``taichi_grains.engine.laws``; ``kernel_parameters`` packs the law into the four numbers the engine
evaluates (``kind, p0, p1, p2``), so the engine and the NumPy twin read the same parameters. The
tests require the two to agree.

Equations (paper, section "Methods"; docs/model.md#dry-law, #wet-law):

* dry:  e = 1 - kappa v_n^(1/5)                                    (viscoelastic spheres)
* wet:  St = rho d v_n / (9 eta);  e = e_inf (1 - St_c/St) if St >= St_c, else 0   (paper Eq. 1)
* constant: e

Every law is clamped to [0, 1]. ``v_n`` is the normal approach speed [m/s] relative to the other
body (a particle, or the moving wall).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

# Kind codes shared with the engine's Taichi function; the numbers are part of the engine ABI.
KIND_CONSTANT = 0
KIND_DRY = 1
KIND_WET = 2

STOKES_CONVENTIONS = ("paper", "two_body")


def _plain_fields(law) -> None:
    """Turn NumPy scalars given for a law's fields into Python floats (frozen dataclass)."""
    import dataclasses

    for f in dataclasses.fields(law):
        value = getattr(law, f.name)
        if isinstance(value, np.generic) and isinstance(value, numbers.Real) and not isinstance(
                value, np.bool_):
            object.__setattr__(law, f.name, float(value))


def _check_finite(law: str, name: str, value: float, *, lo: float, lo_open: bool, hi=None,
                  unit: str = "", fix: str = "") -> None:
    ok = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
    if ok:
        try:
            ok = math.isfinite(float(value))
        except OverflowError:  # an int too large for a float (10**400)
            ok = False
    if ok:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value <= hi
    if not ok:
        rule = f"{'>' if lo_open else '>='} {lo}" + (f" and <= {hi}" if hi is not None else "")
        raise ConfigError(
            f"{law}.{name} = {value!r} {unit}".rstrip()
            + f" is invalid: it must be a finite number {rule}. {fix}".rstrip()
        )


@dataclass(frozen=True)
class ConstantRestitution:
    """A velocity-independent normal coefficient of restitution.

    Parameters
    ----------
    e : float
        Normal coefficient of restitution, 0 <= e <= 1 [-].
    """

    e: float = 1.0

    def __post_init__(self):
        _plain_fields(self)
        _check_finite("ConstantRestitution", "e", self.e, lo=0.0, lo_open=False, hi=1.0,
                      fix="Use 1 for elastic and 0 for perfectly plastic impacts.")

    def coefficient(self, v_n, *, diameter: float, density: float, pair: bool = False):
        """e_n at normal approach speed ``v_n`` [m/s] (array or scalar) [-]."""
        v = np.asarray(v_n, dtype=float)
        return np.full_like(v, float(self.e))

    def kernel_parameters(self, *, diameter: float, density: float, pair: bool):
        return (KIND_CONSTANT, float(self.e), 0.0, 0.0)

    def describe(self) -> str:
        return f"constant e={self.e:g}"


@dataclass(frozen=True)
class DryRestitution:
    """Dry viscoelastic law, e = 1 - kappa v_n^(1/5) (paper, Methods; docs/model.md#dry-law).

    Parameters
    ----------
    kappa : float
        Material constant [(s/m)^(1/5)]; the paper uses 0.1.
    """

    kappa: float = 0.1

    def __post_init__(self):
        _plain_fields(self)
        _check_finite("DryRestitution", "kappa", self.kappa, lo=0.0, lo_open=False,
                      unit="(s/m)^(1/5)", fix="The paper uses kappa = 0.1.")

    def coefficient(self, v_n, *, diameter: float, density: float, pair: bool = False):
        """e_n at normal approach speed ``v_n`` [m/s] [-], clamped to [0, 1]."""
        v = np.abs(np.asarray(v_n, dtype=float))
        return np.clip(1.0 - self.kappa * v**0.2, 0.0, 1.0)

    def kernel_parameters(self, *, diameter: float, density: float, pair: bool):
        return (KIND_DRY, float(self.kappa), 0.0, 0.0)

    def describe(self) -> str:
        return f"dry kappa={self.kappa:g}"


@dataclass(frozen=True)
class WetRestitution:
    """Wet-impact law of Gollwitzer et al. (2012) / Mueller & Huang (2016), paper Eq. (1).

    St = rho d v_n / (9 eta); e = e_inf (1 - St_c / St) for St >= St_c, else 0.

    Parameters
    ----------
    st_c : float
        Critical Stokes number below which no rebound occurs [-]; the paper uses 40.
    e_inf : float
        Coefficient of restitution at infinite Stokes number [-]; the paper uses 0.91.
    viscosity : float
        Liquid dynamic viscosity eta [Pa s]; the paper uses 1e-3.
    stokes_convention : str
        How St is formed for particle-particle impacts. ``"paper"`` (default) uses the
        single-sphere St above for pairs too, as the paper does; ``"two_body"`` uses the reduced
        mass and radius (m/2, R/2), i.e. St_pp = 2 St, which halves the critical impact speed.
        Wall impacts always use the single-sphere St.
    """

    st_c: float = 40.0
    e_inf: float = 0.91
    viscosity: float = 1.0e-3
    stokes_convention: str = "paper"

    def __post_init__(self):
        _plain_fields(self)
        _check_finite("WetRestitution", "st_c", self.st_c, lo=0.0, lo_open=False,
                      fix="The paper uses St_c = 40 (glass beads) and scans 15 to 90.")
        _check_finite("WetRestitution", "e_inf", self.e_inf, lo=0.0, lo_open=False, hi=1.0,
                      fix="The paper uses e_inf = 0.91.")
        _check_finite("WetRestitution", "viscosity", self.viscosity, lo=0.0, lo_open=True,
                      unit="Pa s", fix="Water is 1e-3 Pa s.")
        if (not isinstance(self.stokes_convention, str)
                or self.stokes_convention not in STOKES_CONVENTIONS):
            raise ConfigError(
                f"WetRestitution.stokes_convention = {self.stokes_convention!r} is invalid: it must"
                f" be one of {STOKES_CONVENTIONS}. Use 'paper' for the paper's single-sphere St."
            )

    def stokes_per_velocity(self, *, diameter: float, density: float, pair: bool) -> float:
        """St / v_n = rho d / (9 eta), doubled for pairs in the two-body convention [s/m]."""
        factor = 2.0 if (pair and self.stokes_convention == "two_body") else 1.0
        return factor * density * diameter / (9.0 * self.viscosity)

    def stokes_number(self, v_n, *, diameter: float, density: float, pair: bool = False):
        """St at normal approach speed ``v_n`` [m/s] [-]."""
        return self.stokes_per_velocity(diameter=diameter, density=density, pair=pair) * np.abs(
            np.asarray(v_n, dtype=float)
        )

    def critical_velocity(self, *, diameter: float, density: float, pair: bool = False) -> float:
        """Impact speed at St = St_c, below which e = 0 [m/s]."""
        return self.st_c / self.stokes_per_velocity(diameter=diameter, density=density, pair=pair)

    def coefficient(self, v_n, *, diameter: float, density: float, pair: bool = False):
        """e_n at normal approach speed ``v_n`` [m/s] [-], clamped to [0, 1]."""
        st = self.stokes_number(v_n, diameter=diameter, density=density, pair=pair)
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(st >= self.st_c, self.e_inf * (1.0 - self.st_c / np.maximum(st, 1e-300)),
                         0.0)
        return np.clip(e, 0.0, 1.0)

    def kernel_parameters(self, *, diameter: float, density: float, pair: bool):
        return (KIND_WET, self.stokes_per_velocity(diameter=diameter, density=density, pair=pair),
                float(self.st_c), float(self.e_inf))

    def describe(self) -> str:
        return (f"wet St_c={self.st_c:g} e_inf={self.e_inf:g} eta={self.viscosity:g} Pa s"
                f" ({self.stokes_convention})")


@dataclass(frozen=True)
class CoulombFriction:
    """Rough spheres: Coulomb friction with a tangential restitution, and rotation.

    The standard three-parameter impact model (normal restitution e_n from the normal law,
    Coulomb friction coefficient mu, tangential restitution beta0; Walton 1993, Luding et al.,
    PRE 58, 3416 (1998); docs/model.md "Rough spheres"). With s the tangential velocity of the
    contact points (spin included), an impact maps s -> -beta s with

        beta = min(beta0, -1 + mu (1 + e_n) (1 + 1/q) |g_n| / |s|),

    beta0 where the contact sticks and the Coulomb bound |P_t| <= mu |P_n| where it slides;
    beta = -1 is a smooth impact, +1 a perfectly rough (elastic) one. q is the moment-of-inertia
    factor, ``SimulationConfig.inertia_factor``.

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient, >= 0 [-]; 0 gives smooth spheres.
    beta0 : float
        Tangential restitution of a sticking contact, -1 <= beta0 <= 1 [-].
    """

    mu: float = 0.5
    beta0: float = 0.35

    def __post_init__(self):
        _plain_fields(self)
        _check_finite("CoulombFriction", "mu", self.mu, lo=0.0, lo_open=False,
                      fix="Use 0 for smooth spheres; glass on glass is about 0.1 to 0.5.")
        _check_finite("CoulombFriction", "beta0", self.beta0, lo=-1.0, lo_open=False, hi=1.0,
                      fix="-1 is smooth, 0 stops the contact points, 1 is perfectly rough.")

    def describe(self) -> str:
        return f"coulomb mu={self.mu:g} beta0={self.beta0:g}"


RestitutionLaw = ConstantRestitution | DryRestitution | WetRestitution
LAW_CLASSES = {cls.__name__: cls for cls in (ConstantRestitution, DryRestitution, WetRestitution,
                                             CoulombFriction)}


def law_to_dict(law: RestitutionLaw) -> dict:
    from dataclasses import asdict

    return {"type": type(law).__name__, **asdict(law)}


def law_from_dict(data: dict) -> RestitutionLaw:
    """The law ``law_to_dict`` made ``data`` from; ``ConfigError`` for anything else (a stored
    config that is damaged, or written by hand)."""
    if not isinstance(data, dict) or "type" not in data:
        raise ConfigError(f"law = {data!r} is invalid: it must be a dict with a 'type' (one of"
                          f" {sorted(LAW_CLASSES)}) and the law's fields, as law_to_dict writes"
                          " it, e.g. {'type': 'DryRestitution', 'kappa': 0.1}.")
    data = dict(data)
    kind = data.pop("type")
    if not isinstance(kind, str) or kind not in LAW_CLASSES:
        raise ConfigError(f"restitution type {kind!r} is unknown: use one of"
                          f" {sorted(LAW_CLASSES)}.")
    cls = LAW_CLASSES[kind]
    import dataclasses

    known = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(str(name) for name in set(data) - set(known))
    if unknown:
        raise ConfigError(f"{kind} fields {unknown} are unknown: its fields are {known}.")
    return cls(**data)


def law_by_name(name: str, **params) -> RestitutionLaw:
    """``"dry"``, ``"wet"`` or ``"constant"`` with keyword parameters (used by the CLI)."""
    table = {"dry": DryRestitution, "wet": WetRestitution, "constant": ConstantRestitution}
    if name not in table:
        raise ConfigError(f"law = {name!r} is unknown: use one of {sorted(table)}.")
    return table[name](**params)
