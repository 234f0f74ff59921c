"""Paper section 3.2, the controlled linear corner: step responses (Fig. 14), acceleration PSD vs UTACV (Fig. 16).

Both from the discrete closed loop of the sampled corner, with the continuous loop
(the paper's Simulink setting) alongside; the ±20 % sweep (Fig. 15) is in
:mod:`.uncertainty`.
"""

from __future__ import annotations

import math

import numpy as np

from hyperloop_env.metrics import criteria, spectra
from hyperloop_env.reproduce.base import FigureSpec, ReproConfig, Row, Section, settling_time
from hyperloop_env.reproduce.loops import (
    CONTROLLED,
    CONTROLLER_COLORS,
    CONTROLLER_LABELS,
    closed_loop_track_response,
    continuous_closed_loop,
    count_saturated_steps,
    find_dominant_mode,
    format_hz,
    format_s,
    make_paper_controller,
    make_paper_env,
    percent_overshoot,
    run_env_episode,
    sampled_closed_loop,
)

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
        overshoot = percent_overshoot(y[i_zs], final)
        out["cases"][name] = {
            "z_s": y[i_zs], "z_p": y[i_zp], "z_s_continuous": yc,
            "steady_state": final,
            "overshoot_pct": overshoot,
            "peak_time_s": float(t[np.argmax(y[i_zs])]) if overshoot > 0 else math.nan,  # none: monotone
            "dominant_mode": find_dominant_mode(cl.A, dt),
            "settling_time_s": settling_time(t, y[i_zs], final),
            "overshoot_pct_continuous": percent_overshoot(yc, final_c),
            "max_abs_eigenvalue": float(np.abs(np.linalg.eigvals(np.asarray(cl.A))).max()),
            "max_real_pole_continuous": float(np.linalg.eigvals(np.asarray(cont.A)).real.max()),
            "peak_actuator_force_N_per_mm": 1e-3 * float(np.abs(y[cl.output_labels.index("F_cmd")]).max()),
            "peak_damper_command_N_per_mm": 1e-3 * float(np.abs(y[cl.output_labels.index("u_d")]).max()),
        }
    ground = continuous_closed_loop("lead", cfg.quarter, actuator_reaction="ground")
    yg = control.forced_response(ground[1, 0], tc, np.ones_like(tc)).outputs
    out["lead_overshoot_pct_reaction_to_ground"] = percent_overshoot(yg, float(np.real(control.dcgain(ground[1, 0]))))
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
            f"{c['lead_pd']['overshoot_pct']:.1f} % (2 % settling {format_s(c['lead_pd']['settling_time_s'])})",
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
        ax.step(t[k], c["z_s"][k], where="post", color=CONTROLLER_COLORS[name], label=f"{CONTROLLER_LABELS[name]} (200 Hz loop)")
        if name != "passive":
            ax.plot(tc[kc], c["z_s_continuous"][kc], color=CONTROLLER_COLORS[name], ls="--", lw=1,
                    label=f"{CONTROLLER_LABELS[name]}, continuous")
    ax.plot(tc[kc], d["z_s_lead_reaction_to_ground"][kc], color="C1", ls=":", lw=1,
            label="lead, continuous, actuator reaction to ground (diagnostic)")
    ax.axhline(1.0, color="0.5", ls=":", lw=1)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("secondary displacement $z_s$ per unit track step [m/m]")
    ax.set_title("Controlled $z_s$ step response: ideal actuators, state feedback (cf. paper Fig. 14)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


# -- Fig. 16: acceleration PSD vs UTACV ---------------------------------------


def compute_controlled_psd(cfg: ReproConfig) -> dict:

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
            "env_saturated_fraction": count_saturated_steps(rec) / acc.size,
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
                "model": "QuarterSuspension-v1, linear, actuators='ideal' (±50 kN, damper command ±20 kN), "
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
    met = ", ".join(format_hz(c[k]["met_up_to_hz"]) for k in CONTROLLED)
    return [
        Row("UTACV met from 0.5 Hz up to [Hz] (passive, lead, lead + PD)",
            "\"met for the frequencies up to 4 Hz\" (Fig. 16, section 5), for the controllers", met,
            f"differs (A = {d['roughness_A_m']:g} m, V = {d['speed_m_s']:g} m/s, eq. 17 in (m/s²)²/Hz ÷ g²). Not "
            "from the units: the paper's ÷ g would make the PSD 9.81× higher (met up to "
            + ", ".join(format_hz(c[k]["met_up_to_hz_if_divided_by_g"]) for k in CONTROLLED)
            + " Hz). The UTACV level is an inference (docs/reference.md §4), and the lead on z_p is worse than passive "
            "here (see the step row). Continuous loops: "
            + ", ".join(format_hz(c[k]["met_up_to_hz_continuous"]) for k in CONTROLLED) + " Hz"),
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
            + "); tests/metrics/test_closed_loop_psd.py checks the unsaturated loop"),
    ]


def _plot_controlled_psd(d: dict, fig) -> None:
    ax = fig.subplots()
    f = d["f_hz"]
    for name in CONTROLLED:
        c = d["cases"][name]
        ax.loglog(f, c["psd_g2_per_hz"], color=CONTROLLER_COLORS[name],
                  label=f"{CONTROLLER_LABELS[name]} (200 Hz loop; met to {format_hz(c['met_up_to_hz'])} Hz)")
        ax.loglog(f, c["psd_continuous_g2_per_hz"], color=CONTROLLER_COLORS[name], ls="--", lw=1,
                  label=f"{CONTROLLER_LABELS[name]}, continuous" + (" (eq. 17)" if name == "passive" else ""))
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


SECTION_CONTROLLED_STEPS = Section(
    "controlled_steps", compute_controlled_steps, _summary_controlled_steps, _rows_controlled_steps,
    (FigureSpec("fig14_controlled_step.png",
                "Controlled z_s unit-step responses, ideal actuators, state feedback (paper Fig. 14).",
                _plot_controlled_steps, (8.5, 5.0)),))

SECTION_CONTROLLED_PSD = Section(
    "controlled_psd", compute_controlled_psd, _summary_controlled_psd, _rows_controlled_psd,
    (FigureSpec("fig16_acceleration_psd_utacv.png",
                "Body acceleration PSD vs the UTACV limit, V = 150 m/s, A = 1e-6 m (paper Fig. 16).",
                _plot_controlled_psd, (8.5, 5.5)),))
