"""±20 % on m_p, m_s and Λ_L: the passive corner (paper section 2.3, Fig. 7) and the controlled one (Fig. 15).

Both sweep the nominal case and the 8 corners of :func:`_corner_factors`; the
controlled sweep keeps the controller designed on the nominal model.
"""

from __future__ import annotations

import numpy as np

from hyperloop_env.model import physics
from hyperloop_env.reproduce.base import FigureSpec, ReproConfig, Row, Section, settling_time
from hyperloop_env.reproduce.loops import (
    CONTROLLER_LABELS,
    format_s,
    make_paper_controller,
    make_paper_env,
    percent_overshoot,
    sampled_closed_loop,
)


def _corner_factors(spread: float) -> list:
    """Nominal, then the 8 corners of ±spread on (m_p, m_s, Λ_L)."""
    s = spread
    return [(1.0, 1.0, 1.0)] + [(a, b, c) for a in (1 - s, 1 + s) for b in (1 - s, 1 + s) for c in (1 - s, 1 + s)]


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
            "settling_time_s": settling_time(t, z_s),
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


# -- Fig. 15: controlled uncertainty ------------------------------------------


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
                          "overshoot_pct": percent_overshoot(z_s, final), "settling_time_s": settling_time(t, z_s, final),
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
            f"±{100 * d['spread']:.0f} % on m_p, m_s, Λ_L with {CONTROLLER_LABELS[name].split(' (')[0]} "
            f"({len(cases) - 1} corners + nominal)",
            "\"no negative influence on the control performance\" (Fig. 15)",
            f"all stable: {all(c['stable'] for c in cases)}; max |z| = {max(c['max_abs_eigenvalue'] for c in cases):.4f}; "
            f"overshoot {min(os_):.1f} – {max(os_):.1f} %",
            f"2 % settling {format_s(min(ts))} – {format_s(max(ts))} (10 s window); controller designed on the "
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
        ax.set_title(f"({panel}) {CONTROLLER_LABELS[name]}")
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("$z_s$ per unit track step [m/m]")
    axes[1].legend(fontsize=7, ncol=1, loc="lower right")
    fig.suptitle(f"Controlled $z_s$ step responses, ±{100 * d['spread']:.0f} % on $m_p$, $m_s$, $\\Lambda_L$, "
                 "controller designed on the nominal model (cf. paper Fig. 15)")


SECTION_UNCERTAINTY = Section(
    "uncertainty", compute_uncertainty, _summary_uncertainty, _rows_uncertainty,
    (FigureSpec("fig07_uncertainty_step.png", "z_s step responses over the ±20 % corners (paper Fig. 7).",
                _plot_uncertainty, (8.5, 5.0)),))

SECTION_CONTROLLED_UNCERTAINTY = Section(
    "controlled_uncertainty", compute_controlled_uncertainty, _summary_controlled_uncertainty,
    _rows_controlled_uncertainty,
    (FigureSpec("fig15_controlled_uncertainty.png",
                "Controlled z_s step responses over the ±20 % corners (paper Fig. 15).",
                _plot_controlled_uncertainty, (12.0, 4.8)),))
