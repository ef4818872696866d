"""``SphereEngine``: B independent systems of spheres in three dimensions, one fused kernel.

The host API is that of the two-dimensional ``BatchEngine`` (engine/host.EngineHost, shared),
so the driver runs either: ``load``, ``advance``, ``frames``, ``state``, ``checkpoint``,
``status_info``, ``counter_values``, ``free``. Frames and states have three components
(x, y, z). The modules it composes:

=====================  ==========================================================
``geometry.py``        the cell L_x x depth x L_z, its wraps and minimum image
``state.py``           the fields; load, checkpoint, restore
``drift.py``           the ballistic drift, the rebuild test and the wall list
``pair_sweep.py``      the Gauss-Seidel sweep over the cell list's pairs
``walls.py``           bottom, lid, front and back impacts
``checks.py``          NaN, escape, too-fast checks
``step.py``            the fused step and the kernels
=====================  ==========================================================

The physics that is the same as in two dimensions is the same source: the binary impulses
(engine/pair_impulse.py), the restitution laws (engine/laws.py), the Coulomb bound
(engine/friction.py), the wall contact time, replay and rough rule (engine/walls.py) and the
cell list (engine/cell_list.py).
"""


import numpy as np
import taichi as ti

from ..host import EngineHost
from ..neighbours import SKIN
from .checks import SphereChecks
from .drift import Drift
from .geometry import CellGeometry
from .pair_sweep import SpherePairSweep
from .state import SphereState
from .step import SphereStepper
from .walls import SphereWalls

# Spheres of diameter d that do not overlap: at most 12 touch one, and within (1 + SKIN) d
# = 1.5 d about 30 centres fit around one (15 pairs per sphere); the capacity leaves room.
PAIRS_PER_SPHERE = 24


class SphereEngine(EngineHost):
    """Fields and the fused kernel for ``n_systems`` sphere systems sharing one cell.

    Parameters
    ----------
    n_systems, max_particles : int
        Systems in the batch, and the largest N among them.
    diameter, width, depth, height : float
        d [m], L_x [m], L_y [m], L_z [m] (compiled in).
    periodic_y, periodic_z : bool
        y periodic instead of front and back walls; z periodic with no container (compiled in).
    precision : str
        ``"f64"`` or ``"f32"`` storage of positions, velocities and spins.
    chunk_frames : int
        Initial length of the frame buffer [frames] (it grows on demand).
    record_dtype : numpy dtype
        Precision of the recorded frames.
    rough : bool
        Compile in spin and friction.
    """

    dim = 3

    def __init__(self, n_systems: int, max_particles: int, *, diameter: float, width: float,
                 depth: float, height: float, periodic_y: bool, periodic_z: bool,
                 precision: str, chunk_frames: int = 64, record_dtype=np.float32,
                 rough: bool = False):
        self.B = int(n_systems)
        self.NM = int(max_particles)
        self.K = int(chunk_frames)
        self.rough = bool(rough)
        self.geometry = CellGeometry(diameter, width, depth, height, periodic_y, periodic_z)
        self.real = ti.f64 if precision == "f64" else ti.f32
        self.record_dtype = np.dtype(record_dtype)
        g = self.geometry
        s = SphereState(self.B, self.NM, g, real=self.real, rough=self.rough,
                        reach=(1.0 + SKIN) * g.d,
                        pairs_per_particle=PAIRS_PER_SPHERE)
        self.state_fields = s
        self._allocate_frames()
        walls = None if (periodic_y and periodic_z) else SphereWalls(s, g)
        self._stepper = SphereStepper(
            state=s, geometry=g, drift=Drift(s, g, walls), pair_sweep=SpherePairSweep(s, g, walls),
            walls=walls, checks=SphereChecks(s, g),
            record=ti.f32 if self.record_dtype == np.float32 else ti.f64)

    def state(self):
        """Position (B, NM, 3) [m], velocity (B, NM, 3) [m/s], spin (B, NM, 3) [rad/s] at each
        system's present step, float64."""
        return self.state_fields.present()

    def neighbour_pairs(self, b: int) -> np.ndarray:
        """Rebuild the lists now and return system ``b``'s listed pairs, (P, 2) int."""
        self._stepper.rebuild_lists()
        return self.state_fields.cells.pairs(b)
