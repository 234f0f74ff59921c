"""Figures of the analysis, drawn from its results (nothing is computed here but the spectra they plot).

* :func:`plot_comfort_psd`: each controller's body-acceleration transmissibility squared times the
  track's elevation PSD, against the UTACV limit, in g²/Hz, with the bands where each exceeds it;
* :func:`plot_transmissibility`: gain against frequency, the stepped sine (markers) over the linear
  model (lines);
* :func:`plot_robustness`: Wk r.m.s. against each parameter's error.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from hyperloop_env.analysis.frequency import OUTPUT_UNITS, FrequencyAnalysis
from hyperloop_env.analysis.robustness import PARAMETERS, summary
from hyperloop_env.metrics import criteria
from hyperloop_env.model import track as trk
from hyperloop_env.utils.plotting import pyplot

__all__ = ["track_elevation_psd", "comfort_psd", "plot_comfort_psd", "plot_transmissibility", "plot_robustness",
           "G_M_S2"]

G_M_S2 = 9.81
_ROUGH = inspect.signature(trk.roughness).parameters


def track_elevation_psd(f_hz, speed_m_s: float, roughness_A_m: float, form: str = "eq17",
                        band: bool = True) -> np.ndarray:
    """One-sided temporal PSD [m²/Hz] of the guideway elevation at ``speed_m_s``: ``G(f) = 2π Φ(2πf/V)/V``.

    Φ is :func:`hyperloop_env.model.track.roughness_psd`; ``band``: zero outside the wavelengths the env's
    roughness keeps (:func:`~hyperloop_env.model.track.roughness`' defaults, 1-300 m: 0.5-150 Hz at 150 m/s).
    """
    f = np.asarray(f_hz, dtype=float)
    G = 2 * np.pi * trk.roughness_psd(2 * np.pi * f / speed_m_s, roughness_A_m, speed_m_s, form) / speed_m_s
    if band:
        lo = speed_m_s / _ROUGH["max_wavelength_m"].default
        hi = speed_m_s / _ROUGH["min_wavelength_m"].default
        G = np.where((f >= lo) & (f <= hi), G, 0.0)
    return G


def comfort_psd(analysis: FrequencyAnalysis, name: str, output: str = "body_acc_heave") -> tuple[np.ndarray, np.ndarray]:
    """(f, |H(f)|² G(f)/g²) [Hz, g²/Hz] of controller ``name``'s stepped-sine transmissibility of ``output``."""
    c = next(c for c in analysis.controllers if c.name == name)
    j = c.sweep.outputs.index(output)
    f = c.sweep.frequencies_hz
    G = track_elevation_psd(f, analysis.speed_m_s, analysis.roughness_A_m, analysis.roughness_form)
    return f, np.abs(c.sweep.response[:, j]) ** 2 * G / G_M_S2**2


def _colors(names):
    cmap = pyplot().get_cmap("tab10")
    return {n: cmap(i % 10) for i, n in enumerate(names)}


def plot_comfort_psd(analysis: FrequencyAnalysis, path, names=None, curve: criteria.ComfortCurve | None = None,
                     title: str | None = None):
    """Heave body-acceleration PSD each controller's transmissibility gives on the env's roughness, against UTACV."""
    plt = pyplot()
    names = list(names or [c.name for c in analysis.controllers])
    curve = curve or criteria.utacv_curve(0.1, 100.0)
    colors = _colors(names)
    fig, (ax, strip) = plt.subplots(2, 1, figsize=(7.5, 5.6), sharex=True,
                                    gridspec_kw={"height_ratios": [4, max(1, len(names)) * 0.35]})
    exceed = {}
    for n in names:
        f, P = comfort_psd(analysis, n)
        ok = P > 0
        ax.loglog(f[ok], P[ok], "o-", ms=3, lw=1.4, color=colors[n], label=n)
        exceed[n] = (f, P > curve.limit(f))
    fc = np.geomspace(0.1, 50.0, 300)
    ax.loglog(fc, curve.limit(fc), "k--", lw=1.5, label=curve.name)
    ax.set_ylabel("body acc. PSD [g²/Hz]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(title or (f"|T(f)|² × track PSD (A = {analysis.roughness_A_m:g} m, {analysis.roughness_form}, "
                           f"V = {analysis.speed_m_s:g} m/s) vs UTACV"), fontsize=9)
    for k, n in enumerate(names):
        f, bad = exceed[n]
        # the bands above the limit: between the midpoints (in log f) around each sample that exceeds it
        edges = np.sqrt(f[:-1] * f[1:])
        lo = np.concatenate([[f[0]], edges])
        hi = np.concatenate([edges, [f[-1]]])
        for a, b, x in zip(lo, hi, bad):
            if x:
                strip.fill_between([a, b], k - 0.35, k + 0.35, color=colors[n], lw=0)
    strip.set_yticks(range(len(names)))
    strip.set_yticklabels(names, fontsize=7)
    strip.set_ylim(-0.6, len(names) - 0.4)
    strip.invert_yaxis()
    strip.set_xscale("log")
    strip.set_xlabel("frequency [Hz]")
    strip.set_title("above the limit", fontsize=8)
    strip.grid(True, axis="x", which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_transmissibility(analysis: FrequencyAnalysis, path, names=None,
                          outputs=("body_acc_heave", "body_acc_pitch", "travel_front", "air_gap_front",
                                   "actuator_force_front")):
    """Gain of each output: the stepped sine (markers, the real track) and the linear model (lines)."""
    plt = pyplot()
    names = list(names or [c.name for c in analysis.controllers])
    colors = _colors(names)
    n = len(outputs)
    ncols = 2 if n > 1 else 1
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 3.0 * nrows), squeeze=False)
    for k, o in enumerate(outputs):
        ax = axes.flat[k]
        for c in analysis.controllers:
            if c.name not in names:
                continue
            j = c.sweep.outputs.index(o)
            f = c.sweep.frequencies_hz
            g = np.abs(c.sweep.response[:, j])
            ok = np.isfinite(g) & (g > 0)
            ax.loglog(f[ok], g[ok], "o", ms=3.5, color=colors[c.name], label=f"{c.name} (stepped sine)")
            if c.linear is not None:
                gl = np.abs(c.linear["track"][:, j])
                okl = gl > 0
                ax.loglog(f[okl], gl[okl], "-", lw=1.2, color=colors[c.name], label=f"{c.name} (linear)")
        ax.set_title(f"{o} [{OUTPUT_UNITS[o]}]", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xlabel("frequency [Hz]")
    for k in range(n, nrows * ncols):
        axes.flat[k].set_visible(False)
    axes.flat[0].legend(fontsize=6, loc="best")
    fig.suptitle(f"transmissibility from the guideway elevation (A = {analysis.plan.amplitude_m:g} m sine; "
                 "the rear corner L/V after the front)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_robustness(rows, path, title: str | None = None, reference: str = "passive"):
    """Wk r.m.s. against the error of each parameter, a column per parameter, a line per controller.

    With ``reference`` among the rows, a second row of panels divides each controller's mean by the
    reference's on the same perturbed plant: what is left of the controller's gain over it, apart from
    what the plant's change does to every controller.
    """
    plt = pyplot()
    s = summary(rows)
    order = list(dict.fromkeys(r.controller for r in rows))
    names = [n for n in order if any(k[0] == n for k in s)]
    pars = [p for p in PARAMETERS if any(k[1] == p for k in s)]
    colors = _colors(names)
    ratio = reference in names and len(names) > 1
    nrows = 2 if ratio else 1
    fig, axes = plt.subplots(nrows, len(pars), figsize=(3.3 * len(pars), 3.0 * nrows), squeeze=False,
                             sharey="row", sharex=True)
    for k, p in enumerate(pars):
        ax = axes[0, k]
        ref = s.get((reference, p))
        for n in names:
            if (n, p) not in s:
                continue
            e, mean, lo, hi, term = s[(n, p)]
            ax.plot(e, mean, "o-", color=colors[n], label=n, ms=3.5)
            ax.fill_between(e, lo, hi, color=colors[n], alpha=0.15, lw=0)
            bad = term > 0
            if bad.any():
                ax.plot(e[bad], mean[bad], "x", color="k", ms=7)
            if ratio and n != reference and ref is not None and np.array_equal(ref[0], e):
                axes[1, k].plot(e, mean / ref[1], "o-", color=colors[n], ms=3.5)
        ax.set_title(p, fontsize=9)
        ax.grid(True, alpha=0.3)
        axes[-1, k].set_xlabel("parameter error [%]")
        if ratio:
            axes[1, k].grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("Wk r.m.s. body acc. [m/s²]")
    if ratio:
        axes[1, 0].set_ylabel(f"÷ {reference} on the same plant")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title or "Wk r.m.s. on held-out seeds against the plant's error (controllers designed for the "
                 "nominal; band: seed range; x: an episode ended early)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
