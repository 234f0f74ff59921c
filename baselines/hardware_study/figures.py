"""The hardware study's figures, drawn from points.csv's rows and the units' mean PSDs (nothing computed here)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hyperloop_env.metrics import criteria
from hyperloop_env.utils.plotting import pyplot

from .answer import compliant_or_best
from .grid import NOMINAL

__all__ = ["write_figures", "pareto_front"]

_COLORS = {"passive": "0.5", "passive_best": "0.2", "lqg": "C0", "preview_lqr": "C1", "mpc": "C2",
           "clairvoyant": "C3", "clairvoyant_bound": "C4"}


def pareto_front(power, wk):
    """Indices of the points no other point beats in both power and Wk, in order of power."""
    order = np.argsort(power, kind="stable")
    out, best = [], math.inf
    for i in order:
        if wk[i] < best:
            out.append(int(i))
            best = wk[i]
    return out


def _finite(x):
    return np.asarray([v if v is not None else math.nan for v in x], dtype=float)


def write_figures(d: Path, rows: list[dict], results: list[dict]) -> list[str]:
    """Write the three figures into ``d``; returns their file names."""
    plt = pyplot()
    d.mkdir(parents=True, exist_ok=True)
    names = []
    ctrls = [c for c in _COLORS if any(r["controller"] == c for r in rows)]

    # 1. comfort against power, a Pareto front per controller (the 150 m/s points)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for c in ctrls:
        rs = [r for r in rows if r["controller"] == c and r["speed_m_s"] == NOMINAL.speed_m_s]
        P = _finite([r["mean_actuator_abs_power_W"] for r in rs])
        W = _finite([r["wk_rms_m_s2"] for r in rs])
        ok = np.isfinite(P) & np.isfinite(W)
        if not ok.any():
            continue
        P, W = P[ok], W[ok]
        P = np.maximum(P, 1.0)  # the passive rows (0 W) on the log axis
        ax.scatter(P, W, s=14, color=_COLORS[c], alpha=0.6)
        f = pareto_front(P, W)
        ax.plot(P[f], W[f], "-", color=_COLORS[c], label=c)
    ax.axhline(0.315, color="k", ls="--", lw=0.8)
    ax.text(1.05, 0.315, "ISO 2631 'not uncomfortable'", fontsize=7, va="bottom")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("mean actuator power |F_a v|, pod [W] (passive drawn at 1 W)")
    ax.set_ylabel("Wk r.m.s. body acceleration [m/s²]")
    ax.set_title("Comfort against power at 150 m/s (Pareto front per controller)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    names.append("hardware_pareto.png")
    fig.savefig(d / names[-1], dpi=120)
    plt.close(fig)

    # 2. UTACV worst ratio against the force limit, a line per bandwidth, a panel per active controller
    act = [c for c in ctrls if c not in ("passive", "passive_best")]
    plane = [r for r in rows if r["speed_m_s"] == NOMINAL.speed_m_s and r["damper_bandwidth_hz"] ==
             NOMINAL.damper_bandwidth_hz and r["damper_force_range_N"] == NOMINAL.damper_force_range_N]
    if act:
        fig, axes = plt.subplots(1, len(act), figsize=(3.2 * len(act), 3.4), sharey=True, squeeze=False)
        for ax, c in zip(axes[0], act):
            rs = [r for r in plane if r["controller"] == c]
            for j, bw in enumerate(sorted({r["bandwidth_hz"] for r in rs})):
                sel = sorted((r for r in rs if r["bandwidth_hz"] == bw), key=lambda r: r["force_limit_N"])
                ax.plot([r["force_limit_N"] / 1e3 for r in sel], _finite([r["utacv_worst_ratio"] for r in sel]),
                        "o-", ms=3, color=f"C{j}", label=f"{bw:g} Hz")
            ax.axhline(1.0, color="k", ls="--", lw=0.8)
            ax.set_xscale("log")
            ax.set_yscale("log")
            forces = sorted({r["force_limit_N"] / 1e3 for r in rs})
            ax.set_xticks(forces, [f"{f:g}" for f in forces])
            ax.xaxis.set_minor_locator(plt.NullLocator())
            ax.set_xlabel("force limit [kN]")
            ax.set_title(c, fontsize=9)
        axes[0, 0].set_ylabel("UTACV worst PSD/limit, 0.5–20 Hz")
        axes[0, 0].legend(fontsize=7, title="actuator", title_fontsize=7)
        fig.suptitle("UTACV worst ratio against force and bandwidth (150 m/s; 1 = compliant)", fontsize=9)
        fig.tight_layout()
        names.append("hardware_utacv.png")
        fig.savefig(d / names[-1], dpi=120)
        plt.close(fig)

    # 3. the PSD against the UTACV limit at each controller's smallest compliant point (or its best)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    curve = criteria.utacv_curve()
    ax.loglog(curve.frequencies_hz, curve.psd_limit_g2_per_hz, "k--", lw=1.0, label="UTACV limit")
    for c in ctrls:
        pick = compliant_or_best(rows, c, "utacv_worst_ratio", 1.0)
        if pick is None:
            continue
        row, met = pick
        for r in results:
            if r["controller"] == c and all(float(r["point"][k]) == row[k] for k in
                                            ("force_limit_N", "bandwidth_hz", "damper_bandwidth_hz",
                                             "damper_force_range_N", "speed_m_s")):
                f = np.asarray(r["psd_frequencies_hz"], float)
                p = _finite(r["psd_g2_per_hz"])
                if f.size:
                    tag = "meets" if met else "best"
                    ax.loglog(f[1:], p[1:], color=_COLORS[c], lw=0.9,
                              label=f"{c} ({tag}: {row['force_limit_N'] / 1e3:g} kN, {row['bandwidth_hz']:g} Hz)")
                break
    ax.set_xlim(0.5, 50)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("body acceleration PSD [g²/Hz]")
    ax.set_title("PSD at the smallest compliant point (or the best point), 150 m/s", fontsize=9)
    ax.legend(fontsize=6)
    fig.tight_layout()
    names.append("hardware_psd.png")
    fig.savefig(d / names[-1], dpi=120)
    plt.close(fig)
    return names
