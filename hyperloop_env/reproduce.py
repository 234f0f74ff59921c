"""Reproduce the paper's passive and controlled results as a report: numbers, figures, a README.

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

To add results, write those four pieces and append a :class:`Section` to
:data:`SECTIONS` (or pass a list to :func:`build_report`).

The controlled results (:data:`CONTROLLED_SECTIONS`, paper Fig. 14-21) use the
paper's setting: ideal actuators, exact state observations, the lead of eq. 20 on
the primary displacement z_p (eq. 18) and the PD of Table 4 on z_s, as
:mod:`baselines.controllers` runs them (Tustin, 200 Hz). Fig. 14-16 come from the
discrete closed loop of the linear corner (:func:`sampled_closed_loop`,
:func:`closed_loop_track_response`), with the continuous loop drawn alongside;
Fig. 17-21 are episodes of the gymnasium envs (:func:`run_env_episode`).

Paper references are the paper's figure, table and equation numbers;
``shared/REFERENCE.md`` §2 holds the independently checked values.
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
    "CONTROLLED",
    "CONTROLLED_SECTIONS",
    "control_actuators",
    "make_paper_env",
    "make_paper_controller",
    "sampled_closed_loop",
    "closed_loop_track_response",
    "continuous_closed_loop",
    "run_env_episode",
    "compute_controlled_steps",
    "compute_controlled_uncertainty",
    "compute_controlled_psd",
    "compute_controlled_quarter_bump",
    "compute_controlled_white_noise",
    "compute_controlled_pod_bump",
    "compute_controlled_combined_sines",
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
    # controlled results (section 3.2, Fig. 14-16, section 4, Fig. 20, section 5)
    "controlled_step_lead_pd": "overdamped (no overshoot)",
    "controlled_uncertainty": "no negative influence on the control performance",
    "utacv_met_up_to_hz": {"lead": 4.0, "lead_pd": 4.0},
    "pitch_peak_deg_below": {"passive": 0.04, "lead": 0.01, "lead_pd": 0.01},
    "pitch_settles_after_s": 0.2,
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
    controlled_step_window_s: float = 10.0
    """Window of the controlled step metrics (the lead's zero at 0.0095 rad/s leaves a slow tail)."""
    controlled_plot_s: float = 3.0
    roughness_A_m: float = 1e-6
    """Fig. 16: roughness amplitude A of the track PSD (eq. 17 form)."""
    psd_resolution_hz: float = 0.01
    """Frequency grid of the analytic PSD (and so the resolution of ``utacv_met_up_to_hz``)."""
    psd_env_check_s: float = 20.0
    """Fig. 16 cross-check: one roughness episode of the linear env per controller (the first 2 s skipped)."""
    utacv_band_hz: tuple = (0.5, 20.0)
    white_noise_duration_s: float = 5.0
    """Fig. 18: our choice (the paper gives none)."""
    white_noise_seed: int = 0
    pod_bump_controlled_duration_s: float = 3.0
    """Fig. 20 with control: long enough for the lead's pitch to peak (about 2 s)."""
    combined_duration_s: float = 25.0
    """Fig. 21: 5 s of start-up transient, then one period of the 0.05 Hz sine."""
    combined_skip_s: float = 5.0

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
    factors = _corner_factors(s)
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


# ---------------------------------------------------------------------------
# Controlled results (section 3, Fig. 14-16; section 4, Fig. 17-21)
#
# The paper's setting: ideal actuators (``ActuatorParams(mode="ideal")``), state
# observations (``observe="state"``), the lead compensator of eq. 20 / Table 3 fed the
# primary displacement z_p (eq. 18: "its reference input signal is a primary suspension
# displacement") and the PD of Table 4 fed the secondary displacement z_s, both as the
# baselines run them (:mod:`baselines.controllers`: Tustin at the 200 Hz control step,
# zero-order hold). Where the forces act is ours (docs/model.md, *Force placement*): the
# actuator and the damper push the primary with +F and the body with −F.
#
# Linear analysis (Fig. 14-16) uses the discrete closed loop of the sampled corner
# (:func:`baselines.design.sampled_plant` + :func:`baselines.design.close_loop`), which is
# the loop the linear QuarterSuspension env runs; the continuous loop with the continuous
# lead and PD (the paper's Simulink setting) is drawn alongside. Time simulations
# (Fig. 17-21) run the controllers' ``predict`` through the gymnasium envs.

#: the controllers of the controlled results, in the paper's order
CONTROLLED = ("passive", "lead", "lead_pd")
_CTRL_LABEL = {"passive": "passive", "lead": "lead on $z_p$ (eq. 20)", "lead_pd": "lead + PD (Tables 3, 4)"}
_CTRL_COLOR = {"passive": "C0", "lead": "C1", "lead_pd": "C2"}


def control_actuators(cfg: ReproConfig) -> ActuatorParams:
    """The paper's ideal actuators (``cfg.actuators`` with ``mode="ideal"``)."""
    return dataclasses.replace(cfg.actuators, mode="ideal")


def make_paper_env(cfg: ReproConfig, pod: bool = False, linear: bool = False, episode_s: float = 5.0,
                   scenario: str = "roughness", **env_kwargs):
    """A gymnasium env in the paper's setting: ideal actuators, exact state observations.

    QuarterSuspension-v0 (``linear`` selects eq. 9's magnetic spring) or HyperloopPod-v0,
    with ``cfg``'s parameters, speed and control step, and ``max_episode_steps`` matching
    ``episode_s``; ``env_kwargs`` go to ``gym.make``.
    """
    import gymnasium as gym

    import hyperloop_env

    n = int(round(episode_s / cfg.control_dt_s))
    kw = dict(actuators=control_actuators(cfg), observe="state", scenario=scenario, speed_m_s=cfg.speed_m_s,
              control_dt_s=cfg.control_dt_s, substeps=cfg.substeps, episode_s=episode_s, max_episode_steps=n)
    kw.update(env_kwargs)
    if pod:
        return gym.make(hyperloop_env.POD_ID, vehicle=cfg.vehicle, **kw)
    return gym.make(hyperloop_env.QUARTER_ID, quarter=cfg.quarter, linear=linear, **kw)


def make_paper_controller(name: str, env):
    """``baselines.make_controller`` with the paper's measurement (the lead on z_p, the PD on z_s)."""
    from baselines import make_controller

    return make_controller(name, env, **({"measurement": "z_p"} if name in ("lead", "lead_pd") else {}))


def _controller_map(ctrl) -> "Any":
    """A controller as a discrete map from its corner's observation block to ``[F_cmd, u_d]`` [N]."""
    import control

    if hasattr(ctrl, "output_map"):
        return ctrl.output_map()
    n = ctrl.spec.block_indices().shape[1]  # passive: the zero map
    return control.ss(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((2, 0)), np.zeros((2, n)), ctrl.control_dt_s)


def sampled_closed_loop(ctrl, quarter: QuarterParams | None = None):
    """Discrete closed loop of a (possibly varied) linear corner with ``ctrl`` designed on the nominal one.

    Returns ``(closed_loop, plant)``; input z_t (held over the step), outputs the
    observation block then ``[F_cmd, u_d]`` (:func:`baselines.design.close_loop`). With
    ``quarter=None`` this is ``ctrl.closed_loop()``.
    """
    from baselines import design

    spec = ctrl.spec
    plant = design.sampled_plant(quarter or spec.corner, spec.actuators, spec.control_dt_s, spec.observe)
    return design.close_loop(plant, _controller_map(ctrl)), plant


def closed_loop_track_response(ctrl, f_hz, quarter: QuarterParams | None = None) -> np.ndarray:
    """Frequency response from the track to the body acceleration the env reports, with ``ctrl`` in the loop.

    For a track ``z_t(t) = e^{jωt}`` the sampled closed loop responds at the samples
    exactly as the discrete system ``X_{k+1} = A_cl X_k + b_cl(ω) e^{jωkT}`` evaluated at
    ``z = e^{jωT}``: :func:`sampled_closed_loop` with its z_t input column corrected from
    "held over the step" to the exact ``Γ(ω) = ∫_0^T e^{A(T−τ)} b_t e^{jωτ} dτ`` (A, b_t
    of eq. 10; the observed z_t at the sample is exact already). The env's body
    acceleration is the mean over each step, ``(ż_s,k+1 − ż_s,k)/T``, so the result is
    ``(1 − z⁻¹)/T · Ẑ̇_s(ω)`` [m/s² per m]. For the passive loop this equals the
    continuous ``s² G_s(jω)`` times ``e^{−jωT/2} sinc(fT)`` (the boxcar average); the
    held-input approximation would differ by up to 3 % at 30 Hz. Alias images of the
    track spectrum above the Nyquist frequency are not included (they are negligible:
    the body's response falls off as 1/f there).
    """
    spec = ctrl.spec
    q = quarter or spec.corner
    dt = spec.control_dt_s
    cl, plant = sampled_closed_loop(ctrl, q)
    A = np.asarray(cl.A)
    b_held = np.asarray(cl.B)[:, 0].astype(complex)
    lin = physics.quarter_state_space(q)
    A4, b_t = np.asarray(lin.A), np.asarray(lin.B)[:, 0]
    lam, V = np.linalg.eig(A4)
    c = np.linalg.solve(V, b_t)
    w = 2.0 * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float))
    jw = 1j * w[:, None]
    phi = (np.exp(lam * dt) - np.exp(jw * dt)) / (lam - jw)  # ∫_0^T e^{λ(T−τ)} e^{jωτ} dτ per eigenvalue
    gamma = (phi * c) @ V.T  # (F, 4)
    b = np.tile(b_held, (w.size, 1))
    b[:, :4] += gamma - np.asarray(plant.B)[:4, 0]
    z = np.exp(1j * w * dt)
    n = A.shape[0]
    X = np.linalg.solve(z[:, None, None] * np.eye(n) - A, b[:, :, None])[:, :, 0]
    return (1.0 - 1.0 / z) / dt * X[:, 3]


def continuous_closed_loop(name: str, q: QuarterParams, actuator_reaction: str = "body"):
    """The continuous loop: eq. 10 with the continuous lead on z_p and PD on z_s (paper section 3).

    Input z_t; outputs ``[z_p, z_s, z̈_s]``. ``actuator_reaction="ground"`` applies the
    actuator force to m_p alone (as eq. 18's inner loop, which has only m_p), a
    diagnostic of where the paper's and our results part; ``"body"`` is the env's placement.
    """
    import control

    from baselines import design

    lin = physics.quarter_state_space(q)
    A4, B4 = np.asarray(lin.A), np.asarray(lin.B)
    Bu = B4[:, 1:].copy()
    if actuator_reaction == "ground":
        Bu[3, 0] = 0.0
    elif actuator_reaction != "body":
        raise ValueError(f"actuator_reaction must be 'body' or 'ground', got {actuator_reaction!r}")
    zero = control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)))
    lead = control.ss(-design.lead_tf()) if name in ("lead", "lead_pd") else zero
    pd = control.ss(design.pd_tf()) if name == "lead_pd" else zero
    K = control.append(lead, pd)  # [z_p, z_s] -> [F_a, u_d]
    Ak, Bk, Ck, Dk = (np.asarray(m, dtype=float) for m in (K.A, K.B, K.C, K.D))
    nk = Ak.shape[0]
    Cy = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    A = np.block([[A4 + Bu @ Dk @ Cy, Bu @ Ck.reshape(2, nk)], [Bk.reshape(nk, 2) @ Cy, Ak]])
    B = np.vstack([B4[:, :1], np.zeros((nk, 1))])
    c_acc = np.hstack([A4[3] + Bu[3] @ Dk @ Cy, Bu[3] @ Ck.reshape(2, nk)])
    C = np.vstack([np.eye(4 + nk)[0], np.eye(4 + nk)[2], c_acc])
    return control.ss(A, B, C, np.zeros((3, 1)), inputs=["z_t"], outputs=["z_p", "z_s", "a_s"])


def run_env_episode(env, policy, track_profile, seed: int = 0) -> dict:
    """One episode of ``policy`` (SB3 ``predict``) on ``env`` over a given track; signal histories by name.

    ``track_profile=None``: the env draws its scenario's track from ``seed``.

    Per-corner arrays have shape (T, n_corners): ``z_p``, ``zdot_p``, ``z_s``, ``zdot_s``,
    ``z_t`` (the state observation), ``body_acc_m_s2`` (mean over each step),
    ``suspension_travel_m``, ``air_gap_m``, ``actuator_force_N``, ``damper_force_N``;
    ``pitch_rad`` (T,), ``action`` (T, n_act), ``t_s`` (T,), ``termination``.
    """
    core = env.unwrapped.core
    idx = np.array([[i * 6 + j for j in range(6)] for i in range(core.n_corners)])  # design.STATE_BLOCK
    obs, info = env.reset(seed=seed, options=None if track_profile is None else {"track": track_profile})
    keys = ("body_acc_m_s2", "suspension_travel_m", "air_gap_m", "actuator_force_N", "damper_force_N")
    hist = {k: [] for k in keys}
    obs_hist, act_hist, pitch = [], [], []
    start, termination = True, "time_limit"
    while True:
        action, _ = policy.predict(obs, episode_start=start)
        start = False
        obs, _, terminated, truncated, info = env.step(action)
        obs_hist.append(np.asarray(obs, dtype=float)[idx])
        act_hist.append(np.asarray(action, dtype=float))
        pitch.append(info["pitch_rad"])
        for k in keys:
            hist[k].append(info[k])
        if terminated or truncated:
            termination = info["termination"] if terminated else "time_limit"
            break
    o = np.array(obs_hist)  # (T, n_c, 6)
    out = {k: np.array(v) for k, v in hist.items()}
    for j, name in enumerate(("z_p", "zdot_p", "z_s", "zdot_s", "z_t", "actuator_obs_N")):
        out[name] = o[:, :, j]
    out["pitch_rad"] = np.array(pitch)
    out["action"] = np.array(act_hist)
    out["t_s"] = core.control_dt_s * np.arange(1, o.shape[0] + 1)
    out["termination"] = termination
    return out


def _saturated_steps(rec: dict) -> int:
    """Steps where any action component was at the ±1 clip (the ideal damper's ±F_d range binds)."""
    return int(np.sum(np.any(np.abs(rec["action"]) >= 1.0 - 1e-6, axis=1)))


def _fmt_s(x: float) -> str:
    return f"{x:.2f} s" if math.isfinite(x) else "not settled in the window"


def _fmt_hz(x: float) -> str:
    return f"{x:.2f}" if math.isfinite(x) else "< 0.5 (fails at 0.5 Hz)"


def _dominant_mode(A_discrete, dt_s: float) -> dict:
    """Largest-|z| eigenvalue of a discrete loop: |z|, its frequency [Hz] and damping ratio (via s = ln z / T)."""
    ev = np.linalg.eigvals(np.asarray(A_discrete))
    z = ev[np.argmax(np.abs(ev))]
    s = np.log(complex(z)) / dt_s
    return {"abs_z": float(abs(z)), "frequency_hz": float(abs(s.imag) / (2 * np.pi)),
            "damping_ratio": float(-s.real / abs(s)) if abs(s) > 0 else 1.0}


def _overshoot_pct(y, final) -> float:
    """Overshoot above the steady state in % (0 for a response that never exceeds it)."""
    return float(max(0.0, 100.0 * (np.max(y) / final - 1.0)))


# -- Fig. 14: controlled step responses ---------------------------------------


def compute_controlled_steps(cfg: ReproConfig) -> dict:
    import control

    env = make_paper_env(cfg, linear=True)
    dt = cfg.control_dt_s
    n = int(round(cfg.controlled_step_window_s / dt)) + 1
    t = dt * np.arange(n)
    tc = np.arange(0.0, cfg.controlled_step_window_s + 0.5 * cfg.step_dt_s, cfg.step_dt_s)
    out = {"t_s": t, "t_continuous_s": tc, "plot_s": cfg.controlled_plot_s, "window_s": cfg.controlled_step_window_s,
           "dt_s": dt, "cases": {}}
    for name in CONTROLLED:
        ctrl = make_paper_controller(name, env)
        cl, _ = sampled_closed_loop(ctrl)
        i_zs, i_zp = cl.output_labels.index("z_s"), cl.output_labels.index("z_p")
        y = control.forced_response(cl, t, np.ones(n)).outputs  # unit step of z_t at t = 0 (a sample)
        final = float(np.real(control.dcgain(cl[i_zs, 0])))
        cont = continuous_closed_loop(name, cfg.quarter)
        yc = control.forced_response(cont[1, 0], tc, np.ones_like(tc)).outputs
        final_c = float(np.real(control.dcgain(cont[1, 0])))
        overshoot = _overshoot_pct(y[i_zs], final)
        out["cases"][name] = {
            "z_s": y[i_zs], "z_p": y[i_zp], "z_s_continuous": yc,
            "steady_state": final,
            "overshoot_pct": overshoot,
            "peak_time_s": float(t[np.argmax(y[i_zs])]) if overshoot > 0 else math.nan,  # none: monotone
            "dominant_mode": _dominant_mode(cl.A, dt),
            "settling_time_s": _settling_time(t, y[i_zs], final),
            "overshoot_pct_continuous": _overshoot_pct(yc, final_c),
            "max_abs_eigenvalue": float(np.abs(np.linalg.eigvals(np.asarray(cl.A))).max()),
            "max_real_pole_continuous": float(np.linalg.eigvals(np.asarray(cont.A)).real.max()),
            "peak_actuator_force_N_per_mm": 1e-3 * float(np.abs(y[cl.output_labels.index("F_cmd")]).max()),
            "peak_damper_command_N_per_mm": 1e-3 * float(np.abs(y[cl.output_labels.index("u_d")]).max()),
        }
    ground = continuous_closed_loop("lead", cfg.quarter, actuator_reaction="ground")
    yg = control.forced_response(ground[1, 0], tc, np.ones_like(tc)).outputs
    out["lead_overshoot_pct_reaction_to_ground"] = _overshoot_pct(yg, float(np.real(control.dcgain(ground[1, 0]))))
    out["z_s_lead_reaction_to_ground"] = yg
    return out


def _summary_controlled_steps(d: dict) -> dict:
    c = d["cases"]
    return {
        "controlled_step_overshoot_pct": {k: c[k]["overshoot_pct"] for k in CONTROLLED},
        "controlled_step": {
            "model": "discrete closed loop of the linear corner at the control step (baselines.design.sampled_plant "
                     "+ close_loop), ideal actuators, state observations; unit track step (1 mm normalised)",
            "window_s": d["window_s"],
            "steady_state": {k: c[k]["steady_state"] for k in CONTROLLED},
            "peak_time_s": {k: c[k]["peak_time_s"] for k in CONTROLLED},
            "dominant_mode": {k: c[k]["dominant_mode"] for k in CONTROLLED},
            "settling_time_2pct_s": {k: c[k]["settling_time_s"] for k in CONTROLLED},
            "closed_loop_max_abs_eigenvalue": {k: c[k]["max_abs_eigenvalue"] for k in CONTROLLED},
            "continuous_overshoot_pct": {k: c[k]["overshoot_pct_continuous"] for k in CONTROLLED},
            "continuous_max_real_pole": {k: c[k]["max_real_pole_continuous"] for k in CONTROLLED},
            "lead_overshoot_pct_if_actuator_reaction_to_ground": d["lead_overshoot_pct_reaction_to_ground"],
            "peak_actuator_force_N_per_mm": {k: c[k]["peak_actuator_force_N_per_mm"] for k in CONTROLLED},
            "peak_damper_command_N_per_mm": {k: c[k]["peak_damper_command_N_per_mm"] for k in CONTROLLED},
        },
    }


def _rows_controlled_steps(d: dict) -> list:
    c = d["cases"]
    return [
        Row("Controlled unit-step overshoot of z_s, lead + PD", "overdamped (Fig. 14)",
            f"{c['lead_pd']['overshoot_pct']:.1f} % (2 % settling {_fmt_s(c['lead_pd']['settling_time_s'])})",
            f"discrete closed loop at {1e3 * d['dt_s']:g} ms; continuous lead + PD: "
            f"{c['lead_pd']['overshoot_pct_continuous']:.1f} %; passive {c['passive']['overshoot_pct']:.1f} %"),
        Row("Controlled unit-step overshoot of z_s, lead on z_p", "reduced vs passive (Fig. 14, section 5)",
            f"{c['lead']['overshoot_pct']:.0f} % (peak at {c['lead']['peak_time_s']:.3f} s)",
            "differs: the actuator's reaction acts on the body (our placement), so feeding back the absolute z_p "
            "pushes the body; with the reaction taken to ground (eq. 18's m_p-only loop) the same continuous lead "
            f"gives {d['lead_overshoot_pct_reaction_to_ground']:.0f} %"),
        Row("Closed-loop max |eigenvalue| (passive, lead, lead + PD)", "stable (implied)",
            ", ".join(f"{c[k]['max_abs_eigenvalue']:.4f}" for k in CONTROLLED),
            "all inside the unit circle; the lead's slowest mode is a lightly damped body mode at "
            f"{c['lead']['dominant_mode']['frequency_hz']:.2f} Hz, ζ = {c['lead']['dominant_mode']['damping_ratio']:.3f} "
            "(passive: 3.10 Hz, ζ = 0.18)"),
    ]


def _plot_controlled_steps(d: dict, fig) -> None:
    ax = fig.subplots()
    t, tc = d["t_s"], d["t_continuous_s"]
    k, kc = t <= d["plot_s"] + 1e-9, tc <= d["plot_s"] + 1e-9
    for name in CONTROLLED:
        c = d["cases"][name]
        ax.step(t[k], c["z_s"][k], where="post", color=_CTRL_COLOR[name], label=f"{_CTRL_LABEL[name]} (200 Hz loop)")
        if name != "passive":
            ax.plot(tc[kc], c["z_s_continuous"][kc], color=_CTRL_COLOR[name], ls="--", lw=1,
                    label=f"{_CTRL_LABEL[name]}, continuous")
    ax.plot(tc[kc], d["z_s_lead_reaction_to_ground"][kc], color="C1", ls=":", lw=1,
            label="lead, continuous, actuator reaction to ground (diagnostic)")
    ax.axhline(1.0, color="0.5", ls=":", lw=1)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("secondary displacement $z_s$ per unit track step [m/m]")
    ax.set_title("Controlled $z_s$ step response: ideal actuators, state feedback (cf. paper Fig. 14)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


# -- Fig. 15: controlled uncertainty ------------------------------------------


def _corner_factors(spread: float) -> list:
    """Nominal, then the 8 corners of ±spread on (m_p, m_s, Λ_L)."""
    s = spread
    return [(1.0, 1.0, 1.0)] + [(a, b, c) for a in (1 - s, 1 + s) for b in (1 - s, 1 + s) for c in (1 - s, 1 + s)]


def compute_controlled_uncertainty(cfg: ReproConfig) -> dict:
    import control

    env = make_paper_env(cfg, linear=True)
    dt = cfg.control_dt_s
    n = int(round(cfg.controlled_step_window_s / dt)) + 1
    t = dt * np.arange(n)
    out = {"t_s": t, "spread": cfg.uncertainty_spread, "plot_s": cfg.controlled_plot_s, "controllers": {}}
    for name in ("lead", "lead_pd"):
        ctrl = make_paper_controller(name, env)  # designed on the nominal corner
        cases = []
        for fp, fs, fl in _corner_factors(cfg.uncertainty_spread):
            cl, _ = sampled_closed_loop(ctrl, cfg.quarter.scaled(fp, fs, fl))
            i_zs = cl.output_labels.index("z_s")
            ev = np.abs(np.linalg.eigvals(np.asarray(cl.A))).max()
            z_s = control.forced_response(cl[i_zs, 0], t, np.ones(n)).outputs
            final = float(np.real(control.dcgain(cl[i_zs, 0])))
            cases.append({"m_p_factor": fp, "m_s_factor": fs, "Lambda_L_factor": fl,
                          "max_abs_eigenvalue": float(ev), "stable": bool(ev < 1.0),
                          "overshoot_pct": _overshoot_pct(z_s, final), "settling_time_s": _settling_time(t, z_s, final),
                          "z_s": z_s})
        out["controllers"][name] = cases
    return out


def _summary_controlled_uncertainty(d: dict) -> dict:
    out = {"spread": d["spread"], "model": "nominal controller, sampled corner with varied m_p, m_s, Λ_L"}
    for name, cases in d["controllers"].items():
        out[name] = {
            "n_cases": len(cases),
            "all_stable": all(c["stable"] for c in cases),
            "max_abs_eigenvalue": max(c["max_abs_eigenvalue"] for c in cases),
            "overshoot_pct_range": [min(c["overshoot_pct"] for c in cases), max(c["overshoot_pct"] for c in cases)],
            "settling_time_2pct_s_range": [min(c["settling_time_s"] for c in cases),
                                           max(c["settling_time_s"] for c in cases)],
            "cases": [{k: v for k, v in c.items() if k != "z_s"} for c in cases],
        }
    return {"controlled_uncertainty": out}


def _rows_controlled_uncertainty(d: dict) -> list:
    rows = []
    for name, cases in d["controllers"].items():
        os_ = [c["overshoot_pct"] for c in cases]
        ts = [c["settling_time_s"] for c in cases]
        rows.append(Row(
            f"±{100 * d['spread']:.0f} % on m_p, m_s, Λ_L with {_CTRL_LABEL[name].split(' (')[0]} "
            f"({len(cases) - 1} corners + nominal)",
            "\"no negative influence on the control performance\" (Fig. 15)",
            f"all stable: {all(c['stable'] for c in cases)}; max |z| = {max(c['max_abs_eigenvalue'] for c in cases):.4f}; "
            f"overshoot {min(os_):.1f} – {max(os_):.1f} %",
            f"2 % settling {_fmt_s(min(ts))} – {_fmt_s(max(ts))} (10 s window); controller designed on the "
            "nominal model"))
    return rows


def _plot_controlled_uncertainty(d: dict, fig) -> None:
    axes = fig.subplots(1, 2, sharey=True)
    t = d["t_s"]
    k = t <= d["plot_s"] + 1e-9
    for ax, (name, cases), panel in zip(axes, d["controllers"].items(), "ab"):
        for c in cases[1:]:
            lab = f"m_p×{c['m_p_factor']:.1f}, m_s×{c['m_s_factor']:.1f}, Λ_L×{c['Lambda_L_factor']:.1f}"
            ax.plot(t[k], c["z_s"][k], lw=1, alpha=0.85, label=lab)
        ax.plot(t[k], cases[0]["z_s"][k], color="k", lw=2, label="nominal")
        ax.axhline(1.0, color="0.5", ls=":", lw=1)
        ax.set_title(f"({panel}) {_CTRL_LABEL[name]}")
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("$z_s$ per unit track step [m/m]")
    axes[1].legend(fontsize=7, ncol=1, loc="lower right")
    fig.suptitle(f"Controlled $z_s$ step responses, ±{100 * d['spread']:.0f} % on $m_p$, $m_s$, $\\Lambda_L$, "
                 "controller designed on the nominal model (cf. paper Fig. 15)")


# -- Fig. 16: acceleration PSD vs UTACV ---------------------------------------


def compute_controlled_psd(cfg: ReproConfig) -> dict:
    from . import criteria, spectra

    env = make_paper_env(cfg, linear=True)
    res = cfg.psd_resolution_hz
    nyq = 0.5 / cfg.control_dt_s
    f = res * np.arange(1, int(math.floor(nyq / res)))  # up to just below the control Nyquist
    G_t = spectra.track_displacement_psd_hz(f, cfg.roughness_A_m, cfg.speed_m_s)
    curve = criteria.utacv_curve()
    band = cfg.utacv_band_hz
    wk2 = criteria.weighting_magnitude(f, "wk") ** 2
    keep = (f >= band[0]) & (f <= band[1])
    out = {"f_hz": f, "track_psd_m2_per_hz": G_t, "band_hz": band, "roughness_A_m": cfg.roughness_A_m,
           "speed_m_s": cfg.speed_m_s, "utacv_f_hz": curve.frequencies_hz, "utacv_g2_per_hz": curve.psd_limit_g2_per_hz,
           "cases": {}}

    def assess(psd_si):
        a = spectra.utacv_assessment(spectra.Psd(f, spectra.to_g2_per_hz(psd_si), spectra.UNITS_G2), curve, band)
        return a

    g = criteria.STANDARD_GRAVITY_M_S2
    for name in CONTROLLED:
        ctrl = make_paper_controller(name, env)
        psd = np.abs(closed_loop_track_response(ctrl, f)) ** 2 * G_t
        h_c = np.asarray(continuous_closed_loop(name, cfg.quarter)[2, 0](2j * np.pi * f)).ravel()
        psd_c = np.abs(h_c) ** 2 * G_t
        a, a_c = assess(psd), assess(psd_c)
        # the paper's eq. 17 as printed divides (m/s²)²/Hz by g once: 9.81 x our g²/Hz
        a_lit = spectra.utacv_assessment(spectra.Psd(f, psd / g, spectra.UNITS_G2), curve, band)
        out["cases"][name] = {
            "psd_g2_per_hz": spectra.to_g2_per_hz(psd), "psd_continuous_g2_per_hz": spectra.to_g2_per_hz(psd_c),
            "met_up_to_hz": a.met_up_to_hz, "worst_ratio": a.worst_ratio, "worst_frequency_hz": a.worst_frequency_hz,
            "met_up_to_hz_continuous": a_c.met_up_to_hz, "met_up_to_hz_if_divided_by_g": a_lit.met_up_to_hz,
            "rms_in_band_m_s2": float(np.sqrt(np.trapezoid(psd[keep], f[keep]))),
            "wk_rms_m_s2": float(np.sqrt(np.trapezoid(psd * wk2, f))),
        }
        # the same loop in the linear env (the env's ideal ranges: ±50 kN actuator, ±20 kN damper command)
        sim_env = make_paper_env(cfg, linear=True, episode_s=cfg.psd_env_check_s, roughness_A_m=cfg.roughness_A_m)
        rec = run_env_episode(sim_env, make_paper_controller(name, sim_env), None, seed=cfg.white_noise_seed)
        sim_env.close()
        acc = rec["body_acc_m_s2"][:, 0]
        est = spectra.welch_psd(acc[int(round(2.0 / cfg.control_dt_s)):], 1.0 / cfg.control_dt_s)
        fw = est.frequencies_hz
        pred = np.abs(closed_loop_track_response(ctrl, fw[fw > 0])) ** 2 * spectra.track_displacement_psd_hz(
            fw[fw > 0], cfg.roughness_A_m, cfg.speed_m_s)
        sim = est.psd[fw > 0]
        ratios = {}
        for lo, hi in ((1.0, 8.0), (8.0, 30.0)):
            k = (fw[fw > 0] >= lo) & (fw[fw > 0] < hi)
            ratios[f"{lo:g}-{hi:g}_hz"] = float(sim[k].sum() / pred[k].sum())
        out["cases"][name].update({
            "env_band_power_over_analytic": ratios,
            "env_saturated_fraction": _saturated_steps(rec) / acc.size,
            "env_wk_rms_m_s2": float(criteria.weighted_rms(acc, 1.0 / cfg.control_dt_s, kind="wk", skip_s=2.0)),
            "env_termination": rec["termination"],
        })
    out["env_check_s"] = cfg.psd_env_check_s
    return out


def _summary_controlled_psd(d: dict) -> dict:
    c = d["cases"]
    return {
        "utacv_met_up_to_hz": {k: c[k]["met_up_to_hz"] for k in CONTROLLED},
        "controlled_psd": {
            "model": "|H(e^{jωT})|² G_t(f): H from the track to the per-step mean body acceleration of the discrete "
                     "closed loop (exact track input over the step), G_t = track_displacement_psd_hz (eq. 17 form); "
                     "(m/s²)²/Hz divided by g² for g²/Hz",
            "roughness_A_m": d["roughness_A_m"],
            "speed_m_s": d["speed_m_s"],
            "band_hz": list(d["band_hz"]),
            "utacv_worst_ratio": {k: c[k]["worst_ratio"] for k in CONTROLLED},
            "utacv_worst_frequency_hz": {k: c[k]["worst_frequency_hz"] for k in CONTROLLED},
            "utacv_met_up_to_hz_continuous": {k: c[k]["met_up_to_hz_continuous"] for k in CONTROLLED},
            "utacv_met_up_to_hz_if_divided_by_g": {k: c[k]["met_up_to_hz_if_divided_by_g"] for k in CONTROLLED},
            "rms_in_band_m_s2": {k: c[k]["rms_in_band_m_s2"] for k in CONTROLLED},
            "wk_rms_m_s2": {k: c[k]["wk_rms_m_s2"] for k in CONTROLLED},
            "env_check": {
                "model": "QuarterSuspension-v0, linear, actuators='ideal' (±50 kN, damper command ±20 kN), "
                         "observe='state', roughness, one episode, Wk r.m.s. after 2 s",
                "duration_s": d["env_check_s"],
                "saturated_fraction": {k: c[k]["env_saturated_fraction"] for k in CONTROLLED},
                "band_power_over_analytic": {k: c[k]["env_band_power_over_analytic"] for k in CONTROLLED},
                "wk_rms_m_s2": {k: c[k]["env_wk_rms_m_s2"] for k in CONTROLLED},
                "termination": {k: c[k]["env_termination"] for k in CONTROLLED},
            },
        },
    }


def _rows_controlled_psd(d: dict) -> list:
    c = d["cases"]
    met = ", ".join(_fmt_hz(c[k]["met_up_to_hz"]) for k in CONTROLLED)
    return [
        Row("UTACV met from 0.5 Hz up to [Hz] (passive, lead, lead + PD)",
            "\"met for the frequencies up to 4 Hz\" (Fig. 16, section 5), for the controllers", met,
            f"differs (A = {d['roughness_A_m']:g} m, V = {d['speed_m_s']:g} m/s, eq. 17 in (m/s²)²/Hz ÷ g²). Not "
            "from the units: the paper's ÷ g would make the PSD 9.81× higher (met up to "
            + ", ".join(_fmt_hz(c[k]["met_up_to_hz_if_divided_by_g"]) for k in CONTROLLED)
            + " Hz). The UTACV level is an inference (REFERENCE.md §4), and the lead on z_p is worse than passive "
            "here (see the step row). Continuous loops: "
            + ", ".join(_fmt_hz(c[k]["met_up_to_hz_continuous"]) for k in CONTROLLED) + " Hz"),
        Row("Worst PSD / UTACV ratio over 0.5–20 Hz (passive, lead, lead + PD)",
            "\"the criterion is still exceeded\"",
            ", ".join(f"{c[k]['worst_ratio']:.0f} at {c[k]['worst_frequency_hz']:.1f} Hz" for k in CONTROLLED),
            "the lead on z_p sharpens the body resonance; the PD removes it and leaves a peak at "
            f"{c['lead_pd']['worst_frequency_hz']:.1f} Hz"),
        Row("Analytic Wk-weighted r.m.s. body acceleration (passive, lead, lead + PD)",
            "\"significant decrease in PSD for an active system\"",
            ", ".join(f"{c[k]['wk_rms_m_s2']:.2f}" for k in CONTROLLED) + " m/s²",
            "ISO 2631-1 Wk on the analytic PSD, 0–100 Hz"),
        Row("Same loops in the linear env on roughness: Wk r.m.s. (passive, lead, lead + PD)", "—",
            ", ".join(f"{c[k]['env_wk_rms_m_s2']:.2f}" for k in CONTROLLED) + " m/s²",
            f"one {d['env_check_s']:g} s episode; the analytic PSD assumes unlimited actuators: in the env's ideal "
            f"mode the PD's damper command is at its ±20 kN clip in {100 * c['lead_pd']['env_saturated_fraction']:.0f} % "
            "of the steps (the PD on the absolute z_s fights the long track waves): simulated / analytic power "
            + ", ".join(f"{v:.2f} at {b.replace('_hz', ' Hz')}" for b, v in c["lead_pd"]["env_band_power_over_analytic"].items())
            + " (passive: " + ", ".join(f"{v:.2f}" for v in c["passive"]["env_band_power_over_analytic"].values())
            + "); tests/test_closed_loop_psd.py checks the unsaturated loop"),
    ]


def _plot_controlled_psd(d: dict, fig) -> None:
    ax = fig.subplots()
    f = d["f_hz"]
    for name in CONTROLLED:
        c = d["cases"][name]
        ax.loglog(f, c["psd_g2_per_hz"], color=_CTRL_COLOR[name],
                  label=f"{_CTRL_LABEL[name]} (200 Hz loop; met to {_fmt_hz(c['met_up_to_hz'])} Hz)")
        ax.loglog(f, c["psd_continuous_g2_per_hz"], color=_CTRL_COLOR[name], ls="--", lw=1,
                  label=f"{_CTRL_LABEL[name]}, continuous" + (" (eq. 17)" if name == "passive" else ""))
    ax.loglog(d["utacv_f_hz"], d["utacv_g2_per_hz"], color="k", lw=2, label="UTACV limit")
    ax.axvspan(d["band_hz"][0], d["band_hz"][1], color="0.9", zorder=0)
    ax.set_xlim(0.1, 100)
    ax.set_ylim(1e-7, 1e0)
    ax.set_xlabel("frequency f [Hz]")
    ax.set_ylabel("body acceleration PSD [g²/Hz]")
    ax.set_title(f"Body acceleration PSD, V = {d['speed_m_s']:g} m/s, A = {d['roughness_A_m']:g} m "
                 "(eq. 17 ÷ g²; cf. paper Fig. 16)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)


# -- Fig. 17, 19: controlled 5 mm bump on the quarter --------------------------


def compute_controlled_quarter_bump(cfg: ReproConfig) -> dict:
    b_s = cfg.quarter.secondary_damping_N_s_per_m
    out = {"bump_amplitude_m": cfg.bump_amplitude_m, "bump_length_m": cfg.bump_length_m,
           "speed_m_s": cfg.speed_m_s, "cases": {}}
    for name in CONTROLLED:
        case = {}
        for label, linear in (("nonlinear", False), ("linear", True)):
            env = make_paper_env(cfg, linear=linear, episode_s=cfg.bump_duration_s)
            rec = run_env_episode(env, make_paper_controller(name, env), cfg.bump)
            env.close()
            rec["damper_control_N"] = rec["damper_force_N"] - b_s * (rec["zdot_s"] - rec["zdot_p"])
            case[label] = rec
        nl, li = case["nonlinear"], case["linear"]
        pk_nl, pk_li = float(np.abs(nl["z_s"]).max()), float(np.abs(li["z_s"]).max())
        case.update({
            "peak_z_s_nonlinear_m": pk_nl, "peak_z_s_linear_m": pk_li,
            "nonlinear_vs_linear_rel_diff": (pk_nl - pk_li) / pk_li,
            "peak_z_p_m": float(np.abs(nl["z_p"]).max()),
            "peak_body_acc_m_s2": float(np.abs(nl["body_acc_m_s2"]).max()),
            "peak_actuator_force_N": float(np.abs(nl["actuator_force_N"]).max()),
            "peak_damper_control_N": float(np.abs(nl["damper_control_N"]).max()),
            "max_travel_m": float(np.abs(nl["suspension_travel_m"]).max()),
            "min_air_gap_m": float(nl["air_gap_m"].min()),
            "saturated_steps": _saturated_steps(nl),
            "termination": nl["termination"],
        })
        out["cases"][name] = case
    return out


def _summary_controlled_quarter_bump(d: dict) -> dict:
    A = d["bump_amplitude_m"]
    keys = ("peak_z_s_nonlinear_m", "peak_z_s_linear_m", "nonlinear_vs_linear_rel_diff", "peak_z_p_m",
            "peak_body_acc_m_s2", "peak_actuator_force_N", "peak_damper_control_N", "max_travel_m", "min_air_gap_m",
            "saturated_steps", "termination")
    out = {name: {k: c[k] for k in keys} for name, c in d["cases"].items()}
    for name, c in d["cases"].items():
        out[name]["peak_z_s_over_bump"] = c["peak_z_s_nonlinear_m"] / A
    return {"controlled_quarter_bump": {"bump_amplitude_m": A, "bump_length_m": d["bump_length_m"],
                                        "model": "QuarterSuspension-v0, ideal actuators, observe='state'", **out}}


def _rows_controlled_quarter_bump(d: dict) -> list:
    c, A = d["cases"], d["bump_amplitude_m"]
    sat = c["lead_pd"]["saturated_steps"]
    return [
        Row("5 mm bump: peak z_s / bump (passive, lead, lead + PD)",
            "passive amplified; lead \"much smaller\"; lead + PD \"negligible\" (Fig. 17)",
            ", ".join(f"{c[k]['peak_z_s_nonlinear_m'] / A:.2f}" for k in CONTROLLED),
            "lead differs (our force placement, see the step row); nonlinear env"
            + (f"; the PD's damper command reaches the ideal ±F_d range in {sat} steps" if sat else "")),
        Row("5 mm bump: peak body acceleration (passive, lead, lead + PD)", "not printed (Fig. 17)",
            ", ".join(f"{c[k]['peak_body_acc_m_s2']:.2f}" for k in CONTROLLED) + " m/s²",
            "mean over each 5 ms step, as the env reports it"),
        Row("Nonlinear vs linear peak z_s with control (lead, lead + PD)",
            "nonlinear \"slightly bigger\", \"minor differences\" (Fig. 19)",
            ", ".join(f"{100 * c[k]['nonlinear_vs_linear_rel_diff']:+.1f} %" for k in ("lead", "lead_pd")),
            f"passive {100 * c['passive']['nonlinear_vs_linear_rel_diff']:+.1f} %"),
    ]


def _plot_controlled_quarter_bump(d: dict, fig) -> None:
    ax_z, ax_a = fig.subplots(1, 2)
    p = d["cases"]["passive"]["nonlinear"]
    ax_z.plot(p["t_s"], 1e3 * p["z_t"][:, 0], color="0.5", ls=":", label="track $z_t$")
    for name in CONTROLLED:
        r = d["cases"][name]["nonlinear"]
        ax_z.plot(r["t_s"], 1e3 * r["z_s"][:, 0], color=_CTRL_COLOR[name], label=_CTRL_LABEL[name])
        ax_a.plot(r["t_s"], r["body_acc_m_s2"][:, 0], color=_CTRL_COLOR[name], label=_CTRL_LABEL[name])
    ax_z.set_ylabel("secondary displacement $z_s$ [mm]")
    ax_z.set_title("(a) body displacement")
    ax_a.set_ylabel("body acceleration (mean per 5 ms step) [m/s²]")
    ax_a.set_title("(b) body acceleration")
    for ax in (ax_z, ax_a):
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Quarter suspension over a {1e3 * d['bump_amplitude_m']:g} mm half-sine bump at {d['speed_m_s']:g} m/s, "
                 "nonlinear, ideal actuators (cf. paper Fig. 17)")


def _plot_controlled_nonlinear_vs_linear(d: dict, fig) -> None:
    axes = fig.subplots(1, 3, sharey=True)
    for ax, name, panel in zip(axes, CONTROLLED, "abc"):
        c = d["cases"][name]
        ax.plot(c["nonlinear"]["t_s"], 1e3 * c["nonlinear"]["z_s"][:, 0], color=_CTRL_COLOR[name], label="nonlinear")
        ax.plot(c["linear"]["t_s"], 1e3 * c["linear"]["z_s"][:, 0], color="k", ls="--", lw=1, label="linear (eq. 9)")
        ax.set_title(f"({panel}) {_CTRL_LABEL[name]}: {100 * c['nonlinear_vs_linear_rel_diff']:+.1f} % peak")
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("secondary displacement $z_s$ [mm]")
    fig.suptitle(f"Nonlinear vs linearised quarter suspension on the {1e3 * d['bump_amplitude_m']:g} mm bump, "
                 "with control (cf. paper Fig. 19)")


# -- Fig. 18: controlled white-noise roughness ---------------------------------


def compute_controlled_white_noise(cfg: ReproConfig) -> dict:
    import scipy.signal

    b_s = cfg.quarter.secondary_damping_N_s_per_m
    dur = cfg.white_noise_duration_s
    length = cfg.speed_m_s * dur * 1.1 + 30.0  # as the env sizes its tracks
    profile = track.white_noise(np.random.default_rng(cfg.white_noise_seed), length, peak_m=1e-3,
                                speed_m_s=cfg.speed_m_s)
    out = {"duration_s": dur, "seed": cfg.white_noise_seed, "speed_m_s": cfg.speed_m_s, "cases": {}}
    for name in CONTROLLED:
        env = make_paper_env(cfg, episode_s=dur)
        rec = run_env_episode(env, make_paper_controller(name, env), profile)
        env.close()
        rec["damper_control_N"] = rec["damper_force_N"] - b_s * (rec["zdot_s"] - rec["zdot_p"])
        rec.update({
            "rms_z_s_m": float(np.std(rec["z_s"])), "peak_z_s_m": float(np.abs(rec["z_s"]).max()),
            "rms_z_t_m": float(np.std(rec["z_t"])), "peak_z_t_m": float(np.abs(rec["z_t"]).max()),
            "rms_body_acc_m_s2": float(np.sqrt(np.mean(rec["body_acc_m_s2"] ** 2))),
            "max_travel_m": float(np.abs(rec["suspension_travel_m"]).max()),
            "rms_actuator_force_N": float(np.sqrt(np.mean(rec["actuator_force_N"] ** 2))),
            "rms_damper_control_N": float(np.sqrt(np.mean(rec["damper_control_N"] ** 2))),
        })
        out["cases"][name] = rec
    z = out["cases"]["passive"]["z_s"][:, 0]
    fs = 1.0 / cfg.control_dt_s
    fz, pz = scipy.signal.periodogram(z - z.mean(), fs=fs, window="hann", nfft=16 * z.size)
    k = fz > 0.5
    out["passive_dominant_period_s"] = float(1.0 / fz[k][np.argmax(pz[k])])
    return out


def _summary_controlled_white_noise(d: dict) -> dict:
    keys = ("rms_z_s_m", "peak_z_s_m", "rms_z_t_m", "peak_z_t_m", "rms_body_acc_m_s2", "max_travel_m",
            "rms_actuator_force_N", "rms_damper_control_N", "termination")
    return {"controlled_white_noise": {
        "duration_s": d["duration_s"], "seed": d["seed"], "peak_track_m": 1e-3,
        "passive_dominant_period_s": d["passive_dominant_period_s"],
        **{name: {k: c[k] for k in keys} for name, c in d["cases"].items()},
    }}


def _rows_controlled_white_noise(d: dict) -> list:
    c = d["cases"]
    return [
        Row("1 mm white noise: r.m.s. z_s / r.m.s. z_t (passive, lead, lead + PD)",
            "lead + PD \"much smaller than input signal amplitude\" (Fig. 18a)",
            ", ".join(f"{c[k]['rms_z_s_m'] / c[k]['rms_z_t_m']:.2f}" for k in CONTROLLED),
            f"{d['duration_s']:g} s, 50 Hz band-limited (our choice), same track for all"),
        Row("1 mm white noise: dominant period of the passive z_s", "≈ 0.4 s (section 4)",
            f"{d['passive_dominant_period_s']:.2f} s", "the body mode is at 3.1 Hz (0.32 s)"),
        Row("1 mm white noise: r.m.s. body acceleration (passive, lead, lead + PD)",
            "\"small for all suspension configurations\" (Fig. 18a)",
            ", ".join(f"{c[k]['rms_body_acc_m_s2']:.3f}" for k in CONTROLLED) + " m/s²", ""),
        Row("1 mm white noise: r.m.s. actuator / damper control force (lead + PD)", "Fig. 18b (curves only)",
            f"{c['lead_pd']['rms_actuator_force_N']:.0f} N / {c['lead_pd']['rms_damper_control_N']:.0f} N",
            f"max travel {1e3 * c['lead_pd']['max_travel_m']:.2f} mm"),
    ]


def _plot_controlled_white_noise(d: dict, fig) -> None:
    (ax_z, ax_a), (ax_x, ax_f) = fig.subplots(2, 2, sharex=True)
    p = d["cases"]["passive"]
    ax_z.plot(p["t_s"], 1e3 * p["z_t"][:, 0], color="0.7", lw=0.8, label="track $z_t$")
    for name in CONTROLLED:
        r = d["cases"][name]
        col = _CTRL_COLOR[name]
        ax_z.plot(r["t_s"], 1e3 * r["z_s"][:, 0], color=col, lw=1, label=_CTRL_LABEL[name])
        ax_a.plot(r["t_s"], r["body_acc_m_s2"][:, 0], color=col, lw=0.8, label=_CTRL_LABEL[name])
        ax_x.plot(r["t_s"], 1e3 * r["suspension_travel_m"][:, 0], color=col, lw=0.8, label=_CTRL_LABEL[name])
        if name != "passive":
            ax_f.plot(r["t_s"], 1e-3 * r["actuator_force_N"][:, 0], color=col, lw=0.8, label=f"{name}: actuator $F_a$")
        if name == "lead_pd":
            ax_f.plot(r["t_s"], 1e-3 * r["damper_control_N"][:, 0], color="C3", lw=0.8,
                      label="lead_pd: damper control force $u_d$")
    ax_z.set_ylabel("displacement [mm]")
    ax_z.set_title("(a) body displacement $z_s$")
    ax_a.set_ylabel("body acceleration [m/s²]")
    ax_a.set_title("(a) body acceleration (mean per step)")
    ax_x.set_ylabel("deflection $z_s - z_p$ [mm]")
    ax_x.set_title("(b) suspension deflection")
    ax_f.set_ylabel("force [kN]")
    ax_f.set_title("(b) feedback forces of the active elements")
    for ax in (ax_z, ax_a, ax_x, ax_f):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    for ax in (ax_x, ax_f):
        ax.set_xlabel("time t [s]")
    fig.suptitle(f"Quarter suspension on 1 mm-peak white-noise roughness at {d['speed_m_s']:g} m/s, nonlinear, "
                 "ideal actuators (cf. paper Fig. 18)")


# -- Fig. 20, 21: the 3-DOF pod with control -----------------------------------


def compute_controlled_pod_bump(cfg: ReproConfig) -> dict:
    dur = cfg.pod_bump_controlled_duration_s
    half = 0.5 * cfg.vehicle.spacing_m
    t_arrival = (cfg.bump_start_m - half) / cfg.speed_m_s  # the bump reaches the front corner
    out = {"duration_s": dur, "t_arrival_s": t_arrival, "speed_m_s": cfg.speed_m_s,
           "bump_amplitude_m": cfg.bump_amplitude_m, "cases": {}}
    for name in CONTROLLED:
        env = make_paper_env(cfg, pod=True, episode_s=dur)
        rec = run_env_episode(env, make_paper_controller(name, env), cfg.bump)
        env.close()
        pitch = np.degrees(rec["pitch_rad"])
        peak = float(np.abs(pitch).max())
        big = np.nonzero(np.abs(pitch) > 0.1 * peak)[0]
        if big.size == 0:
            settle = 0.0
        elif big[-1] + 1 >= pitch.size:
            settle = math.inf  # not within the window
        else:
            settle = float(rec["t_s"][big[-1] + 1] - t_arrival)
        rec.update({"pitch_deg": pitch, "peak_pitch_deg": peak,
                    "peak_pitch_time_s": float(rec["t_s"][np.argmax(np.abs(pitch))]),
                    "pitch_settling_s": settle,
                    "peak_heave_m": float(np.abs(rec["z_s"].mean(axis=1)).max()),
                    "peak_body_acc_m_s2": float(np.abs(rec["body_acc_m_s2"]).max()),
                    "saturated_steps": _saturated_steps(rec)})
        out["cases"][name] = rec
    return out


def _summary_controlled_pod_bump(d: dict) -> dict:
    c = d["cases"]
    keys = ("peak_pitch_time_s", "pitch_settling_s", "peak_heave_m", "peak_body_acc_m_s2", "saturated_steps",
            "termination")
    return {
        "pitch_peak_deg": {k: c[k]["peak_pitch_deg"] for k in CONTROLLED},
        "controlled_pod_bump": {
            "duration_s": d["duration_s"],
            "model": "HyperloopPod-v0 (nonlinear), ideal actuators, observe='state'",
            "pitch_settling_definition": "time from the bump's arrival under the front corner until |θ| stays below "
                                         "10 % of its peak (null: not within the window)",
            **{name: {k: c[name][k] for k in keys} for name in CONTROLLED},
        },
    }


def _rows_controlled_pod_bump(d: dict) -> list:
    c = d["cases"]
    return [
        Row("3-DOF bump: peak pitch (passive, lead, lead + PD)", "below 0.04° passive, below 0.01° controlled (Fig. 20)",
            ", ".join(f"{c[k]['peak_pitch_deg']:.4f}°" for k in CONTROLLED),
            f"lead differs: its lightly damped 2.4 Hz heave mode drives the pitch mode (same frequency at "
            f"L = 2√(I/m)) through the drag moment; the lead's pitch peaks at {c['lead']['peak_pitch_time_s']:.2f} s"),
        Row("3-DOF bump: pitch settling (passive, lead, lead + PD)", "≈ 0.2 s with the controllers (Fig. 20)",
            ", ".join(_fmt_s(c[k]["pitch_settling_s"]) for k in CONTROLLED),
            f"from the bump's arrival to |θ| < 10 % of its peak, {d['duration_s']:g} s window"),
    ]


def _plot_controlled_pod_bump(d: dict, fig) -> None:
    ax_z, ax_p = fig.subplots(1, 2)
    for name in CONTROLLED:
        r = d["cases"][name]
        ax_z.plot(r["t_s"], 1e3 * r["z_s"].mean(axis=1), color=_CTRL_COLOR[name], label=_CTRL_LABEL[name])
        ax_p.plot(r["t_s"], r["pitch_deg"], color=_CTRL_COLOR[name], label=_CTRL_LABEL[name])
    for y in (0.04, -0.04):
        ax_p.axhline(y, color="0.5", ls=":", lw=1)
    for y in (0.01, -0.01):
        ax_p.axhline(y, color="0.5", ls="--", lw=0.8)
    ax_p.text(0.99, 0.02, "paper: |θ| < 0.04° passive (dotted), < 0.01° controlled (dashed)", fontsize=7,
              ha="right", transform=ax_p.transAxes)
    ax_z.set_ylabel("heave of the centre of mass [mm]")
    ax_z.set_title("(a) heave")
    ax_p.set_ylabel("pitch angle θ [deg] (nose up +)")
    ax_p.set_title("(b) pitch")
    for ax in (ax_z, ax_p):
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"3-DOF pod over the {1e3 * d['bump_amplitude_m']:g} mm bump at {d['speed_m_s']:g} m/s, "
                 "ideal actuators (cf. paper Fig. 20)")


def compute_controlled_combined_sines(cfg: ReproConfig) -> dict:
    dur = cfg.combined_duration_s
    amps, freqs = (2e-3, 1e-3), (0.05, 9.0)
    profile = track.sines(amps, freqs, speed_m_s=cfg.speed_m_s)
    L = cfg.vehicle.spacing_m
    out = {"duration_s": dur, "amplitudes_m": amps, "frequencies_hz": freqs, "speed_m_s": cfg.speed_m_s,
           "skip_s": cfg.combined_skip_s, "cases": {}}
    dt = cfg.control_dt_s
    w = int(round(1.0 / dt))  # 1 s moving average: keeps the 0.05 Hz slope, removes the 9 Hz and the body modes
    kernel = np.ones(w) / w
    for name in CONTROLLED:
        env = make_paper_env(cfg, pod=True, episode_s=dur)
        rec = run_env_episode(env, make_paper_controller(name, env), profile)
        env.close()
        pitch = rec["pitch_rad"]
        track_pitch = (rec["z_t"][:, 0] - rec["z_t"][:, 1]) / L  # geometric pitch of the track under the corners
        lp_p = np.convolve(pitch, kernel, mode="same")
        lp_t = np.convolve(track_pitch, kernel, mode="same")
        k = (rec["t_s"] >= cfg.combined_skip_s) & (rec["t_s"] <= rec["t_s"][-1] - 0.5)  # past the transient
        X = np.column_stack([lp_t[k], np.ones(k.sum())])
        (gain, offset), *_ = np.linalg.lstsq(X, lp_p[k], rcond=None)
        r2 = float(1.0 - np.sum((lp_p[k] - X @ [gain, offset]) ** 2) / np.sum((lp_p[k] - lp_p[k].mean()) ** 2))
        rec.update({"pitch_deg": np.degrees(pitch), "track_pitch_deg": np.degrees(track_pitch),
                    "slow_pitch_deg": np.degrees(lp_p), "slow_track_pitch_deg": np.degrees(lp_t),
                    "slow_pitch_offset_deg": float(np.degrees(offset)), "fit_mask": k,
                    "peak_pitch_deg": float(np.degrees(np.abs(pitch).max())),
                    "peak_heave_m": float(np.abs(rec["z_s"].mean(axis=1)).max()),
                    "rms_body_acc_m_s2": float(np.sqrt(np.mean(rec["body_acc_m_s2"] ** 2))),
                    "slow_pitch_over_track_slope": float(gain), "slow_pitch_r2": r2,
                    "stable": bool(rec["termination"] == "time_limit"
                                   and np.all(np.isfinite(rec["z_s"])) and np.all(np.isfinite(pitch)))})
        out["cases"][name] = rec
    return out


def _summary_controlled_combined_sines(d: dict) -> dict:
    keys = ("peak_pitch_deg", "peak_heave_m", "rms_body_acc_m_s2", "slow_pitch_over_track_slope", "slow_pitch_r2",
            "slow_pitch_offset_deg", "stable", "termination")
    return {"controlled_combined_sines": {
        "duration_s": d["duration_s"], "fit_from_s": d["skip_s"], "amplitudes_m": list(d["amplitudes_m"]),
        "frequencies_hz": list(d["frequencies_hz"]),
        **{name: {k: c[k] for k in keys} for name, c in d["cases"].items()},
    }}


def _rows_controlled_combined_sines(d: dict) -> list:
    c = d["cases"]
    return [
        Row("3-DOF 2 mm @ 0.05 Hz + 1 mm @ 9 Hz: stable (passive, lead, lead + PD)", "\"remains stable\" (Fig. 21)",
            ", ".join(str(c[k]["stable"]) for k in CONTROLLED),
            f"{d['duration_s']:g} s; peak pitch " + ", ".join(f"{c[k]['peak_pitch_deg']:.4f}°" for k in CONTROLLED)),
        Row("3-DOF combined sines: slow pitch / track slope (1 s averages; passive, lead, lead + PD)",
            "\"pitch angle is proportional to the track slope\" (Fig. 21)",
            ", ".join(f"{c[k]['slow_pitch_over_track_slope']:.2f} (R² {c[k]['slow_pitch_r2']:.2f})" for k in CONTROLLED),
            f"θ = gain·(z_t,f − z_t,r)/L + offset fitted from t = {d['skip_s']:g} s; offsets "
            + ", ".join(f"{c[k]['slow_pitch_offset_deg']:+.4f}°" for k in CONTROLLED)
            + " (the lift and drag's exponential gap law rectifies the 9 Hz gap motion)"),
    ]


def _plot_controlled_combined_sines(d: dict, fig) -> None:
    ax_p, ax_s, ax_z = fig.subplots(1, 3)
    p = d["cases"]["passive"]
    ax_z.plot(p["t_s"], 1e3 * p["z_t"].mean(axis=1), color="0.75", lw=0.5, label="track (mean under the corners)")
    k = p["fit_mask"]
    ax_s.plot(p["t_s"][k], p["slow_track_pitch_deg"][k], color="k", ls="--", lw=1.5, label="track slope $(z_{t,f}-z_{t,r})/L$")
    for name in CONTROLLED:
        r = d["cases"][name]
        col = _CTRL_COLOR[name]
        ax_p.plot(r["t_s"], r["pitch_deg"], color=col, lw=0.5, alpha=0.8, label=_CTRL_LABEL[name])
        ax_s.plot(r["t_s"][k], r["slow_pitch_deg"][k] - r["slow_pitch_offset_deg"], color=col, lw=1,
                  label=f"{name} (offset {r['slow_pitch_offset_deg']:+.4f}° removed)")
        ax_z.plot(r["t_s"], 1e3 * r["z_s"].mean(axis=1), color=col, lw=0.6, label=_CTRL_LABEL[name])
    ax_p.set_ylabel("pitch θ [deg]")
    ax_p.set_title("(a) pitch")
    ax_s.set_ylabel("1 s moving average [deg]")
    ax_s.set_title("(b) slow pitch (offset removed) vs track slope")
    ax_z.set_ylabel("heave [mm]")
    ax_z.set_title("(c) heave of the centre of mass")
    for ax, loc in ((ax_p, "upper right"), (ax_s, "lower right"), (ax_z, "upper right")):
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc=loc)
    fig.suptitle("3-DOF pod on 2 mm at 0.05 Hz plus 1 mm at 9 Hz, ideal actuators (cf. paper Fig. 21)")


CONTROLLED_SECTIONS: list[Section] = [
    Section("controlled_steps", compute_controlled_steps, _summary_controlled_steps, _rows_controlled_steps,
            (FigureSpec("fig14_controlled_step.png",
                        "Controlled z_s unit-step responses, ideal actuators, state feedback (paper Fig. 14).",
                        _plot_controlled_steps, (8.5, 5.0)),)),
    Section("controlled_uncertainty", compute_controlled_uncertainty, _summary_controlled_uncertainty,
            _rows_controlled_uncertainty,
            (FigureSpec("fig15_controlled_uncertainty.png",
                        "Controlled z_s step responses over the ±20 % corners (paper Fig. 15).",
                        _plot_controlled_uncertainty, (12.0, 4.8)),)),
    Section("controlled_psd", compute_controlled_psd, _summary_controlled_psd, _rows_controlled_psd,
            (FigureSpec("fig16_acceleration_psd_utacv.png",
                        "Body acceleration PSD vs the UTACV limit, V = 150 m/s, A = 1e-6 m (paper Fig. 16).",
                        _plot_controlled_psd, (8.5, 5.5)),)),
    Section("controlled_quarter_bump", compute_controlled_quarter_bump, _summary_controlled_quarter_bump,
            _rows_controlled_quarter_bump,
            (FigureSpec("fig17_quarter_bump_controlled.png",
                        "Quarter suspension over the 5 mm bump with control (paper Fig. 17).",
                        _plot_controlled_quarter_bump),
             FigureSpec("fig19_nonlinear_vs_linear_controlled.png",
                        "Nonlinear vs linearised quarter suspension on the bump, with control (paper Fig. 19).",
                        _plot_controlled_nonlinear_vs_linear, (13.5, 4.2)))),
    Section("controlled_white_noise", compute_controlled_white_noise, _summary_controlled_white_noise,
            _rows_controlled_white_noise,
            (FigureSpec("fig18_white_noise_controlled.png",
                        "Quarter suspension on 1 mm white-noise roughness with control (paper Fig. 18).",
                        _plot_controlled_white_noise, (12.0, 7.0)),)),
    Section("controlled_pod_bump", compute_controlled_pod_bump, _summary_controlled_pod_bump, _rows_controlled_pod_bump,
            (FigureSpec("fig20_pod_bump_controlled.png", "3-DOF pod over the 5 mm bump with control (paper Fig. 20).",
                        _plot_controlled_pod_bump, (11.0, 4.2)),)),
    Section("controlled_combined_sines", compute_controlled_combined_sines, _summary_controlled_combined_sines,
            _rows_controlled_combined_sines,
            (FigureSpec("fig21_pod_combined_sines_controlled.png",
                        "3-DOF pod on combined low- and high-frequency sines with control (paper Fig. 21).",
                        _plot_controlled_combined_sines, (15.0, 4.4)),)),
]
"""The controlled results (paper section 3, Fig. 14-16, and section 4, Fig. 17-21)."""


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
    *CONTROLLED_SECTIONS,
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
                "controlled": {"actuator_mode": "ideal", "observe": "state", "lead_measurement": "z_p",
                               "pd_measurement": "z_s", "discretisation": "tustin"},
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
        "# Reproduction of the paper's passive and controlled results",
        "",
        "Generated by `python -m hyperloop_env.reproduce`. Paper: *Modeling and control of a simplified",
        "high-speed vehicle moving in reduced-pressure conditions* (sections 2 to 4). Every number below is",
        "also in `paper.json`; the model and the choices behind it are described in `docs/model.md`.",
        "",
        "Controlled results (Fig. 14–21) are in the paper's setting: ideal actuators, exact state observations,",
        "the lead compensator of eq. 20 / Table 3 fed the primary displacement z_p (eq. 18) and the PD of",
        "Table 4 fed the body displacement z_s, run as `baselines` runs them (Tustin, zero-order hold at the",
        "control step). Fig. 14–16 use the discrete closed loop of the linear corner (continuous loops dashed);",
        "Fig. 17–21 are episodes of `QuarterSuspension-v0` / `HyperloopPod-v0`. The actuator and damper act",
        "between the primary and the body (our placement, `docs/model.md`), which is where the lead's results",
        "part from the paper's.",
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
        description="Reproduce the paper's passive and controlled results: paper.json, PNG figures and README.md.",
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
