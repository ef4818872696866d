"""``Trajectory``: the recorded frames of one run, with the config that made them.

Pure NumPy; no Taichi. ``save`` writes an ``.npz``, or HDF5 for a ``.h5``/``.hdf5`` name, with the
config (JSON), the run metadata and the kind tag ``"taichi_grains.trajectory"`` embedded,
atomically (a temporary file renamed into place) so an interrupted save never leaves a broken file.
``load`` reads both formats and can read a range of frames. The formats are ``io/npz.py`` and
``io/hdf5.py`` (with the streaming ``TrajectoryWriter``); they hand over the fields as a dict,
from which the class builds itself (``Trajectory(**fields)``).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field

import numpy as np

from ..config import SimulationConfig
from ..errors import ConfigError
from . import files
from .atomic import atomic_path, atomic_write  # noqa: F401  (importable from here, as before)
from .format import FORMAT_VERSION, TRAJECTORY_KIND  # noqa: F401  (likewise)


@dataclass
class Trajectory:
    """Frames of one simulated system, lab frame, SI units.

    Attributes
    ----------
    time : (F,) float64
        Frame times [s]; frame k is at k / (M f).
    position : (F, N, 2) float, or (F, N, 3) in three dimensions
        Particle centres (x, z), or (x, y, z) for a config with a ``depth``, in the lab frame
        [m]; x in [0, L_x). The height z is always the last component (``z``).
    velocity : (F, N, 2) or (F, N, 3) float
        Particle velocities after the step that ends at the frame [m/s].
    container_z : (F,) float64
        Height of the container bottom, A sin(2 pi f t) [m]; the lid is at + L_z.
    config : SimulationConfig
        The configuration that produced the run.
    metadata : dict
        Resolved run values (time step, rest velocity, backend, counters, ...).
    final_position, final_velocity : (N, 2) float64 or None
        The engine state after the last step, at engine precision (frames may be stored as f32).
    angular_velocity : (F, N) float, or (F, N, 3) in three dimensions
        Spin about +y (a vector in three dimensions) after the step that ends at the frame
        [rad/s] (right-handed x, y, z with z up). Zeros (a read-only broadcast view, no
        memory) for smooth spheres.
    final_angular_velocity : (N,) or (N, 3) float64 or None
        The engine's spins after the last step (rough spheres only).
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    container_z: np.ndarray
    config: SimulationConfig
    metadata: dict = field(default_factory=dict)
    final_position: np.ndarray | None = None
    final_velocity: np.ndarray | None = None
    angular_velocity: np.ndarray | None = None
    final_angular_velocity: np.ndarray | None = None

    def __post_init__(self):
        shape = self.position.shape[:2]
        if self.position.ndim == 3 and self.position.shape[2] == 3:
            shape = (*shape, 3)  # spin vectors
        if self.angular_velocity is None:
            self.angular_velocity = np.broadcast_to(np.zeros((), self.velocity.dtype), shape)
        elif self.angular_velocity.shape != shape:
            raise ValueError(f"Trajectory.angular_velocity has shape"
                             f" {self.angular_velocity.shape}, but it must be {shape}"
                             " (frames, particles, and 3 components in three dimensions)"
                             " [rad/s].")

    @property
    def spins(self) -> bool:
        """True if the run had rough (spinning) spheres."""
        return self.config.rough

    @property
    def n_frames(self) -> int:
        return int(self.time.shape[0])

    @property
    def n_particles(self) -> int:
        return int(self.position.shape[1])

    @property
    def dim(self) -> int:
        """Space dimensions of the positions: 2 (x, z) or 3 (x, y, z)."""
        return int(self.position.shape[2])

    @property
    def z(self) -> np.ndarray:
        """Heights z of every particle per frame, (F, N) [m] (lab frame)."""
        return self.position[..., -1]

    @property
    def container_velocity(self) -> np.ndarray:
        """Velocity of the container, A omega cos(omega t) [m/s], per frame."""
        c = self.config
        return c.amplitude * c.angular_frequency * np.cos(c.angular_frequency * self.time)

    @property
    def lid_z(self) -> np.ndarray:
        """Height of the lid, container_z + L_z [m], per frame."""
        return self.container_z + self.config.height

    def kinetic_energy(self) -> np.ndarray:
        """Total kinetic energy per frame, (m/2) sum |v|^2 [J] (translation only)."""
        v = self.velocity.astype(np.float64)
        return 0.5 * self.config.mass * np.sum(v * v, axis=(1, 2))

    def rotational_energy(self) -> np.ndarray:
        """Total rotational energy per frame, (I/2) sum omega^2 with I = q m (d/2)^2 [J]."""
        w = np.asarray(self.angular_velocity, dtype=np.float64)
        return 0.5 * self.config.moment_of_inertia * np.sum(
            w * w, axis=tuple(range(1, w.ndim)))

    def save(self, path: str | os.PathLike) -> None:
        """Write the trajectory atomically, with its config and metadata embedded.

        A ``.h5``/``.hdf5`` name writes HDF5 (chunked, compressed, readable in part); any other
        name an ``.npz``. Both carry ``kind = "taichi_grains.trajectory"``
        (``taichi_grains.io.files``).
        """
        files.write(self.fields(), path)

    def fields(self) -> dict:
        """The dataclass fields by name (arrays not copied): what the file formats write."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def load(cls, path: str | os.PathLike, frames=None) -> Trajectory:
        """Read a trajectory file (``.npz`` or HDF5, told apart by content).

        Parameters
        ----------
        path : str or PathLike
        frames : slice, range, int or None
            The frames to read, e.g. ``slice(1000, 2000)``, ``slice(None, None, 10)`` or ``-1``
            (the last frame); None reads all. The result equals ``load(path)`` sliced the same
            way (final state and metadata included). From HDF5 only the chunks holding those
            frames are read; an ``.npz`` has no partial reads, so each frame array is still
            read (and decompressed) whole before it is sliced.

        Raises
        ------
        ConfigError
            ``path`` is not a trajectory file: missing (also a ``FileNotFoundError``), empty,
            text, truncated, a sweep table, or a foreign ``.npz``/HDF5 file; the message names
            the path and what was expected. A file written by a run that is still going, or
            was killed, loads with the frames written so far (``metadata["complete"]`` is
            False).
        """
        fields = files.read(path, frames)
        try:
            return cls(**fields)
        except ValueError as err:
            raise ConfigError(f"{os.fspath(path)}: the stored arrays do not fit together"
                              f" ({err}); the file is damaged.") from None

    def slice_frames(self, start: int = 0, stop: int | None = None) -> Trajectory:
        """A view of frames ``start:stop``."""
        s = slice(start, stop)
        return Trajectory(self.time[s], self.position[s], self.velocity[s], self.container_z[s],
                          self.config, dict(self.metadata), self.final_position,
                          self.final_velocity, self.angular_velocity[s],
                          self.final_angular_velocity)
