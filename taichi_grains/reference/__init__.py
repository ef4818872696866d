"""Slow, exact reference solvers in NumPy/SciPy for tests and the accuracy report.

Nothing here imports Taichi. Modules:

* :mod:`.single_particle`: one particle in the vibrated container, event by event with root
  finding (docs/single_particle.md): :func:`simulate_ball`, :func:`orbit_period` and the closed-form
  thresholds of the completely inelastic ball.
* :mod:`.binary`: exact pair and wall collision operators and the in-step contact time
  (docs/model.md#smooth-binary-collision, §6.2).
* :mod:`.rough`: the rough-sphere impact rule (Coulomb friction with rotation) and the cooling
  spin ratio of a rough gas from sampled binary collisions (docs/model.md#rough-spheres).
* :mod:`.kinetic`: 2D hard-disk kinetic theory, Henderson EOS, Enskog frequency, Haff's law
  (docs/validation.md#where-the-expected-numbers-come-from).
"""

from .binary import (
    binary_collision,
    collision_energy_change,
    contact_frame,
    contact_time,
    container_motion,
    wall_collision,
)
from .kinetic import (
    area_fraction,
    contact_value,
    enskog_frequency,
    haff_inverse_time,
    haff_temperature,
    haff_temperature_collisions,
    haff_time,
    henderson_z,
    number_density_from_fraction,
    pair_collision_rate,
    per_component_temperature,
    sonine_a2,
    square_box_side,
    virial_compressibility,
)
from .rough import (
    cooling_spin_ratio,
    cooling_spin_ratio_3d,
    rough_beta,
    rough_energy_change,
    rough_gas_spin_ratio_3d,
    rough_pair_collision,
    rough_pair_collision_3d,
    rough_wall_energy_change,
)
from .single_particle import (
    BallResult,
    OrbitResult,
    lid_touch_estimate,
    locked_onset,
    nonlocked_multiplier,
    nonlocked_takeoff_phase,
    open_plate_thresholds,
    orbit_period,
    period_doubling_threshold,
    simulate_ball,
    takeoff_phase,
    unlock_threshold,
)

__all__ = [
    "BallResult",
    "OrbitResult",
    "area_fraction",
    "binary_collision",
    "collision_energy_change",
    "contact_frame",
    "contact_time",
    "contact_value",
    "cooling_spin_ratio",
    "cooling_spin_ratio_3d",
    "rough_gas_spin_ratio_3d",
    "rough_pair_collision_3d",
    "container_motion",
    "enskog_frequency",
    "haff_inverse_time",
    "haff_temperature",
    "haff_temperature_collisions",
    "haff_time",
    "henderson_z",
    "lid_touch_estimate",
    "locked_onset",
    "nonlocked_multiplier",
    "nonlocked_takeoff_phase",
    "number_density_from_fraction",
    "open_plate_thresholds",
    "orbit_period",
    "pair_collision_rate",
    "per_component_temperature",
    "period_doubling_threshold",
    "rough_beta",
    "rough_energy_change",
    "rough_pair_collision",
    "rough_wall_energy_change",
    "simulate_ball",
    "sonine_a2",
    "square_box_side",
    "takeoff_phase",
    "unlock_threshold",
    "virial_compressibility",
    "wall_collision",
]
