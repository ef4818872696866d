"""What a sweep keeps of each run: the per-point reduction of the streamed frames.

``run_batch`` runs a batch of configs through ``tg.stream`` and reduces each on the fly to z_cm(t),
T~(t), optional compartment heights, the period class, T~ mean and sd and the kink columns
(``reduce_point``), never keeping whole trajectories.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Mapping, Sequence

import numpy as np

from ..config import SimulationConfig
from ..errors import ConfigError


# ----------------------------------------------------------------------------- the worker
def nan_fit() -> dict:
    return {"centre": math.nan, "sigma": math.nan, "height": math.nan, "snr": math.nan}

# Compartment heights for the kink columns: every 2nd frame (1750 Hz at 70 Hz, 25 samples per
# f_d/3 cycle), enough for the f_d/3 lock-in.
KINK_STRIDE = 2

def kink_columns(config: SimulationConfig, heights, height_frames, start: int) -> dict:
    """Kink columns of one point (NaN where the run failed or is too short to analyse)."""
    from ..analysis import detect_kinks

    cols = {"kink_has_period": False, "kink_mean_count": math.nan,
            "kink_fraction": math.nan, "kink_fronts": 0, "kink_traveling": 0,
            "kink_speed": math.nan}
    if heights is None:
        return cols
    # Frames of the steady state that were computed; a compartment that is empty in a frame
    # is NaN there, which the detector handles (a frame is not dropped for it).
    keep = (height_frames >= start) & np.any(np.isfinite(heights), axis=1)
    if keep.sum() < 2:
        return cols
    try:
        k = detect_kinks(heights[keep], height_frames[keep] * config.frame_interval,
                         config.frequency, config.width, period=3)
    except ConfigError:  # e.g. a steady state shorter than one analysis window
        return cols
    cols.update(kink_has_period=bool(k.has_period), kink_mean_count=float(k.mean_count),
                kink_fraction=float(k.fraction_with_kinks), kink_fronts=int(k.n_fronts),
                kink_traveling=len(k.traveling_fronts), kink_speed=float(k.front_speed))
    return cols

def reduce_point(config: SimulationConfig, info: dict, zcm, tt, heights, height_frames,
                  transient, criterion: dict, kink_heights=None, kink_frames=None) -> dict:
    """Classify one finished system and pack its record (row values + series)."""
    from ..analysis import classify_signal, steady_state_start

    max_period = int(criterion.get("max_period", 4))
    frames = int(info["frames"])
    zcm = zcm[:frames]
    tt = tt[:frames]
    time = np.arange(frames) * config.frame_interval
    row = {"status": int(info["status"]), "message": info["message"], "n_frames": frames,
           "steps": int(info["steps"])}
    fits = {n: nan_fit() for n in range(1, max_period + 1)}
    passed = {n: False for n in range(2, max_period + 1)}
    period, passing, consistent, lcm = 0, (), False, 0
    start = frames
    t_mean = t_std = math.nan
    if info["status"] == 0:
        start = steady_state_start(time, transient, config.frequency)
        result = classify_signal(zcm, config.frames_per_cycle * config.frequency,
                                 config.frequency, transient_frames=start, **criterion)
        period, passing = result.period, result.passing
        consistent, lcm = result.consistent, result.lcm_period
        for test in (result.reference, *result.tests.values()):
            fits[test.n] = {"centre": test.fit.centre, "sigma": test.fit.sigma,
                            "height": test.fit.height, "snr": test.snr}
            if test.n >= 2:
                passed[test.n] = bool(result.reference_ok and test.passed)
        steady = tt[start:]
        if np.any(np.isfinite(steady)):
            t_mean = float(np.nanmean(steady))
            t_std = float(np.nanstd(steady))
    row.update(period=int(period), passing=" ".join(str(n) for n in passing),
               consistent=bool(consistent), lcm_period=int(lcm), steady_start=int(start),
               T_mean=t_mean, T_std=t_std)
    for n in range(1, max_period + 1):
        tag = "fd" if n == 1 else f"fd{n}"
        for name, value in fits[n].items():
            row[f"{tag}_{name}"] = float(value)
        if n >= 2:
            row[f"{tag}_passed"] = passed[n]
    row.update(kink_columns(config, kink_heights, kink_frames, start)
               if info["status"] == 0 else kink_columns(config, None, None, start))
    series = {"zcm": zcm, "T_rescaled": tt, "frame_interval": np.array(config.frame_interval)}
    if heights is not None:
        series["compartment_height"] = heights
        series["compartment_frames"] = height_frames
    return {"row": row, "series": series}

def run_batch(configs: Sequence, transient: float | None = None,
              criterion: Mapping | None = None, height_stride: int | None = None,
              n_compartments: int = 50) -> list[dict]:
    """Run ``configs`` together through ``tg.stream`` and reduce each one (the sweep's task).

    ``configs`` are ``SimulationConfig`` objects or their ``to_dict()`` forms. Returns one record
    per config, ``{"row": {...}, "series": {...}}`` (see the module docstring). Runs in any
    process: an executor's worker imports Taichi here, not at submission.
    """
    from ..analysis import compartment_com_height, rescaled_temperature
    from ..simulation.driver import stream

    configs = [c if isinstance(c, SimulationConfig) else SimulationConfig.from_dict(c)
               for c in configs]
    criterion = dict(criterion or {})
    zcm = [np.full(c.n_frames, np.nan) for c in configs]
    tt = [np.full(c.n_frames, np.nan) for c in configs]
    stride = int(height_stride) if height_stride else 0
    h_frames = [np.arange(0, c.n_frames, stride) if stride else None for c in configs]
    heights = [np.full((len(f), n_compartments), np.nan, np.float32) if stride else None
               for f in h_frames]
    # The kink columns' heights; the kept heights serve when they have the same stride.
    shared = stride == KINK_STRIDE
    k_frames = h_frames if shared else [np.arange(0, c.n_frames, KINK_STRIDE) for c in configs]
    k_heights = heights if shared else [np.full((len(f), n_compartments), np.nan, np.float32)
                                        for f in k_frames]

    def reduce(k, first, pos, vel):
        c = configs[k]
        m = len(pos)
        zcm[k][first:first + m] = pos[:, :, -1].mean(axis=1, dtype=np.float64)  # z: last
        if c.peak_velocity > 0:
            tt[k][first:first + m] = rescaled_temperature(vel, pos[:, :, 0], c.width,
                                                          c.peak_velocity, n_compartments)
        local = np.arange(first, first + m)
        stores = ((stride, heights[k]),) if shared else (
            (stride, heights[k]), (KINK_STRIDE, k_heights[k]))
        for every, store in stores:
            if every and store is not None:
                keep = local % every == 0
                if np.any(keep):
                    store[local[keep] // every] = compartment_com_height(
                        pos[keep], c.width, n_compartments=n_compartments)

    t0 = _time.perf_counter()
    infos = stream(configs, reduce, progress=False)
    wall = (_time.perf_counter() - t0) / len(configs)
    records = []
    for k, c in enumerate(configs):
        rec = reduce_point(c, infos[k], zcm[k], tt[k], heights[k], h_frames[k], transient,
                            criterion, k_heights[k], k_frames[k])
        rec["row"]["wall_seconds"] = wall
        records.append(rec)
    return records
