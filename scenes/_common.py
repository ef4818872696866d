"""Shared helpers of the scene scripts: arguments, the paper's reference configs, timing, and an
on-the-fly reducer for ``tg.stream`` (so 7 s runs never keep whole trajectories in memory).

The paper's reference point (Yue, Yan & Huang, Fig. 1 caption and Methods): N = 700, f = 70 Hz,
Gamma = 30, wet law St_c = 40, e_inf = 0.91 (dry law kappa = 0.1), 7 s, 50 frames per cycle,
transient max(0.5 s, 35 cycles). Every default of ``SimulationConfig`` is that point; the scenes
only change what a figure needs (law, Gamma, seed) and, with ``--quick``, the duration.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

# Running ``python scenes/x.py`` puts scenes/ on sys.path, so ``import _common`` works; the
# package itself is installed (editable) in the venv.
import taichi_grains as tg
from taichi_grains.analysis import (
    classify_period,
    compartment_com_height,
    default_transient,
    power_spectrum,
    rescaled_temperature,
)

PAPER = {
    "n_particles": 700,
    "frequency": 70.0,
    "gamma": 30.0,
    "st_c": 40.0,
    "e_inf": 0.91,
    "kappa": 0.1,
    "duration": 7.0,
    "frames_per_cycle": 50,
}
"""The paper's reference parameters (Fig. 1 caption, Table 1)."""

PAPER_T_DRY = 0.061
PAPER_T_WET = 0.039

QUICK_DURATION = 0.5
"""--quick: simulated time [s] (paper geometry and N, so the figures look like the real ones)."""
QUICK_TRANSIENT = 0.2
"""--quick: transient skipped [s] (the paper's max(0.5 s, 35 cycles) would leave nothing)."""

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
"""The repository root (this folder's parent)."""

DEFAULT_OUT_DIR = os.path.join(REPO, "renders")
QUICK_OUT_DIR = os.path.join(DEFAULT_OUT_DIR, "quick")
"""--quick writes here (ignored by git) unless --out-dir is given: a smoke test never replaces
the committed full-length figures."""


def repo_relative(path: str, outside: str) -> str:
    """``path`` as a written report names it: relative to the repository, with ``/``, when it lies
    inside it, else ``outside`` (a placeholder the report explains): never the absolute path of
    the machine that wrote it."""
    try:
        rel = os.path.relpath(os.path.abspath(path), REPO)
    except ValueError:  # another drive (Windows)
        return outside
    if rel == os.pardir or rel.startswith(os.pardir + os.sep):
        return outside
    return rel.replace(os.sep, "/")


REUSE_HELP = ("run every sweep point here, even one that a sweep table in the output folder"
              " already holds (by default such a point is copied, bit for bit the same run:"
              " taichi_grains.reuse)")


def add_reuse_argument(p: argparse.ArgumentParser) -> None:
    """``--no-reuse``: the sweep scenes copy points other tables in their output folder hold."""
    p.add_argument("--no-reuse", action="store_true", help=REUSE_HELP)


def add_seed_argument(p: argparse.ArgumentParser) -> None:
    """``--seed``: the realisation of every point of a sweep scene (default 1, the committed
    figures'); another seed writes its tables and figure under a ``_seed<n>`` suffix."""
    p.add_argument("--seed", type=int, default=1,
                   help="placement seed of every point (default 1); another seed adds the"
                        " suffix _seed<n> to the output names, so seed 1's tables stay")


def seed_suffix(seed: int) -> str:
    """The output-name suffix of ``--seed``: empty for seed 1, else ``_seed<n>``."""
    return "" if seed == 1 else f"_seed{seed}"


def reuse_from(args, out_dir: str):
    """The ``reuse=`` of a scene's sweeps: its output folder, or None with ``--no-reuse`` or
    while the folder does not exist yet (a new folder holds nothing to copy)."""
    if getattr(args, "no_reuse", False) or not os.path.isdir(out_dir):
        return None
    return out_dir


def parser(description: str, default_seeds=(1,)) -> argparse.ArgumentParser:
    """An ``ArgumentParser`` with the options every scene has."""
    p = argparse.ArgumentParser(description=description,
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help=f"short smoke-test version ({QUICK_DURATION:g} s simulated, transient"
                        f" {QUICK_TRANSIENT:g} s) instead of the paper's 7 s")
    p.add_argument("--out-dir", default=None,
                   help=f"where the outputs go (default: {os.path.relpath(DEFAULT_OUT_DIR)},"
                        f" or {os.path.relpath(QUICK_OUT_DIR)} with --quick)")
    p.add_argument("--seeds", type=int, nargs="+", default=list(default_seeds),
                   help="placement seeds (several are batched in one simulate/stream call)")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time [s] (default: 7 s, or the --quick duration)")
    p.add_argument("--model", choices=MODELS, default="stated",
                   help="the paper's stated model, or the best closure of the closure study"
                        " (SimulationConfig.paper; outputs get a _closure suffix)")
    p.add_argument("--threads", type=int, default=1,
                   help="CPU threads for the batched engine (the machine is shared: default 1)")
    return p


def parse(p: argparse.ArgumentParser, argv=None) -> argparse.Namespace:
    args = p.parse_args(argv)
    if args.out_dir is None:
        args.out_dir = QUICK_OUT_DIR if args.quick else DEFAULT_OUT_DIR
    if args.duration is None:
        args.duration = QUICK_DURATION if args.quick else PAPER["duration"]
    args.transient = (QUICK_TRANSIENT if args.quick
                      else default_transient(PAPER["frequency"]))
    if args.transient >= args.duration:
        p.error(f"--duration {args.duration:g} s must exceed the transient {args.transient:g} s")
    os.makedirs(args.out_dir, exist_ok=True)
    tg.init("cpu", threads=args.threads)
    return args


def law(kind: str, st_c: float = PAPER["st_c"], e_inf: float = PAPER["e_inf"],
        kappa: float = PAPER["kappa"]):
    """The paper's restitution law: ``"wet"`` (St_c, e_inf) or ``"dry"`` (kappa); the model
    variants ``"wet_two_body"`` (two-body Stokes number for pairs) and ``"plastic"`` (e = 0 for
    every impact: the paper's "extremely large St_c" limit, section 5)."""
    if kind == "wet":
        return tg.WetRestitution(st_c=st_c, e_inf=e_inf)
    if kind == "wet_two_body":
        return tg.WetRestitution(st_c=st_c, e_inf=e_inf, stokes_convention="two_body")
    if kind == "dry":
        return tg.DryRestitution(kappa=kappa)
    if kind == "plastic":
        return tg.ConstantRestitution(0.0)
    raise ValueError(f"law kind {kind!r}: use 'wet', 'dry', 'wet_two_body' or 'plastic'")


MODELS = ("stated", "closure")
MODEL_NOTES = {"stated": "stated model",
               "closure": "closure: rough disks mu 0.5, dry v in mm/s, eta in Pa s"}


def paper_config(kind: str = "wet", *, duration: float = PAPER["duration"], seed: int = 1,
                 model: str = "stated", **changes) -> tg.SimulationConfig:
    """The paper's reference config (wet or dry law) in ``model`` ("stated" or "closure",
    ``SimulationConfig.paper``), with ``changes`` on top. The variants "wet_two_body" and
    "plastic" exist in the stated model only."""
    base = {"n_particles": PAPER["n_particles"], "frequency": PAPER["frequency"],
            "gamma": PAPER["gamma"], "frames_per_cycle": PAPER["frames_per_cycle"],
            "duration": duration, "seed": seed}
    base.update(changes)
    if kind in ("wet", "dry"):
        return tg.SimulationConfig.paper(kind, model, **base)
    if model != "stated":
        raise ValueError(f"law kind {kind!r} exists in the stated model only")
    return tg.SimulationConfig(restitution=law(kind), **base)


def law_note(config: tg.SimulationConfig) -> str:
    """A short label of a run's law: "wet (St_c = 40, e_inf = 0.91)", "dry (κ = 0.1)", ..."""
    law = config.restitution
    if isinstance(law, tg.WetRestitution):
        eta = "" if law.viscosity == 1e-3 else f", η = {law.viscosity:g} Pa s"
        return f"wet (St_c = {law.st_c:g}, e_inf = {law.e_inf:g}{eta})"
    if isinstance(law, tg.DryRestitution):
        return f"dry (κ = {law.kappa:.3g})"
    return law.describe()


def output_name(args, filename: str) -> str:
    """``filename`` in ``args.out_dir``, with ``_closure`` before the extension for
    ``--model closure`` (so the stated and closure figures live side by side)."""
    stem, ext = os.path.splitext(filename)
    suffix = "" if getattr(args, "model", "stated") == "stated" else f"_{args.model}"
    return os.path.join(args.out_dir, f"{stem}{suffix}{ext}")


def describe_run(args) -> str:
    mode = "QUICK (smoke test, not the paper's length)" if args.quick else "full paper length"
    return (f"{mode}: {args.duration:g} s simulated, transient {args.transient:g} s,"
            f" seeds {args.seeds}, {args.threads} thread(s)")


class Timer:
    """``with Timer("fig1") as t: ...`` prints the wall time at the end; ``t.elapsed`` [s]."""

    def __init__(self, name: str):
        self.name = name
        self.elapsed = 0.0

    def __enter__(self):
        self.start = time.perf_counter()
        return self

    def lap(self) -> float:
        return time.perf_counter() - self.start

    def __exit__(self, *exc):
        self.elapsed = time.perf_counter() - self.start
        print(f"[{self.name}] finished in {self.elapsed:.1f} s wall time", flush=True)
        return False


def report_written(paths) -> None:
    for path in paths:
        size = os.path.getsize(path) if os.path.exists(path) else -1
        print(f"wrote {os.path.relpath(path)} ({size} bytes)", flush=True)


# --------------------------------------------------------------------------- streaming reducer
@dataclass
class Reduced:
    """What a scene keeps of one run: per-frame series, never the full (F, N, 2) arrays.

    time, container_z : (F,) [s], [m]; com : (F,) lab-frame c.m. height [m];
    heights : (F, N_c) compartment c.m. heights (lab) [m] or None; temperature : (F,) T~ [-] or
    None; kept : {frame index: (N, 2) positions [m]} for the frames asked for; info : stream info.
    """

    config: tg.SimulationConfig
    time: np.ndarray
    container_z: np.ndarray
    com: np.ndarray
    heights: np.ndarray | None = None
    temperature: np.ndarray | None = None
    kept: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.info.get("status", 0) == 0

    @property
    def frames(self) -> int:
        return int(self.info.get("frames", self.time.shape[0]))

    def steady(self, transient: float) -> slice:
        return slice(round(transient / self.config.frame_interval), self.frames)

    def spectrum(self, transient: float):
        c = self.config
        s = self.steady(transient)
        return power_spectrum(self.com[s], c.frames_per_cycle * c.frequency)

    def period(self, transient: float):
        freqs, power = self.spectrum(transient)
        return classify_period(freqs, power, self.config.frequency)

    def temperature_stats(self, transient: float) -> dict:
        t = self.temperature[self.steady(transient)]
        return {"mean": float(np.nanmean(t)), "std": float(np.nanstd(t))}


def kinks_of(r: Reduced, transient: float):
    """``analysis.detect_kinks`` at f_d/3 on the steady compartment heights of a run, or None
    when the run is too short for one analysis window (docs/kinks.md)."""
    from taichi_grains.analysis import detect_kinks

    c = r.config
    s = r.steady(transient)
    try:
        return detect_kinks(r.heights[s].astype(np.float64), r.time[s], c.frequency, c.width,
                            period=3)
    except tg.ConfigError as err:
        print(f"kinks: not analysed ({err})", flush=True)
        return None


def run_reduced(configs, *, heights: bool = True, temperature: bool = True,
                keep=None, progress: bool = False) -> list[Reduced]:
    """``tg.stream`` the configs and reduce every chunk on the fly.

    ``keep(index, frame) -> bool`` selects frames whose positions are stored (snapshots, video).
    A failed run (status != 0) keeps the frames it reached and its message in ``info``.
    """
    configs = list(configs)
    out = []
    for c in configs:
        f = c.n_frames
        t = np.arange(f) * c.frame_interval
        out.append(Reduced(
            config=c, time=t, container_z=c.amplitude * np.sin(c.angular_frequency * t),
            com=np.full(f, np.nan),
            heights=np.full((f, 50), np.nan, np.float32) if heights else None,
            temperature=np.full(f, np.nan) if temperature else None))

    def on_chunk(k, first, pos, vel):
        r = out[k]
        c = r.config
        s = slice(first, first + len(pos))
        r.com[s] = pos[..., 1].mean(axis=1, dtype=np.float64)
        if r.heights is not None:
            r.heights[s] = compartment_com_height(pos, c.width)
        if r.temperature is not None:
            r.temperature[s] = rescaled_temperature(vel, pos[..., 0], c.width, c.peak_velocity)
        if keep is not None:
            for j in range(len(pos)):
                if keep(k, first + j):
                    r.kept[first + j] = np.array(pos[j], dtype=np.float64)

    infos = tg.stream(configs, on_chunk, progress=progress)
    for r, info in zip(out, infos):
        r.info = {k: v for k, v in info.items() if k not in ("final_position", "final_velocity")}
        if info["status"] != 0:
            print(f"WARNING: {r.config.restitution.describe()} seed {r.config.seed}:"
                  f" {info['message']}", file=sys.stderr, flush=True)
    return out
