"""Kink wave fronts (KWFs) as a measured observable (docs/kinks.md).

The definition is that of docs/closure.md, "Kinks as a measurement". In a period-n state the
c.m. height z_j(t) of each compartment carries a component at f_d/n. Its phase phi_j is the
collision cycle of that part of the layer: regions colliding one drive cycle apart differ by
2 pi/n (the paper's regions I and II, Fig. 1). A **kink** is a jump of
phi by about 2 pi/n between neighbouring compartments (x periodic); a **front** is a kink
tracked over several analysis windows, and a **traveling** front is one whose position drifts.
The paper only shows them in pictures (Fig. 5); this module counts them.

The method, step by step (docs/kinks.md gives the reasons for each default):

1. **Lock-in per window.** The run is cut into windows of ``window_cycles`` drive cycles
   (default 2 n: two periods of f_d/n), ``hop_cycles`` apart (default n: half-overlapping).
   In each window and compartment a least-squares fit of

       z_j(t) ~ a + b t + sum_k Re[c_k exp(i 2 pi f_k t)]

   over a rectangular window gives the complex amplitudes c_k at f_d/n, its harmonics up to
   f_d, and the two neighbouring Fourier bins of the window, f_d/n +- 1/T_w ("noise bins").
   With T_w an integer number of f_d/n periods the bins are orthogonal, so a strictly period-n
   signal leaves the noise bins empty. The phase is referred to t = 0 of ``time``: the
   component is |c| cos(2 pi f_d t/n + phi), phi = arg c.
2. **Significance.** The noise level of a window, sigma_w, is the median of |c|^2 over both
   noise bins of all its compartments divided by ln 2 (the mean of an exponential, i.e. of
   Gaussian noise), square-rooted. A cell (window, compartment) has a phase only if
   |c(f_d/n)| >= ``min_snr`` sigma_w; otherwise its phase is NaN and it carries no kink. If
   fewer than ``min_coverage`` of all cells pass, the run has **no period-n component**
   (``has_period`` False): no kinks are reported, and ``summary`` says so. This is a flagged
   result, not an error, so sweeps over non-period-n states keep going.
3. **Kinks per window.** Between consecutive significant compartments around the ring (at most
   ``max_bridge`` insignificant ones between them) the wrapped phase difference Delta is taken.
   |Delta| <= ``flat_tolerance`` (2 pi/n) is continuous; runs of consecutive larger steps
   spanning at most ``max_spread`` compartment widths are summed, and a run whose sum S lies
   within ``jump_tolerance`` (2 pi/n) of m 2 pi/n, m != 0, is one kink of charge m at the
   |Delta|-weighted centre of the run. A jump spread over two or three compartments is one
   kink; a one-compartment outlier (+Delta then -Delta) sums to 0 and is none.
4. **Fronts.** Kinks are linked from window to window by greedy nearest-neighbour matching in
   periodic x (same charge, at most ``max_jump`` per hop, missing windows bridged up to
   ``max_gap_windows``). A track detected in at least ``min_windows`` windows is a front; the
   others are discarded. Its speed is the slope of a linear fit of its unwrapped position
   against time; it is **traveling** when the fitted drift over its lifetime, |v| T, reaches
   ``travel_distance`` (default two compartment widths, twice the position resolution) and
   |v| exceeds twice its standard error.

``count``, ``positions``, births, deaths, lifetimes and speeds then follow from the fronts.
Sum of the charges: around the periodic ring the phase differences add up to a multiple of
2 pi, so the charges of a window's kinks add up to a multiple of n (two kinks +1 and -1, or
three of +1 at n = 3).

NumPy/SciPy only (no Taichi). 17 500 frames x 50 compartments take well under a second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..errors import ConfigError
from .compartments import compartment_com_height_of
from .steady import steady_state_start

DEFAULT_MIN_SNR = 3.0
"""Amplitude signal-to-noise ratio a cell needs for a phase [-]."""
DEFAULT_MIN_COVERAGE = 0.25
"""Fraction of significant cells below which the run has no period-n component [-]."""
DEFAULT_FLAT_TOLERANCE = 0.25
"""|Delta| up to this fraction of 2 pi/n is a continuous phase [-]."""
DEFAULT_JUMP_TOLERANCE = 0.375
"""A run of steps is a kink when its sum is within this fraction of 2 pi/n of m 2 pi/n [-]."""
DEFAULT_MAX_SPREAD = 3
"""Widest kink, in compartment widths [-]."""
DEFAULT_MAX_BRIDGE = 2
"""Insignificant compartments a phase difference may bridge [-]."""
DEFAULT_MIN_WINDOWS = 5
"""Windows a kink must be detected in to be a front [-]."""
DEFAULT_MAX_GAP_WINDOWS = 3
"""Consecutive windows a front may go undetected and still be the same front [-]."""
DEFAULT_MAX_JUMP_WIDTHS = 3.0
"""Default ``max_jump``, in compartment widths per hop [-]."""
DEFAULT_TRAVEL_WIDTHS = 2.0
"""Default ``travel_distance``, in compartment widths [-]."""

_TWO_PI = 2.0 * math.pi


def _fail(name: str, value, unit: str, rule: str, fix: str):
    shown = f"{value!r} {unit}".rstrip()
    raise ConfigError(f"detect_kinks: {name} = {shown} is invalid: {rule}. {fix}".rstrip())


def _wrap(angle):
    """Angle(s) wrapped into [-pi, pi)."""
    return np.mod(np.asarray(angle) + math.pi, _TWO_PI) - math.pi


def _canonical_charge(m: int, period: int) -> int:
    """m modulo n in (-n/2, n/2]: jumps of m and m + n are the same change of cycle."""
    r = int(m) % period
    return r - period if r > period / 2 else r


def _periodic_diff(a, b, width):
    """a - b as the shortest signed distance on a ring of length ``width``."""
    return np.mod(np.asarray(a) - b + 0.5 * width, width) - 0.5 * width


@dataclass(frozen=True, eq=False)
class Front:
    """One kink wave front: a kink tracked over consecutive analysis windows.

    Attributes
    ----------
    index : int
        Number of the front in ``KinkResult.fronts`` [-].
    charge : int
        The phase jump across the front, phi(+x side) - phi(-x side), in units of 2 pi/n [-].
        The region on the +x side collides ``-charge`` (mod n) drive cycles after the other.
    windows : (K,) int array
        Window indices from birth to death, every window included; ``detected`` says which
        ones found the kink (the others are bridged gaps, positions interpolated).
    times : (K,) float array
        Window centre times [s].
    positions : (K,) float array
        x of the front in [0, L_x) [m].
    unwrapped : (K,) float array
        x followed continuously across the periodic boundary [m].
    detected : (K,) bool array
    speed : float
        Slope of the linear fit of ``unwrapped`` against ``times`` over the detected windows
        [m/s] (+x positive).
    speed_error : float
        Standard error of that slope [m/s] (NaN with fewer than 3 detections).
    excursion : float
        max - min of ``unwrapped`` [m]: how far it meandered.
    traveling : bool
        |speed| x lifetime >= travel_distance and |speed| > 2 speed_error.
    alive_at_start, alive_at_end : bool
        Born in the first window or alive in the last one: the lifetime is then a lower bound
        (censored), and the birth or death is not an observed event.
    """

    index: int
    charge: int
    windows: np.ndarray
    times: np.ndarray
    positions: np.ndarray
    unwrapped: np.ndarray
    detected: np.ndarray
    speed: float
    speed_error: float
    excursion: float
    traveling: bool
    alive_at_start: bool
    alive_at_end: bool

    @property
    def birth(self) -> float:
        """Centre time of the first window [s]."""
        return float(self.times[0])

    @property
    def death(self) -> float:
        """Centre time of the last window [s]."""
        return float(self.times[-1])

    @property
    def lifetime(self) -> float:
        """death - birth [s]."""
        return self.death - self.birth

    @property
    def n_detected(self) -> int:
        return int(np.count_nonzero(self.detected))

    def position_at(self, window: int) -> float:
        """x [m] in window ``window`` (NaN outside birth..death)."""
        k = int(window) - int(self.windows[0])
        if 0 <= k < self.windows.shape[0]:
            return float(self.positions[k])
        return float("nan")


@dataclass(frozen=True, eq=False)
class KinkResult:
    """Outcome of ``detect_kinks`` (see the module docstring and docs/kinks.md).

    Attributes
    ----------
    period : int
        n: the component analysed is at f_d/n [-].
    drive_frequency : float
        f_d [Hz].
    width : float
        L_x [m].
    n_compartments : int
        N_c [-].
    window_time : (W,) array
        Centres of the analysis windows [s].
    window_duration, hop : float
        Window length and spacing [s].
    phase : (W, N_c) array
        Phase phi of the f_d/n component, in [-pi, pi) [rad]; NaN where not significant.
    amplitude : (W, N_c) array
        |c(f_d/n)|, amplitude of that component [m].
    snr : (W, N_c) array
        amplitude / noise [-].
    noise : (W,) array
        Noise amplitude sigma_w of each window [m].
    significant : (W, N_c) bool array
    coverage : float
        Fraction of significant cells [-].
    has_period : bool
        coverage >= min_coverage. If False no kinks are reported (``message`` says why).
    message : str
        One line on the outcome.
    candidates : list of W arrays
        x [m] of every kink found in each window, persistent or not.
    candidate_charges : list of W int arrays
        Their charges [-].
    fronts : tuple of Front
        The persistent kinks (tracked over >= min_windows windows).
    count : (W,) int array
        Fronts alive in each window (bridged gaps included) [-].
    positions : list of W arrays
        x [m] of those fronts in each window, sorted.
    parameters : dict
        Every parameter of the detector, resolved.
    """

    period: int
    drive_frequency: float
    width: float
    n_compartments: int
    window_time: np.ndarray
    window_duration: float
    hop: float
    phase: np.ndarray
    amplitude: np.ndarray
    snr: np.ndarray
    noise: np.ndarray
    significant: np.ndarray
    coverage: float
    has_period: bool
    message: str
    candidates: list
    candidate_charges: list
    fronts: tuple
    count: np.ndarray
    positions: list
    parameters: dict = field(default_factory=dict)

    @property
    def n_windows(self) -> int:
        return int(self.window_time.shape[0])

    @property
    def compartment_width(self) -> float:
        """L_x / N_c [m]."""
        return self.width / self.n_compartments

    @property
    def mean_count(self) -> float:
        """Mean number of fronts per window [-]."""
        return float(np.mean(self.count)) if self.count.size else 0.0

    @property
    def fraction_with_kinks(self) -> float:
        """Fraction of windows with at least one front [-]."""
        return float(np.mean(self.count > 0)) if self.count.size else 0.0

    @property
    def n_fronts(self) -> int:
        return len(self.fronts)

    @property
    def traveling_fronts(self) -> tuple:
        """The fronts flagged ``traveling``."""
        return tuple(f for f in self.fronts if f.traveling)

    @property
    def lifetimes(self) -> np.ndarray:
        """Lifetime of each front [s] (lower bounds for those alive at the start or end)."""
        return np.array([f.lifetime for f in self.fronts], dtype=np.float64)

    @property
    def speeds(self) -> np.ndarray:
        """Fitted speed of each front [m/s]."""
        return np.array([f.speed for f in self.fronts], dtype=np.float64)

    @property
    def front_speed(self) -> float:
        """Mean |speed| of the fronts, weighted by lifetime [m/s]; NaN if there is none."""
        if not self.fronts:
            return float("nan")
        weights = self.lifetimes
        speeds = np.abs(self.speeds)
        if weights.sum() <= 0:
            return float(np.mean(speeds))
        return float(np.average(speeds, weights=weights))

    @property
    def births(self) -> np.ndarray:
        """Birth times [s] of the fronts that appeared during the run (not in window 0)."""
        return np.array([f.birth for f in self.fronts if not f.alive_at_start])

    @property
    def deaths(self) -> np.ndarray:
        """Death times [s] of the fronts that vanished during the run (not in the last window)."""
        return np.array([f.death for f in self.fronts if not f.alive_at_end])

    def window_index(self, time: float) -> int:
        """Index of the window whose centre is nearest to ``time`` [s]."""
        if self.n_windows == 0:
            raise ValueError("the result has no windows.")
        return int(np.argmin(np.abs(self.window_time - float(time))))

    def regions(self, time: float) -> np.ndarray:
        """``region_labels(self, time)``."""
        return region_labels(self, time)

    def summary(self) -> str:
        """Text: coverage, mean count, fronts with lifetimes and speeds."""
        p = self.parameters
        head = (f"Kinks of the f_d/{self.period} = {self.drive_frequency / self.period:.4g} Hz"
                f" component: {self.n_windows} windows of {self.window_duration * 1e3:.1f} ms"
                f" every {self.hop * 1e3:.1f} ms, N_c = {self.n_compartments},"
                f" L_x = {self.width * 1e3:.4g} mm")
        noise = float(np.nanmedian(self.noise)) if self.noise.size else 0.0
        amplitude = float(np.nanmedian(self.amplitude)) if self.amplitude.size else 0.0
        lines = [head, f"  significant cells: {self.coverage:.1%} (min_snr = {p.get('min_snr')};"
                       f" median noise {noise * 1e3:.3g} mm, median f_d/{self.period} amplitude"
                       f" {amplitude * 1e3:.3g} mm)"]
        if not self.has_period:
            lines.append(f"  {self.message}")
            return "\n".join(lines)
        n_candidates = sum(len(c) for c in self.candidates)
        lines.append(f"  kinks found in single windows: {n_candidates}; persistent fronts"
                     f" (>= {p.get('min_windows')} windows): {self.n_fronts}")
        lines.append(f"  count per window: mean {self.mean_count:.3g}, max"
                     f" {int(self.count.max()) if self.count.size else 0}; windows with >= 1:"
                     f" {self.fraction_with_kinks:.1%}")
        if self.fronts:
            life = self.lifetimes
            lines.append(f"  lifetimes: mean {life.mean():.3g} s, max {life.max():.3g} s"
                         f" ({sum(f.alive_at_start or f.alive_at_end for f in self.fronts)}"
                         " censored by the run's ends)")
            lines.append(f"  front speed (lifetime-weighted mean |v|): {self.front_speed:.3g} m/s;"
                         f" traveling: {len(self.traveling_fronts)} of {self.n_fronts};"
                         f" births {self.births.size}, deaths {self.deaths.size}")
            lines.append("    #  charge  birth[s]  death[s]  life[s]  x0[mm]  x1[mm]"
                         "  v[mm/s]  excursion[mm]  traveling")
            for f in self.fronts:
                lines.append(f"  {f.index:3d}  {f.charge:+5d}  {f.birth:8.3f}  {f.death:8.3f}"
                             f"  {f.lifetime:7.3f}  {f.positions[0] * 1e3:6.1f}"
                             f"  {f.positions[-1] * 1e3:6.1f}  {f.speed * 1e3:7.1f}"
                             f"  {f.excursion * 1e3:13.1f}  {f.traveling}")
        lines.append(f"  {self.message}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------- lock-in


def _lock_in(heights, time, drive_frequency, period, window_frames, hop_frames, q):
    """Least-squares amplitudes per window and compartment.

    Returns window start indices (W,), c at f_d/n (W, N), c at the two noise bins (W, N, 2),
    and the fraction of missing frames per cell (W, N).
    """
    n_frames, n_comp = heights.shape
    missing = ~np.isfinite(heights)
    filled = heights
    if missing.any():
        filled = heights.copy()
        frames = np.arange(n_frames)
        for j in np.flatnonzero(missing.any(axis=0)):
            ok = ~missing[:, j]
            if ok.any():
                filled[~ok, j] = np.interp(frames[~ok], frames[ok], heights[ok, j])
            else:
                filled[:, j] = 0.0
    filled = filled - np.mean(filled, axis=0)
    starts = np.arange(0, n_frames - window_frames + 1, hop_frames)
    dt = (time[-1] - time[0]) / (n_frames - 1)
    tau = np.arange(window_frames) * dt
    bin_frequency = drive_frequency / (q * period)  # 1 / T_w
    bins = sorted({q * k for k in range(1, period + 1)} | {q - 1, q + 1})
    columns = [np.ones(window_frames), (tau - tau.mean()) / max(tau[-1], dt)]
    for b in bins:
        omega = _TWO_PI * b * bin_frequency
        columns += [np.cos(omega * tau), np.sin(omega * tau)]
    design = np.stack(columns, axis=1)
    pinv = np.linalg.pinv(design)  # (p, L)
    index = {b: 2 + 2 * i for i, b in enumerate(bins)}
    wanted = [q, q - 1, q + 1]
    rows = np.concatenate([[index[b], index[b] + 1] for b in wanted])
    proj = pinv[rows]  # (6, L)
    windows = sliding_window_view(filled, window_frames, axis=0)[starts]  # (W, N, L)
    coef = windows @ proj.T  # (W, N, 6)
    c = coef[..., 0::2] - 1j * coef[..., 1::2]  # A e^{i phi} in local time
    # Refer the phases to t = 0: phi = phi_local - omega t_start.
    t_start = time[starts]
    for k, b in enumerate(wanted):
        omega = _TWO_PI * b * bin_frequency
        c[..., k] *= np.exp(-1j * omega * t_start)[:, None]
    cum = np.concatenate([np.zeros((1, n_comp)), np.cumsum(missing, axis=0)])
    missing_fraction = (cum[starts + window_frames] - cum[starts]) / window_frames
    return starts, c[..., 0], c[..., 1:], missing_fraction


# ----------------------------------------------------------------------------- kinks per window


def _kinks_in_window(phase, valid, period, flat_tol, jump_tol, max_spread, max_bridge):
    """Kinks on one ring of compartments: (positions in compartment units, charges)."""
    n = phase.shape[0]
    idx = np.flatnonzero(valid)
    if idx.size < 2:
        return [], []
    step = _TWO_PI / period
    nxt = np.roll(idx, -1)
    gap = np.mod(nxt - idx, n)
    gap[gap == 0] = n
    delta = _wrap(phase[nxt] - phase[idx])
    linked = gap <= max_bridge + 1
    flat = np.abs(delta) <= flat_tol
    is_step = linked & ~flat
    n_links = idx.size
    if is_step.all():
        return [], []  # no continuous stretch anywhere: no regions to separate
    # Start the scan just after a link that is not a step, so no run wraps around the list.
    first = int(np.flatnonzero(~is_step)[0]) + 1
    order = (np.arange(n_links) + first) % n_links
    positions, charges = [], []
    run: list[int] = []

    def close(run):
        if not run:
            return
        total = float(np.sum(delta[run]))
        span = int(np.sum(gap[run]))
        m = int(round(total / step))
        if m == 0 or span > max_spread or abs(total - m * step) > jump_tol:
            return
        m = _canonical_charge(m, period)
        if m == 0:
            return  # a full 2 pi winding: the same collision cycle on both sides
        # |Delta|-weighted centre of the run's link midpoints, in compartments from idx[run[0]].
        offsets = np.cumsum(np.concatenate([[0], gap[run][:-1]])) + 0.5 * gap[run]
        weights = np.abs(delta[run])
        centre = idx[run[0]] + float(np.sum(offsets * weights) / np.sum(weights))
        positions.append(centre + 0.5)
        charges.append(m)

    for k in order:
        if is_step[k]:
            run.append(int(k))
        else:
            close(run)
            run = []
    close(run)
    positions = [float(np.mod(p, n)) for p in positions]
    return positions, charges


# ----------------------------------------------------------------------------- tracking


def _track(candidates, charges, window_time, width, max_jump, max_gap_windows):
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


def _front_of(index, track, window_time, width, n_windows, travel_distance):
    det_w = np.asarray(track["windows"])
    det_x = np.asarray(track["x"])
    unwrapped = det_x[0] + np.concatenate(
        [[0.0], np.cumsum(_periodic_diff(det_x[1:], det_x[:-1], width))])
    windows = np.arange(det_w[0], det_w[-1] + 1)
    full = np.interp(windows, det_w, unwrapped)
    detected = np.isin(windows, det_w)
    times = window_time[windows]
    t_det = window_time[det_w]
    if det_w.size >= 2:
        fit = np.polyfit(t_det, unwrapped, 1)
        speed = float(fit[0])
        if det_w.size >= 3:
            resid = unwrapped - np.polyval(fit, t_det)
            sxx = float(np.sum((t_det - t_det.mean()) ** 2))
            dof = det_w.size - 2
            speed_error = float(math.sqrt(np.sum(resid**2) / dof / sxx)) if sxx > 0 else math.nan
        else:
            speed_error = math.nan
    else:
        speed, speed_error = 0.0, math.nan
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


# ----------------------------------------------------------------------------- entry points


def _check_int(name, value, low, fix):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        _fail(name, value, "", f"it must be an integer >= {low}", fix)
    return int(value)


def _check_real(name, value, unit, rule, ok, fix):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(value) or not ok(value):
        _fail(name, value, unit, rule, fix)
    return float(value)


def detect_kinks(heights, time, drive_frequency: float = 70.0, width: float = 0.16,
                 period: int = 3, *, window_cycles: int | None = None,
                 hop_cycles: int | None = None, min_snr: float = DEFAULT_MIN_SNR,
                 min_coverage: float = DEFAULT_MIN_COVERAGE,
                 flat_tolerance: float = DEFAULT_FLAT_TOLERANCE,
                 jump_tolerance: float = DEFAULT_JUMP_TOLERANCE,
                 max_spread: int = DEFAULT_MAX_SPREAD, max_bridge: int = DEFAULT_MAX_BRIDGE,
                 min_windows: int = DEFAULT_MIN_WINDOWS,
                 max_gap_windows: int = DEFAULT_MAX_GAP_WINDOWS,
                 max_jump: float | None = None, travel_distance: float | None = None,
                 max_missing: float = 0.2) -> KinkResult:
    """Kinks of the f_d/``period`` phase between compartments, and the fronts they form.

    Parameters
    ----------
    heights : (F, N_c) array
        Compartment c.m. heights z_j(t) [m] (``compartment_com_height``; NaN = empty
        compartment, bridged by interpolation). Lab or container frame: f_d and its harmonics
        are fitted separately and do not matter.
    time : (F,) array
        Frame times [s], uniformly spaced. Phases are referred to t = 0.
    drive_frequency : float
        f_d [Hz].
    width : float
        L_x [m]; compartment j spans [j, j+1) L_x/N_c, periodic.
    period : int
        n >= 2: the component analysed is f_d/n (3: period tripling).
    window_cycles : int, optional
        Window length in drive cycles, a multiple q n of ``period`` with q >= 2 (default 2 n:
        the shortest length with noise bins between the harmonics of f_d/n).
    hop_cycles : int, optional
        Window spacing in drive cycles (default n: windows overlap by half).
    min_snr : float
        |c(f_d/n)| / sigma_w a cell needs for a phase [-] (default 3: Gaussian noise passes
        with probability e^-9 = 1.2e-4).
    min_coverage : float
        Fraction of significant cells for ``has_period`` [-] (default 0.25).
    flat_tolerance, jump_tolerance : float
        In units of 2 pi/n: |Delta| up to ``flat_tolerance`` is continuous (default 0.25, i.e.
        30 deg at n = 3); a run of steps is a kink when its sum is within ``jump_tolerance``
        (default 0.375, 45 deg at n = 3) of a non-zero multiple of 2 pi/n.
    max_spread : int
        Widest kink in compartment widths (default 3).
    max_bridge : int
        Insignificant compartments a phase difference may bridge (default 2: the
        compartments at a real front often mix both cycles and lose significance).
    min_windows : int
        Windows a kink must be found in to count as a front (default 5: at the default hop,
        0.17 s and three windows that share no frames).
    max_gap_windows : int
        Consecutive windows a front may be missed in (default 3).
    max_jump : float, optional
        Largest move of a front per hop [m] (default 3 compartment widths; 0.22 m/s at the
        defaults and f_d = 70 Hz, L_x = 0.16 m).
    travel_distance : float, optional
        Fitted drift |v| x lifetime that makes a front traveling [m] (default 2 compartment
        widths).
    max_missing : float
        A cell with more than this fraction of NaN frames gets no phase [-].

    Returns
    -------
    KinkResult

    Raises
    ------
    ConfigError
        Bad shapes, non-uniform time, a run shorter than one window, bad parameters. A run with
        no period-n component is not an error: ``has_period`` is False.
    """
    heights = np.asarray(heights, dtype=np.float64)
    time = np.asarray(time, dtype=np.float64)
    if heights.ndim != 2:
        _fail("heights", f"<array of shape {heights.shape}>", "", "it must be a 2D array"
              " (frames F, compartments N_c) of compartment c.m. heights [m]",
              "Use analysis.compartment_com_height(...) or detect_kinks_of(traj).")
    n_frames, n_comp = heights.shape
    if n_comp < 3:
        _fail("heights", f"<array of shape {heights.shape}>", "", f"it has {n_comp}"
              " compartments; a ring needs at least 3", "Use N_c = 50 compartments (the paper's).")
    if time.ndim != 1 or time.shape[0] != n_frames:
        _fail("time", f"<array of shape {time.shape}>", "", f"it must be 1D with one time per"
              f" frame of heights ({n_frames})", "Pass the frame times that match heights.")
    if n_frames < 2:
        _fail("time", f"<{n_frames} frame(s)>", "", "it needs at least 2 frames",
              "Give a longer run.")
    if not np.all(np.isfinite(time)):
        _fail("time", "<array with NaN/inf>", "", "every frame time must be finite",
              "Pass the recorded frame times.")
    steps = np.diff(time)
    dt = float(np.mean(steps))
    if not dt > 0 or np.max(np.abs(steps - dt)) > 1e-6 * dt:
        _fail("time", f"<spacing {steps.min():.6g}..{steps.max():.6g} s>", "",
              "it must be increasing and uniformly spaced (the lock-in assumes a fixed frame"
              " interval)", "Resample heights onto a uniform time grid first.")
    drive_frequency = _check_real("drive_frequency", drive_frequency, "Hz", "it must be a finite"
                                  " number > 0", lambda v: v > 0, "Use the config's frequency.")
    width = _check_real("width", width, "m", "it must be a finite number > 0", lambda v: v > 0,
                        "Use the container width L_x, e.g. 0.16.")
    period = _check_int("period", period, 2, "Use 3 for period tripling, 2 for period doubling"
                        " (period 1 has no subharmonic and no kinks).")
    if window_cycles is None:
        window_cycles = 2 * period
    window_cycles = _check_int("window_cycles", window_cycles, 1, f"Use {2 * period}.")
    if window_cycles % period or window_cycles // period < 2:
        _fail("window_cycles", window_cycles, "cycles", f"it must be a multiple q x {period}"
              f" of period = {period} with q >= 2 (noise bins lie between the harmonics of"
              " f_d/n only then)", f"Use {2 * period} or {3 * period}.")
    q = window_cycles // period
    if hop_cycles is None:
        hop_cycles = period
    hop_cycles = _check_real("hop_cycles", hop_cycles, "cycles", "it must be a number > 0",
                             lambda v: v > 0, f"Use {period}.")
    min_snr = _check_real("min_snr", min_snr, "", "it must be a number >= 0", lambda v: v >= 0,
                          f"Use {DEFAULT_MIN_SNR}.")
    min_coverage = _check_real("min_coverage", min_coverage, "", "it must be in [0, 1]",
                               lambda v: 0 <= v <= 1, f"Use {DEFAULT_MIN_COVERAGE}.")
    flat_tolerance = _check_real("flat_tolerance", flat_tolerance, "x 2 pi/n", "it must be in"
                                 " (0, 0.5)", lambda v: 0 < v < 0.5,
                                 f"Use {DEFAULT_FLAT_TOLERANCE}.")
    jump_tolerance = _check_real("jump_tolerance", jump_tolerance, "x 2 pi/n", "it must be in"
                                 " (0, 0.5]", lambda v: 0 < v <= 0.5,
                                 f"Use {DEFAULT_JUMP_TOLERANCE}.")
    max_spread = _check_int("max_spread", max_spread, 1, f"Use {DEFAULT_MAX_SPREAD}.")
    max_bridge = _check_int("max_bridge", max_bridge, 0, f"Use {DEFAULT_MAX_BRIDGE}.")
    min_windows = _check_int("min_windows", min_windows, 1, f"Use {DEFAULT_MIN_WINDOWS}.")
    max_gap_windows = _check_int("max_gap_windows", max_gap_windows, 0,
                                 f"Use {DEFAULT_MAX_GAP_WINDOWS}.")
    dx = width / n_comp
    if max_jump is None:
        max_jump = DEFAULT_MAX_JUMP_WIDTHS * dx
    max_jump = _check_real("max_jump", max_jump, "m", "it must be a number > 0",
                           lambda v: v > 0, "Use None (3 compartment widths).")
    if travel_distance is None:
        travel_distance = DEFAULT_TRAVEL_WIDTHS * dx
    travel_distance = _check_real("travel_distance", travel_distance, "m", "it must be a"
                                  " number >= 0", lambda v: v >= 0,
                                  "Use None (2 compartment widths).")
    max_missing = _check_real("max_missing", max_missing, "", "it must be in [0, 1]",
                              lambda v: 0 <= v <= 1, "Use 0.2.")
    frames_per_cycle = 1.0 / (drive_frequency * dt)
    window_frames = int(round(window_cycles * frames_per_cycle))
    hop_frames = max(1, int(round(hop_cycles * frames_per_cycle)))
    if period * q * 2 >= window_frames:
        _fail("time", f"<{frames_per_cycle:.3g} frames per cycle>", "", "the sampling is too"
              " coarse to resolve f_d within a window (Nyquist)", "Record more frames per cycle.")
    if n_frames < window_frames:
        _fail("heights", f"<{n_frames} frames = {n_frames * dt:.4g} s>", "", f"one window needs"
              f" {window_frames} frames ({window_cycles} cycles ="
              f" {window_cycles / drive_frequency:.4g} s)",
              "Give a longer run, or a smaller window_cycles (a multiple of period, at least"
              " 2 x period).")

    starts, c, c_noise, missing_fraction = _lock_in(heights, time, drive_frequency, period,
                                                     window_frames, hop_frames, q)
    window_time = time[starts] + 0.5 * (window_frames - 1) * dt
    amplitude = np.abs(c)
    noise_power = np.median(np.abs(c_noise) ** 2, axis=(1, 2)) / math.log(2.0)
    noise = np.sqrt(noise_power)
    tiny = 1e-12 * max(float(np.max(amplitude)) if amplitude.size else 0.0, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        snr = amplitude / np.maximum(noise, tiny)[:, None]
    significant = (snr >= min_snr) & (missing_fraction <= max_missing) & (amplitude > 0)
    phase = np.where(significant, np.angle(c), np.nan)
    phase = np.where(np.isnan(phase), np.nan, _wrap(phase))
    coverage = float(np.mean(significant)) if significant.size else 0.0
    has_period = coverage >= min_coverage and coverage > 0

    parameters = dict(period=period, window_cycles=window_cycles, hop_cycles=hop_cycles,
                      window_frames=window_frames, hop_frames=hop_frames, min_snr=min_snr,
                      min_coverage=min_coverage, flat_tolerance=flat_tolerance,
                      jump_tolerance=jump_tolerance, max_spread=max_spread,
                      max_bridge=max_bridge, min_windows=min_windows,
                      max_gap_windows=max_gap_windows, max_jump=max_jump,
                      travel_distance=travel_distance, max_missing=max_missing,
                      noise="median |c|^2 / ln 2 over bins f_d/n +- 1/T_w, per window",
                      phase="z_j ~ |c| cos(2 pi f_d t / n + phi), t from time = 0")
    n_windows = starts.shape[0]
    candidates = [np.zeros(0) for _ in range(n_windows)]
    candidate_charges = [np.zeros(0, dtype=np.int64) for _ in range(n_windows)]
    fronts: list[Front] = []
    if has_period:
        step = _TWO_PI / period
        for w in range(n_windows):
            pos, qs = _kinks_in_window(phase[w], significant[w], period, flat_tolerance * step,
                                       jump_tolerance * step, max_spread, max_bridge)
            candidates[w] = np.asarray(pos, dtype=np.float64) * dx
            candidate_charges[w] = np.asarray(qs, dtype=np.int64)
        tracks = _track(candidates, candidate_charges, window_time, width, max_jump,
                        max_gap_windows)
        tracks = [t for t in tracks if len(t["windows"]) >= min_windows]
        tracks.sort(key=lambda t: (t["windows"][0], t["x"][0]))
        fronts = [_front_of(i, t, window_time, width, n_windows, travel_distance)
                  for i, t in enumerate(tracks)]
    count = np.zeros(n_windows, dtype=np.int64)
    per_window: list[list[float]] = [[] for _ in range(n_windows)]
    for f in fronts:
        for w, x in zip(f.windows, f.positions):
            count[w] += 1
            per_window[w].append(float(x))
    positions = [np.sort(np.asarray(p, dtype=np.float64)) for p in per_window]
    if not has_period:
        message = (f"no period-{period} component: the f_d/{period} amplitude is significant"
                   f" (snr >= {min_snr:g}) in {coverage:.1%} of the cells, below min_coverage ="
                   f" {min_coverage:g}; no kinks are reported.")
    elif fronts:
        message = (f"period {period}: {len(fronts)} persistent fronts,"
                   f" {sum(f.traveling for f in fronts)} traveling.")
    else:
        message = f"period {period}, but no persistent kinks (a coherent layer)."
    return KinkResult(period=period, drive_frequency=drive_frequency, width=width,
                      n_compartments=n_comp, window_time=window_time,
                      window_duration=window_frames * dt, hop=hop_frames * dt, phase=phase,
                      amplitude=amplitude, snr=snr, noise=noise, significant=significant,
                      coverage=coverage, has_period=bool(has_period), message=message,
                      candidates=candidates, candidate_charges=candidate_charges,
                      fronts=tuple(fronts), count=count, positions=positions,
                      parameters=parameters)


def detect_kinks_of(traj, period: int = 3, *, transient: float = 0.0, frame: str = "lab",
                    n_compartments: int = 50, **options) -> KinkResult:
    """``detect_kinks`` of a ``Trajectory``: its compartment c.m. heights, f_d and L_x.

    ``transient`` [s] skips the start of the run (default 0: keep everything, so the birth of
    the fronts is seen; ``analysis.default_transient(f)`` is the steady-state choice).
    ``frame`` and ``n_compartments`` go to ``compartment_com_height_of``; other keywords go to
    ``detect_kinks``.
    """
    start = steady_state_start(traj.time, transient)
    heights = compartment_com_height_of(traj, n_compartments=n_compartments, frame=frame)
    return detect_kinks(heights[start:], traj.time[start:], traj.config.frequency,
                        traj.config.width, period, **options)


def region_labels(result: KinkResult, time: float) -> np.ndarray:
    """Collision cycle of each compartment at ``time`` [s], relative to the majority.

    Label k in 0..n-1 means the compartment's f_d/n phase lags the majority's by k 2 pi/n, i.e.
    it collides k drive cycles later (modulo n); -1 marks a compartment with no significant
    phase. Uses the window nearest to ``time``. In the paper's Fig. 1 the majority is region I
    (label 0) and region II has label 1 or 2.
    """
    w = result.window_index(time)
    phi = result.phase[w]
    n = result.period
    labels = np.full(phi.shape, -1, dtype=np.int64)
    ok = np.isfinite(phi)
    if not ok.any():
        return labels
    # The n-fold circular mean puts every region on one reference level.
    ref = np.angle(np.mean(np.exp(1j * n * phi[ok]))) / n
    level = np.mod(np.round(-(phi[ok] - ref) / (_TWO_PI / n)), n).astype(np.int64)
    majority = int(np.argmax(np.bincount(level, minlength=n)))
    labels[ok] = np.mod(level - majority, n)
    return labels
