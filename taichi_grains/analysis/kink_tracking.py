"""Step 4 of the kink detector (docs/kinks.md): kink wave fronts from the kinks of each window.

Kinks are linked from window to window by greedy nearest-neighbour matching in periodic x (same
charge, at most ``max_jump`` [m] per hop, missing windows bridged up to ``max_gap_windows``). A
track detected in at least ``min_windows`` windows is a front; the others are discarded. Its
speed [m/s] is the slope of a linear fit of its unwrapped position against time; it is
**traveling** when the fitted drift over its lifetime, ``|v| T``, reaches ``travel_distance``
(default two compartment widths, twice the position resolution) and ``|v|`` exceeds twice its
standard error.
"""

from __future__ import annotations

import math

import numpy as np

from .kink_parameters import KinkOptions
from .kink_result import Front


def _periodic_diff(a, b, width):
    """a - b as the shortest signed distance on a ring of length ``width``."""
    return np.mod(np.asarray(a) - b + 0.5 * width, width) - 0.5 * width


def link_kinks(candidates, charges, width, max_jump, max_gap_windows):
    """Greedy nearest-neighbour linking; returns a list of tracks (window list, x list, charge)."""
    tracks: list[dict] = []
    active: list[dict] = []
    for w, (xs, qs) in enumerate(zip(candidates, charges)):
        active = [t for t in active if w - t["windows"][-1] <= max_gap_windows + 1]
        pairs = []
        for ti, t in enumerate(active):
            hops = w - t["windows"][-1]
            for di, (x, qc) in enumerate(zip(xs, qs)):
                if qc != t["charge"]:
                    continue
                d = abs(float(_periodic_diff(x, t["x"][-1], width)))
                if d <= max_jump * hops:
                    pairs.append((d, ti, di))
        pairs.sort()
        used_t, used_d = set(), set()
        for _, ti, di in pairs:
            if ti in used_t or di in used_d:
                continue
            used_t.add(ti)
            used_d.add(di)
            t = active[ti]
            t["windows"].append(w)
            t["x"].append(float(xs[di]))
        for di, (x, qc) in enumerate(zip(xs, qs)):
            if di not in used_d:
                t = {"windows": [w], "x": [float(x)], "charge": int(qc)}
                tracks.append(t)
                active.append(t)
    return tracks


def _fit_speed(t_det, unwrapped):
    """Slope [m/s] of x(t) over the detections and its standard error (NaN below 3 points)."""
    if t_det.size >= 2:
        fit = np.polyfit(t_det, unwrapped, 1)
        speed = float(fit[0])
        if t_det.size >= 3:
            resid = unwrapped - np.polyval(fit, t_det)
            sxx = float(np.sum((t_det - t_det.mean()) ** 2))
            dof = t_det.size - 2
            speed_error = float(math.sqrt(np.sum(resid**2) / dof / sxx)) if sxx > 0 else math.nan
        else:
            speed_error = math.nan
    else:
        speed, speed_error = 0.0, math.nan
    return speed, speed_error


def front_of(index, track, window_time, width, n_windows, travel_distance):
    """The ``Front`` of a track of ``link_kinks``, gaps interpolated in unwrapped x."""
    det_w = np.asarray(track["windows"])
    det_x = np.asarray(track["x"])
    unwrapped = det_x[0] + np.concatenate(
        [[0.0], np.cumsum(_periodic_diff(det_x[1:], det_x[:-1], width))])
    windows = np.arange(det_w[0], det_w[-1] + 1)
    full = np.interp(windows, det_w, unwrapped)
    detected = np.isin(windows, det_w)
    times = window_time[windows]
    speed, speed_error = _fit_speed(window_time[det_w], unwrapped)
    lifetime = float(times[-1] - times[0])
    significant_drift = not (speed_error > 0) or abs(speed) > 2.0 * speed_error
    traveling = bool(abs(speed) * lifetime >= travel_distance and significant_drift
                     and speed != 0.0)
    return Front(index=index, charge=int(track["charge"]), windows=windows, times=times,
                 positions=np.mod(full, width), unwrapped=full, detected=detected,
                 speed=speed, speed_error=speed_error,
                 excursion=float(full.max() - full.min()), traveling=traveling,
                 alive_at_start=bool(windows[0] == 0),
                 alive_at_end=bool(windows[-1] == n_windows - 1))


def persistent_fronts(candidates, charges, window_time, width, options: KinkOptions) -> list:
    """The fronts: tracks found in >= ``min_windows`` windows, by birth window, then by x."""
    tracks = link_kinks(candidates, charges, width, options.max_jump, options.max_gap_windows)
    tracks = [t for t in tracks if len(t["windows"]) >= options.min_windows]
    tracks.sort(key=lambda t: (t["windows"][0], t["x"][0]))
    n_windows = window_time.shape[0]
    return [front_of(i, t, window_time, width, n_windows, options.travel_distance)
            for i, t in enumerate(tracks)]


def fronts_per_window(fronts, n_windows: int):
    """Fronts alive in each window (bridged gaps included): count (W,) and sorted x [m]."""
    count = np.zeros(n_windows, dtype=np.int64)
    per_window: list[list[float]] = [[] for _ in range(n_windows)]
    for f in fronts:
        for w, x in zip(f.windows, f.positions):
            count[w] += 1
            per_window[w].append(float(x))
    positions = [np.sort(np.asarray(p, dtype=np.float64)) for p in per_window]
    return count, positions
