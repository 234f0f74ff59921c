"""Paper section 2.2-2.3: the passive linear quarter suspension (eq. 10-12) and its step responses (Fig. 6)."""

from __future__ import annotations

import dataclasses

import numpy as np

from hyperloop_env.model import physics
from hyperloop_env.reproduce.base import (
    FigureSpec,
    ReproConfig,
    Row,
    Section,
    complex_pairs,
    format_complex_pairs,
    settling_time,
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
        "poles": complex_pairs(poles),
        "damping_ratio": float(zeta[i]),
        "natural_frequency_hz": float(wn[i] / (2 * np.pi)),
        "Gp_zeros": complex_pairs(G_p.zeros()),
        "Gs_zeros": complex_pairs(G_s.zeros()),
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
        Row("Dominant natural frequency [Hz]", "not printed", f"{d['natural_frequency_hz']:.3f}", "docs/reference.md: 3.10 Hz"),
        Row("Zeros of G_p [rad/s]", "-19 ± 15.9j", format_complex_pairs(d["Gp_zeros"], 4), "eq. 11"),
        Row("Zero of G_s [rad/s]", "-16.1", format_complex_pairs(d["Gs_zeros"], 4), "eq. 12"),
        Row("DC gain of G_p, G_s", "1 (implied)", f"{d['dc_gain_Gp']:.6f}, {d['dc_gain_Gs']:.6f}", ""),
        Row("Magnetic stiffness k_m* [N/m]", "7.405e5 (Table 2)", f"{d['k_m_star_N_per_m']:.4e}",
            "balance='table2': h0 chosen so that eq. 9 gives Table 2's k_m*"),
        Row("Equilibrium gap h0 [mm]", "not printed", f"{1e3 * d['equilibrium_gap_m']:.2f}",
            f"lift there {1e-3 * d['static_load_N']:.2f} kN vs quarter weight {1e-3 * d['quarter_weight_N']:.2f} kN "
            "(docs/reference.md §3.1)"),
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
        "settling_time_s_secondary": settling_time(t, z_s),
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
            f"{d['overshoot_pct_secondary']:.1f} %", "docs/reference.md: about 71 %"),
        Row("Unit-step overshoot of z_p", "not printed (Fig. 6)", f"{d['overshoot_pct_primary']:.1f} %",
            "docs/reference.md: about 52 %"),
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


SECTION_PASSIVE_LINEAR = Section("passive_linear", compute_passive_linear, _summary_passive_linear,
                                 _rows_passive_linear)

SECTION_PASSIVE_STEPS = Section(
    "passive_steps", compute_step_responses, _summary_steps, _rows_steps,
    (FigureSpec("fig06_passive_step.png", "Passive unit-step responses of z_p and z_s (paper Fig. 6).",
                _plot_steps, (7.5, 4.5)),))
