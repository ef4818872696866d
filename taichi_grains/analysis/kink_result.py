"""What the kink detector reports (docs/kinks.md): ``Front`` and ``KinkResult``.

A **front** is a kink (a jump of the f_d/n phase by about 2 pi/n between neighbouring
compartments) tracked over several analysis windows; ``KinkResult`` holds the phase map of a run,
the kinks found in each window and the fronts, and derives from them the count per window,
positions, births, deaths, lifetimes [s] and speeds [m/s]. Both are built by ``detect_kinks``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .kink_regions import region_labels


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
        ``|speed|`` x lifetime >= travel_distance and ``|speed|`` > 2 speed_error.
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
        ``|c(f_d/n)|``, amplitude of that component [m].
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
        """Mean ``|speed|`` of the fronts, weighted by lifetime [m/s]; NaN if there is none."""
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
