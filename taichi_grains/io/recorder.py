"""``FrameRecorder``: the frames of one run collected in memory as they arrive from the engine.

``simulate`` records with it; an interrupted run keeps what arrived (``trajectory()`` builds a
``Trajectory`` of the frames so far).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..config import SimulationConfig
from .buffers import frame_buffer
from .trajectory import Trajectory

__all__ = ["FrameRecorder"]


class FrameRecorder:
    """Collect the frames of one run from ``tg.stream`` in memory, as ``simulate`` does, and
    build a ``Trajectory`` of whatever arrived so far (so an interrupted run keeps its frames).

    Use as the ``on_chunk`` of ``stream([config], recorder, with_spin=True)``.
    """

    def __init__(self, config: SimulationConfig, dtype=np.float32):
        self.config = config
        self.dtype = np.dtype(dtype)
        self.n_frames = 0
        self._pos = self._vel = self._spin = None

    def __call__(self, k, first, position, velocity, angular_velocity=None):
        c = self.config
        if self._pos is None:
            shape = (c.n_frames, c.n_particles)
            # Memory maps: ~10x faster to fill than np.empty here (taichi_grains/io/buffers.py).
            self._pos = frame_buffer((*shape, c.dim), self.dtype)
            self._vel = frame_buffer((*shape, c.dim), self.dtype)
            # Spins: about +y in two dimensions, vectors in three.
            spin_shape = shape if c.dim == 2 else (*shape, 3)
            self._spin = frame_buffer(spin_shape, self.dtype, zeros=True) if c.rough else None
        m = len(position)
        self._pos[first:first + m] = position
        self._vel[first:first + m] = velocity
        if self._spin is not None and angular_velocity is not None:
            self._spin[first:first + m] = angular_velocity
        self.n_frames = max(self.n_frames, first + m)

    def trajectory(self, metadata: Mapping | None = None, info: Mapping | None = None):
        """The frames so far as a Trajectory (None if no frame arrived); ``info`` (a stream
        info dict) adds the final state."""
        if self._pos is None:
            return None
        c = self.config
        f = self.n_frames
        info = info or {}
        t = info.get("start_time", 0.0) + np.arange(f) * c.frame_interval
        return Trajectory(
            time=t, position=self._pos[:f], velocity=self._vel[:f],
            container_z=c.amplitude * np.sin(c.angular_frequency * t), config=c,
            metadata=dict(metadata or {}), final_position=info.get("final_position"),
            final_velocity=info.get("final_velocity"),
            angular_velocity=None if self._spin is None else self._spin[:f],
            final_angular_velocity=info.get("final_angular_velocity") if c.rough else None)
