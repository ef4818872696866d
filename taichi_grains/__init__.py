"""taichi_grains: vibrated dry and wet granular layers, time-stepped hard spheres on Taichi.

Importing the package does not import Taichi or initialise a backend; ``init`` (or the first
``simulate``) does. Analysis, rendering and I/O work on NumPy arrays and saved trajectories.
"""

from .adaptive import adaptive_sweep
from .config import SimulationConfig
from .errors import ConfigError, SimulationError
from .laws import ConstantRestitution, CoulombFriction, DryRestitution, WetRestitution
from .placement import InitialState
from .sweep import SweepResult, sweep
from .trajectory import Trajectory

__version__ = "0.1.0"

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
        from . import driver

        return getattr(driver, name)
    # tg.analysis, tg.render, tg.reference: imported on first use (none of them imports Taichi).
    if name in _SUBMODULES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'taichi_grains' has no attribute {name!r}")
