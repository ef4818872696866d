"""LAMMPS (GRANULAR package) on the paper's dry scene: the peer timing behind
``benchmarks/engine_speed.py --lammps``.

Optional: needs the ``lmp`` executable of the PyPI wheel, and MPICH for it to load::

    pip install "lammps[mpi]"      # lammps 2025.7.22.x; plain "lammps" lacks libmpi.so.12

``find_lmp()`` says whether it is usable (and why not); ``run_lammps()`` writes an input into a
temporary directory, runs ``lmp`` on one MPI rank with ``OMP_NUM_THREADS=1``, and returns the
wall time LAMMPS reports for the timed ``run`` (its "Loop time"), with sanity figures of the
final state.

The scene (``SimulationConfig()`` defaults, dry): N = 700 glass spheres, d = 0.8 mm,
rho = 2500 kg/m^3, L_x = 0.16 m periodic, bottom and lid 0.0112 m apart moving together with
f = 70 Hz, Gamma = 30, g = 9.81 m/s^2. The LAMMPS setting, chosen to match the project's
earlier peer measurement (docs/performance.md, "Peers on the same scene": stiffness softened
315x, dt = 1e-6 s):

* 2D: ``dimension 2`` (LAMMPS's 2D is the x-y plane, so our z is LAMMPS's y; gravity along -y),
  atoms are spheres (mass rho pi d^3/6, checked in the output) whose centres move in the plane,
  ``fix nve/sphere`` + ``fix enforce2d``; boundary ``p f p`` (an atom leaving the box is lost,
  which LAMMPS treats as an error).
* Contacts: ``pair_style granular``, ``hertz/material`` with Young's modulus E = 63 GPa / 315
  = 2.0e8 Pa, nu = 0.2, ``damping viscoelastic`` (eta_n = eta_n0 a m_eff, a = sqrt(R delta),
  Brilliantov et al.). Hertz with this damping gives e(v) = 1 - c v^(1/5) to first order: the
  same form as the engine's dry law e = 1 - 0.1 v^(1/5). eta_n0 is calibrated (``calibrate``)
  by integrating the one-contact equation so that e equals the dry law at 0.5 m/s, separately
  for pairs (R_eff = d/4, m_eff = m/2) and for walls (R_eff = d/2, m_eff = m), since the same
  eta_n0 would damp a wall impact 2^0.8 = 1.74x more. Smooth spheres as in the engine's default
  (e_t = 1): ``tangential linear_nohistory 0 0`` (no tangential force).
* Walls: ``fix wall/gran granular`` (same contact model) ``yplane lo hi wiggle y A 1/f``. LAMMPS
  moves a wiggled wall as coord + A - A cos(2 pi f t); with coord = -A for the bottom, the
  bottom is at -A cos(2 pi f t), the paper's motion a quarter period out of phase with ours.
* dt = 1e-6 s: 25 steps per pair contact and 29 per wall contact at 1 m/s
  (``contact_model()``); a Hertz contact lasts ~ E^(-2/5), so glass stiffness needs
  dt = 1e-7 s (``python benchmarks/lammps_peer.py --softening 1 --dt 1e-7``).
* Start: ``create_atoms random`` without overlap in the lower 11 d of the container, at rest;
  then ``warm`` simulated seconds excluded from the timing (engine_speed.py passes its own
  warm-up, 0.3 s), then ``repeats`` timed ``run`` commands of ``duration`` each (default
  0.05 s, 3.5 cycles) on the continuing state; the median "Loop time" is reported.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import statistics
import subprocess
import tempfile
import time

# The scene (taichi_grains.SimulationConfig defaults); repeated here so that this module runs
# without importing the engine.
N_PARTICLES = 700
DIAMETER = 0.8e-3  # [m]
DENSITY = 2500.0  # [kg/m^3]
WIDTH = 0.16  # [m]
HEIGHT = 0.0112  # [m]
FREQUENCY = 70.0  # [Hz]
GAMMA = 30.0
GRAVITY = 9.81  # [m/s^2]
DRY_KAPPA = 0.1  # e(v) = 1 - kappa v^(1/5), v in m/s

GLASS_MODULUS = 63e9  # [Pa], soda-lime glass
POISSON = 0.2
SOFTENING = 315.0  # the earlier peer measurement's factor (dt 1e-7 s -> 1e-6 s: 315^(2/5) = 10)
DT = 1e-6  # [s]
CALIBRATION_SPEED = 0.5  # [m/s], where e equals the dry law exactly


def find_lmp(executable: str | None = None):
    """(path, None) when a working ``lmp`` with the GRANULAR package is found, else
    (None, reason)."""
    path = executable or shutil.which("lmp")
    if path is None:
        return None, "no `lmp` executable on PATH (pip install \"lammps[mpi]\")"
    try:
        out = subprocess.run([path, "-h"], capture_output=True, text=True, timeout=60,
                             env=_env())
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"`{path} -h` failed: {exc}"
    text = out.stdout + out.stderr
    if out.returncode != 0:
        last = text.strip().splitlines()[-1] if text.strip() else f"exit {out.returncode}"
        return None, f"`{path} -h` failed: {last}"
    packages = text.split("Installed packages:", 1)[-1].split("List of individual", 1)[0]
    if "GRANULAR" not in packages.split():
        return None, f"`{path}` was built without the GRANULAR package"
    return path, None


def _env():
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = "1"
    return env


def mass() -> float:
    return DENSITY * math.pi / 6.0 * DIAMETER ** 3


def amplitude() -> float:
    return GAMMA * GRAVITY / (2.0 * math.pi * FREQUENCY) ** 2


def _contact(beta: float, h: float = 2e-3):
    """One Hertz contact with viscoelastic damping in scaled units: x'' = -x^1.5 - beta x^0.5 x',
    x(0) = 0, x'(0) = 1 (x = delta/delta0, delta0 = (v^2/k')^(2/5), time in delta0/v).
    Returns (restitution, scaled duration). RK4 in plain Python, ~2k steps."""
    def acc(x, u):
        xp = max(x, 0.0)
        return -xp * math.sqrt(xp) - beta * math.sqrt(xp) * u

    x, u, t = 0.0, 1.0, 0.0
    while True:
        k1x, k1u = u, acc(x, u)
        k2x, k2u = u + 0.5 * h * k1u, acc(x + 0.5 * h * k1x, u + 0.5 * h * k1u)
        k3x, k3u = u + 0.5 * h * k2u, acc(x + 0.5 * h * k2x, u + 0.5 * h * k2u)
        k4x, k4u = u + h * k3u, acc(x + h * k3x, u + h * k3u)
        xn = x + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        un = u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u)
        if xn <= 0.0 and t > 0.0:
            frac = x / (x - xn)  # linear interpolation of the exit
            return -(u + frac * (un - u)), t + frac * h
        x, u, t = xn, un, t + h


def _kprime(modulus: float, r_eff: float, m_eff: float) -> float:
    """k' in delta'' = -k' delta^(3/2): hertz/material's (4/3) E_eff R^(1/2) / m_eff, with LAMMPS's
    E_eff = E / (2 (1 - nu^2)) for equal materials (pairs, and walls as documented)."""
    e_eff = modulus / (2.0 * (1.0 - POISSON ** 2))
    return 4.0 / 3.0 * e_eff * math.sqrt(r_eff) / m_eff


def _beta_per_eta(modulus, r_eff, m_eff, v):
    """beta / eta_n0 at impact speed v: beta = eta_n0 R^(1/2) k'^(-3/5) v^(1/5)."""
    return math.sqrt(r_eff) * _kprime(modulus, r_eff, m_eff) ** -0.6 * v ** 0.2


def dry_law(v: float) -> float:
    return 1.0 - DRY_KAPPA * v ** 0.2


def calibrate(modulus: float, r_eff: float, m_eff: float, v_ref: float = CALIBRATION_SPEED):
    """eta_n0 [1/(m s)] of ``damping viscoelastic`` for which e(v_ref) = 1 - 0.1 v_ref^(1/5)."""
    target = dry_law(v_ref)
    lo, hi = 0.0, 1.0
    while _contact(hi)[0] > target:
        hi *= 2.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _contact(mid)[0] > target else (lo, mid)
    return 0.5 * (lo + hi) / _beta_per_eta(modulus, r_eff, m_eff, v_ref)


def restitution(eta0, modulus, r_eff, m_eff, v):
    return _contact(eta0 * _beta_per_eta(modulus, r_eff, m_eff, v))[0]


def contact_time(eta0, modulus, r_eff, m_eff, v):
    delta0 = (v * v / _kprime(modulus, r_eff, m_eff)) ** 0.4
    return _contact(eta0 * _beta_per_eta(modulus, r_eff, m_eff, v))[1] * delta0 / v


def contact_model(softening: float = SOFTENING):
    """The contact parameters and what they give: e at 0.3/0.5/1 m/s, contact times."""
    modulus = GLASS_MODULUS / softening
    m = mass()
    r = DIAMETER / 2.0
    out = {"youngs_modulus": modulus, "poisson": POISSON, "softening": softening}
    for name, r_eff, m_eff in (("pair", r / 2.0, m / 2.0), ("wall", r, m)):
        eta0 = calibrate(modulus, r_eff, m_eff)
        out[name] = {
            "eta_n0": eta0,
            "e": {v: restitution(eta0, modulus, r_eff, m_eff, v) for v in (0.3, 0.5, 1.0)},
            "contact_time_1ms": contact_time(eta0, modulus, r_eff, m_eff, 1.0),
        }
    return out


def write_input(directory: str, duration: float, warm: float, dt: float = DT,
                softening: float = SOFTENING, seed: int = 12345, repeats: int = 1) -> dict:
    """Writes ``in.vibrated`` into ``directory``: a ``run`` of ``warm`` then ``repeats`` runs of
    ``duration`` each; returns the setting (steps, model, ...)."""
    model = contact_model(softening)
    a = amplitude()
    d = DIAMETER
    lo, hi = -a, -a + HEIGHT  # wall positions at t = 0 (the bottom then moves as -A cos)
    warm_steps = max(1, round(warm / dt))
    steps = max(1, round(duration / dt))
    pair, wall = model["pair"], model["wall"]
    contact = ("hertz/material {E:.6e} {eta:.6e} {nu} tangential linear_nohistory 0.0 0.0"
               " damping viscoelastic")
    timed_runs = "".join(f"run             {steps}\n" for _ in range(repeats))
    text = f"""# taichi_grains peer benchmark: the paper's dry scene (benchmarks/lammps_peer.py)
units           si
dimension       2
atom_style      sphere
atom_modify     map array
boundary        p f p
comm_modify     vel yes
newton          off

region          box block 0 {WIDTH} {lo - 2 * a - d} {hi + 2 * a + d} {-d} {d} units box
create_box      1 box
region          fill block 0 {WIDTH} {lo + 0.6 * d} {lo + 11.6 * d} {-d} {d} units box
create_atoms    1 random {N_PARTICLES} {seed} fill overlap {1.02 * d} maxtry 1000
set             type 1 diameter {d}
set             type 1 density {DENSITY}
velocity        all set 0.0 0.0 0.0

pair_style      granular
pair_coeff      * * {contact.format(E=model["youngs_modulus"], eta=pair["eta_n0"], nu=POISSON)}
neighbor        {0.25 * d} bin
neigh_modify    delay 0 every 1 check yes

fix             integrate all nve/sphere
fix             gravity all gravity {GRAVITY} vector 0 -1 0
fix             walls all wall/gran granular {contact.format(E=model["youngs_modulus"], eta=wall["eta_n0"], nu=POISSON)} yplane {lo} {hi} wiggle y {a} {1.0 / FREQUENCY}
fix             plane all enforce2d

compute         ymin all reduce min y
compute         ymax all reduce max y
compute         ymean all reduce ave y
variable        vx2 atom vx*vx
variable        vy2 atom vy*vy
compute         v2 all reduce ave v_vx2 v_vy2
timestep        {dt}
thermo_style    custom step time atoms ke c_ymin c_ymax c_ymean c_v2[1] c_v2[2] cpu
thermo_modify   lost error norm no
thermo          {max(1, (warm_steps + repeats * steps) // 8)}

run             {warm_steps}
{timed_runs}print           "RESULT atoms $(atoms) mass $(mass[1]:%.6e) ke $(ke:%.6e) ymin $(c_ymin:%.6e) ymax $(c_ymax:%.6e) ymean $(c_ymean:%.6e) vx2 $(c_v2[1]:%.6e) vy2 $(c_v2[2]:%.6e) time $(time:%.6e)"
"""
    with open(os.path.join(directory, "in.vibrated"), "w") as fh:
        fh.write(text)
    return {"model": model, "dt": dt, "warm_steps": warm_steps, "steps": steps,
            "repeats": repeats,
            "amplitude": a, "wall_lo": lo, "wall_hi": hi}


def measured_restitution(v: float = 0.5, softening: float = SOFTENING, dt: float = DT,
                         lmp: str | None = None) -> dict:
    """e measured by LAMMPS itself at impact speed v: a head-on pair (each at v/2) and a sphere
    on a still wall, no gravity, 200 steps after contact; checks the calibration."""
    path, why = find_lmp(lmp)
    if path is None:
        raise RuntimeError(why)
    model = contact_model(softening)
    d = DIAMETER
    contact = ("hertz/material {E:.6e} {eta:.6e} {nu} tangential linear_nohistory 0.0 0.0"
               " damping viscoelastic")
    steps = round((0.5 * d / v + 4 * model["wall"]["contact_time_1ms"] * v ** -0.2) / dt)
    text = f"""units si
dimension 2
atom_style sphere
atom_modify map array
boundary p f p
comm_modify vel yes
region box block {-20 * d} {20 * d} 0 {20 * d} {-d} {d} units box
create_box 1 box
create_atoms 1 single {-0.76 * d} {10 * d} 0.0 units box
create_atoms 1 single {0.76 * d} {10 * d} 0.0 units box
create_atoms 1 single {10 * d} {0.76 * d} 0.0 units box
set type 1 diameter {d}
set type 1 density {DENSITY}
velocity all set 0.0 0.0 0.0
set atom 1 vx {v / 2}
set atom 2 vx {-v / 2}
set atom 3 vy {-v}
pair_style granular
pair_coeff * * {contact.format(E=model["youngs_modulus"], eta=model["pair"]["eta_n0"], nu=POISSON)}
fix integrate all nve/sphere
fix walls all wall/gran granular {contact.format(E=model["youngs_modulus"], eta=model["wall"]["eta_n0"], nu=POISSON)} yplane 0.0 NULL
fix plane all enforce2d
timestep {dt}
thermo {steps}
run {steps}
print "RESULT pair $((vx[2]-vx[1])/{v}:%.6f) wall $(vy[3]/{v}:%.6f)"
"""
    with tempfile.TemporaryDirectory(prefix="lammps_e_") as tmp:
        with open(os.path.join(tmp, "in.e"), "w") as fh:
            fh.write(text)
        proc = subprocess.run([path, "-in", "in.e", "-log", "none", "-nocite"], cwd=tmp,
                              capture_output=True, text=True, env=_env())
    if proc.returncode != 0 or "RESULT" not in proc.stdout:
        raise RuntimeError(f"restitution check failed: {(proc.stdout + proc.stderr)[-500:]}")
    line = proc.stdout.split("RESULT", 1)[1].splitlines()[0].split()
    return {"v": v, "pair": float(line[1]), "wall": float(line[3]), "law": dry_law(v)}


_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def run_lammps(duration: float = 0.05, warm: float = 0.02, dt: float = DT,
               softening: float = SOFTENING, seed: int = 12345, repeats: int = 1,
               lmp: str | None = None, keep: str | None = None) -> dict:
    """One LAMMPS process: ``warm`` simulated seconds untimed, then ``repeats`` timed runs of
    ``duration`` each on the continuing state (as engine_speed.py times its launches).
    Returns the median wall seconds of a timed run (LAMMPS's "Loop time"), all of them, per
    simulated second, steps, and a sanity summary of the final state. ``keep``: a directory
    to write the input and log into instead of a temporary one."""
    path, why = find_lmp(lmp)
    if path is None:
        raise RuntimeError(why)
    with tempfile.TemporaryDirectory(prefix="lammps_peer_") as tmp:
        directory = keep or tmp
        os.makedirs(directory, exist_ok=True)
        setting = write_input(directory, duration, warm, dt, softening, seed, repeats)
        log = os.path.join(directory, "log.lammps")
        t0 = time.perf_counter()
        proc = subprocess.run([path, "-in", "in.vibrated", "-log", log, "-screen", "none",
                               "-nocite"], cwd=directory, capture_output=True, text=True,
                              env=_env())
        process_wall = time.perf_counter() - t0
        text = open(log).read() if os.path.exists(log) else ""
    if proc.returncode != 0:
        errors = [ln for ln in (text + proc.stdout + proc.stderr).splitlines() if "ERROR" in ln]
        raise RuntimeError(f"lmp exited with {proc.returncode}: "
                           f"{errors[-1] if errors else (proc.stderr or proc.stdout)[-500:]}")
    loops = _LOOP.findall(text)
    if len(loops) != repeats + 1:
        raise RuntimeError(f"expected {repeats + 1} 'Loop time' lines in the LAMMPS log, got"
                           f" {loops}")
    walls = [float(loop[0]) for loop in loops[1:]]
    wall = statistics.median(walls)
    procs, steps, atoms = int(loops[1][1]), int(loops[1][2]), int(loops[-1][3])
    result = dict(re.findall(r"(\w+) ([-0-9.eE+]+)", text.rsplit("RESULT", 1)[1].splitlines()[0]))
    result = {k: float(v) for k, v in result.items()}
    t_end = result["time"]
    bottom = setting["wall_lo"] + amplitude() * (1.0 - math.cos(2 * math.pi * FREQUENCY * t_end))
    d = DIAMETER
    sane = {
        "atoms": int(result["atoms"]),
        "mass_ratio": result["mass"] / mass(),
        "min_gap_bottom_d": (result["ymin"] - bottom) / d - 0.5,
        "min_gap_lid_d": (bottom + HEIGHT - result["ymax"]) / d - 0.5,
        "mean_height_d": (result["ymean"] - bottom) / d,
        # Horizontal rms velocity: no wall drives x, so it is the layer's thermal agitation.
        "rms_vx": math.sqrt(result["vx2"]),
        "rms_vz": math.sqrt(result["vy2"]),
        "mean_ke_per_grain": result["ke"] / max(1.0, result["atoms"]),
        "v0": GAMMA * GRAVITY / (2 * math.pi * FREQUENCY),
    }
    # Soft contacts overlap by ~1 % d; a grain past a wall by a quarter diameter has escaped.
    sane["contained"] = (sane["atoms"] == N_PARTICLES and sane["min_gap_bottom_d"] > -0.25
                         and sane["min_gap_lid_d"] > -0.25)
    return {"wall_s": wall, "walls": walls, "wall_s_per_sim_s": wall / (steps * dt),
            "wall_s_per_sim_s_all": [w / (steps * dt) for w in walls], "steps": steps,
            "procs": procs, "atoms": atoms, "dt": dt, "sim_s": steps * dt,
            "us_per_step": wall / steps * 1e6, "process_wall_s": process_wall,
            "warm": warm, "setting": setting, "sanity": sane}


def describe(setting: dict) -> str:
    """A few lines on the LAMMPS setting, for the benchmark's report."""
    m = setting["model"]
    p, w = m["pair"], m["wall"]

    def es(x):
        return ", ".join(f"{x['e'][v]:.3f}@{v:g}" for v in (0.3, 0.5, 1.0))

    law = ", ".join(f"{dry_law(v):.3f}@{v:g}" for v in (0.3, 0.5, 1.0))
    dt = setting["dt"]
    return (f"  pair_style granular hertz/material E = {m['youngs_modulus']:.3g} Pa (glass/"
            f"{m['softening']:g}), nu = {m['poisson']}, damping viscoelastic eta_n0 ="
            f" {p['eta_n0']:.4g} (pairs) / {w['eta_n0']:.4g} (walls) 1/(m s); no friction\n"
            f"  e(v) pairs {es(p)}, walls {es(w)} m/s (dry law {law}); contact"
            f" {p['contact_time_1ms'] * 1e6:.1f} us (pair), {w['contact_time_1ms'] * 1e6:.1f} us"
            f" (wall) at 1 m/s = {p['contact_time_1ms'] / dt:.0f}, "
            f"{w['contact_time_1ms'] / dt:.0f} steps of dt = {dt:g} s\n"
            f"  dimension 2 + fix enforce2d, fix nve/sphere, fix wall/gran yplane wiggle"
            f" (A = {setting['amplitude'] * 1e3:.3f} mm, 70 Hz), one MPI rank, OMP_NUM_THREADS=1")


if __name__ == "__main__":
    import argparse
    import json

    ap = argparse.ArgumentParser(description="one LAMMPS peer run on the dry paper scene")
    ap.add_argument("--duration", type=float, default=0.05)
    ap.add_argument("--warm", type=float, default=0.02)
    ap.add_argument("--dt", type=float, default=DT)
    ap.add_argument("--softening", type=float, default=SOFTENING)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--keep", default=None, help="directory for the input and the log")
    a = ap.parse_args()
    r = run_lammps(a.duration, a.warm, a.dt, a.softening, repeats=a.repeats, keep=a.keep)
    print(describe(r["setting"]))
    r.pop("setting")
    print(json.dumps(r, indent=1))
