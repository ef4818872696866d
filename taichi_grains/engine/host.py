"""``EngineHost``: the host API both engines share (``BatchEngine`` in 2D, ``SphereEngine`` in
3D), so the driver, sweeps, restarts and files serve either.

A subclass sets ``B``, ``K``, ``NM``, ``dim`` (2 or 3), ``rough``, ``record_dtype``,
``state_fields`` (its state: ``load``, ``checkpoint``, the status fields, counters) and
``_stepper`` (its ``advance`` kernel, engine/step.FrameLoop).
"""


import numpy as np


class EngineHost:
    """Frames in and out, status, counters and the lifetime of the fields."""

    dim = 2

    def _allocate_frames(self):
        # Recorded frames, [position, velocity] x particle x component: a NumPy array the
        # kernel writes into (no copy on the CPU backend, and its length is not compiled into
        # the kernel); a frame's positions are contiguous, so copying them out is a block copy.
        B, K, NM = self.B, self.K, self.NM
        self._frames = np.zeros((B, K, 2, NM, self.dim), dtype=self.record_dtype)
        # Spin frames: (B, K, NM) about y in 2D, (B, K, NM, 3) vectors in 3D; a 1-element
        # stand-in for smooth engines, which never write it.
        spin = (B, K, NM) if self.dim == 2 else (B, K, NM, 3)
        stand_in = (1, 1, 1) if self.dim == 2 else (1, 1, 1, 3)
        self._spin_frames = np.zeros(spin if self.rough else stand_in, dtype=self.record_dtype)

    # The fields the driver reads between launches.
    @property
    def status(self):
        return self.state_fields.status

    @property
    def frames_left(self):
        return self.state_fields.frames_left

    def load(self, systems: list[dict]):
        """Set per-system state and parameters from dictionaries (see ``simulate``)."""
        self.state_fields.load(systems)

    def checkpoint(self) -> list[dict]:
        """Per system, the bookkeeping that continues a run exactly (plain lists, JSON-ready);
        pass it back as ``system["checkpoint"]`` to ``load`` with the state of ``state()``."""
        return self.state_fields.checkpoint()

    def advance(self, n_frames: int) -> np.ndarray:
        """Advance every system by up to ``n_frames`` frames; frames done per system.

        The frame buffer grows to ``n_frames`` if it is shorter (no recompilation).
        """
        n_frames = int(n_frames)
        if n_frames < 1:
            raise ValueError(f"n_frames = {n_frames} is invalid: it must be >= 1")
        if n_frames > self.K:
            self.K = n_frames
            self._allocate_frames()
        self._stepper.advance(n_frames, self._frames, self._spin_frames)
        return self.state_fields.frames_done.to_numpy()

    def release_frames(self):
        """Drop the frame buffer (a kept engine then holds no frame memory until it runs)."""
        self.K = 0
        self._allocate_frames()

    def frames(self):
        """Frames of the last ``advance``: position and velocity, (B, K, NM, dim) each, and the
        spins (None for a smooth engine).

        Read-only views of the engine's buffer, valid until the next ``advance``: copy what
        you keep.
        """
        pos, vel = self._frames[:, :, 0], self._frames[:, :, 1]
        spin = self._spin_frames[:, :self.K] if self.rough else None
        for view in (pos, vel, spin):
            if view is not None:
                view.flags.writeable = False
        return pos, vel, spin

    def status_info(self):
        """Per system: status code, failing particle, value, and step count (NumPy arrays)."""
        s = self.state_fields
        return (s.status.to_numpy(), s.status_particle.to_numpy(), s.status_value.to_numpy(),
                s.step_count.to_numpy())

    def counter_values(self) -> list[dict]:
        """Per system, every counter by name (``COUNTER_NAMES``)."""
        return self.state_fields.counter_values()

    def free(self):
        """Release the fields (the kernels of this engine become unusable)."""
        self.state_fields.free()
