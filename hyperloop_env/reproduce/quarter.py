"""Paper section 4 on the quarter suspension: the 5 mm bump (Fig. 17, 19) and white-noise roughness (Fig. 18).

The passive bump runs the compiled kernel directly (:func:`.base.simulate_quarter`),
nonlinear and linearised; the controlled runs are episodes of ``QuarterSuspension-v1``
in the paper's setting (:mod:`.loops`).
"""

from __future__ import annotations

import numpy as np

from hyperloop_env.model import physics, track
from hyperloop_env.reproduce.base import FigureSpec, ReproConfig, Row, Section, simulate_quarter
from hyperloop_env.reproduce.loops import (
    CONTROLLED,
    CONTROLLER_COLORS,
    CONTROLLER_LABELS,
    count_saturated_steps,
    make_paper_controller,
    make_paper_env,
    run_env_episode,
)

# ---------------------------------------------------------------------------
# Section: passive 5 mm bump, quarter (Fig. 17/19, passive curves)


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
            "saturated_steps": count_saturated_steps(nl),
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
                                        "model": "QuarterSuspension-v1, ideal actuators, observe='state'", **out}}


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
        ax_z.plot(r["t_s"], 1e3 * r["z_s"][:, 0], color=CONTROLLER_COLORS[name], label=CONTROLLER_LABELS[name])
        ax_a.plot(r["t_s"], r["body_acc_m_s2"][:, 0], color=CONTROLLER_COLORS[name], label=CONTROLLER_LABELS[name])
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
        ax.plot(c["nonlinear"]["t_s"], 1e3 * c["nonlinear"]["z_s"][:, 0], color=CONTROLLER_COLORS[name], label="nonlinear")
        ax.plot(c["linear"]["t_s"], 1e3 * c["linear"]["z_s"][:, 0], color="k", ls="--", lw=1, label="linear (eq. 9)")
        ax.set_title(f"({panel}) {CONTROLLER_LABELS[name]}: {100 * c['nonlinear_vs_linear_rel_diff']:+.1f} % peak")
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
        col = CONTROLLER_COLORS[name]
        ax_z.plot(r["t_s"], 1e3 * r["z_s"][:, 0], color=col, lw=1, label=CONTROLLER_LABELS[name])
        ax_a.plot(r["t_s"], r["body_acc_m_s2"][:, 0], color=col, lw=0.8, label=CONTROLLER_LABELS[name])
        ax_x.plot(r["t_s"], 1e3 * r["suspension_travel_m"][:, 0], color=col, lw=0.8, label=CONTROLLER_LABELS[name])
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


SECTION_QUARTER_BUMP = Section(
    "quarter_bump", compute_quarter_bump, _summary_quarter_bump, _rows_quarter_bump,
    (FigureSpec("fig17_quarter_bump_passive.png",
                "Passive quarter suspension over the 5 mm bump, nonlinear and linear (paper Fig. 17, 19).",
                _plot_quarter_bump),))

SECTION_CONTROLLED_QUARTER_BUMP = Section(
    "controlled_quarter_bump", compute_controlled_quarter_bump, _summary_controlled_quarter_bump,
    _rows_controlled_quarter_bump,
    (FigureSpec("fig17_quarter_bump_controlled.png",
                "Quarter suspension over the 5 mm bump with control (paper Fig. 17).",
                _plot_controlled_quarter_bump),
     FigureSpec("fig19_nonlinear_vs_linear_controlled.png",
                "Nonlinear vs linearised quarter suspension on the bump, with control (paper Fig. 19).",
                _plot_controlled_nonlinear_vs_linear, (13.5, 4.2))))

SECTION_CONTROLLED_WHITE_NOISE = Section(
    "controlled_white_noise", compute_controlled_white_noise, _summary_controlled_white_noise,
    _rows_controlled_white_noise,
    (FigureSpec("fig18_white_noise_controlled.png",
                "Quarter suspension on 1 mm white-noise roughness with control (paper Fig. 18).",
                _plot_controlled_white_noise, (12.0, 7.0)),))
