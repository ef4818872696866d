"""Per-system parameters as typed Taichi structs, and their packing from the host.

Everything that may differ between the systems of one batch is a per-system parameter (one
compiled kernel serves a whole sweep); what is compiled in is in ``Geometry``. Kernels read a
system's parameters as ``p = state.params[b]`` and then ``p.dt``, ``p.pair_law.p0``, ...

The host describes a system as a dict (``taichi_grains.simulation.driver`` makes it from a
``SimulationConfig``); ``pack`` turns a list of them into the arrays these structs load from.
"""


import numpy as np
import taichi as ti

# A restitution law as ``law.kernel_parameters`` packs it (engine/laws.py): kind code and three
# numbers.
LawParams = ti.types.struct(kind=ti.i32, p0=ti.f64, p1=ti.f64, p2=ti.f64)

# The three-parameter rough-sphere rule's tangential part (docs/model.md#rough-spheres):
# Coulomb coefficient mu [-] and the sticking restitution beta0 [-]; mu = 0, beta0 = -1 is a
# smooth contact.
FrictionParams = ti.types.struct(mu=ti.f64, beta0=ti.f64)

SystemParams = ti.types.struct(
    n=ti.i32,                # particles [-]
    steps_per_frame=ti.i32,  # time steps between recorded frames [-]
    n_sweeps=ti.i32,         # Gauss-Seidel sweeps per step [-]
    backoff=ti.i32,          # 1: back-off overlap correction, 0: push only
    dt=ti.f64,               # time step [s]
    gravity=ti.f64,          # g [m/s^2]
    omega=ti.f64,            # angular frequency of the drive 2 pi f [rad/s]
    amplitude=ti.f64,        # drive amplitude A = Gamma g / omega^2 [m]
    e_t=ti.f64,              # tangential restitution of smooth contacts [-]
    v_rest=ti.f64,           # rest velocity: slower impacts get e = 0 [m/s]
    inertia_q=ti.f64,        # I / (m a^2) [-] (rough spheres)
    pair_law=LawParams,
    wall_law=LawParams,
    pair_friction=FrictionParams,
    wall_friction=FrictionParams,
)

# The struct's members as the host packs them: a path in SystemParams and the key of a host
# system dict. One kernel (``SystemState.load``) stores the packed columns, member by member:
# from_numpy of the struct would compile a kernel per member for every new engine.
FLOAT_MEMBERS = (
    ("dt", "dt"), ("gravity", "gravity"), ("omega", "omega"), ("amplitude", "amplitude"),
    ("e_t", "e_t"), ("v_rest", "v_rest"), ("inertia_q", "inertia_q"),
    ("pair_law.p0", "pair_p0"), ("pair_law.p1", "pair_p1"), ("pair_law.p2", "pair_p2"),
    ("wall_law.p0", "wall_p0"), ("wall_law.p1", "wall_p1"), ("wall_law.p2", "wall_p2"),
    ("pair_friction.mu", "mu"), ("pair_friction.beta0", "beta0"),
    ("wall_friction.mu", "wall_mu"), ("wall_friction.beta0", "wall_beta0"),
)
INT_MEMBERS = (
    ("n", "n"), ("steps_per_frame", "steps_per_frame"), ("n_sweeps", "n_sweeps"),
    ("backoff", "backoff"), ("pair_law.kind", "pair_kind"), ("wall_law.kind", "wall_kind"),
)


def member(struct_field, path: str):
    """The field of member ``path`` (e.g. ``"pair_law.p0"``) of a ``SystemParams`` field."""
    field = struct_field
    for name in path.split("."):
        field = getattr(field, name)
    return field


def pack(systems: list[dict], n_slots: int) -> tuple[np.ndarray, np.ndarray]:
    """The parameters of ``systems`` (host dicts) as columns: floats (n_slots, len(FLOAT_MEMBERS))
    and integers (n_slots, len(INT_MEMBERS)), in the order of those tuples.

    Slots beyond ``len(systems)`` stay zero (n = 0: no loop visits them).
    """
    floats = np.zeros((n_slots, len(FLOAT_MEMBERS)))
    ints = np.zeros((n_slots, len(INT_MEMBERS)), dtype=np.int32)
    for b, s in enumerate(systems):
        floats[b] = [s[key] for _, key in FLOAT_MEMBERS]
        ints[b] = [s[key] for _, key in INT_MEMBERS]
    return floats, ints
