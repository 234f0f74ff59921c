"""Paper section 2.1: the Inductrack lift and drag (eq. 1, Table 1) and the linearised lift (Fig. 2-4)."""

from __future__ import annotations

import numpy as np

from hyperloop_env.model import physics
from hyperloop_env.reproduce.base import FigureSpec, ReproConfig, Row, Section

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
