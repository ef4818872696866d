"""Work-precision diagrams of the time-stepped engine (GitHub issue 5).

Wall time (compile excluded, one CPU thread) against error, log-log, like the work-precision
diagrams of ODE solvers, for the engine settings

* ``dt`` in {2e-5, 1e-5, 5e-6, 2.5e-6} s (``SimulationConfig.dt``; the step actually used,
  ``config.time_step``, divides the frame interval and is recorded in the JSON),
* ``overlap_correction`` backoff vs push, ``n_sweeps`` 1 vs 3, ``precision`` f64 vs f32.

Each "family" is one line: ``default`` (backoff, 1 sweep, f64) and the three one-change variants
``push``, ``sweeps3``, ``f32``, each over the dt grid.

Error measures
--------------
(a) single particle against the exact event-driven ball (``reference.single_particle``):
    ``ball_e0``: N = 1, e = 0 walls, f = 50 Hz, Gamma = 5.5 (period-2 orbit), 20 cycles; max
    error of the take-off and landing phases [deg] after 3 cycles of transient.
    ``ball_wet``: N = 1, wet-law walls, f = 50 Hz, Gamma = 8, from rest on the plate, 30 cycles;
    rms error of the impact phases [deg] (impacts faster than 0.02 m/s, matched to the nearest
    exact impact). One frame per step, so the recorded frames are the engine's own steps.
(b) elastic gas: gravity 0, Gamma 0, periodic in x and z, e = 1, N = 256, square box at area
    fraction 0.1 and 0.3, Gaussian velocities with T/m = 0.09 m^2/s^2 per component, 0.5 s;
    relative error of the collision frequency per particle 2 C / (N t) against Enskog-Henderson
    (``reference.kinetic.enskog_frequency``; that closed form itself is good to ~0.5 % at
    eta = 0.3) and the relative kinetic-energy drift |KE(t)/KE(0) - 1|.
(c) the paper scene (N = 700, f = 70 Hz, Gamma = 30, wet and dry), **1.5 s per run** (transient
    0.5 s, so 1 s of steady state; ``--scene-duration``) against a converged run of the same
    length (the smallest dt, 2.5e-6, with 3 sweeps, backoff, f64; ``--ref-dt``). The push,
    sweeps3 and f32 lines use dt in {2e-5, 1e-5, 5e-6} only (CPU budget): relative error of
    the mean T~, absolute error of the f_d/3 peak
    centre [Hz] (Gaussian fit, bin width 1 Hz at 1 s of data) and relative error of its height,
    and the max and mean pair overlap [d] (counters; these go to 0 with dt, so they are shown as
    they are). The scene is chaotic, so runs with different settings decorrelate: the
    ``seed noise`` row (the default setting with another seed) is the statistical floor below
    which the paper-scene errors mean nothing.

    The elastic gas has a ``seed noise`` row too (the default setting, dt = 1e-5, from another
    initial state): the relative difference of the two collision frequencies.

Timing: ``run_seconds`` of each run, the engine prepared and compiled beforehand by a two-frame
run of the same config (the driver keeps engines), so it is stepping and recording only.

Figure: only the panels that answer "what do I pay for what error", wall time against the error
of (a) the e = 0 ball's phases, (b) the gas collision frequency at eta = 0.3 and (c, d) the paper
scene's mean T~ (wet, dry), each with the floor below which its error means nothing: the event
timing resolution of half a step for the deterministic ball, the seed noise for the gas and the
scene. Everything else (the wet ball, eta = 0.1, the energy drift, the f_d/3 peak, which is
noise at Gamma = 30 where there is no peak, overlaps, us per step) is in the ``.md`` table.

Usage: ``python benchmarks/work_precision.py`` (full; renders/README.md gives its time) or
``--quick`` (a smoke run with the default family at two dt only; its numbers are not
measurements).
Writes ``renders/work_precision.{png,md,json}``; quick runs write
``renders/quick/work_precision.*`` (ignored by git), so they never replace the committed
figure; ``--out STEM`` writes elsewhere. ``--replot JSON`` redraws the figure and the table from
a saved ``.json`` without running anything.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import taichi_grains as tg
from taichi_grains.analysis import fit_gaussian_peak, power_spectrum, rescaled_temperature
from taichi_grains.reference import enskog_frequency, simulate_ball, square_box_side

ROOT = Path(__file__).resolve().parents[1]
D = 0.8e-3
DT_GRID = (2e-5, 1e-5, 5e-6, 2.5e-6)
FAMILIES = {
    "default": dict(overlap_correction="backoff", n_sweeps=1, precision="f64"),
    "push": dict(overlap_correction="push", n_sweeps=1, precision="f64"),
    "sweeps3": dict(overlap_correction="backoff", n_sweeps=3, precision="f64"),
    "f32": dict(overlap_correction="backoff", n_sweeps=1, precision="f32"),
}
STYLE = {"default": ("C0", "o"), "push": ("C1", "s"), "sweeps3": ("C2", "^"),
         "f32": ("C3", "v")}


# ----------------------------------------------------------------------------- helpers
def run(config, initial_state=None, record_dtype=np.float64):
    """simulate() and its wall time [s] without kernel preparation or compile.

    A two-frame run of the same config first prepares the engine (and compiles its kernel); the
    driver keeps it, so the timed run reuses it and ``run_seconds`` is stepping only.
    """
    tg.simulate(config.replace(duration=2 * config.frame_interval), initial_state=initial_state,
                record_dtype=record_dtype, progress=False)
    traj = tg.simulate(config, initial_state=initial_state, record_dtype=record_dtype,
                       progress=False)
    return traj, float(traj.metadata["run_seconds"])


def _nearest_error(times, ref_times):
    """|t - nearest reference time| for each t [s]."""
    if len(times) == 0 or len(ref_times) == 0:
        return np.array([np.inf])
    ref = np.sort(np.asarray(ref_times))
    idx = np.clip(np.searchsorted(ref, times), 1, len(ref) - 1)
    return np.minimum(np.abs(times - ref[idx - 1]), np.abs(times - ref[idx]))


# ----------------------------------------------------------------------------- (a) single ball
BALL_F, BALL_HEIGHT = 50.0, 0.2


def ball_config(law, gamma, n_cycles, dt, fam):
    # One frame per step: the frame interval is dt (the grid divides 1/(M f) exactly).
    m = int(round(1.0 / (BALL_F * dt)))
    return tg.SimulationConfig(n_particles=1, width=20 * D, height=BALL_HEIGHT, gamma=gamma,
                               frequency=BALL_F, restitution=law, frames_per_cycle=m,
                               duration=n_cycles / BALL_F, dt=dt, **FAMILIES[fam])


def ball_events(traj):
    """Engine impact times (relative-velocity jumps > 0.02 m/s), take-offs and landings [s]."""
    c = traj.config
    t = traj.time
    w = c.angular_frequency
    vw = c.amplitude * w * np.cos(w * t)
    z = traj.position[:, 0, 1].astype(np.float64)
    gap = z - traj.container_z - c.radius
    rel = traj.velocity[:, 0, 1].astype(np.float64) - vw
    # On the plate the e = 0 impulse sets v_z = v_wall to round-off; after take-off the relative
    # velocity grows only quadratically, so the tolerance must be at round-off level.
    tol = 1e-12 if c.precision == "f64" else 2e-8
    on = (np.abs(rel) < tol) & (gap < 1e-6)
    jump = np.diff(rel)
    # The event lies between two frames (= steps): take the midpoint, error <= dt/2 + bias.
    mid = 0.5 * (t[:-1] + t[1:])
    takeoff = mid[on[:-1] & ~on[1:]]
    landing = mid[~on[:-1] & on[1:]]
    impacts = mid[(jump > 0.02) & (gap[:-1] > -1e-9)]
    return impacts, takeoff, landing


_BALL_REFERENCES: dict = {}


def ball_e0(dt, fam, n_cycles=20, gamma=5.5, ref_cache=_BALL_REFERENCES):
    c = ball_config(tg.ConstantRestitution(0.0), gamma, n_cycles, dt, fam)
    v0 = c.peak_velocity
    start = tg.InitialState(np.array([[5 * D, c.radius]]), np.array([[0.0, v0]]))
    traj, wall = run(c, start)
    key = ("e0", gamma, n_cycles)
    if key not in ref_cache:
        ref_cache[key] = simulate_ball(BALL_F, gamma, law=tg.ConstantRestitution(0.0),
                                       diameter=D, height=BALL_HEIGHT, n_cycles=n_cycles)
    ref = ref_cache[key]
    _, takeoff, landing = ball_events(traj)
    skip = 3.0 / BALL_F
    ref_take = ref.takeoff_time[ref.takeoff_time > 0]
    ref_land = ref.impact_time
    err_t = _nearest_error(takeoff[takeoff > skip], ref_take)
    err_l = _nearest_error(landing[landing > skip], ref_land)
    err = np.degrees(max(err_t.max(), err_l.max()) * c.angular_frequency)
    return dict(error=float(err), wall=wall, time_step=c.time_step,
                takeoff_err_deg=float(np.degrees(err_t.max() * c.angular_frequency)),
                landing_err_deg=float(np.degrees(err_l.max() * c.angular_frequency)),
                n_takeoffs=int((takeoff > skip).sum()))


def ball_wet(dt, fam, n_cycles=30, gamma=8.0, ref_cache=_BALL_REFERENCES):
    law = tg.WetRestitution()
    c = ball_config(law, gamma, n_cycles, dt, fam)
    start = tg.InitialState(np.array([[5 * D, c.radius]]), np.array([[0.0, c.peak_velocity]]))
    traj, wall = run(c, start)
    key = ("wet", gamma, n_cycles)
    if key not in ref_cache:
        ref_cache[key] = simulate_ball(BALL_F, gamma, law=law, diameter=D, height=BALL_HEIGHT,
                                       n_cycles=n_cycles)
    ref = ref_cache[key]
    impacts, _, _ = ball_events(traj)
    ref_imp = ref.impact_time[ref.impact_speed > 0.02]
    err = _nearest_error(impacts, ref_imp) * c.angular_frequency
    return dict(error=float(np.degrees(np.sqrt(np.mean(err**2)))), wall=wall,
                time_step=c.time_step, n_impacts=int(len(impacts)), n_ref=int(len(ref_imp)),
                max_err_deg=float(np.degrees(err.max())))


# ----------------------------------------------------------------------------- (b) elastic gas
def gas(dt, fam, eta, n=256, duration=0.5, t_per_mass=0.09, seed=3, velocity_seed=11):
    side = square_box_side(n, D, eta)
    c = tg.SimulationConfig(n_particles=n, width=side, height=side, gamma=0.0, gravity=0.0,
                            periodic_z=True, restitution=tg.ConstantRestitution(1.0),
                            rest_velocity=0.0, frequency=50.0, frames_per_cycle=100,
                            duration=duration, dt=dt, seed=seed, **FAMILIES[fam])
    pos, _ = tg.placement.initial_state(c)
    rng = np.random.default_rng(velocity_seed)
    vel = rng.normal(0.0, 1.0, (n, 2))
    vel -= vel.mean(axis=0)
    vel *= math.sqrt(t_per_mass * 2 * n / np.sum(vel**2))
    traj, wall = run(c, tg.InitialState(pos, vel), record_dtype=np.float32)
    ke0 = np.sum(vel**2)
    ke1 = np.sum(traj.final_velocity.astype(np.float64) ** 2)
    t = traj.metadata["steps"] * c.time_step
    freq = 2 * traj.metadata["counters"]["pair_collisions"] / (n * t)
    omega_e = float(enskog_frequency(n / side**2, D, t_per_mass))
    return dict(error=abs(freq / omega_e - 1), wall=wall, time_step=c.time_step,
                frequency_ratio=freq / omega_e, energy_drift=abs(ke1 / ke0 - 1),
                max_overlap_d=traj.metadata["counters"]["max_overlap"] / D)


# ----------------------------------------------------------------------------- (c) paper scene
def scene_config(law, dt, fam, duration, **extra):
    restitution = tg.WetRestitution() if law == "wet" else tg.DryRestitution()
    return tg.SimulationConfig(restitution=restitution, duration=duration, dt=dt,
                               **{**FAMILIES[fam], **extra})


def scene_stats(traj, wall, transient=0.5):
    c = traj.config
    start = int(round(transient / c.frame_interval))
    vel = traj.velocity[start:]
    tt = rescaled_temperature(vel, traj.position[start:, :, 0], c.width, c.peak_velocity)
    zcm = traj.position[:, :, 1].astype(np.float64).mean(axis=1)
    freqs, power = power_spectrum(zcm, 1.0 / c.frame_interval, transient_frames=start)
    peak = fit_gaussian_peak(freqs, power, c.frequency / 3, half_window=4.0)
    k = traj.metadata["counters"]
    return dict(wall=wall, time_step=c.time_step, T_mean=float(np.nanmean(tt)),
                peak_centre=float(peak.centre), peak_height=float(peak.height),
                peak_ok=bool(peak.success),
                max_overlap_d=k["max_overlap"] / c.diameter,
                mean_overlap_d=k["overlap_sum"] / max(k["overlap_count"], 1) / c.diameter,
                pair_collisions=k["pair_collisions"], list_rebuilds=k["list_rebuilds"],
                steps=traj.metadata["steps"],
                us_per_step=1e6 * wall / max(traj.metadata["steps"], 1))


def scene(law, dt, fam, duration, **extra):
    c = scene_config(law, dt, fam, duration, **extra)
    traj, wall = run(c, record_dtype=np.float32)
    return scene_stats(traj, wall)


def scene_errors(s, ref):
    return dict(T_err=abs(s["T_mean"] / ref["T_mean"] - 1),
                peak_centre_err=abs(s["peak_centre"] - ref["peak_centre"]),
                peak_height_err=abs(s["peak_height"] / ref["peak_height"] - 1))


# ----------------------------------------------------------------------------- driver
def log(msg):
    print(msg, flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke run, < 60 s")
    ap.add_argument("--scene-duration", type=float, default=1.5)
    ap.add_argument("--ref-dt", type=float, default=2.5e-6)
    ap.add_argument("--scene-variant-dts", type=int, default=3,
                    help="paper scene: the push/sweeps3/f32 lines use the first K dt of the grid")
    ap.add_argument("--out", default=None,
                    help="output stem (default renders/work_precision; quick runs:"
                         " renders/quick/work_precision)")
    ap.add_argument("--replot", default=None, metavar="JSON",
                    help="redraw the figure and table from a saved .json (runs nothing); they"
                         " go next to it unless --out is given")
    args = ap.parse_args(argv)
    if args.replot:
        src = Path(args.replot)
        results = json.loads(src.read_text())
        stem = Path(args.out) if args.out else src.with_suffix("")
        write_table(results, stem.with_suffix(".md"))
        plot(results, stem.with_suffix(".png"))
        log(f"wrote {stem}.{{md,png}} from {src}")
        return 0
    tg.init(threads=1)
    t_start = time.perf_counter()
    if args.quick:
        dts, fams = (2e-5, 1e-5), ("default",)
        scene_laws, scene_dur, ref_dt = ("wet",), 0.6, 5e-6
        ball_cycles, gas_n, gas_dur, etas = (6, 10), 64, 0.04, (0.3,)
    else:
        dts, fams = DT_GRID, tuple(FAMILIES)
        scene_laws, scene_dur, ref_dt = ("wet", "dry"), args.scene_duration, args.ref_dt
        ball_cycles, gas_n, gas_dur, etas = (20, 30), 256, 0.5, (0.1, 0.3)
    # Quick (smoke) runs never replace the committed full-run figure.
    stem = Path(args.out) if args.out else (
        ROOT / "renders" / "quick" / "work_precision" if args.quick
        else ROOT / "renders" / "work_precision")
    stem.parent.mkdir(parents=True, exist_ok=True)
    results = {"settings": dict(dts=list(dts), families={f: FAMILIES[f] for f in fams},
                                scene_duration=scene_dur, scene_reference_dt=ref_dt,
                                scene_reference_sweeps=3, transient=0.5, quick=args.quick,
                                threads=1),
               "rows": []}
    rows = results["rows"]

    def add(case, fam, dt, res):
        row = dict(case=case, family=fam, dt=dt, **res)
        rows.append(row)
        log(f"{case:12s} {fam:8s} dt={dt:8.2e} step={res['time_step']:.3e} "
            f"wall={res['wall']:7.3f}s err={res.get('error', float('nan')):.3e} "
            + " ".join(f"{k}={v:.4g}" for k, v in res.items()
                       if k not in ("error", "wall", "time_step") and isinstance(v, float)))

    for fam in fams:
        for dt in dts:
            add("ball_e0", fam, dt, ball_e0(dt, fam, n_cycles=ball_cycles[0]))
            add("ball_wet", fam, dt, ball_wet(dt, fam, n_cycles=ball_cycles[1]))
    for eta in etas:
        for fam in fams:
            for dt in dts:
                res = gas(dt, fam, eta, n=gas_n, duration=gas_dur)
                add(f"gas_eta{eta:g}", fam, dt, res)
        # Statistical floor: the default setting from another initial state, against the
        # default run at the same dt (1e-5, or the first dt of the grid).
        base = next((r for r in rows if r["case"] == f"gas_eta{eta:g}"
                     and r["family"] == "default" and r["dt"] == 1e-5),
                    next(r for r in rows if r["case"] == f"gas_eta{eta:g}"))
        noise = gas(base["dt"], "default", eta, n=gas_n, duration=gas_dur, seed=4,
                    velocity_seed=12)
        noise["error"] = abs(noise["frequency_ratio"] / base["frequency_ratio"] - 1)
        noise["noise_dt"] = base["dt"]
        add(f"gas_eta{eta:g}", "seed_noise", float("nan"), noise)
    for law in scene_laws:
        ref = scene(law, ref_dt, "sweeps3", scene_dur)
        add(f"scene_{law}", "reference", ref_dt, ref)
        noise = scene(law, None, "default", scene_dur, seed=2)
        noise.update(scene_errors(noise, ref))
        add(f"scene_{law}", "seed_noise", float("nan"), noise)
        for fam in fams:
            fam_dts = dts if fam == "default" else dts[:args.scene_variant_dts]
            for dt in fam_dts:
                if fam == "sweeps3" and dt == ref_dt:
                    continue  # that is the reference itself
                s = scene(law, dt, fam, scene_dur)
                s.update(scene_errors(s, ref))
                add(f"scene_{law}", fam, dt, s)
        # dt = None (the current default, min(1e-5, 0.025 d / v_max)) resolves to the same step
        # as dt = 1e-5 here (frame interval / 29 = 9.852e-6 s), so the dt = 1e-5 default row
        # is the default setting.
    import hashlib

    import taichi_grains.engine.batch as batch_module
    results["engine_sha256"] = hashlib.sha256(Path(batch_module.__file__).read_bytes()).hexdigest()
    results["total_seconds"] = time.perf_counter() - t_start
    stem.with_suffix(".json").write_text(json.dumps(results, indent=1, default=float))
    write_table(results, stem.with_suffix(".md"))
    plot(results, stem.with_suffix(".png"))
    log(f"wrote {stem}.{{json,md,png}} in {results['total_seconds']:.0f} s")


# ----------------------------------------------------------------------------- outputs
def _fmt(v, spec=".3g"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec)


def write_table(results, path):
    rows = results["rows"]
    s = results["settings"]
    out = ["# Work-precision of the time-stepped engine", "",
           f"One CPU thread; wall time excludes the JIT compile (see the script). Paper-scene runs"
           f" are {s['scene_duration']:g} s long (0.5 s transient), against a reference of the"
           f" same length at dt = {s['scene_reference_dt']:g} s with 3 sweeps.", "",
           "The figure (`.png`) shows wall time against the error of the e = 0 ball's phases,"
           " the gas collision frequency at eta = 0.3 and the paper scene's mean T~, each with"
           " its floor (timing resolution, seed noise). Every other measure is only here: the"
           " wet ball, eta = 0.1, the energy drift, the f_d/3 peak (noise at Gamma = 30, where"
           " there is no peak), the overlaps and the cost per step.", ""]
    if s.get("quick"):
        out += ["**Quick (smoke) run: these numbers are not measurements.**", ""]
    out += ["## (a) single particle and (b) elastic gas", "",
            "| case | family | dt [s] | step used [s] | wall [s] | error | extra |",
            "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["case"].startswith("scene"):
            continue
        if r["case"] == "ball_e0":
            extra = (f"take-off {r['takeoff_err_deg']:.3g} deg, landing "
                     f"{r['landing_err_deg']:.3g} deg (max phase error)")
        elif r["case"] == "ball_wet":
            extra = (f"rms impact-phase error [deg]; max {r['max_err_deg']:.3g}; impacts "
                     f"{r['n_impacts']}/{r['n_ref']}")
        elif r["family"] == "seed_noise":
            extra = (f"another initial state at dt = {_fmt(r.get('noise_dt'), '.2g')}: error ="
                     f" |omega/omega_default - 1| (the statistical floor); omega/omega_E ="
                     f" {r['frequency_ratio']:.4f}")
        else:
            extra = (f"omega/omega_E = {r['frequency_ratio']:.4f}; |dKE/KE| = "
                     f"{r['energy_drift']:.2e}; max overlap {r['max_overlap_d']:.2e} d")
        out.append(f"| {r['case']} | {r['family']} | {_fmt(r['dt'], '.2e')} | "
                   f"{r['time_step']:.3e} | {r['wall']:.3f} | {r['error']:.3e} | {extra} |")
    out += ["", "## (c) paper scene (N = 700, 70 Hz, Gamma = 30)", "",
            "| law | family | dt [s] | step used [s] | wall [s] | us/step | T~ | T~ rel. err |"
            " f_d/3 centre [Hz] | centre err [Hz] | height | height rel. err |"
            " max overlap [d] | mean overlap [d] |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if not r["case"].startswith("scene"):
            continue
        out.append(
            f"| {r['case'][6:]} | {r['family']} | {_fmt(r['dt'], '.2e')} | {r['time_step']:.3e} |"
            f" {r['wall']:.2f} | {r['us_per_step']:.1f} | {r['T_mean']:.4f} |"
            f" {_fmt(r.get('T_err'), '.2%')} | {r['peak_centre']:.2f} |"
            f" {_fmt(r.get('peak_centre_err'), '.2f')} | {r['peak_height']:.3g} |"
            f" {_fmt(r.get('peak_height_err'), '.1%')} | {r['max_overlap_d']:.3g} |"
            f" {r['mean_overlap_d']:.3g} |")
    path.write_text("\n".join(out) + "\n")
    print("\n".join(out))


# (case, key, title, x label, floor): the panels of the figure; everything else is in the table.
PANELS = [
    ("ball_e0", "error", "(a) e = 0 ball vs the exact event-driven ball",
     "max take-off / landing phase error [deg]", "resolution"),
    ("gas_eta0.3", "error", "(b) elastic gas, eta = 0.3: collision frequency",
     "|omega / omega_Enskog - 1|", "seed_noise"),
    ("scene_wet", "T_err", "(c) paper scene, wet: mean T~", "|T~ / T~_ref - 1|",
     "seed_noise"),
    ("scene_dry", "T_err", "(d) paper scene, dry: mean T~", "|T~ / T~_ref - 1|",
     "seed_noise"),
]
# Enskog-Henderson's own accuracy at eta = 0.3 (module docstring): below it the gas error is
# the closed form's, not the engine's.
ENSKOG_ACCURACY = {"gas_eta0.3": 5e-3}
TINY = 1e-17  # errors of exactly 0 are drawn here on the log axes


def _log_ticks(axis, lo, hi):
    """Readable ticks on a log axis over [lo, hi]: decades, with 2 and 5 between them when the
    range is short, labelled in %g, no minor labels (so labels cannot collide)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    decades = math.log10(hi / lo)
    subs = (1.0,) if decades > 2.5 else (1.0, 2.0, 5.0)
    step = max(1, math.ceil(decades / 6)) if decades > 2.5 else 1
    if step > 1:
        axis.set_major_locator(LogLocator(base=10.0 ** step, subs=(1.0,)))
    else:
        axis.set_major_locator(LogLocator(base=10.0, subs=subs))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    rows = results["rows"]
    panels = [p for p in PANELS if any(r["case"] == p[0] and r["family"] == "default"
                                       for r in rows)]
    ncol = 2 if len(panels) == 4 else len(panels)
    nrow = math.ceil(len(panels) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.6 * ncol, 4.4 * nrow + 0.9),
                             squeeze=False)
    used = set()
    for ax, (case, key, title, xlabel, floor_kind) in zip(axes.flat, panels):
        xs, ys = [], []
        for fam, (color, marker) in STYLE.items():
            sel = [r for r in rows if r["case"] == case and r["family"] == fam and key in r]
            if not sel:
                continue
            sel.sort(key=lambda r: -r["dt"])
            x = np.array([max(r[key], TINY) for r in sel])
            y = np.array([r["wall"] for r in sel])
            ax.loglog(x, y, marker=marker, color=color, lw=1.2, ms=5)
            used.add(fam)
            xs += list(x)
            ys += list(y)
            if fam == "default":
                for r, xi, yi in zip(sel, x, y):
                    # Left of and below the point: the lines run up-left from it, and the
                    # other families lie beside it at about the same height.
                    ax.annotate(f"{r['dt']:.2g}", (xi, yi), fontsize=7, xytext=(-6, -4),
                                textcoords="offset points", color=color, ha="right",
                                va="top")
                dflt = [(xi, yi) for r, xi, yi in zip(sel, x, y) if r["dt"] == 1e-5]
                for xi, yi in dflt:
                    ax.plot([xi], [yi], "k*", ms=12, zorder=5)
                    used.add("star")
                if floor_kind == "resolution":
                    # Event times come from frames one step apart: each is known to +-dt/2,
                    # i.e. 180 f dt degrees of phase; an error at or below it is unresolved.
                    res = np.array([180.0 * BALL_F * r["time_step"] for r in sel])
                    ax.plot(res, y, "|", color="0.35", ms=14, mew=1.5)
                    used.add("resolution")
                    xs += list(res)
        if floor_kind == "seed_noise":
            for r in rows:
                if r["case"] == case and r["family"] == "seed_noise" and key in r:
                    ax.axvline(max(r[key], TINY), color="0.35", ls="--", lw=1.2)
                    used.add("seed_noise")
                    xs.append(max(r[key], TINY))
        if case in ENSKOG_ACCURACY:
            ax.axvline(ENSKOG_ACCURACY[case], color="0.35", ls=":", lw=1.4)
            used.add("enskog")
            xs.append(ENSKOG_ACCURACY[case])
        # Whole decades around the data (x; a factor 4 spare on the left for the dt labels),
        # a margin of ~25 % (y), so every axis has ticks.
        xlo = 10.0 ** math.floor(math.log10(min(xs) / 4.0))
        xhi = 10.0 ** math.ceil(math.log10(max(xs)))
        if xhi / xlo < 100:
            xlo, xhi = xlo / 3.0, xhi * 3.0
        ylo, yhi = min(ys) / 1.25, max(ys) * 1.25
        if yhi / ylo < 5.0:  # at least a factor 5, so that 1-2-5 ticks label it
            mid = math.sqrt(ylo * yhi)
            ylo, yhi = mid / 2.25, mid * 2.25
        ax.set_xlim(xlo, xhi)
        ax.set_ylim(ylo, yhi)
        _log_ticks(ax.xaxis, xlo, xhi)
        _log_ticks(ax.yaxis, ylo, yhi)
        ax.tick_params(labelsize=8)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(xlabel, fontsize=9)
        ax.set_ylabel("wall time [s]", fontsize=9)
        ax.grid(True, which="major", alpha=0.3)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    handles = [Line2D([], [], color=STYLE[f][0], marker=STYLE[f][1], lw=1.2, label=f)
               for f in STYLE if f in used]
    extra = {
        "star": Line2D([], [], color="k", marker="*", ls="", ms=12,
                       label="current default (dt = 1e-5 s)"),
        "resolution": Line2D([], [], color="0.35", marker="|", ls="", ms=12, mew=1.5,
                             label="(a) event timing resolution, half a step"),
        "seed_noise": Line2D([], [], color="0.35", ls="--", lw=1.2,
                             label="(b-d) seed noise: statistical floor"),
        "enskog": Line2D([], [], color="0.35", ls=":", lw=1.4,
                         label="(b) accuracy of the Enskog-Henderson closed form"),
    }
    handles += [h for k, h in extra.items() if k in used]
    ncol_legend = len(handles) if len(handles) <= 5 else math.ceil(len(handles) / 2)
    fig.legend(handles=handles, loc="lower center", ncol=ncol_legend, fontsize=8,
               frameon=False)
    s = results["settings"]
    note = " QUICK SMOKE RUN, not measurements." if s.get("quick") else ""
    fig.suptitle("What each error costs: wall time (one CPU thread, compile excluded) against"
                 " error; point labels: dt [s]\n"
                 f"paper scene: {s['scene_duration']:g} s runs against one at"
                 f" dt = {s['scene_reference_dt']:g} s with 3 sweeps; the rest of the"
                 f" measures are in the .md table.{note}", fontsize=9.5)
    legend_rows = math.ceil(len(handles) / ncol_legend)
    bottom = (0.03 * legend_rows + 0.02) * 5.3 / fig.get_figheight()
    fig.tight_layout(rect=(0, bottom, 1, 1 - 0.5 / fig.get_figheight()))
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
