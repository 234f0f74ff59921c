"""Paper section 4 on the 3-DOF pod: the 5 mm bump (Fig. 20) and combined sines (Fig. 21), passive and controlled.

The passive bump runs the compiled kernel directly (:func:`.base.simulate_pod`); the
controlled runs are episodes of ``HyperloopPod-v1`` in the paper's setting (:mod:`.loops`).
"""

from __future__ import annotations

import math

import numpy as np

from hyperloop_env.model import physics, track
from hyperloop_env.reproduce.base import FigureSpec, ReproConfig, Row, Section, simulate_pod
from hyperloop_env.reproduce.loops import (
    CONTROLLED,
    CONTROLLER_COLORS,
    CONTROLLER_LABELS,
    count_saturated_steps,
    format_s,
    make_paper_controller,
    make_paper_env,
    run_env_episode,
)

# ---------------------------------------------------------------------------
# Section: passive 5 mm bump, 3-DOF pod (Fig. 20)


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
                    "saturated_steps": count_saturated_steps(rec)})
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
            "model": "HyperloopPod-v1 (nonlinear), ideal actuators, observe='state'",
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
            ", ".join(format_s(c[k]["pitch_settling_s"]) for k in CONTROLLED),
            f"from the bump's arrival to |θ| < 10 % of its peak, {d['duration_s']:g} s window"),
    ]


def _plot_controlled_pod_bump(d: dict, fig) -> None:
    ax_z, ax_p = fig.subplots(1, 2)
    for name in CONTROLLED:
        r = d["cases"][name]
        ax_z.plot(r["t_s"], 1e3 * r["z_s"].mean(axis=1), color=CONTROLLER_COLORS[name], label=CONTROLLER_LABELS[name])
        ax_p.plot(r["t_s"], r["pitch_deg"], color=CONTROLLER_COLORS[name], label=CONTROLLER_LABELS[name])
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
        col = CONTROLLER_COLORS[name]
        ax_p.plot(r["t_s"], r["pitch_deg"], color=col, lw=0.5, alpha=0.8, label=CONTROLLER_LABELS[name])
        ax_s.plot(r["t_s"][k], r["slow_pitch_deg"][k] - r["slow_pitch_offset_deg"], color=col, lw=1,
                  label=f"{name} (offset {r['slow_pitch_offset_deg']:+.4f}° removed)")
        ax_z.plot(r["t_s"], 1e3 * r["z_s"].mean(axis=1), color=col, lw=0.6, label=CONTROLLER_LABELS[name])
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


SECTION_POD_BUMP = Section(
    "pod_bump", compute_pod_bump, _summary_pod_bump, _rows_pod_bump,
    (FigureSpec("fig20_pod_bump_passive.png", "Passive 3-DOF pod over the 5 mm bump (paper Fig. 20).",
                _plot_pod_bump, (13.5, 4.2)),))

SECTION_CONTROLLED_POD_BUMP = Section(
    "controlled_pod_bump", compute_controlled_pod_bump, _summary_controlled_pod_bump, _rows_controlled_pod_bump,
    (FigureSpec("fig20_pod_bump_controlled.png", "3-DOF pod over the 5 mm bump with control (paper Fig. 20).",
                _plot_controlled_pod_bump, (11.0, 4.2)),))

SECTION_CONTROLLED_COMBINED_SINES = Section(
    "controlled_combined_sines", compute_controlled_combined_sines, _summary_controlled_combined_sines,
    _rows_controlled_combined_sines,
    (FigureSpec("fig21_pod_combined_sines_controlled.png",
                "3-DOF pod on combined low- and high-frequency sines with control (paper Fig. 21).",
                _plot_controlled_combined_sines, (15.0, 4.4)),))
