"""Spheres in three dimensions: the engine of ``SimulationConfig(depth=...)``."""

from .engine import CELL_CAPACITY, PAIRS_PER_SPHERE, SphereEngine

__all__ = ["CELL_CAPACITY", "PAIRS_PER_SPHERE", "SphereEngine"]
