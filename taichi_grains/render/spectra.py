"""Power spectra of the c.m. height for several runs (paper, Fig. 2).

log P against f, one curve per run (typically one per Gamma), with dotted lines at f_d and f_d/n,
and an inset with a close view of one spectrum near f_d/n and its Gaussian fit
(``analysis.fit_gaussian_peak``), as in Fig. 2(a).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from ..analysis.centre_of_mass import com_height_of
from ..analysis.spectra import GaussianPeak, fit_gaussian_peak, power_spectrum
from ..analysis.steady import steady_state_start
from .metadata import new_figure, save_figure


def render_spectra(spectra: Sequence[tuple[np.ndarray, np.ndarray]], path: str | os.PathLike,
                   drive_frequency: float, labels: Sequence[str] | None = None, *,
                   inset_index: int | None = 0, inset_n: int = 3,
                   inset_fit: GaussianPeak | None = None, half_window: float = 1.5,
                   f_max: float | None = None, p_min: float = 1e-8, sources=None,
                   title: str | None = None, figsize: tuple[float, float] = (7.0, 4.5),
                   dpi: float = 150) -> str:
    """Plot normalised power spectra P(f) on a log scale; returns ``path``.

    Parameters
    ----------
    spectra : sequence of (freqs [Hz], P [-]) pairs
        E.g. from ``analysis.power_spectrum``.
    drive_frequency : float
        f_d [Hz], marked with f_d/n for n = 2..``inset_n``.
    labels : sequence of str, optional
        Legend entries, e.g. "Γ = 28".
    inset_index : int or None
        Which spectrum the inset zooms into near f_d/``inset_n``; None: no inset.
    inset_fit : GaussianPeak, optional
        The fit to show; by default ``fit_gaussian_peak`` around f_d/inset_n ± half_window [Hz].
    f_max : float, optional
        Upper frequency limit [Hz] (default 1.5 f_d).
    p_min : float
        Lower limit of the P axis [-].
    sources : Trajectories or SimulationConfigs, optional
        Recorded as provenance (one per spectrum).
    """
    spectra = list(spectra)
    if not spectra:
        raise ValueError("spectra is empty: give at least one (freqs, P) pair.")
    if labels is None:
        labels = [f"run {k}" for k in range(len(spectra))]
    labels = list(labels)
    if len(labels) != len(spectra):
        raise ValueError(f"{len(labels)} labels for {len(spectra)} spectra.")
    f_max = 1.5 * drive_frequency if f_max is None else f_max
    fig = new_figure(figsize=figsize, dpi=dpi)
    ax = fig.add_subplot()
    for (freqs, power), label in zip(spectra, labels, strict=True):
        keep = (freqs > 0) & (freqs <= f_max)
        ax.semilogy(freqs[keep], np.maximum(power[keep], p_min), lw=0.8, label=label)
    for n in range(1, max(inset_n, 2) + 1):
        ax.axvline(drive_frequency / n, color="0.6", lw=0.6, ls=":", zorder=0)
    ax.set_xlim(0, f_max)
    ax.set_ylim(p_min, 2.0)
    ax.set_xlabel(r"$f$ [Hz]")
    ax.set_ylabel(r"$P / P_{\max}$ [-]")
    ax.legend(loc="lower right", fontsize="small")
    ax.set_title(title or f"Power spectrum of the c.m. height, f_d = {drive_frequency:g} Hz",
                 fontsize="medium")
    extra = {"kind": "power_spectra", "drive_frequency": drive_frequency, "labels": labels}
    if inset_index is not None:
        freqs, power = spectra[inset_index]
        centre = drive_frequency / inset_n
        fit = inset_fit or fit_gaussian_peak(freqs, power, centre, half_window)
        # Between f_d/2 and f_d, clear of the f_d marker on the right.
        inset = ax.inset_axes([0.3, 0.55, 0.36, 0.38])
        df = freqs[1] - freqs[0] if freqs.shape[0] > 1 else half_window
        view = max(half_window, 3 * df)  # show a few bins even for a coarse spectrum
        near = (freqs >= centre - view) & (freqs <= centre + view)
        inset.plot(freqs[near], power[near], "o", ms=2.5, color=f"C{inset_index % 10}")
        inset.set_xlim(centre - view, centre + view)
        if fit.success:
            fine = np.linspace(centre - view, centre + view, 400)
            inset.plot(fine, fit(fine), "k-", lw=0.9)
            inset.set_title(f"$f_d/{inset_n}$: centre {fit.centre:.2f} Hz,"
                            f" σ = {fit.sigma:.3f} Hz", fontsize="x-small")
        else:
            inset.set_title(f"$f_d/{inset_n}$: no fit ({fit.message})", fontsize="x-small")
        inset.set_xlabel("f [Hz]", fontsize="x-small")
        inset.set_ylabel("P [-]", fontsize="x-small")
        inset.tick_params(labelsize="x-small")
        extra["inset"] = {"index": inset_index, "n": inset_n, "centre": fit.centre,
                          "sigma": fit.sigma, "height": fit.height, "baseline": fit.baseline,
                          "success": fit.success}
    return save_figure(fig, path, sources, labels=labels if sources is not None else None,
                       extra=extra)


def render_spectra_of(trajectories: Sequence, path: str | os.PathLike,
                      labels: Sequence[str] | None = None, transient: float | None = None,
                      frame: str = "lab", **options) -> str:
    """``render_spectra`` of the steady-state c.m. height of Trajectories (same f_d).

    ``transient`` [s] is skipped (None: max(0.5 s, 35 cycles)); labels default to "Γ = ...".
    """
    trajectories = list(trajectories)
    spectra = []
    for traj in trajectories:
        c = traj.config
        start = steady_state_start(traj.time, transient, c.frequency)
        spectra.append(power_spectrum(com_height_of(traj, frame), c.frames_per_cycle * c.frequency,
                                      transient_frames=start))
    if labels is None:
        labels = [f"Γ = {t.config.gamma:g}" for t in trajectories]
    c = trajectories[0].config
    options.setdefault("title", f"c.m. height spectrum: N = {c.n_particles},"
                                f" f = {c.frequency:g} Hz, {c.restitution.describe()}")
    return render_spectra(spectra, path, trajectories[0].config.frequency, labels,
                          sources=trajectories, **options)
