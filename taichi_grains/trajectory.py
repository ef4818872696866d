"""``Trajectory``: the recorded frames of one run, with the config that made them.

Pure NumPy; no Taichi. Saved as ``.npz`` with the config (JSON) and run metadata embedded, written
atomically (a temporary file renamed into place) so an interrupted save never leaves a broken file.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

from .config import SimulationConfig

FORMAT_VERSION = 1


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None):
    """Yield a temporary file name next to ``path``; rename it onto ``path`` when the block ends
    without an error (removing it otherwise), so a reader never sees a half-written file.

    ``suffix`` (default: the extension of ``path``) lets writers that pick a format from the
    file name (imageio, gsd) see the right one.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    if suffix is None:
        suffix = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-", suffix=suffix)
    os.close(fd)
    try:
        yield tmp
        # mkstemp creates mode 0600; give the file the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write(path: str | os.PathLike, write) -> None:
    """Call ``write(file_object)`` on a temporary file next to ``path``, then rename it there."""
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        write(handle)


@dataclass
class Trajectory:
    """Frames of one simulated system, lab frame, SI units.

    Attributes
    ----------
    time : (F,) float64
        Frame times [s]; frame k is at k / (M f).
    position : (F, N, 2) float
        Particle centres (x, z) in the lab frame [m]; x in [0, L_x).
    velocity : (F, N, 2) float
        Particle velocities (v_x, v_z) after the step that ends at the frame [m/s].
    container_z : (F,) float64
        Height of the container bottom, A sin(2 pi f t) [m]; the lid is at + L_z.
    config : SimulationConfig
        The configuration that produced the run.
    metadata : dict
        Resolved run values (time step, rest velocity, backend, counters, ...).
    final_position, final_velocity : (N, 2) float64 or None
        The engine state after the last step, at engine precision (frames may be stored as f32).
    angular_velocity : (F, N) float
        Spin about +y after the step that ends at the frame [rad/s] (right-handed x, y, z with
        z up). Zeros (a read-only broadcast view, no memory) for smooth spheres.
    final_angular_velocity : (N,) float64 or None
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
        if self.angular_velocity is None:
            self.angular_velocity = np.broadcast_to(np.zeros((), self.velocity.dtype), shape)
        elif self.angular_velocity.shape != shape:
            raise ValueError(f"Trajectory.angular_velocity has shape"
                             f" {self.angular_velocity.shape}, but it must be (frames,"
                             f" particles) = {shape} [rad/s].")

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
        return 0.5 * self.config.moment_of_inertia * np.sum(w * w, axis=1)

    def save(self, path: str | os.PathLike) -> None:
        """Write an ``.npz`` (config and metadata embedded as JSON), atomically."""
        arrays = {
            "time": self.time,
            "position": self.position,
            "velocity": self.velocity,
            "container_z": self.container_z,
            "config_json": np.array(self.config.to_json()),
            "metadata_json": np.array(json.dumps(self.metadata, sort_keys=True, default=str)),
            "format_version": np.array(FORMAT_VERSION),
        }
        if self.final_position is not None:
            arrays["final_position"] = self.final_position
            arrays["final_velocity"] = self.final_velocity
        if self.config.rough:
            arrays["angular_velocity"] = np.ascontiguousarray(self.angular_velocity)
            if self.final_angular_velocity is not None:
                arrays["final_angular_velocity"] = self.final_angular_velocity
        atomic_write(path, lambda handle: np.savez(handle, **arrays))

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory written by ``save``."""
        with np.load(path, allow_pickle=False) as data:
            version = int(data["format_version"])
            if version != FORMAT_VERSION:
                raise ValueError(f"{path}: trajectory format_version = {version} is not supported"
                                 f" (this library reads version {FORMAT_VERSION}).")
            final_p = data["final_position"] if "final_position" in data else None
            final_v = data["final_velocity"] if "final_velocity" in data else None
            spin = data["angular_velocity"] if "angular_velocity" in data else None
            final_w = (data["final_angular_velocity"] if "final_angular_velocity" in data
                       else None)
            return cls(
                time=data["time"],
                position=data["position"],
                velocity=data["velocity"],
                container_z=data["container_z"],
                config=SimulationConfig.from_json(str(data["config_json"])),
                metadata=json.loads(str(data["metadata_json"])),
                final_position=final_p,
                final_velocity=final_v,
                angular_velocity=spin,
                final_angular_velocity=final_w,
            )

    def slice_frames(self, start: int = 0, stop: int | None = None) -> Trajectory:
        """A view of frames ``start:stop``."""
        s = slice(start, stop)
        return Trajectory(self.time[s], self.position[s], self.velocity[s], self.container_z[s],
                          self.config, dict(self.metadata), self.final_position,
                          self.final_velocity, self.angular_velocity[s],
                          self.final_angular_velocity)
