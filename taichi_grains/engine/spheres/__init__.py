"""Spheres in three dimensions: the engine of ``SimulationConfig(depth=...)``."""

from .engine import PAIRS_PER_SPHERE, SphereEngine

__all__ = ["PAIRS_PER_SPHERE", "SphereEngine"]
