"""Shared helpers of the render functions: unpacking a Trajectory or arrays, length units."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import SimulationConfig
from ..io.trajectory import Trajectory

UNITS = ("mm", "d", "m")


@dataclass(frozen=True)
class Scene:
    """What a snapshot or a video needs: positions, container heights and geometry (SI).

    position : (F, N, 2) [m]; container_z : (F,) [m]; time : (F,) [s] or None; width, height,
    diameter [m]; amplitude : largest |z_c| [m]; config : SimulationConfig or None.
    """

    position: np.ndarray
    container_z: np.ndarray
    time: np.ndarray | None
    width: float
    height: float
    diameter: float
    amplitude: float
    config: SimulationConfig | None

    @property
    def n_frames(self) -> int:
        return int(self.position.shape[0])

    def frame_index(self, frame: int) -> int:
        k = int(frame)
        if not -self.n_frames <= k < self.n_frames:
            raise IndexError(f"frame = {frame} is out of range for {self.n_frames} frames.")
        return k % self.n_frames


def scene_of(source, container_z=None, time=None, config: SimulationConfig | None = None,
             width: float | None = None, height: float | None = None,
             diameter: float | None = None) -> Scene:
    """A ``Scene`` from a Trajectory, or from a position array (N, 2) or (F, N, 2) [m].

    For arrays, geometry comes from ``config`` when given, else from ``width``, ``height`` and
    ``diameter`` [m]; ``container_z`` [m] is a scalar, an (F,) array or None (0).
    """
    if isinstance(source, Trajectory):
        config = source.config
        position, container_z, time = source.position, source.container_z, source.time
        if position.shape[2] == 3:
            position = position[..., ::2]  # spheres: the side view, (x, z)
    else:
        position = np.asarray(source)
        if position.ndim == 2:
            position = position[None]
        if position.ndim != 3 or position.shape[2] != 2:
            raise ValueError(f"position has shape {np.shape(source)}: expected (N, 2) or"
                             " (F, N, 2) centres (x, z) [m].")
    n_frames = position.shape[0]
    if config is not None:
        width = config.width if width is None else width
        height = config.height if height is None else height
        diameter = config.diameter if diameter is None else diameter
    missing = [n for n, v in (("width", width), ("height", height), ("diameter", diameter))
               if v is None]
    if missing:
        raise ValueError(f"{', '.join(missing)} not given: pass config=SimulationConfig(...) or"
                         " width=, height=, diameter= in metres.")
    if container_z is None:
        container_z = np.zeros(n_frames)
    container_z = np.broadcast_to(np.asarray(container_z, dtype=np.float64), (n_frames,))
    amplitude = config.amplitude if config is not None else float(np.max(np.abs(container_z)))
    if time is not None:
        time = np.asarray(time, dtype=np.float64)
    return Scene(position, container_z, time, float(width), float(height), float(diameter),
                 float(amplitude), config)


def length_scale(units: str, diameter: float | None = None) -> tuple[float, str]:
    """Factor from metres to ``units`` and the axis-label unit: "mm", "d" (diameters) or "m"."""
    if units == "mm":
        return 1e3, "mm"
    if units == "m":
        return 1.0, "m"
    if units == "d":
        if not diameter:
            raise ValueError("units = 'd' needs the particle diameter.")
        return 1.0 / diameter, "d"
    raise ValueError(f"units = {units!r} is invalid: it must be one of {UNITS}.")
