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

# The keys of a host system dict for each struct member.
_FLOAT_KEYS = {"dt": "dt", "gravity": "gravity", "omega": "omega", "amplitude": "amplitude",
               "e_t": "e_t", "v_rest": "v_rest", "inertia_q": "inertia_q"}
_INT_KEYS = {"n": "n", "steps_per_frame": "steps_per_frame", "n_sweeps": "n_sweeps",
             "backoff": "backoff"}


def _law(systems: list[dict], prefix: str, n_slots: int) -> dict:
    kind = np.zeros(n_slots, dtype=np.int32)
    numbers = np.zeros((3, n_slots))
    for b, s in enumerate(systems):
        kind[b] = s[f"{prefix}_kind"]
        for k in range(3):
            numbers[k, b] = s[f"{prefix}_p{k}"]
    return {"kind": kind, "p0": numbers[0], "p1": numbers[1], "p2": numbers[2]}


def _friction(systems: list[dict], mu_key: str, beta0_key: str, n_slots: int) -> dict:
    mu = np.zeros(n_slots)
    beta0 = np.zeros(n_slots)
    for b, s in enumerate(systems):
        mu[b] = s[mu_key]
        beta0[b] = s[beta0_key]
    return {"mu": mu, "beta0": beta0}


def pack(systems: list[dict], n_slots: int) -> dict:
    """The ``SystemParams`` arrays of ``systems`` (host dicts), for ``n_slots`` systems.

    Slots beyond ``len(systems)`` stay zero (n = 0: no loop visits them).
    """
    out: dict = {}
    for member, key in _FLOAT_KEYS.items():
        values = np.zeros(n_slots)
        values[:len(systems)] = [s[key] for s in systems]
        out[member] = values
    for member, key in _INT_KEYS.items():
        values = np.zeros(n_slots, dtype=np.int32)
        values[:len(systems)] = [s[key] for s in systems]
        out[member] = values
    out["pair_law"] = _law(systems, "pair", n_slots)
    out["wall_law"] = _law(systems, "wall", n_slots)
    out["pair_friction"] = _friction(systems, "mu", "beta0", n_slots)
    out["wall_friction"] = _friction(systems, "wall_mu", "wall_beta0", n_slots)
    return out
