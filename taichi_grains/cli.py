"""Command line: ``python -m taichi_grains simulate ...`` (see ``--help``)."""

from __future__ import annotations

import argparse
import sys
import time

from .config import SimulationConfig
from .errors import ConfigError, SimulationError
from .laws import CoulombFriction, law_by_name


def _simulate_parser(sub):
    p = sub.add_parser("simulate", help="run one system and save its trajectory (.npz)")
    d = SimulationConfig()
    p.add_argument("--n-particles", type=int, default=d.n_particles, help="N [-]")
    p.add_argument("--diameter", type=float, default=d.diameter, help="d [m]")
    p.add_argument("--density", type=float, default=d.density, help="rho_p [kg/m^3]")
    p.add_argument("--width", type=float, default=d.width, help="L_x [m]")
    p.add_argument("--height", type=float, default=d.height, help="L_z [m]")
    p.add_argument("--frequency", type=float, default=d.frequency, help="f [Hz]")
    p.add_argument("--gamma", type=float, default=d.gamma, help="Gamma [-]")
    p.add_argument("--law", choices=["wet", "dry", "constant"], default="wet")
    p.add_argument("--st-c", type=float, default=40.0, help="wet: St_c [-]")
    p.add_argument("--e-inf", type=float, default=0.91, help="wet: e_inf [-]")
    p.add_argument("--viscosity", type=float, default=1e-3, help="wet: eta [Pa s]")
    p.add_argument("--stokes-convention", choices=["paper", "two_body"], default="paper")
    p.add_argument("--kappa", type=float, default=0.1, help="dry: kappa [(s/m)^(1/5)]")
    p.add_argument("--e", type=float, default=1.0, help="constant: e [-]")
    p.add_argument("--e-t", type=float, default=d.tangential_restitution, help="e_t [-]")
    p.add_argument("--mu", type=float, default=None,
                   help="rough spheres: Coulomb friction mu [-] (spin on; default: smooth)")
    p.add_argument("--beta0", type=float, default=None,
                   help="rough spheres: tangential restitution of a sticking contact [-]"
                        " (default 0.35)")
    p.add_argument("--wall-mu", type=float, default=None,
                   help="walls: mu [-] (default: the same rule as pairs)")
    p.add_argument("--wall-beta0", type=float, default=None, help="walls: beta0 [-]")
    p.add_argument("--inertia-factor", type=float, default=d.inertia_factor,
                   help="q in I = q m (d/2)^2 [-] (2/5: solid sphere)")
    p.add_argument("--rest-velocity", type=float, default=None, help="[m/s]; default 2 g dt")
    p.add_argument("--duration", type=float, default=d.duration, help="[s]")
    p.add_argument("--frames-per-cycle", type=int, default=d.frames_per_cycle, help="M [-]")
    p.add_argument("--dt", type=float, default=None, help="largest time step [s]")
    p.add_argument("--n-sweeps", type=int, default=d.n_sweeps)
    p.add_argument("--overlap-correction", choices=["backoff", "push"], default="backoff")
    p.add_argument("--precision", choices=["f64", "f32"], default="f64")
    p.add_argument("--placement", choices=["random", "lattice"], default="random")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--arch", default="cpu", help="Taichi backend (cpu, cuda, ...)")
    p.add_argument("--threads", type=int, default=None,
                   help="CPU threads (default: all cores; one system runs on one thread)")
    p.add_argument("--out", required=True, help="output .npz path")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def _config_from_args(a) -> SimulationConfig:
    law_params = {
        "wet": dict(st_c=a.st_c, e_inf=a.e_inf, viscosity=a.viscosity,
                    stokes_convention=a.stokes_convention),
        "dry": dict(kappa=a.kappa),
        "constant": dict(e=a.e),
    }[a.law]
    default_beta0 = CoulombFriction().beta0

    def friction(mu, beta0, name):
        if mu is None:
            if beta0 is not None:
                raise ConfigError(f"--{name}beta0 = {beta0} needs --{name}mu: beta0 only acts"
                                  f" on rough spheres. Add --{name}mu (e.g. 0.5).")
            return None
        return CoulombFriction(mu=mu, beta0=default_beta0 if beta0 is None else beta0)

    return SimulationConfig(
        friction=friction(a.mu, a.beta0, ""),
        wall_friction=friction(a.wall_mu, a.wall_beta0, "wall-"),
        inertia_factor=a.inertia_factor,
        n_particles=a.n_particles, diameter=a.diameter, density=a.density, width=a.width,
        height=a.height, frequency=a.frequency, gamma=a.gamma,
        restitution=law_by_name(a.law, **law_params), tangential_restitution=a.e_t,
        rest_velocity=a.rest_velocity, duration=a.duration,
        frames_per_cycle=a.frames_per_cycle, dt=a.dt, n_sweeps=a.n_sweeps,
        overlap_correction=a.overlap_correction, precision=a.precision,
        placement=a.placement, seed=a.seed)


def main(argv=None) -> int:
    """Run the command line; a ConfigError anywhere prints its one-line message and exits 2."""
    try:
        return _main(argv)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


def _main(argv=None) -> int:
    from . import __version__

    parser = argparse.ArgumentParser(prog="python -m taichi_grains",
                                     description="Vibrated dry and wet granular layers.")
    parser.add_argument("--version", action="version", version=f"taichi_grains {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _simulate_parser(sub)
    args = parser.parse_args(argv)
    config = _config_from_args(args)
    from . import driver

    try:
        driver.init(arch=args.arch, threads=args.threads)
    except ValueError as err:  # a bad --threads or --arch: the init message names the fix
        raise ConfigError(str(err)) from None
    start = time.perf_counter()
    try:
        traj = driver.simulate(config, progress=not args.no_progress)
    except SimulationError as err:
        partial = args.out.removesuffix(".npz") + ".partial.npz"
        err.trajectory.save(partial)
        print(f"error: {err}\nwrote the {err.trajectory.n_frames} frames recorded so far to"
              f" {partial}", file=sys.stderr)
        return 1
    traj.save(args.out)
    print(f"wrote {args.out}: {traj.n_frames} frames of {traj.n_particles} particles,"
          f" {config.duration:g} s simulated in {time.perf_counter() - start:.1f} s")
    return 0
