"""Module paths of taichi_grains 0.1 keep working after the package was split into rooms.

``import taichi_grains.driver`` (now ``taichi_grains.simulation.driver``) gives the moved module
itself, so its names, and patches of them, are those of the new module. The old
``taichi_grains.trajectory_io`` was split in several; its name gives a module that looks each
public name up in the new ones. New code imports the new paths (docs/architecture.md).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types

MOVED = {
    "taichi_grains.buffers": "taichi_grains.io.buffers",
    "taichi_grains.trajectory": "taichi_grains.io.trajectory",
    "taichi_grains.placement": "taichi_grains.simulation.placement",
    "taichi_grains.driver": "taichi_grains.simulation.driver",
    "taichi_grains.sweep": "taichi_grains.studies.sweep",
    "taichi_grains.adaptive": "taichi_grains.studies.adaptive",
    "taichi_grains.reuse": "taichi_grains.studies.reuse",
}
"""Old module path -> the module it is now."""

SPLIT = {
    "taichi_grains.trajectory_io": ("taichi_grains.io.format", "taichi_grains.io.files",
                                    "taichi_grains.io.hdf5", "taichi_grains.io.recorder",
                                    "taichi_grains.simulation.to_file"),
}
"""Old module path -> the modules its public names are now in."""


def _load(path, frames=None):
    from .io.trajectory import Trajectory

    return Trajectory.load(path, frames)


def _save(traj, path) -> None:
    traj.save(path)


class _SplitModule(types.ModuleType):
    """A module whose public names are looked up in ``sources`` (the old ``load(path)`` and
    ``save(traj, path)`` of trajectory_io included)."""

    def __init__(self, name: str, sources: tuple):
        super().__init__(name, f"Moved: its names are now in {', '.join(sources)}.")
        self._sources = sources
        self.load = _load
        self.save = _save

    def __getattr__(self, attr: str):
        if not attr.startswith("_"):
            for source in self._sources:
                module = importlib.import_module(source)
                if hasattr(module, attr):
                    return getattr(module, attr)
        raise AttributeError(f"module {self.__name__!r} has no attribute {attr!r} (it moved:"
                             f" see {', '.join(self._sources)})")


class _Finder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def __init__(self):
        self._specs: dict = {}

    def find_spec(self, name, path=None, target=None):
        if name in MOVED or name in SPLIT:
            return importlib.machinery.ModuleSpec(name, self)
        return None

    def create_module(self, spec):
        if spec.name in SPLIT:
            return _SplitModule(spec.name, SPLIT[spec.name])
        module = importlib.import_module(MOVED[spec.name])
        self._specs[spec.name] = module.__spec__
        return module

    def exec_module(self, module):
        # The import system gave the moved module the alias's spec; give it its own back.
        alias = next((k for k, v in MOVED.items() if v == module.__name__), None)
        if alias in self._specs:
            module.__spec__ = self._specs[alias]


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once), and register the aliases of modules that are
    imported already.

    Registering matters for ``taichi_grains.sweep``: the import system sets a newly loaded
    module as an attribute of its parent, which would replace the function ``tg.sweep`` with
    the module; an alias already in ``sys.modules`` is bound without that.
    """
    for alias, target in MOVED.items():
        if target in sys.modules:
            sys.modules.setdefault(alias, sys.modules[target])
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())
