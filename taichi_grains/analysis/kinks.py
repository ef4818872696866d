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
   component is ``|c|`` cos(2 pi f_d t/n + phi), phi = arg c.
2. **Significance.** The noise level of a window, sigma_w, is the median of ``|c|^2`` over both
   noise bins of all its compartments divided by ln 2 (the mean of an exponential, i.e. of
   Gaussian noise), square-rooted. A cell (window, compartment) has a phase only if
   ``|c(f_d/n)|`` >= ``min_snr`` sigma_w; otherwise its phase is NaN and it carries no kink. If
   fewer than ``min_coverage`` of all cells pass, the run has **no period-n component**
   (``has_period`` False): no kinks are reported, and ``summary`` says so. This is a flagged
   result, not an error, so sweeps over non-period-n states keep going.
3. **Kinks per window.** Between consecutive significant compartments around the ring (at most
   ``max_bridge`` insignificant ones between them) the wrapped phase difference Delta is taken.
   ``|Delta|`` <= ``flat_tolerance`` (2 pi/n) is continuous; runs of consecutive larger steps
   spanning at most ``max_spread`` compartment widths are summed, and a run whose sum S lies
   within ``jump_tolerance`` (2 pi/n) of m 2 pi/n, m != 0, is one kink of charge m at the
   ``|Delta|``-weighted centre of the run. A jump spread over two or three compartments is one
   kink; a one-compartment outlier (+Delta then -Delta) sums to 0 and is none.
4. **Fronts.** Kinks are linked from window to window by greedy nearest-neighbour matching in
   periodic x (same charge, at most ``max_jump`` per hop, missing windows bridged up to
   ``max_gap_windows``). A track detected in at least ``min_windows`` windows is a front; the
   others are discarded. Its speed is the slope of a linear fit of its unwrapped position
   against time; it is **traveling** when the fitted drift over its lifetime, ``|v| T``, reaches
   ``travel_distance`` (default two compartment widths, twice the position resolution) and
   ``|v|`` exceeds twice its standard error.

``count``, ``positions``, births, deaths, lifetimes and speeds then follow from the fronts.
Sum of the charges: around the periodic ring the phase differences add up to a multiple of
2 pi, so the charges of a window's kinks add up to a multiple of n (two kinks +1 and -1, or
three of +1 at n = 3).

The steps live in ``kink_parameters`` (inputs and defaults), ``kink_phase`` (1, 2),
``kink_candidates`` (3), ``kink_tracking`` (4), ``kink_result`` and ``kink_regions``; this module
is the entry point. NumPy/SciPy only (no Taichi). 17 500 frames x 50 compartments take well under
a second.
"""

from __future__ import annotations

from .compartments import compartment_com_height_of
from .kink_candidates import empty_candidates, find_candidates
from .kink_parameters import (
    DEFAULT_FLAT_TOLERANCE,
    DEFAULT_JUMP_TOLERANCE,
    DEFAULT_MAX_BRIDGE,
    DEFAULT_MAX_GAP_WINDOWS,
    DEFAULT_MAX_JUMP_WIDTHS,
    DEFAULT_MAX_MISSING,
    DEFAULT_MAX_SPREAD,
    DEFAULT_MIN_COVERAGE,
    DEFAULT_MIN_SNR,
    DEFAULT_MIN_WINDOWS,
    DEFAULT_TRAVEL_WIDTHS,
    KinkOptions,
    check_drive,
    check_series,
    resolve_options,
)
from .kink_phase import PhaseMap, measure_phases
from .kink_regions import region_labels
from .kink_result import Front, KinkResult
from .kink_tracking import fronts_per_window, persistent_fronts
from .steady import steady_state_start

__all__ = [
    "DEFAULT_FLAT_TOLERANCE",
    "DEFAULT_JUMP_TOLERANCE",
    "DEFAULT_MAX_BRIDGE",
    "DEFAULT_MAX_GAP_WINDOWS",
    "DEFAULT_MAX_JUMP_WIDTHS",
    "DEFAULT_MAX_MISSING",
    "DEFAULT_MAX_SPREAD",
    "DEFAULT_MIN_COVERAGE",
    "DEFAULT_MIN_SNR",
    "DEFAULT_MIN_WINDOWS",
    "DEFAULT_TRAVEL_WIDTHS",
    "Front",
    "KinkResult",
    "detect_kinks",
    "detect_kinks_of",
    "region_labels",
]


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
                 max_missing: float = DEFAULT_MAX_MISSING) -> KinkResult:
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
        ``|c(f_d/n)|`` / sigma_w a cell needs for a phase [-] (default 3: Gaussian noise passes
        with probability e^-9 = 1.2e-4).
    min_coverage : float
        Fraction of significant cells for ``has_period`` [-] (default 0.25).
    flat_tolerance, jump_tolerance : float
        In units of 2 pi/n: ``|Delta|`` up to ``flat_tolerance`` is continuous (default 0.25, i.e.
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
        Fitted drift ``|v|`` x lifetime that makes a front traveling [m] (default 2 compartment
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
    heights, time, dt = check_series(heights, time)
    drive_frequency, width = check_drive(drive_frequency, width)
    n_frames, n_comp = heights.shape
    options = resolve_options(
        period, window_cycles=window_cycles, hop_cycles=hop_cycles, min_snr=min_snr,
        min_coverage=min_coverage, flat_tolerance=flat_tolerance, jump_tolerance=jump_tolerance,
        max_spread=max_spread, max_bridge=max_bridge, min_windows=min_windows,
        max_gap_windows=max_gap_windows, max_jump=max_jump, travel_distance=travel_distance,
        max_missing=max_missing, n_frames=n_frames, n_compartments=n_comp, dt=dt,
        drive_frequency=drive_frequency, width=width)
    phases = measure_phases(heights, time, dt, drive_frequency, options)
    n_windows = phases.window_time.shape[0]
    if phases.has_period:
        candidates, candidate_charges = find_candidates(phases.phase, phases.significant,
                                                        width / n_comp, options)
        fronts = persistent_fronts(candidates, candidate_charges, phases.window_time, width,
                                   options)
    else:  # no period-n component: a flagged result, with no kinks
        candidates, candidate_charges = empty_candidates(n_windows)
        fronts = []
    count, positions = fronts_per_window(fronts, n_windows)
    return KinkResult(period=options.period, drive_frequency=drive_frequency, width=width,
                      n_compartments=n_comp, window_time=phases.window_time,
                      window_duration=options.window_frames * dt, hop=options.hop_frames * dt,
                      phase=phases.phase, amplitude=phases.amplitude, snr=phases.snr,
                      noise=phases.noise, significant=phases.significant,
                      coverage=phases.coverage, has_period=phases.has_period,
                      message=_outcome(phases, options, fronts),
                      candidates=candidates, candidate_charges=candidate_charges,
                      fronts=tuple(fronts), count=count, positions=positions,
                      parameters=options.as_dict())


def _outcome(phases: PhaseMap, options: KinkOptions, fronts) -> str:
    """The one-line ``KinkResult.message``."""
    period = options.period
    if not phases.has_period:
        return (f"no period-{period} component: the f_d/{period} amplitude is significant"
                f" (snr >= {options.min_snr:g}) in {phases.coverage:.1%} of the cells, below"
                f" min_coverage = {options.min_coverage:g}; no kinks are reported.")
    if fronts:
        return (f"period {period}: {len(fronts)} persistent fronts,"
                f" {sum(f.traveling for f in fronts)} traveling.")
    return f"period {period}, but no persistent kinks (a coherent layer)."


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

