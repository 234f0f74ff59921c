"""Reproduce the paper's passive-suspension results as a report: numbers, figures, a README.

Usage::

    python -m hyperloop_env.reproduce --out reproduction

writes ``reproduction/paper.json`` (every reproduced number), PNG figures and
``reproduction/README.md`` (a table putting each reproduced number beside the
paper's). The directory is built under a temporary name next to ``--out`` and
renamed into place at the end, so a report is written whole or not at all; an
existing report at ``--out`` is replaced.

Layout: compute, then plot (python-control's ``*_response`` / ``*_plot`` split).
Each :class:`Section` holds

* ``compute(config) -> dict``: the data (SI units in the key names), no plotting;
* ``summary(data) -> dict``: the entries it adds to ``paper.json``;
* ``rows(data) -> list[Row]``: its lines of the README table;
* ``figures``: :class:`FigureSpec` s whose ``plot(data, fig)`` draws on a fresh
  matplotlib :class:`~matplotlib.figure.Figure` and computes nothing.

To add results (e.g. the controlled responses of Fig. 14-21), write those four
pieces and append a :class:`Section` to :data:`SECTIONS` (or pass a list to
:func:`build_report`). Paper references are the paper's figure, table and
equation numbers; ``shared/REFERENCE.md`` §2 holds the independently checked values.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import shutil
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from . import physics, track
from .params import ActuatorParams, QuarterParams, VehicleParams

__all__ = [
    "ReproConfig",
    "Row",
    "FigureSpec",
    "Section",
    "SECTIONS",
    "PAPER",
    "simulate_quarter",
    "simulate_pod",
    "compute_levitation",
    "compute_passive_linear",
    "compute_step_responses",
    "compute_uncertainty",
    "compute_quarter_bump",
    "compute_pod_bump",
    "build_report",
    "write_report",
    "main",
]

#: The paper's printed values (section 2.3, Table 2, section 4); None where it prints none.
PAPER: dict[str, Any] = {
    "passive_poles": [[-3.54, 19.2], [-3.54, -19.2], [-23.6, 0.0], [-1015.4, 0.0]],
    "passive_damping_ratio": 0.182,
    "Gp_zeros": [[-19.0, 15.9], [-19.0, -15.9]],
    "Gs_zeros": [[-16.1, 0.0]],
    "k_m_star_N_per_m": 7.405e5,
    "pod_bump_peak_pitch_deg_below": 0.04,
}


# ---------------------------------------------------------------------------
# Configuration and report structure


@dataclass(frozen=True)
class ReproConfig:
    """Everything the reproduction depends on; the defaults are the paper's case."""

    quarter: QuarterParams = field(default_factory=QuarterParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    actuators: ActuatorParams = field(default_factory=ActuatorParams)
    speed_m_s: float = 150.0
    """V of section 4."""
    control_dt_s: float = 0.005
    substeps: int = 4
    bump_amplitude_m: float = 5e-3
    """Section 4: 5 mm half-sine bump."""
    bump_length_m: float = 15.0
    """Our choice (the paper gives none): 0.1 s at 150 m/s."""
    bump_start_m: float = 15.0
    bump_duration_s: float = 1.5
    step_duration_s: float = 2.0
    step_dt_s: float = 1e-3
    uncertainty_spread: float = 0.2
    """Section 2.3: ±20 % on m_p, m_s and Λ_L."""

    @property
    def bump(self) -> track.TrackProfile:
        return track.bump(self.bump_amplitude_m, self.bump_length_m, self.bump_start_m)


@dataclass(frozen=True)
class Row:
    """One line of the README table."""

    quantity: str
    paper: str
    reproduced: str
    note: str = ""


@dataclass(frozen=True)
class FigureSpec:
    filename: str
    caption: str
    plot: Callable[[dict, Any], None]
    size_in: tuple[float, float] = (10.0, 4.2)


@dataclass(frozen=True)
class Section:
    name: str
    compute: Callable[[ReproConfig], dict]
    summary: Callable[[dict], dict]
    rows: Callable[[dict], list]
    figures: tuple = ()


# ---------------------------------------------------------------------------
# Small helpers


def _pairs(values) -> list[list[float]]:
    """Complex numbers as [re, im], sorted by real part then imaginary part, both descending."""
    out = [[float(np.real(v)), float(np.imag(v))] for v in np.atleast_1d(values)]
    return sorted(out, key=lambda p: (-p[0], -p[1]))


def _fmt_complex_pairs(pairs, digits) -> str:
    """[[-3.54, 19.2], [-3.54, -19.2], [-23.6, 0]] -> '-3.54 ± 19.2j, -23.6'."""
    parts, seen = [], set()
    for re, im in pairs:
        if im < 0 and (re, -im) in seen:
            continue
        seen.add((re, im))
        parts.append(f"{re:.{digits}f} ± {abs(im):.{digits}f}j" if im != 0 else f"{re:.{digits}f}")
    return ", ".join(parts)


def _settling_time(t, y, final=1.0, band=0.02) -> float:
    """Last time |y - final| leaves the ±band·final tube."""
    outside = np.nonzero(np.abs(y - final) > band * abs(final))[0]
    if outside.size == 0:
        return float(t[0])
    if outside[-1] + 1 >= t.size:
        return math.inf  # not settled within the window
    return float(t[outside[-1] + 1])


# ---------------------------------------------------------------------------
# Simulation (compiled fixed-step kernels)


def simulate_quarter(params_row, trk, duration_s, dt_s=0.005, substeps=4, speed_m_s=150.0, policy=None) -> dict:
    """Run one quarter suspension; returns the signal histories by name (``CORNER_SIGNALS``).

    ``policy(t, signals) -> action (2,)`` is called before each step (None: zero action).
    """
    n = int(round(duration_s / dt_s))
    states = np.zeros((1, 5))
    pos = np.zeros(1)
    sig_hist = np.empty((n, physics.n_signals(1)))
    sig = np.zeros(physics.n_signals(1))
    action = np.zeros((1, 2))
    for k in range(n):
        if policy is not None:
            action[0] = policy(k * dt_s, sig)
        states, pos, s = physics.quarter_step(states, pos, speed_m_s, action, params_row, trk, dt_s, substeps)
        sig = s[0]
        sig_hist[k] = sig
    out = {name: sig_hist[:, i] for i, name in enumerate(physics.CORNER_SIGNALS)}
    out["position_m"] = sig_hist[:, physics.N_CSIG + 3]
    out["t_s"] = dt_s * np.arange(1, n + 1)
    return out


def simulate_pod(params_row, trk, duration_s, dt_s=0.005, substeps=4, speed_m_s=150.0, policy=None) -> dict:
    """Run one 3-DOF pod at constant reference speed; returns signal histories by name.

    Corner signals get a ``front_`` / ``rear_`` prefix; vehicle signals keep their names.
    """
    n = int(round(duration_s / dt_s))
    states = np.zeros((1, 12))
    states[0, 1] = speed_m_s
    nsig = physics.n_signals(2)
    sig_hist = np.empty((n, nsig))
    sig = np.zeros(nsig)
    action = np.zeros((1, 4))
    for k in range(n):
        if policy is not None:
            action[0] = policy(k * dt_s, sig)
        states, s = physics.pod_step(states, speed_m_s, 0.0, action, params_row, trk, dt_s, substeps)
        sig = s[0]
        sig_hist[k] = sig
    out = {}
    for c, prefix in enumerate(("front_", "rear_")):
        for i, name in enumerate(physics.CORNER_SIGNALS):
            out[prefix + name] = sig_hist[:, c * physics.N_CSIG + i]
    for i, name in enumerate(physics.VEHICLE_SIGNALS):
        out[name] = sig_hist[:, 2 * physics.N_CSIG + i]
    out["t_s"] = dt_s * np.arange(1, n + 1)
    return out


# ---------------------------------------------------------------------------
# Section: levitation forces (eq. 1, Fig. 2-4)


def compute_levitation(cfg: ReproConfig) -> dict:
    q = cfg.quarter
    lev = q.levitation
    gaps = np.linspace(0.0, 0.08, 401)
    speeds_for_gap = np.array([2.0, 5.0, 10.0, 25.0, 150.0])
    speeds = np.linspace(0.0, 200.0, 2001)
    gaps_for_speed = np.array([0.010, 0.020, 0.030, q.equilibrium_gap_m, 0.050])
    dh = np.linspace(-0.010, 0.010, 401)
    h0, V = q.equilibrium_gap_m, cfg.speed_m_s
    F0 = float(physics.lift_force(V, h0, lev))
    k = float(physics.magnetic_stiffness(h0, lev, speed_m_s=V))
    exact = physics.lift_force(V, h0 + dh, lev)
    linear = F0 - k * dh  # eq. 4 / eq. 9 about h0
    with np.errstate(invalid="ignore", divide="ignore"):
        rel_total = (linear - exact) / exact  # error of the linearised lift, relative to the lift
        rel_perturbation = np.where(dh != 0, (linear - exact) / (exact - F0), 0.0)  # relative to ΔF
    lift_150 = float(physics.lift_force(V, 0.03, lev))
    drag_150 = float(physics.drag_force(V, 0.03, lev))
    return {
        "gaps_m": gaps,
        "speeds_for_gap_m_s": speeds_for_gap,
        "lift_vs_gap_N": np.array([physics.lift_force(v, gaps, lev) for v in speeds_for_gap]),
        "drag_vs_gap_N": np.array([physics.drag_force(v, gaps, lev) for v in speeds_for_gap]),
        "speeds_m_s": speeds,
        "gaps_for_speed_m": gaps_for_speed,
        "lift_vs_speed_N": np.array([physics.lift_force(speeds, h, lev) for h in gaps_for_speed]),
        "drag_vs_speed_N": np.array([physics.drag_force(speeds, h, lev) for h in gaps_for_speed]),
        "gap_deviation_m": dh,
        "linearised_lift_rel_error": rel_total,
        "linearised_lift_rel_error_of_perturbation": rel_perturbation,
        "equilibrium_gap_m": h0,
        "lift_at_equilibrium_N": F0,
        "lift_to_drag_ratio": lift_150 / drag_150,
        "velocity_factor": lev.velocity_factor(V),
        "speed_m_s": V,
        "beta_m_s": lev.transition_speed_m_s,
        "lin_error_at_1mm": float(np.interp(1e-3, dh, rel_total)),
        "lin_error_at_minus_1mm": float(np.interp(-1e-3, dh, rel_total)),
        "lin_error_at_5mm": float(np.interp(5e-3, dh, rel_total)),
        "lin_error_at_minus_5mm": float(np.interp(-5e-3, dh, rel_total)),
    }


def _summary_levitation(d: dict) -> dict:
    return {
        "lift_to_drag_ratio_at_150_m_s": d["lift_to_drag_ratio"],
        "velocity_factor_at_150_m_s": d["velocity_factor"],
        "linearised_lift_rel_error": {
            "at_+1mm": d["lin_error_at_1mm"], "at_-1mm": d["lin_error_at_minus_1mm"],
            "at_+5mm": d["lin_error_at_5mm"], "at_-5mm": d["lin_error_at_minus_5mm"],
        },
    }


def _rows_levitation(d: dict) -> list:
    return [
        Row("Lift-to-drag ratio at 150 m/s", "not printed (eq. 1: V/β)", f"{d['lift_to_drag_ratio']:.1f}",
            "Table 1's Λ_D = Λ_L β, so F_D = F_L β/V"),
        Row("Velocity factor V²/(V²+β²) at 150 m/s", "≈ 1 (\"constant at high speed\")", f"{d['velocity_factor']:.4f}", "eq. 3"),
        Row("Linearised lift error at Δh = ±1 mm", "Fig. 4 (curve only)",
            f"{100 * d['lin_error_at_1mm']:+.2f} % / {100 * d['lin_error_at_minus_1mm']:+.2f} %",
            "(F_L0 − k_m Δh − F_L)/F_L about h0"),
        Row("Linearised lift error at Δh = ±5 mm", "Fig. 4 (curve only)",
            f"{100 * d['lin_error_at_5mm']:+.1f} % / {100 * d['lin_error_at_minus_5mm']:+.1f} %", ""),
    ]


def _plot_forces_vs_gap(d: dict, fig) -> None:
    ax_l, ax_d = fig.subplots(1, 2)
    g_mm = 1e3 * d["gaps_m"]
    for v, lift, drag in zip(d["speeds_for_gap_m_s"], d["lift_vs_gap_N"], d["drag_vs_gap_N"]):
        ax_l.plot(g_mm, 1e-3 * lift, label=f"V = {v:g} m/s")
        ax_d.plot(g_mm, 1e-3 * drag, label=f"V = {v:g} m/s")
    for ax, name in ((ax_l, "(a) Lift force $F_L$"), (ax_d, "(b) Drag force $F_D$")):
        ax.set_xlabel("air gap h [mm]")
        ax.set_ylabel(f"{name.split()[-1]} [kN]")
        ax.set_title(name)
        ax.axvline(1e3 * d["equilibrium_gap_m"], color="0.5", ls=":", lw=1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Inductrack lift and drag vs air gap (eq. 1, Table 1; cf. paper Fig. 2)")


def _plot_forces_vs_speed(d: dict, fig) -> None:
    ax_l, ax_d = fig.subplots(1, 2)
    for h, lift, drag in zip(d["gaps_for_speed_m"], d["lift_vs_speed_N"], d["drag_vs_speed_N"]):
        lab = f"h = {1e3 * h:.1f} mm" + (" (h0)" if abs(h - d["equilibrium_gap_m"]) < 1e-9 else "")
        ax_l.plot(d["speeds_m_s"], 1e-3 * lift, label=lab)
        ax_d.plot(d["speeds_m_s"], 1e-3 * drag, label=lab)
    for ax, name in ((ax_l, "(a) Lift force $F_L$"), (ax_d, "(b) Drag force $F_D$")):
        ax.set_xlabel("speed V [m/s]")
        ax.set_ylabel(f"{name.split()[-1]} [kN]")
        ax.set_title(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="center right" if ax is ax_l else "upper right")
    ax_d.axvline(d["beta_m_s"], color="0.5", ls=":", lw=1)
    ax_d.annotate("V = β", (d["beta_m_s"], ax_d.get_ylim()[1] * 0.9), xytext=(8, 0), textcoords="offset points", fontsize=8)
    fig.suptitle("Inductrack lift and drag vs speed (eq. 1, Table 1; cf. paper Fig. 3)")


def _plot_lift_linearisation(d: dict, fig) -> None:
    ax = fig.subplots()
    dh_mm = 1e3 * d["gap_deviation_m"]
    ax.plot(dh_mm, 100 * d["linearised_lift_rel_error"], label="relative to the lift $F_L(h_0+\\Delta h)$")
    ax.plot(dh_mm, 100 * d["linearised_lift_rel_error_of_perturbation"], "--",
            label="relative to the lift change $F_L(h_0+\\Delta h)-F_L(h_0)$")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("air-gap deviation from equilibrium Δh [mm]")
    ax.set_ylabel("relative error of the linearised lift [%]")
    ax.set_title(f"Linearised lift (eq. 9) about h0 = {1e3 * d['equilibrium_gap_m']:.1f} mm, "
                 f"V = {d['speed_m_s']:g} m/s (cf. paper Fig. 4)")
    ax.grid(alpha=0.3)
    ax.legend()


SECTION_LEVITATION = Section(
    "levitation", compute_levitation, _summary_levitation, _rows_levitation,
    (
        FigureSpec("fig02_forces_vs_gap.png", "Lift and drag vs air gap at several speeds (paper Fig. 2).",
                   _plot_forces_vs_gap),
        FigureSpec("fig03_forces_vs_speed.png", "Lift and drag vs speed at several air gaps (paper Fig. 3).",
                   _plot_forces_vs_speed),
        FigureSpec("fig04_lift_linearisation_error.png", "Relative error of the linearised lift (paper Fig. 4).",
                   _plot_lift_linearisation, (7.5, 4.5)),
    ),
)


# ---------------------------------------------------------------------------
# Section: passive linear quarter suspension (eq. 10-12, section 2.3)


def compute_passive_linear(cfg: ReproConfig) -> dict:
    import control

    q = cfg.quarter
    ss = physics.quarter_state_space(q)
    G_p, G_s = physics.quarter_transfer_functions(q)
    wn, zeta, poles = control.damp(ss, doprint=False)
    i = int(np.argmin(zeta))
    qw = dataclasses.replace(q, balance="weight")
    return {
        "poles": _pairs(poles),
        "damping_ratio": float(zeta[i]),
        "natural_frequency_hz": float(wn[i] / (2 * np.pi)),
        "Gp_zeros": _pairs(G_p.zeros()),
        "Gs_zeros": _pairs(G_s.zeros()),
        "k_m_star_N_per_m": q.magnetic_stiffness_N_per_m,
        "equilibrium_gap_m": q.equilibrium_gap_m,
        "static_load_N": q.static_load_N,
        "quarter_weight_N": (q.primary_mass_kg + q.secondary_mass_kg) * q.gravity_m_s2,
        "weight_balance_gap_m": qw.equilibrium_gap_m,
        "weight_balance_stiffness_N_per_m": qw.magnetic_stiffness_N_per_m,
        "balance": q.balance,
        "dc_gain_Gp": float(np.real(control.dcgain(G_p))),
        "dc_gain_Gs": float(np.real(control.dcgain(G_s))),
    }


def _summary_passive_linear(d: dict) -> dict:
    return {
        "passive_poles": d["poles"],
        "passive_damping_ratio": d["damping_ratio"],
        "passive_natural_frequency_hz": d["natural_frequency_hz"],
        "Gp_zeros": d["Gp_zeros"],
        "Gs_zeros": d["Gs_zeros"],
        "k_m_star_N_per_m": d["k_m_star_N_per_m"],
        "equilibrium_gap_m": d["equilibrium_gap_m"],
        "static_balance": {
            "mode": d["balance"],
            "static_load_N": d["static_load_N"],
            "quarter_weight_N": d["quarter_weight_N"],
            "weight_balance_gap_m": d["weight_balance_gap_m"],
            "weight_balance_stiffness_N_per_m": d["weight_balance_stiffness_N_per_m"],
        },
    }


def _rows_passive_linear(d: dict) -> list:
    p = d["poles"]
    return [
        Row("Passive poles λ1,2 [rad/s]", "-3.54 ± 19.2j", f"{p[0][0]:.4f} ± {abs(p[0][1]):.4f}j", "section 2.3"),
        Row("Passive pole λ3 [rad/s]", "-23.6", f"{p[2][0]:.4f}", ""),
        Row("Passive pole λ4 [rad/s]", "-1015.4", f"{p[3][0]:.4f}", "far from the axis, little influence"),
        Row("Dominant damping ratio", "0.182", f"{d['damping_ratio']:.4f}", "paper: below the 0.4-0.8 range"),
        Row("Dominant natural frequency [Hz]", "not printed", f"{d['natural_frequency_hz']:.3f}", "REFERENCE.md: 3.10 Hz"),
        Row("Zeros of G_p [rad/s]", "-19 ± 15.9j", _fmt_complex_pairs(d["Gp_zeros"], 4), "eq. 11"),
        Row("Zero of G_s [rad/s]", "-16.1", _fmt_complex_pairs(d["Gs_zeros"], 4), "eq. 12"),
        Row("DC gain of G_p, G_s", "1 (implied)", f"{d['dc_gain_Gp']:.6f}, {d['dc_gain_Gs']:.6f}", ""),
        Row("Magnetic stiffness k_m* [N/m]", "7.405e5 (Table 2)", f"{d['k_m_star_N_per_m']:.4e}",
            "balance='table2': h0 chosen so that eq. 9 gives Table 2's k_m*"),
        Row("Equilibrium gap h0 [mm]", "not printed", f"{1e3 * d['equilibrium_gap_m']:.2f}",
            f"lift there {1e-3 * d['static_load_N']:.2f} kN vs quarter weight {1e-3 * d['quarter_weight_N']:.2f} kN "
            "(REFERENCE.md §3.1)"),
        Row("Weight-balanced variant: h0 [mm], k_m [N/m]", "—",
            f"{1e3 * d['weight_balance_gap_m']:.2f}, {d['weight_balance_stiffness_N_per_m']:.4e}",
            "balance='weight' (not the paper's Table 2)"),
    ]


# ---------------------------------------------------------------------------
# Section: passive step responses (section 2.2, Fig. 6)


def compute_step_responses(cfg: ReproConfig) -> dict:
    import control

    ss = physics.quarter_state_space(cfg.quarter)
    t = np.arange(0.0, cfg.step_duration_s + 0.5 * cfg.step_dt_s, cfg.step_dt_s)
    y = control.forced_response(ss[:, 0], t, np.ones_like(t)).outputs  # unit step of z_t
    z_p, z_s = y[0], y[1]
    return {
        "t_s": t,
        "z_p": z_p,
        "z_s": z_s,
        "overshoot_pct_primary": float(100 * (z_p.max() - 1.0)),
        "overshoot_pct_secondary": float(100 * (z_s.max() - 1.0)),
        "peak_time_s_primary": float(t[np.argmax(z_p)]),
        "peak_time_s_secondary": float(t[np.argmax(z_s)]),
        "settling_time_s_secondary": _settling_time(t, z_s),
    }


def _summary_steps(d: dict) -> dict:
    return {
        "step_overshoot_pct": {"primary": d["overshoot_pct_primary"], "secondary": d["overshoot_pct_secondary"]},
        "step_peak_time_s": {"primary": d["peak_time_s_primary"], "secondary": d["peak_time_s_secondary"]},
        "step_settling_time_2pct_s": {"secondary": d["settling_time_s_secondary"]},
    }


def _rows_steps(d: dict) -> list:
    return [
        Row("Unit-step overshoot of z_s", "not printed (Fig. 6: larger than z_p's)",
            f"{d['overshoot_pct_secondary']:.1f} %", "REFERENCE.md: about 71 %"),
        Row("Unit-step overshoot of z_p", "not printed (Fig. 6)", f"{d['overshoot_pct_primary']:.1f} %",
            "REFERENCE.md: about 52 %"),
        Row("Peak times z_p, z_s [s]", "z_s \"delayed with respect to\" z_p",
            f"{d['peak_time_s_primary']:.3f}, {d['peak_time_s_secondary']:.3f}", ""),
        Row("2 % settling time of z_s [s]", "not printed", f"{d['settling_time_s_secondary']:.2f}", ""),
    ]


def _plot_steps(d: dict, fig) -> None:
    ax = fig.subplots()
    ax.plot(d["t_s"], d["z_p"], label="primary $z_p$ (eq. 11)")
    ax.plot(d["t_s"], d["z_s"], label="secondary $z_s$ (eq. 12)")
    ax.axhline(1.0, color="0.5", ls=":", lw=1, label="track step $z_t$")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("displacement per unit track step [m/m]")
    ax.set_title("Passive quarter suspension, unit step of the track (cf. paper Fig. 6)")
    ax.grid(alpha=0.3)
    ax.legend()


# ---------------------------------------------------------------------------
# Section: ±20 % uncertainty (section 2.3, Fig. 7)


def compute_uncertainty(cfg: ReproConfig) -> dict:
    import control

    q = cfg.quarter
    s = cfg.uncertainty_spread
    t = np.arange(0.0, cfg.step_duration_s + 0.5 * cfg.step_dt_s, cfg.step_dt_s)
    factors = [(1.0, 1.0, 1.0)] + [(a, b, c) for a in (1 - s, 1 + s) for b in (1 - s, 1 + s) for c in (1 - s, 1 + s)]
    cases = []
    for fp, fs, fl in factors:
        ss = physics.quarter_state_space(q.scaled(fp, fs, fl))
        poles = np.linalg.eigvals(ss.A)
        z_s = control.forced_response(ss[1, 0], t, np.ones_like(t)).outputs
        cases.append({
            "m_p_factor": fp, "m_s_factor": fs, "Lambda_L_factor": fl,
            "max_real_pole": float(poles.real.max()),
            "stable": bool(poles.real.max() < 0),
            "overshoot_pct": float(100 * (z_s.max() - 1.0)),
            "settling_time_s": _settling_time(t, z_s),
            "z_s": z_s,
        })
    return {"t_s": t, "spread": s, "cases": cases}


def _summary_uncertainty(d: dict) -> dict:
    cases = d["cases"]
    return {
        "uncertainty": {
            "spread": d["spread"],
            "n_cases": len(cases),
            "max_real_pole": max(c["max_real_pole"] for c in cases),
            "all_stable": all(c["stable"] for c in cases),
            "cases": [{k: v for k, v in c.items() if k != "z_s"} for c in cases],
        }
    }


def _rows_uncertainty(d: dict) -> list:
    cases = d["cases"]
    ts = [c["settling_time_s"] for c in cases]
    os_ = [c["overshoot_pct"] for c in cases]
    return [
        Row(f"Stability over ±{100 * d['spread']:.0f} % on m_p, m_s, Λ_L ({len(cases) - 1} corners + nominal)",
            "\"uncertainties do not cause unstable behaviour\"",
            f"all stable: {all(c['stable'] for c in cases)}; max Re(λ) = {max(c['max_real_pole'] for c in cases):.3f} rad/s",
            "section 2.3, Fig. 7"),
        Row("z_s 2 % settling time over the corners [s]", "\"mainly influence time to steady state\"",
            f"{min(ts):.2f} – {max(ts):.2f}", f"overshoot {min(os_):.0f} – {max(os_):.0f} %"),
    ]


def _plot_uncertainty(d: dict, fig) -> None:
    ax = fig.subplots()
    for c in d["cases"][1:]:
        lab = f"m_p×{c['m_p_factor']:.1f}, m_s×{c['m_s_factor']:.1f}, Λ_L×{c['Lambda_L_factor']:.1f}"
        ax.plot(d["t_s"], c["z_s"], lw=1, alpha=0.85, label=lab)
    nominal = d["cases"][0]
    ax.plot(d["t_s"], nominal["z_s"], color="k", lw=2, label="nominal (Table 2)")
    ax.axhline(1.0, color="0.5", ls=":", lw=1)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("secondary displacement $z_s$ per unit track step [m/m]")
    ax.set_title(f"Passive $z_s$ step response, ±{100 * d['spread']:.0f} % on $m_p$, $m_s$, $\\Lambda_L$ (cf. paper Fig. 7)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)


# ---------------------------------------------------------------------------
# Section: passive 5 mm bump, quarter (Fig. 17/19, passive curves) and 3-DOF pod (Fig. 20)


def compute_quarter_bump(cfg: ReproConfig) -> dict:
    trk = cfg.bump
    out = {"bump_amplitude_m": cfg.bump_amplitude_m, "bump_length_m": cfg.bump_length_m, "speed_m_s": cfg.speed_m_s}
    for label, linear in (("nonlinear", False), ("linear", True)):
        p = physics.quarter_param_vector(cfg.quarter, cfg.actuators, linear=linear)
        out[label] = simulate_quarter(p, trk, cfg.bump_duration_s, cfg.control_dt_s, cfg.substeps, cfg.speed_m_s)
    nl, li = out["nonlinear"], out["linear"]
    out["t_s"] = nl["t_s"]
    out["track_m"] = trk.elevation(nl["position_m"])
    out["peak_z_s_nonlinear_m"] = float(np.abs(nl["body_z_m"]).max())
    out["peak_z_s_linear_m"] = float(np.abs(li["body_z_m"]).max())
    out["peak_z_p_nonlinear_m"] = float(np.abs(nl["primary_z_m"]).max())
    out["peak_body_acc_nonlinear_m_s2"] = float(np.abs(nl["body_acc_m_s2"]).max())
    out["peak_body_acc_linear_m_s2"] = float(np.abs(li["body_acc_m_s2"]).max())
    out["min_air_gap_m"] = float(nl["air_gap_m"].min())
    out["nonlinear_vs_linear_rel_diff"] = (out["peak_z_s_nonlinear_m"] - out["peak_z_s_linear_m"]) / out["peak_z_s_linear_m"]
    return out


def _summary_quarter_bump(d: dict) -> dict:
    return {
        "nonlinear_vs_linear_bump_rel_diff": d["nonlinear_vs_linear_rel_diff"],
        "quarter_bump": {
            "bump_amplitude_m": d["bump_amplitude_m"],
            "bump_length_m": d["bump_length_m"],
            "speed_m_s": d["speed_m_s"],
            "peak_secondary_displacement_m": {"nonlinear": d["peak_z_s_nonlinear_m"], "linear": d["peak_z_s_linear_m"]},
            "peak_primary_displacement_m": d["peak_z_p_nonlinear_m"],
            "peak_body_acc_m_s2": {"nonlinear": d["peak_body_acc_nonlinear_m_s2"], "linear": d["peak_body_acc_linear_m_s2"]},
            "min_air_gap_m": d["min_air_gap_m"],
        },
    }


def _rows_quarter_bump(d: dict) -> list:
    A = d["bump_amplitude_m"]
    return [
        Row("Passive 5 mm bump: peak z_s / bump", "\"bump amplitude is amplified\" (Fig. 17)",
            f"{d['peak_z_s_nonlinear_m'] / A:.2f} ({1e3 * d['peak_z_s_nonlinear_m']:.2f} mm)",
            f"bump length {d['bump_length_m']:g} m (our choice), V = {d['speed_m_s']:g} m/s"),
        Row("Passive 5 mm bump: peak body acceleration", "not printed (Fig. 17)",
            f"{d['peak_body_acc_nonlinear_m_s2']:.2f} m/s² ({d['peak_body_acc_nonlinear_m_s2'] / 9.81:.3f} g)", ""),
        Row("Nonlinear vs linear peak z_s (passive bump)", "nonlinear \"slightly bigger amplitude\" (Fig. 19)",
            f"{100 * d['nonlinear_vs_linear_rel_diff']:+.1f} %", "(peak_nl − peak_lin)/peak_lin"),
        Row("Minimum air gap during the bump [mm]", "not printed", f"{1e3 * d['min_air_gap_m']:.2f}", "nonlinear model"),
    ]


def _plot_quarter_bump(d: dict, fig) -> None:
    ax_z, ax_a = fig.subplots(1, 2)
    t = d["t_s"]
    nl, li = d["nonlinear"], d["linear"]
    ax_z.plot(t, 1e3 * d["track_m"], color="0.5", ls=":", label="track $z_t$")
    ax_z.plot(t, 1e3 * nl["primary_z_m"], label="primary $z_p$ (nonlinear)")
    ax_z.plot(t, 1e3 * nl["body_z_m"], label="secondary $z_s$ (nonlinear)")
    ax_z.plot(t, 1e3 * li["body_z_m"], "--", label="secondary $z_s$ (linear, eq. 9)")
    ax_z.set_ylabel("displacement [mm]")
    ax_z.set_title("(a) displacements")
    ax_a.plot(t, nl["body_acc_m_s2"], label="nonlinear")
    ax_a.plot(t, li["body_acc_m_s2"], "--", label="linear (eq. 9)")
    ax_a.set_ylabel("body acceleration $\\ddot z_s$ [m/s²]")
    ax_a.set_title("(b) secondary (body) acceleration")
    for ax in (ax_z, ax_a):
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Passive quarter suspension over a {1e3 * d['bump_amplitude_m']:g} mm half-sine bump at "
                 f"{d['speed_m_s']:g} m/s (passive curves of paper Fig. 17 and 19)")


def compute_pod_bump(cfg: ReproConfig) -> dict:
    v = cfg.vehicle
    trk = cfg.bump
    p = physics.pod_param_vector(v, cfg.actuators)
    sim = simulate_pod(p, trk, cfg.bump_duration_s, cfg.control_dt_s, cfg.substeps, cfg.speed_m_s)
    half = 0.5 * v.spacing_m
    x = sim["position_m"]
    pitch_deg = np.degrees(sim["pitch_rad"])
    peak = float(np.abs(pitch_deg).max())
    small = np.nonzero(np.abs(pitch_deg) > 0.1 * peak)[0]
    return {
        "t_s": sim["t_s"],
        "sim": sim,
        "track_front_m": trk.elevation(x + half),
        "track_rear_m": trk.elevation(x - half),
        "pitch_deg": pitch_deg,
        "peak_pitch_deg": peak,
        "pitch_below_10pct_after_s": float(sim["t_s"][small[-1]]) if small.size else 0.0,
        "peak_body_z_m": float(max(np.abs(sim["front_body_z_m"]).max(), np.abs(sim["rear_body_z_m"]).max())),
        "peak_body_acc_m_s2": float(max(np.abs(sim["front_body_acc_m_s2"]).max(), np.abs(sim["rear_body_acc_m_s2"]).max())),
        "spacing_m": v.spacing_m,
        "drag_lever_arm_m": v.drag_lever_arm_m,
        "speed_m_s": cfg.speed_m_s,
        "bump_amplitude_m": cfg.bump_amplitude_m,
    }


def _summary_pod_bump(d: dict) -> dict:
    return {
        "pod_bump": {
            "peak_pitch_deg": d["peak_pitch_deg"],
            "pitch_below_10pct_of_peak_after_s": d["pitch_below_10pct_after_s"],
            "peak_body_displacement_m": d["peak_body_z_m"],
            "peak_body_acc_m_s2": d["peak_body_acc_m_s2"],
            "suspension_spacing_m": d["spacing_m"],
            "drag_lever_arm_m": d["drag_lever_arm_m"],
        }
    }


def _rows_pod_bump(d: dict) -> list:
    return [
        Row("3-DOF passive bump: peak pitch", "below 0.04° (Fig. 20)", f"{d['peak_pitch_deg']:.4f}°",
            f"L = {d['spacing_m']:.3f} m = 2√(I/m), H = {d['drag_lever_arm_m']:g} m (our choices)"),
        Row("3-DOF passive bump: peak body displacement / acceleration", "not printed (Fig. 20)",
            f"{1e3 * d['peak_body_z_m']:.2f} mm / {d['peak_body_acc_m_s2']:.2f} m/s²", "body corners"),
    ]


def _plot_pod_bump(d: dict, fig) -> None:
    ax_z, ax_a, ax_p = fig.subplots(1, 3)
    t, s = d["t_s"], d["sim"]
    ax_z.plot(t, 1e3 * d["track_front_m"], color="0.6", ls=":", label="track, front corner")
    ax_z.plot(t, 1e3 * s["front_body_z_m"], label="body, front corner")
    ax_z.plot(t, 1e3 * s["rear_body_z_m"], label="body, rear corner")
    ax_z.plot(t, 1e3 * 0.5 * (s["front_body_z_m"] + s["rear_body_z_m"]), "--", label="heave (centre of mass)")
    ax_z.set_ylabel("displacement [mm]")
    ax_z.set_title("(a) displacements")
    ax_a.plot(t, s["front_body_acc_m_s2"], label="front corner")
    ax_a.plot(t, s["rear_body_acc_m_s2"], label="rear corner")
    ax_a.set_ylabel("body acceleration [m/s²]")
    ax_a.set_title("(b) body acceleration")
    ax_p.plot(t, d["pitch_deg"], color="C3", label="pitch θ (nose up +)")
    ax_p.axhline(0.04, color="0.5", ls=":", lw=1, label="paper: below 0.04°")
    ax_p.axhline(-0.04, color="0.5", ls=":", lw=1)
    ax_p.set_ylabel("pitch angle [deg]")
    ax_p.set_title("(c) pitch")
    for ax in (ax_z, ax_a, ax_p):
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Passive 3-DOF pod over a {1e3 * d['bump_amplitude_m']:g} mm half-sine bump at "
                 f"{d['speed_m_s']:g} m/s (passive curves of paper Fig. 20)")


SECTIONS: list[Section] = [
    SECTION_LEVITATION,
    Section("passive_linear", compute_passive_linear, _summary_passive_linear, _rows_passive_linear),
    Section("passive_steps", compute_step_responses, _summary_steps, _rows_steps,
            (FigureSpec("fig06_passive_step.png", "Passive unit-step responses of z_p and z_s (paper Fig. 6).",
                        _plot_steps, (7.5, 4.5)),)),
    Section("uncertainty", compute_uncertainty, _summary_uncertainty, _rows_uncertainty,
            (FigureSpec("fig07_uncertainty_step.png", "z_s step responses over the ±20 % corners (paper Fig. 7).",
                        _plot_uncertainty, (8.5, 5.0)),)),
    Section("quarter_bump", compute_quarter_bump, _summary_quarter_bump, _rows_quarter_bump,
            (FigureSpec("fig17_quarter_bump_passive.png",
                        "Passive quarter suspension over the 5 mm bump, nonlinear and linear (paper Fig. 17, 19).",
                        _plot_quarter_bump),)),
    Section("pod_bump", compute_pod_bump, _summary_pod_bump, _rows_pod_bump,
            (FigureSpec("fig20_pod_bump_passive.png", "Passive 3-DOF pod over the 5 mm bump (paper Fig. 20).",
                        _plot_pod_bump, (13.5, 4.2)),)),
]
"""The report's sections, in order. Extend by appending (see the module docstring)."""


# ---------------------------------------------------------------------------
# Report assembly


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else None
    return obj


@dataclass
class Report:
    """Computed sections (data, json entries, table rows), ready to be written."""

    config: ReproConfig
    sections: list
    data: dict
    summary: dict
    rows: dict
    compute_s: float

    def paper_json(self) -> dict:
        meta = {
            "generator": "python -m hyperloop_env.reproduce",
            "paper": "Modeling and control of a simplified high-speed vehicle moving in reduced-pressure conditions",
            "paper_values": PAPER,
            "config": {
                "speed_m_s": self.config.speed_m_s,
                "control_dt_s": self.config.control_dt_s,
                "substeps": self.config.substeps,
                "balance": self.config.quarter.balance,
                "actuator_mode": self.config.actuators.mode,
                "bump_amplitude_m": self.config.bump_amplitude_m,
                "bump_length_m": self.config.bump_length_m,
                "suspension_spacing_m": self.config.vehicle.spacing_m,
                "drag_lever_arm_m": self.config.vehicle.drag_lever_arm_m,
            },
            "versions": _versions(),
            "compute_s": self.compute_s,
        }
        return _jsonable({**self.summary, "meta": meta})


def _versions() -> dict:
    import control
    import matplotlib
    import numba
    import scipy

    return {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "control": control.__version__, "numba": numba.__version__, "matplotlib": matplotlib.__version__}


def build_report(config: ReproConfig | None = None, sections: Sequence[Section] | None = None) -> Report:
    """Run every section's compute and summary (no files written)."""
    config = config or ReproConfig()
    sections = list(SECTIONS if sections is None else sections)
    t0 = time.perf_counter()
    data, summary, rows = {}, {}, {}
    for sec in sections:
        d = sec.compute(config)
        data[sec.name] = d
        entries = sec.summary(d)
        clash = set(entries) & set(summary)
        if clash:
            raise ValueError(f"section {sec.name!r} redefines paper.json keys {sorted(clash)}")
        summary.update(entries)
        rows[sec.name] = sec.rows(d)
    return Report(config, sections, data, summary, rows, time.perf_counter() - t0)


def _render_figures(report: Report, directory: Path, dpi: int) -> list:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    written = []
    for sec in report.sections:
        for spec in sec.figures:
            fig = Figure(figsize=spec.size_in, layout="constrained")
            FigureCanvasAgg(fig)
            spec.plot(report.data[sec.name], fig)
            fig.savefig(directory / spec.filename, dpi=dpi)
            written.append(spec)
    return written


def _md_escape(text: str) -> str:
    return str(text).replace("|", "\\|")


def _readme(report: Report, figures: list) -> str:
    lines = [
        "# Reproduction of the paper's passive-suspension results",
        "",
        "Generated by `python -m hyperloop_env.reproduce`. Paper: *Modeling and control of a simplified",
        "high-speed vehicle moving in reduced-pressure conditions* (sections 2 and 4). Every number below is",
        "also in `paper.json`; the model and the choices behind it are described in `docs/model.md`.",
        "",
        f"Operating point: V = {report.config.speed_m_s:g} m/s, static balance `{report.config.quarter.balance}`, "
        f"fixed-step RK4 at {1e3 * report.config.control_dt_s:g} ms with {report.config.substeps} substeps.",
        "",
        "| quantity | paper | reproduced | note |",
        "|---|---|---|---|",
    ]
    for sec in report.sections:
        for row in report.rows[sec.name]:
            lines.append("| " + " | ".join(_md_escape(x) for x in (row.quantity, row.paper, row.reproduced, row.note)) + " |")
    lines += ["", "## Figures", ""]
    for spec in figures:
        lines += [f"### {spec.caption}", "", f"![{spec.caption}]({spec.filename})", ""]
    v = _versions()
    lines += ["## Environment", "", ", ".join(f"{k} {val}" for k, val in v.items()),
              "", f"Compute time {report.compute_s:.1f} s.", ""]
    return "\n".join(lines)


def _replace_dir_atomically(tmp: Path, out: Path) -> None:
    """Move ``tmp`` to ``out``; an existing ``out`` directory is replaced (and removed)."""
    if out.exists() or out.is_symlink():
        if not out.is_dir() or out.is_symlink():
            raise FileExistsError(f"{out} exists and is not a directory; not replacing it")
        old = out.parent / f".{out.name}.old-{uuid.uuid4().hex[:8]}"
        os.rename(out, old)
        try:
            os.rename(tmp, out)
        except BaseException:
            os.rename(old, out)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, out)


def write_report(report: Report, out_dir, dpi: int = 120) -> Path:
    """Write paper.json, the figures and README.md to ``out_dir``, whole or not at all."""
    out = Path(out_dir).absolute()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        figures = _render_figures(report, tmp, dpi)
        with open(tmp / "paper.json", "w", encoding="utf-8") as fh:
            json.dump(report.paper_json(), fh, indent=2, allow_nan=False)
            fh.write("\n")
        (tmp / "README.md").write_text(_readme(report, figures), encoding="utf-8")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private
        _replace_dir_atomically(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m hyperloop_env.reproduce",
        description="Reproduce the paper's passive-suspension results: paper.json, PNG figures and README.md.",
    )
    parser.add_argument("--out", default="reproduction", help="output directory (replaced if it exists)")
    parser.add_argument("--dpi", type=int, default=120, help="figure resolution [dots per inch]")
    parser.add_argument("--only", action="append", choices=[s.name for s in SECTIONS], metavar="SECTION",
                        help="compute only this section (repeatable); default: all of "
                             + ", ".join(s.name for s in SECTIONS))
    args = parser.parse_args(argv)
    if args.dpi <= 0:
        parser.error(f"--dpi must be > 0, got {args.dpi}")
    sections = [s for s in SECTIONS if args.only is None or s.name in args.only]
    t0 = time.perf_counter()
    report = build_report(ReproConfig(), sections)
    out = write_report(report, args.out, dpi=args.dpi)
    n_fig = sum(len(s.figures) for s in sections)
    print(f"wrote {out} (paper.json, README.md, {n_fig} figures) in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
