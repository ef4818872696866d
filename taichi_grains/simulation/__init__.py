"""Running simulations: initial placement, the host driver (``simulate``, ``simulate_many``,
``stream``) and runs streamed to a file (``simulate_to_file``).

The driver is the only host code that reaches the Taichi engine; it imports it when a run starts,
so importing this package does not import Taichi.
"""

from .placement import InitialState

__all__ = ["InitialState"]
