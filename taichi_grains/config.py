"""``SimulationConfig``: every parameter of one run, frozen and validated on construction.

The defaults are the paper's reference point (Yue, Yan & Huang, section "Methods", Table 1 and the
Fig. 1 caption): N = 700 glass spheres of d = 0.8 mm in a 200 d x 14 d container, f = 70 Hz,
Gamma = 30, wet law St_c = 40, e_inf = 0.91, 7 s, 50 frames per cycle. ``SimulationConfig()``
therefore runs the paper's wet scene.

Driving (docs/model.md#geometry-and-driving): the bottom and the lid move together, z_c(t) = A
sin(2 pi f t) with
A = Gamma g / (2 pi f)^2 and peak velocity v0 = Gamma g / (2 pi f).

Modelling details the paper leaves open are fields here, and every output records them:
``tangential_restitution`` (e_t), ``rest_velocity`` (the dry rest rule), ``n_sweeps``,
``overlap_correction``, ``dt`` and, inside ``WetRestitution``, the Stokes convention.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from .capacity import capacity_error
from .errors import ConfigError
from .laws import (
    ConstantRestitution,
    CoulombFriction,
    DryRestitution,
    RestitutionLaw,
    WetRestitution,
    law_from_dict,
    law_to_dict,
)
from .revisions import ENGINE_REVISION, engine_revision  # noqa: F401 (ENGINE_REVISION: tg.config's)

# SimulationConfig.paper(model=...): the paper's stated model, or the best closure of
# scenes/model_closure.py (docs/closure.md): the dry law with v in mm/s, and eta in Pa s.
PAPER_MODELS = ("stated", "closure")
CLOSURE_KAPPA = 0.1 * 1000.0 ** 0.2  # [(s/m)^(1/5)], kappa = 0.1 with v in mm/s
CLOSURE_VISCOSITY = 1.0  # [Pa s], the paper's "1.0" read as Pa s

# The fields of the third dimension and their defaults (a two-dimensional config).
THREE_D_DEFAULTS = {"depth": None, "periodic_y": False}

OVERLAP_CORRECTIONS = ("backoff", "push")
PRECISIONS = ("f64", "f32")
PLACEMENTS = ("random", "lattice")

# Per-step relative displacement limits, in diameters, for the fastest expected impact (see
# ``max_relative_speed``). The default dt keeps it at or below DEFAULT_STEP_FRACTION; a user dt
# above UNSAFE_STEP_FRACTION is refused because overlaps grow past ~10 % d and pairs can tunnel.
DEFAULT_STEP_FRACTION = 0.025
UNSAFE_STEP_FRACTION = 0.1
DEFAULT_MAX_DT = 1.0e-5
# Largest particle and frame counts (the engine counts with 32-bit integers).
MAX_COUNT = 2**31 - 1


def _fail(name: str, value, unit: str, rule: str, fix: str):
    shown = f"{value!r} {unit}".rstrip()
    raise ConfigError(f"SimulationConfig.{name} = {shown} is invalid: {rule}. {fix}".rstrip())


def _is_real(value) -> bool:
    # numbers.Real admits NumPy scalars (np.float64, np.int64, ...); bools are refused, and so
    # is an int too large for a float (10**400: math.isfinite would raise OverflowError).
    if not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _is_int(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _plain(value):
    """A NumPy scalar as the Python number it stands for (so configs compare, hash and go to
    JSON like any other); other values unchanged."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    return value


class SinusoidalDrive:
    """The container's drive z_c(t) = A sin(omega t) from the attributes ``frequency`` f [Hz],
    ``gamma`` Gamma [-] and ``gravity`` g [m/s^2] (paper, Methods); shared by
    ``SimulationConfig`` and the reference ball's ``BallResult``."""

    @property
    def angular_frequency(self) -> float:
        """omega = 2 pi f [rad/s]."""
        return 2.0 * math.pi * self.frequency

    @property
    def amplitude(self) -> float:
        """A = Gamma g / omega^2 [m] (paper, Methods)."""
        return self.gamma * self.gravity / self.angular_frequency**2

    @property
    def peak_velocity(self) -> float:
        """v0 = A omega = Gamma g / (2 pi f) [m/s] (paper, section 4)."""
        return self.amplitude * self.angular_frequency


@dataclass(frozen=True)
class SimulationConfig(SinusoidalDrive):
    """One simulation of hard disks in a vibrated, laterally periodic container (SI units).

    Parameters
    ----------
    n_particles : int
        Number of spheres N [-].
    diameter : float
        Sphere diameter d [m].
    density : float
        Material density rho_p [kg/m^3] (enters the Stokes number only; all masses are equal).
    width : float
        Container width L_x, periodic in x [m].
    height : float
        Container height L_z from bottom to lid [m].
    frequency : float
        Driving frequency f [Hz]; also sets the frame interval 1/(M f).
    gamma : float
        Dimensionless peak acceleration Gamma = 4 pi^2 f^2 A / g [-]; 0 is a still container.
    gravity : float
        Gravitational acceleration g, pointing to -z [m/s^2].
    restitution : law
        Normal restitution law for particle-particle impacts (``DryRestitution``,
        ``WetRestitution`` or ``ConstantRestitution``).
    wall_restitution : law or None
        Law for impacts on the bottom and the lid; ``None`` uses ``restitution`` (the paper: "The
        same rule is applied to particle-wall collisions").
    tangential_restitution : float
        e_t, the factor on the tangential relative velocity in every impact, 0..1 [-], for
        spheres that do not spin. The paper does not state it; 1 (smooth) is the default
        (docs/model.md). Must stay 1 with ``friction``: a rough sphere's tangential loss is
        set by mu and beta0, and the two rules would contradict each other.
    friction : CoulombFriction or None
        Rough spheres that spin (about y in two dimensions, a vector spin in three): Coulomb
        friction mu with tangential restitution beta0 for pair impacts (docs/model.md,
        "Rough spheres"). ``None`` (default): smooth spheres, no rotation, the paper's stated
        model.
    wall_friction : CoulombFriction or None
        The same for wall impacts (bottom and lid; front and back walls in three
        dimensions); ``None`` uses ``friction`` (the paper: "the same
        rule is applied to particle-wall collisions").
    inertia_factor : float
        q in the moment of inertia I = q m (d/2)^2, 0 < q <= 1 [-]; 2/5 is a solid sphere,
        1/2 a disk. Used only with friction.
    rest_velocity : float or None
        Rest rule: impacts with normal speed below it get e = 0 [m/s]. ``None`` means 2 g dt,
        which stops the chatter of a resting dry grain (docs/model.md#rest-rule); 0 disables it.
    duration : float
        Simulated time [s].
    frames_per_cycle : int
        Frames recorded per driving cycle, M [-].
    dt : float or None
        Largest allowed time step [s]. The step actually used divides the frame interval
        exactly (``time_step``). ``None`` picks min(1e-5 s, 0.025 d / v_max).
    n_sweeps : int
        Gauss-Seidel sweeps over the contacts per step [-].
    overlap_correction : str
        ``"backoff"``: move the colliding bodies back along their pre-impact paths to the time of
        impact and forward with the new velocities (no energy is created by the correction);
        ``"push"``: push overlapping pairs apart by half the overlap each and clamp to walls.
        In both modes a residual overlap is pushed apart.
    precision : str
        ``"f64"`` (default, the reference) or ``"f32"`` for the engine's state. f32 is not
        faster on the CPU and fails at small steps: the fall per step g dt^2 nears the f32
        resolution of z (at dt = 5e-6 s the e = 0 ball lands 53 degrees of phase late;
        ``benchmarks/work_precision.py``).
    placement : str
        Initial positions: ``"random"`` (non-overlapping random sequential placement from
        ``seed``) or ``"lattice"`` (triangular rows from the bottom, jittered by ``seed``).
    periodic_z : bool
        Test geometry: no walls, periodic in z too (needs gamma = 0 and gravity = 0); for the
        kinetic-theory checks of a homogeneous gas.
    depth : float or None
        ``None`` (default): disks in the x-z plane, the two-dimensional engine. A length L_y
        [m] >= d: spheres in three dimensions in a cell L_x x L_y x L_z, between flat front
        and back walls at y = 0 and y = L_y that take the wall laws of bottom and lid
        (``wall_restitution``, ``wall_friction``); positions, velocities and spins then have
        three components (docs/model.md#spheres-in-three-dimensions).
    periodic_y : bool
        With a ``depth``: y periodic instead of front and back walls (wide layers); needs
        depth >= 4.5 d (three cells of the cell list).
    seed : int
        Seed of the initial placement [-].
    """

    n_particles: int = 700
    diameter: float = 0.8e-3
    density: float = 2500.0
    width: float = 0.16
    height: float = 0.0112
    frequency: float = 70.0
    gamma: float = 30.0
    gravity: float = 9.81
    restitution: RestitutionLaw = field(default_factory=WetRestitution)
    wall_restitution: RestitutionLaw | None = None
    tangential_restitution: float = 1.0
    friction: CoulombFriction | None = None
    wall_friction: CoulombFriction | None = None
    inertia_factor: float = 0.4
    rest_velocity: float | None = None
    duration: float = 7.0
    frames_per_cycle: int = 50
    dt: float | None = None
    n_sweeps: int = 1
    overlap_correction: str = "backoff"
    precision: str = "f64"
    placement: str = "random"
    periodic_z: bool = False
    seed: int = 1
    depth: float | None = None
    periodic_y: bool = False

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            # Integral fields stay int; real fields given as ints become floats only if NumPy.
            if isinstance(value, np.generic):
                object.__setattr__(self, f.name, _plain(value))
        self._validate()

    # ---------------------------------------------------------------- validation
    def _validate(self):
        if not isinstance(self.periodic_z, bool):
            _fail("periodic_z", self.periodic_z, "", "it must be True or False", "")
        if not _is_int(self.n_particles) or not 1 <= self.n_particles <= MAX_COUNT:
            _fail("n_particles", self.n_particles, "", f"it must be an integer in 1..{MAX_COUNT}"
                  " (the engine counts with 32-bit integers)",
                  "Give at least one particle (the paper uses 700).")
        for name, unit, fix in (
            ("diameter", "m", "The paper uses 0.8e-3 m."),
            ("density", "kg/m^3", "Glass is 2500 kg/m^3."),
            ("width", "m", "The paper uses 200 d = 0.16 m."),
            ("height", "m", "The paper uses 14 d = 0.0112 m."),
            ("frequency", "Hz", "The paper uses 30 to 90 Hz."),
            ("duration", "s", "The paper runs 7 s."),
        ):
            value = getattr(self, name)
            if not _is_real(value) or value <= 0:
                _fail(name, value, unit, "it must be a finite number > 0", fix)
        for name, unit, fix in (
            ("gamma", "", "Use 0 for a still container; the paper scans about 5 to 40."),
            ("gravity", "m/s^2", "Use 9.81, or 0 for a gas without gravity."),
        ):
            value = getattr(self, name)
            if not _is_real(value) or value < 0:
                _fail(name, value, unit, "it must be a finite number >= 0", fix)
        d = self.diameter
        if self.width < 3 * d:
            _fail("width", self.width, "m", f"it must be at least 3 diameters (3 d = {3 * d:g} m)"
                  " for the periodic cell list", "Widen the container.")
        min_height = 3 * d if self.periodic_z else d
        if self.height < min_height:
            _fail("height", self.height, "m",
                  f"it must be at least {min_height / d:g} diameters ({min_height:g} m)",
                  "Raise the lid.")
        for name, law in (("restitution", self.restitution),
                          ("wall_restitution", self.wall_restitution)):
            if law is None and name == "wall_restitution":
                continue
            if not isinstance(law, (DryRestitution, WetRestitution, ConstantRestitution)):
                _fail(name, law, "", "it must be a DryRestitution, WetRestitution or"
                      " ConstantRestitution", "For example restitution=tg.DryRestitution(0.1).")
        e_t = self.tangential_restitution
        if not _is_real(e_t) or not 0.0 <= e_t <= 1.0:
            _fail("tangential_restitution", e_t, "", "it must be a number in [0, 1]",
                  "Use 1 for smooth spheres.")
        for name in ("friction", "wall_friction"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, CoulombFriction):
                _fail(name, value, "", "it must be None or a CoulombFriction",
                      f"For example {name}=tg.CoulombFriction(mu=0.5, beta0=0.35).")
        if self.rough and e_t != 1.0:
            _fail("tangential_restitution", e_t, "", "it must be 1 when friction is set: rough"
                  " spheres lose tangential energy through mu and beta0, and a second"
                  " tangential rule would contradict them",
                  "Drop tangential_restitution, or set friction=None and wall_friction=None.")
        q = self.inertia_factor
        if not _is_real(q) or not 0.0 < q <= 1.0:
            _fail("inertia_factor", q, "", "it must be a number in (0, 1] (I = q m a^2)",
                  "Use 0.4 for a solid sphere, 0.5 for a disk.")
        if self.rest_velocity is not None and (
                not _is_real(self.rest_velocity) or self.rest_velocity < 0):
            _fail("rest_velocity", self.rest_velocity, "m/s", "it must be None or a number >= 0",
                  "Use None for 2 g dt, or 0 to disable the rest rule.")
        if not _is_int(self.frames_per_cycle) or not 1 <= self.frames_per_cycle <= MAX_COUNT:
            _fail("frames_per_cycle", self.frames_per_cycle, "",
                  f"it must be an integer in 1..{MAX_COUNT}",
                  "The paper records 50 frames per cycle.")
        if not _is_int(self.n_sweeps) or not 1 <= self.n_sweeps <= 1000:
            _fail("n_sweeps", self.n_sweeps, "", "it must be an integer in 1..1000",
                  "Use 1 (the default) or a few more for stiff clusters.")
        for name, allowed in (("overlap_correction", OVERLAP_CORRECTIONS),
                              ("precision", PRECISIONS), ("placement", PLACEMENTS)):
            value = getattr(self, name)
            # A str first: `in` on an array or other object would compare element-wise.
            if not isinstance(value, str) or value not in allowed:
                _fail(name, getattr(self, name), "", f"it must be one of {allowed}",
                      f"Use {allowed[0]!r}.")
        if self.gravity == 0 and self.gamma != 0:
            _fail("gamma", self.gamma, "", "Gamma = 4 pi^2 f^2 A / g is defined relative to"
                  " gravity, so gravity = 0 needs gamma = 0", "Set gamma=0.0 or a gravity > 0.")
        if self.periodic_z and (self.gamma != 0 or self.gravity != 0):
            _fail("periodic_z", True, "", "a z-periodic box has no walls, so it needs gamma = 0"
                  f" and gravity = 0 (got gamma = {self.gamma}, gravity = {self.gravity})",
                  "Set gamma=0.0 and gravity=0.0, or periodic_z=False.")
        if not _is_int(self.seed) or self.seed < 0:
            _fail("seed", self.seed, "", "it must be an integer >= 0", "")
        self._validate_depth()
        # The same rule the placement uses (capacity.py), so that a config that cannot be placed
        # is refused here and not only when a run starts.
        message = capacity_error(self.n_particles, d, self.width, self.height, self.placement,
                                 depth=self.depth, periodic_y=self.periodic_y,
                                 periodic_z=self.periodic_z)
        if message:
            raise ConfigError(message)
        self._validate_timing()

    def _validate_depth(self):
        """The third dimension: a depth of at least d, ``periodic_y`` only with a depth."""
        if not isinstance(self.periodic_y, bool):
            _fail("periodic_y", self.periodic_y, "", "it must be True or False", "")
        d = self.diameter
        if self.depth is None:
            if self.periodic_y:
                _fail("periodic_y", True, "", "a periodic y needs a third dimension, and"
                      " depth = None is the two-dimensional engine (disks in the x-z plane)",
                      "Give a depth, e.g. depth=40 * diameter, or set periodic_y=False.")
            return
        if not _is_real(self.depth) or self.depth < d * (1.0 - 1e-12):
            _fail("depth", self.depth, "m", f"it must be None (two dimensions) or a length of at"
                  f" least one diameter (d = {d:g} m): a sphere must fit between the front and"
                  " back walls", f"Use depth >= {d:g} m, e.g. depth={1.25 * d:g} (1.25 d).")
        if self.periodic_y and self.depth < 4.5 * d:
            _fail("depth", self.depth, "m", f"with periodic_y it must be at least 4.5 d ="
                  f" {4.5 * d:g} m (three cells of the cell list, each 1.5 d wide)",
                  "Use a deeper layer, or front and back walls (periodic_y=False).")
        if self.width < 4.5 * d:
            _fail("width", self.width, "m", f"in three dimensions it must be at least 4.5 d ="
                  f" {4.5 * d:g} m (three cells of the cell list along the periodic x)",
                  "Widen the container.")
        if self.periodic_z and self.height < 4.5 * d:
            _fail("height", self.height, "m", f"with periodic_z in three dimensions it must be"
                  f" at least 4.5 d = {4.5 * d:g} m (three cells of the cell list)",
                  "Raise the box.")

    def _validate_timing(self):
        """The driving, the time step and the frame count: finite, safe and bounded."""
        d = self.diameter
        try:  # (2 pi f)^2 raises OverflowError for f above ~1e153 Hz
            speed = self.max_relative_speed
        except OverflowError:
            speed = math.nan
        if not math.isfinite(speed):
            _fail("gamma", self.gamma, "", f"the driving amplitude Gamma g / (2 pi f)^2 and peak"
                  f" velocity Gamma g / (2 pi f) at g = {self.gravity!r} m/s^2 and frequency ="
                  f" {self.frequency!r} Hz are not finite numbers",
                  "Use physical values (the paper: Gamma 5 to 40, f 30 to 90 Hz).")
        if self.dt is not None:
            if not _is_real(self.dt) or self.dt <= 0:
                _fail("dt", self.dt, "s", "it must be None or a finite number > 0",
                      "Use None for the safe default.")
            step = self.max_relative_speed * self.dt / d
            if step > UNSAFE_STEP_FRACTION:
                safe = DEFAULT_STEP_FRACTION * d / self.max_relative_speed
                _fail("dt", self.dt, "s",
                      f"at the expected fastest relative speed {self.max_relative_speed:.3g} m/s"
                      f" (2 v0 + sqrt(2 g L_z)) a step moves {step:.3g} d, above the safe limit"
                      f" {UNSAFE_STEP_FRACTION} d (collisions would be missed)",
                      f"Use dt <= {safe:.3g} s (0.025 d per step), or dt=None.")
        # Frames = duration f M + 1, computed so that it cannot overflow or divide by zero.
        cycles = self.duration * self.frequency
        if not cycles * self.frames_per_cycle <= 50_000_000 or self.frame_interval <= 0:
            _fail("duration", self.duration, "s", f"it gives {cycles * self.frames_per_cycle:.4g}"
                  f" frames at f = {self.frequency!r} Hz and {self.frames_per_cycle} frames per"
                  " cycle, above the limit of 50000000", "Shorten the run or lower"
                  " frames_per_cycle.")
        if self.n_frames > 50_000_000:
            _fail("duration", self.duration, "s", f"it gives {self.n_frames} frames",
                  "Shorten the run or lower frames_per_cycle.")
        if self.steps_per_frame > MAX_COUNT:
            _fail("dt", self.dt, "s", f"it gives {self.steps_per_frame} steps per frame (limit"
                  f" {MAX_COUNT})", "Use a larger dt, or dt=None.")

    # ---------------------------------------------------------------- derived values
    @property
    def radius(self) -> float:
        """Sphere radius d/2 [m]."""
        return 0.5 * self.diameter

    @property
    def mass(self) -> float:
        """Mass of one sphere, rho pi d^3 / 6 [kg]."""
        return self.density * math.pi * self.diameter**3 / 6.0

    @property
    def engine_revision(self):
        """The revision of the engine that runs this config: ``ENGINE_REVISION`` (an int) in
        2D, ``"spheres-<SPHERE_ENGINE_REVISION>"`` with a depth; results of another revision
        are not reused or resumed."""
        return engine_revision(self.depth)

    @property
    def dim(self) -> int:
        """Space dimensions: 2 (disks in the x-z plane, ``depth=None``) or 3 (spheres)."""
        return 2 if self.depth is None else 3

    @property
    def volume_fraction(self) -> float:
        """N pi d^3 / (6 L_x L_y L_z) [-] (three dimensions only)."""
        if self.depth is None:
            raise ValueError("volume_fraction needs a depth (three dimensions); a"
                             " two-dimensional config has area_fraction.")
        return self.n_particles * math.pi * self.diameter**3 / (
            6 * self.width * self.depth * self.height)

    @property
    def rough(self) -> bool:
        """True when spheres spin: ``friction`` or ``wall_friction`` is set."""
        return self.friction is not None or self.wall_friction is not None

    @property
    def wall_tangential_law(self) -> CoulombFriction | None:
        """The friction rule used for bottom and lid impacts (None: smooth walls)."""
        return self.friction if self.wall_friction is None else self.wall_friction

    @property
    def moment_of_inertia(self) -> float:
        """I = q m (d/2)^2 [kg m^2]."""
        return self.inertia_factor * self.mass * self.radius**2

    @property
    def wall_law(self) -> RestitutionLaw:
        """The law used for bottom and lid impacts."""
        return self.restitution if self.wall_restitution is None else self.wall_restitution

    @property
    def max_relative_speed(self) -> float:
        """Expected fastest impact speed 2 v0 + sqrt(2 g L_z) [m/s] (docs/model.md#time-step)."""
        return max(2.0 * self.peak_velocity + math.sqrt(2.0 * self.gravity * self.height), 0.1)

    @property
    def frame_interval(self) -> float:
        """Time between recorded frames, 1/(M f) [s]."""
        return 1.0 / (self.frames_per_cycle * self.frequency)

    @property
    def n_frames(self) -> int:
        """Recorded frames including t = 0: round(duration / frame_interval) + 1 [-]."""
        return int(round(self.duration / self.frame_interval)) + 1

    @property
    def steps_per_frame(self) -> int:
        """Time steps between frames; the step ``time_step`` divides the frame interval [-]."""
        if self.dt is not None:
            target = self.dt
        else:
            target = min(DEFAULT_MAX_DT, DEFAULT_STEP_FRACTION * self.diameter
                         / self.max_relative_speed)
        return max(1, math.ceil(self.frame_interval / target * (1 - 1e-12)))

    @property
    def time_step(self) -> float:
        """Time step actually used, frame_interval / steps_per_frame <= dt [s]."""
        return self.frame_interval / self.steps_per_frame

    @property
    def resolved_rest_velocity(self) -> float:
        """Rest-rule speed in force: ``rest_velocity`` or 2 g dt [m/s]."""
        if self.rest_velocity is not None:
            return float(self.rest_velocity)
        return 2.0 * self.gravity * self.time_step

    @property
    def area_fraction(self) -> float:
        """N pi d^2 / (4 L_x L_z) [-]."""
        return self.n_particles * math.pi * self.diameter**2 / (4 * self.width * self.height)

    @classmethod
    def paper(cls, law: str = "wet", model: str = "stated", **changes) -> SimulationConfig:
        """The paper's reference point (f = 70 Hz, Gamma = 30, N = 700, 7 s), dry or wet, in
        one of two models; ``changes`` go on top (``SimulationConfig.paper("wet", gamma=20)``).

        ``model="stated"``: the model as the paper states it: smooth spheres, e = 1 - 0.1 v^(1/5)
        with v in m/s (dry), the Stokes law St_c = 40, e_inf = 0.91 with eta = 1 mPa s (wet).
        It does not give the paper's state: T~_dry = 1.971 +- 0.003 and T~_wet = 1.533 +- 0.022
        (paper 0.061 and 0.039), no period 3, no kinks (docs/closure.md).

        ``model="closure"``: the best-scoring member of the closure family of
        ``scenes/model_closure.py`` (docs/closure.md, renders/model_closure.md): rough disks,
        Coulomb friction mu = 0.5 with beta0 = 0.35 and I = m a^2 / 2 (q = 1/2), the dry law
        with v in mm/s (kappa_SI = 0.1 x 1000^(1/5) = 0.398), and the viscosity read as 1 Pa s
        (every wet impact below St_c, so e = 0). It is **not** a match: measured at the
        reference point (3 seeds x 7 s), T~_dry = 0.107 +- 0.004 (paper 0.061: +75 %),
        T~_wet = 0.052 +- 0.002 (0.039: +33 %), ratio 2.05 (paper ~1.56); what it does
        reproduce: dry fluctuating more than wet (sd in time 0.043 vs 0.033), period 3 in
        2/3 dry and 3/3 wet seeds, persistent traveling kinks in wet (2/3 and 3/3 seeds) and
        none in dry (3/3). Two of its three choices are readings of units, not physics.
        Out of sample (Fig. 3 at full resolution, seed 1) its wet period-3 band starts at
        40 Hz, Gamma = 10, as the paper's does, and rises with f, but its dry band differs from
        the wet one (the paper: nearly the same) and it has none up to Gamma = 40 at 90 Hz.
        """
        if law not in ("wet", "dry"):
            raise ConfigError(f"SimulationConfig.paper(law={law!r}) is invalid: use 'wet' or"
                              " 'dry'.")
        if model not in PAPER_MODELS:
            raise ConfigError(f"SimulationConfig.paper(model={model!r}) is invalid: use one of"
                              f" {PAPER_MODELS}.")
        base: dict = {"restitution": WetRestitution() if law == "wet" else DryRestitution()}
        if model == "closure":
            base = {"restitution": (WetRestitution(viscosity=CLOSURE_VISCOSITY) if law == "wet"
                                    else DryRestitution(kappa=CLOSURE_KAPPA)),
                    "friction": CoulombFriction(mu=0.5, beta0=0.35),
                    "inertia_factor": 0.5}
        base.update(changes)
        return cls(**base)

    def replace(self, **changes) -> SimulationConfig:
        """A copy with ``changes`` applied (and validated); for sweeps."""
        return dataclasses.replace(self, **changes)

    # ---------------------------------------------------------------- serialisation
    def to_dict(self) -> dict:
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        # The fields of the third dimension are written only when used, so a two-dimensional
        # config's dict, JSON and sweep keys are those of the versions before them.
        for name, default in THREE_D_DEFAULTS.items():
            if data[name] == default:
                del data[name]
        data["restitution"] = law_to_dict(self.restitution)
        for name in ("wall_restitution", "friction", "wall_friction"):
            if getattr(self, name) is not None:
                data[name] = law_to_dict(getattr(self, name))
        return data

    def resolved(self) -> dict:
        """Values derived from the fields that a run actually used (recorded with every output)."""
        return {
            "engine_revision": self.engine_revision,
            "time_step": self.time_step,
            "steps_per_frame": self.steps_per_frame,
            "rest_velocity": self.resolved_rest_velocity,
            "amplitude": self.amplitude,
            "peak_velocity": self.peak_velocity,
            "frame_interval": self.frame_interval,
            "n_frames": self.n_frames,
            "restitution": self.restitution.describe(),
            "wall_restitution": self.wall_law.describe(),
            "friction": self.friction.describe() if self.friction else "smooth",
            "wall_friction": (self.wall_tangential_law.describe() if self.wall_tangential_law
                              else "smooth"),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict) -> SimulationConfig:
        if not isinstance(data, dict):
            raise ConfigError(f"SimulationConfig.from_dict({data!r}) is invalid: give a dict of"
                              " fields, as to_dict writes it.")
        data = dict(data)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"SimulationConfig fields {sorted(map(str, unknown))} are unknown:"
                              f" known fields are {sorted(known)}.")
        for name in ("restitution", "wall_restitution", "friction", "wall_friction"):
            if data.get(name) is not None:
                try:
                    data[name] = law_from_dict(data[name])
                except ConfigError as err:
                    raise ConfigError(f"SimulationConfig.{name}: {err}") from None
        return cls(**data)

    @classmethod
    def from_json(cls, text: str) -> SimulationConfig:
        return cls.from_dict(json.loads(text))
