"""Analysis of recorded trajectories: NumPy/SciPy only, no Taichi.

The paper's observables (Yue, Yan & Huang, sections 3-4; docs/model.md#observables):

* ``com_height``: c.m. height z_cm(t) [m];
* ``power_spectrum`` / ``fit_gaussian_peak``: normalised spectrum P(f) and Gaussian peak fits;
* ``classify_period``: the period-n criterion, sigma(f_d/n) < 2 sigma(f_d) and
  ``|centre - f_d/n| <= 1 Hz``;
* ``compartment_com_height``: local c.m. heights in N_c = 50 strips (Figs. 1, 5);
* ``granular_temperature`` / ``rescaled_temperature``: T_j and T~ = T_bar / v0^2 (Fig. 6);
* ``steady_state_slice``: skip the transient, max(0.5 s, 35 cycles) by default;
* ``detect_kinks`` / ``detect_kinks_of``: kinks of the f_d/n phase between compartments and the
  kink wave fronts they form (count, positions, lifetimes, speeds; docs/kinks.md), with
  ``region_labels`` for the collision cycle of each compartment (regions I, II of Fig. 1);
* ``column_com_height`` / ``kinks_by_strip`` / ``phase_map``: wide 3D layers, the c.m. height
  over the floor (x, y), the kink detector along x in every strip of fixed y, and the phase map
  phi(x, y) where kink lines show.
"""

from .centre_of_mass import com_height, com_height_of
from .compartments import (
    N_COMPARTMENTS,
    compartment_centres,
    compartment_com_height,
    compartment_com_height_of,
    compartment_counts,
    compartment_index,
    granular_temperature,
    mean_temperature,
    rescaled_temperature,
    rescaled_temperature_of,
)
from .kinks import Front, KinkResult, detect_kinks, detect_kinks_of, region_labels
from .layer_map import column_com_height, kink_line_summary, kinks_by_strip, phase_map
from .periodicity import (
    PeakTest,
    PeriodResult,
    classify_period,
    classify_signal,
    classify_trajectory,
    local_noise,
)
from .spectra import GaussianPeak, fit_gaussian_peak, gaussian, power_spectrum
from .steady import default_transient, steady_state_of, steady_state_slice, steady_state_start

__all__ = [
    "N_COMPARTMENTS",
    "Front",
    "GaussianPeak",
    "KinkResult",
    "PeakTest",
    "PeriodResult",
    "classify_period",
    "classify_signal",
    "classify_trajectory",
    "column_com_height",
    "com_height",
    "com_height_of",
    "compartment_centres",
    "compartment_com_height",
    "compartment_com_height_of",
    "compartment_counts",
    "compartment_index",
    "default_transient",
    "detect_kinks",
    "kink_line_summary",
    "kinks_by_strip",
    "phase_map",
    "detect_kinks_of",
    "fit_gaussian_peak",
    "gaussian",
    "granular_temperature",
    "local_noise",
    "mean_temperature",
    "power_spectrum",
    "rescaled_temperature",
    "region_labels",
    "rescaled_temperature_of",
    "steady_state_of",
    "steady_state_slice",
    "steady_state_start",
]
