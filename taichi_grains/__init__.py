"""taichi_grains: vibrated dry and wet granular layers, time-stepped hard spheres on Taichi.

Importing the package does not import Taichi or initialise a backend; ``init`` (or the first
``simulate``) does. Analysis, rendering and I/O work on NumPy arrays and saved trajectories.
"""

from . import _legacy_paths
from .config import SimulationConfig
from .errors import ConfigError, SimulationError
from .io.trajectory import Trajectory
from .laws import ConstantRestitution, CoulombFriction, DryRestitution, WetRestitution
from .simulation.placement import InitialState
from .studies.adaptive import adaptive_sweep
from .studies.sweep import SweepResult, sweep

_legacy_paths.install()  # taichi_grains.driver, .trajectory_io, ... of 0.1 still import


def _version() -> str:
    # The one place the version is written is pyproject.toml: the installed package's metadata
    # carries it. A source tree that was never installed reads it from there; else 0+unknown.
    from importlib import metadata

    try:
        return metadata.version("taichi_grains")
    except metadata.PackageNotFoundError:
        pass
    import os
    import re

    pyproject = os.path.join(os.path.dirname(os.path.dirname(__file__)), "pyproject.toml")
    try:
        with open(pyproject, encoding="utf-8") as fh:
            found = re.search(r'^version\s*=\s*"([^"]+)"', fh.read(), re.MULTILINE)
    except OSError:
        found = None
    return found.group(1) if found else "0+unknown"


__version__ = _version()
"""The installed distribution's version (``importlib.metadata``; pyproject.toml is its source)."""

__all__ = [
    "SimulationConfig",
    "ConfigError",
    "SimulationError",
    "ConstantRestitution",
    "CoulombFriction",
    "DryRestitution",
    "WetRestitution",
    "Trajectory",
    "InitialState",
    "init",
    "simulate",
    "simulate_many",
    "stream",
    "sweep",
    "adaptive_sweep",
    "SweepResult",
    "__version__",
]


_SUBMODULES = ("analysis", "render", "reference", "progress")


def __getattr__(name):
    # The driver pulls in Taichi; load it only when a user asks for it.
    if name in ("init", "simulate", "simulate_many", "stream"):
        from .simulation import driver

        return getattr(driver, name)
    # tg.analysis, tg.render, tg.reference: imported on first use (none of them imports Taichi).
    if name in _SUBMODULES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    # tg.placement, tg.driver, ...: the module paths of 0.1 (_legacy_paths).
    legacy = f"{__name__}.{name}"
    if legacy in _legacy_paths.MOVED or legacy in _legacy_paths.SPLIT:
        import importlib

        return importlib.import_module(legacy)
    raise AttributeError(f"module 'taichi_grains' has no attribute {name!r}")
