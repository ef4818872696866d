"""Error types. Each message names the field, the value with its unit, the rule, and the fix."""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration or input value breaks a rule; raised before any simulation work."""


class SimulationError(RuntimeError):
    """A run stopped because its state became invalid (NaN, escaped or too-fast particle).

    ``trajectory`` holds every frame recorded before the failure (a ``Trajectory``), so no finished
    work is lost; ``system`` is the index of the failing system in ``simulate_many``.
    """

    def __init__(self, message: str, trajectory=None, system: int = 0):
        super().__init__(message)
        self.trajectory = trajectory
        self.system = system
