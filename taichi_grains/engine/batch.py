"""``BatchEngine``: B independent systems advanced by one fused Taichi kernel.

This module is the engine's host API. It puts the physics modules together and moves data in
and out; the physics is in the modules it composes:

=====================  ==========================================================
``geometry.py``        periodic wrap, minimum image, container motion z_c(t), v_c(t)
``params.py``          the per-system parameter structs
``state.py``           the fields; load, checkpoint, restore; the counters
``flight.py``          free flight: positions as functions of time, evaluated where read
``skin_bound.py``      the pair list's rebuild test: a bound kept at impacts only
``neighbours.py``      the Verlet pair list by sweep and prune
``wall_candidates.py`` the particles that can touch a wall before the list is remade
``pair_impulse.py``    the smooth and rough binary impulse, the contact time
``friction.py``        the Coulomb bound and spin factors of the rough rule
``laws.py``            the restitution laws (the Taichi twins of taichi_grains.laws)
``pair_sweep.py``      the Gauss-Seidel sweep over pairs, with the overlap correction
``walls.py``           bottom and lid impacts
``checks.py``          NaN, escape, too-fast checks and the status codes
``step.py``            the fused step and the kernels (advance, rebuild, profile)
``host.py``            the host API both engines share (frames, status, counters)
=====================  ==========================================================

Geometry sizes, the storage precision and ``rough`` (spin and friction compiled in) are
compile-time constants; everything else is per system, so one compiled kernel serves a whole
sweep. The names below stay importable from here for existing code.
"""


import numpy as np
import taichi as ti

from .checks import (
    BIG,
    CHECK_EVERY,
    STATUS_ESCAPED,
    STATUS_MESSAGES,
    STATUS_NAN,
    STATUS_OK,
    STATUS_PAIR_OVERFLOW,
    STATUS_TOO_FAST,
    TOO_FAST_FRACTION,
    Checks,
)
from .flight import Flight
from .geometry import Geometry
from .host import EngineHost
from .neighbours import PAIRS_PER_PARTICLE, SKIN, PairList
from .pair_sweep import PairSweep
from .skin_bound import SkinBound
from .state import COUNTER_NAMES, SystemState
from .step import PROFILE_PARTS, Stepper
from .wall_candidates import WALL_SLACK, WallCandidates
from .walls import WallSweep

__all__ = [
    "BatchEngine", "BIG", "CHECK_EVERY", "COUNTER_NAMES", "PAIRS_PER_PARTICLE", "PROFILE_PARTS",
    "SKIN", "STATUS_ESCAPED", "STATUS_MESSAGES", "STATUS_NAN", "STATUS_OK",
    "STATUS_PAIR_OVERFLOW", "STATUS_TOO_FAST", "TOO_FAST_FRACTION", "WALL_SLACK",
]


class BatchEngine(EngineHost):
    """Fields and the fused kernel for ``n_systems`` systems sharing one geometry.

    Parameters
    ----------
    n_systems, max_particles : int
        Systems in the batch, and the largest N among them.
    diameter, width, height : float
        d [m], L_x [m], L_z [m] (compiled in).
    periodic_z : bool
        No walls, z periodic (compiled in).
    precision : str
        ``"f64"`` or ``"f32"`` storage of positions, velocities and spins.
    chunk_frames : int
        Initial length of the frame buffer [frames] (it grows on demand).
    record_dtype : numpy dtype
        Precision of the recorded frames.
    rough : bool
        Compile in spin and friction (rough spheres).
    """

    def __init__(self, n_systems: int, max_particles: int, *, diameter: float, width: float,
                 height: float, periodic_z: bool, precision: str, chunk_frames: int = 64,
                 record_dtype=np.float32, rough: bool = False):
        self.B = int(n_systems)
        self.NM = int(max_particles)
        self.K = int(chunk_frames)
        self.diameter = float(diameter)
        self.width = float(width)
        self.height = float(height)
        self.periodic_z = bool(periodic_z)
        self.rough = bool(rough)
        self.geometry = Geometry(diameter, width, height, periodic_z, SKIN)
        self.n_rows = self.geometry.n_rows
        self.PM = PAIRS_PER_PARTICLE * self.NM
        self.real = ti.f64 if precision == "f64" else ti.f32
        self.record_dtype = np.dtype(record_dtype)
        self.state_fields = SystemState(self.B, self.NM, real=self.real, rough=self.rough,
                                        pair_capacity=self.PM, n_rows=self.n_rows)
        self._allocate_frames()
        s, g = self.state_fields, self.geometry
        skin_length = SKIN * self.diameter
        flight = Flight(s, g)
        bound = SkinBound(s, skin_length)
        candidates = WallCandidates(s, g, flight, skin_length)
        self._stepper = Stepper(
            state=s, geometry=g, flight=flight, bound=bound, pairs=PairList(s, g),
            wall_candidates=candidates,
            pair_sweep=PairSweep(s, g, flight, bound),
            walls=WallSweep(s, g, flight, bound, candidates), checks=Checks(s, g, flight),
            record=ti.f32 if self.record_dtype == np.float32 else ti.f64)

    @property
    def n_pairs(self):
        return self.state_fields.n_pairs

    # ------------------------------------------------------------------ host API
    def profile_part(self, part: str, reps: int) -> None:
        """Run one part of a step (``PROFILE_PARTS``) ``reps`` times on system 0's state.

        For timing only (``benchmarks/step_profile.py``): a part alone is not a step, so the
        state it leaves is not a trajectory of the model; ``load`` a state again afterwards.
        """
        if part not in PROFILE_PARTS:
            raise ValueError(f"part = {part!r} is invalid: it must be one of {PROFILE_PARTS}")
        self._stepper.profile_part(PROFILE_PARTS.index(part), int(reps))

    def state(self):
        """Engine state at each system's present step, float64: position (B, NM, 2) [m],
        velocity (B, NM, 2) [m/s] and angular velocity (B, NM) [rad/s] (zeros for a smooth
        engine)."""
        pos = np.zeros((self.B, self.NM, 2))
        vel = np.zeros((self.B, self.NM, 2))
        self._stepper.present_state(pos, vel)
        return pos, vel, self.state_fields.spin()

    def neighbour_pairs(self, b: int) -> np.ndarray:
        """Rebuild the lists now and return system ``b``'s listed pairs, (P, 2) int."""
        self._stepper.rebuild_lists()
        return self.current_pairs(b)

    def current_pairs(self, b: int) -> np.ndarray:
        """System ``b``'s pair list as the last step used it (no rebuild), (P, 2) int."""
        return self.state_fields.pairs(b)
