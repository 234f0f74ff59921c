"""The study's answer in words (DIR/README.md), and the transfer path that carries the >10 Hz floor.

:func:`transfer_paths` is the physics beside the measured grid: with the actuator at its limit it adds
nothing that follows the track, so above ~10 Hz the guideway reaches the body through the secondary
spring and damper alone (the paper's eq. 12, ``G_s = Z_s/Z_t``; the body acceleration ``s² G_s``,
python-control on :func:`hyperloop_env.model.linear.quarter_state_space`). Its linear PSD on the
nominal roughness (:func:`hyperloop_env.metrics.spectra.analytic_acceleration_psd`) is compared with the
UTACV limit over 10–20 Hz for the Table 2 secondary and for softer ones.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hyperloop_env.metrics import criteria, spectra
from hyperloop_env.model.linear import quarter_state_space
from hyperloop_env.model.params import ActuatorParams, VehicleParams

from .grid import NOMINAL, POINT_FIELDS

__all__ = ["compliant_or_best", "transfer_paths", "readme_text", "CRITERIA"]

G = 9.81
#: (metric, threshold, what it means): a point meets it when the mean over seeds is at or below the threshold
CRITERIA = (("utacv_worst_ratio", 1.0, "UTACV over 0.5–20 Hz (worst PSD/limit ≤ 1)"),
            ("sperling_wz", 2.5, "Sperling Wz ≤ 2.5"),
            ("wk_rms_m_s2", 0.315, "ISO 2631 'not uncomfortable' (Wk < 0.315 m/s²)"))


def _size_key(r):
    return (r["force_limit_N"], r["bandwidth_hz"], r["damper_bandwidth_hz"], r["damper_force_range_N"])


def compliant_or_best(rows, controller, metric, threshold, speed_m_s=NOMINAL.speed_m_s):
    """(row, True) of the smallest hardware (force, then bandwidth, damper bandwidth, range) at ``speed_m_s``
    where ``controller`` meets ``metric ≤ threshold`` with no episode ended early; else (row of the lowest
    metric, False); None without rows."""
    rs = [r for r in rows if r["controller"] == controller and r["speed_m_s"] == speed_m_s
          and r.get(metric) is not None and math.isfinite(float(r[metric]))]
    if not rs:
        return None
    ok = [r for r in rs if float(r[metric]) <= threshold and int(r.get("ended_early", 0)) == 0]
    if ok:
        return min(ok, key=_size_key), True
    return min(rs, key=lambda r: float(r[metric])), False


def transfer_paths(speed_m_s: float = 150.0, roughness_A_m: float = 1e-6, band_hz=(10.0, 20.0)):
    """Body acceleration from the guideway through the secondary, the actuator at its limit (adding nothing).

    Returns a list of dicts, one per secondary (Table 2; the damper at c_min, the softest the semi-active
    damper reaches; a spring 4x softer; both): ``|a_s/z_t|`` at 15 Hz [1/s²], the share of the
    body force carried by the damper at 15 Hz, the linear PSD's worst ratio to the UTACV limit over
    ``band_hz``, and its mean PSD there [g²/Hz].
    """
    v = VehicleParams()
    q0 = v.corner_params
    act = ActuatorParams()
    cases = (("Table 2 secondary (k_s 8.1e5 N/m, b_s 5.0e4 N s/m)", q0),
             (f"damper at c_min ({act.damper_min_N_s_per_m:.0e} N s/m), spring as Table 2",
              dataclasses.replace(q0, secondary_damping_N_s_per_m=act.damper_min_N_s_per_m)),
             ("spring 4x softer (2.0e5 N/m), b_s as Table 2",
              dataclasses.replace(q0, secondary_stiffness_N_per_m=q0.secondary_stiffness_N_per_m / 4)),
             ("spring 4x softer and damper at c_min",
              dataclasses.replace(q0, secondary_stiffness_N_per_m=q0.secondary_stiffness_N_per_m / 4,
                                  secondary_damping_N_s_per_m=act.damper_min_N_s_per_m)))
    f = np.linspace(band_hz[0], band_hz[1], 101)
    curve = criteria.utacv_curve()
    track = spectra.track_displacement_psd_hz(f, roughness_A_m, speed_m_s)
    out = []
    for name, q in cases:
        sys = quarter_state_space(q)  # outputs [z_p, z_s, a_s, travel, gap_dev]; inputs [z_t, F_a, F_d]
        psd = spectra.analytic_acceleration_psd(sys, f, track, output=2, input=0) / G**2
        h15 = abs(np.asarray(sys(1j * 2 * np.pi * 15.0, squeeze=False))[2, 0])
        w = 2 * np.pi * 15.0
        k, b = q.secondary_stiffness_N_per_m, q.secondary_damping_N_s_per_m
        out.append({"secondary": name, "k_s": k, "b_s": b, "gain_15hz_per_s2": float(h15),
                    "damper_share_15hz": float(b * w / abs(k + 1j * b * w)),
                    "worst_ratio": float(np.max(psd / curve.limit(f))), "mean_psd_g2_per_hz": float(np.mean(psd))})
    return out


def _fmt(x, unit="", digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{float(x):.{digits}g}{unit}"


def readme_text(rows, results, cfg, grid: str, figures=(), elapsed_s: float | None = None) -> str:
    """DIR/README.md: the finding first (computed from the rows), then the table at 150 m/s, then the transfer path."""
    ctrls = [c for c in ("passive", "passive_best", "lqg", "preview_lqr", "mpc", "clairvoyant", "clairvoyant_bound")
             if any(r["controller"] == c for r in rows)]
    L = ["# Hardware study", ""]
    n_points = len({tuple(r[k] for k in POINT_FIELDS) for r in rows})
    lqg = "tuned per point" if cfg.tune else "at its default options (re-designed per point, not re-tuned)"
    L.append(f"Grid: {grid} ({n_points} points); held-out seeds {', '.join(map(str, cfg.seeds))}; "
             f"{cfg.episode_s:g} s episodes of `{cfg.scenario}` (nominal roughness A = 1e-6 m); lqg {lqg}."
             + (f" This invocation took {elapsed_s:.0f} s (units a previous run finished are read, not rerun)."
               if elapsed_s is not None else ""))
    L.append("")
    L.append("## The answer at 150 m/s")
    L.append("")
    L.append("Per criterion and controller: the smallest hardware in the grid (force limit first, then the actuator's "
             "bandwidth, the damper's bandwidth and its force range) that meets it, with the mean actuator power "
             "there; where no point meets it, the best point and its value.")
    L.append("")
    L.append("| criterion | controller | smallest compliant point | value | actuator power [W] |")
    L.append("|---|---|---|---|---|")
    any_met = {}
    for metric, thr, label in CRITERIA:
        for c in ctrls:
            if c == "clairvoyant_bound":  # a bound on Wk, not a trajectory anyone can ride: see below
                continue
            pick = compliant_or_best(rows, c, metric, thr)
            if pick is None:
                continue
            r, met = pick
            pt = (f"{r['force_limit_N'] / 1e3:g} kN, {r['bandwidth_hz']:g} Hz, "
                  f"damper {r['damper_bandwidth_hz']:g} Hz / {r['damper_force_range_N'] / 1e3:g} kN")
            any_met[(metric, c)] = met
            where = pt if met else f"none (best: {pt})"
            L.append(f"| {label} | {c} | {where} | {_fmt(r[metric])} | {_fmt(r.get('mean_actuator_abs_power_W'))} |")
    L.append("")
    causal = [c for c in ctrls if not c.startswith("clairvoyant")]
    missing = [label for metric, thr, label in CRITERIA if not any(any_met.get((metric, c)) for c in causal)]
    paths = transfer_paths()
    if missing:
        L.append("**Met by no controller (passive or reference) anywhere in the grid:** " + "; ".join(missing)
                 + (". `clairvoyant` (a hindsight controller: a plan of the track realised on the env in closed "
                    "loop) is listed beside them: what knowing the track could add." if "clairvoyant" in ctrls
                    else "."))
        L.append("")
    bound = [r for r in rows if r["controller"] == "clairvoyant_bound" and r["speed_m_s"] == NOMINAL.speed_m_s]
    if bound:
        lo = min(bound, key=lambda r: r["wk_rms_m_s2"])
        L.append(f"The relaxed QP's lower bound on Wk (any controller, on the linear model, the damper's passivity "
                 f"dropped) is between {_fmt(lo['wk_rms_m_s2'])} and "
                 f"{_fmt(max(r['wk_rms_m_s2'] for r in bound))} m/s² over the 150 m/s points (table below), as OSQP "
                 "returns it: nearly vacuous (its lag-free 'damper' can cancel the track; the value falls with the "
                 "solver's tolerance, docs/hardware_study.md).")
        L.append("")
    L.append("## The path that carries the >10 Hz floor")
    L.append("")
    L.append("With the actuator at its limit (it adds nothing that follows the track) and the damper's lag (its "
             "command cannot follow above its bandwidth), the guideway reaches the body above ~10 Hz through the "
             "secondary spring and damper: the body acceleration is s² G_s(s) Z_t (eq. 12). Its linear PSD on the "
             "nominal roughness at 150 m/s, against the UTACV limit over 10–20 Hz (python-control, "
             "`baselines.hardware_study.answer.transfer_paths`):")
    L.append("")
    L.append("| secondary | \\|a_s/z_t\\| at 15 Hz [1/s²] | damper's share of the body force at 15 Hz "
             "| mean PSD 10–20 Hz [g²/Hz] | worst PSD/limit 10–20 Hz |")
    L.append("|---|---|---|---|---|")
    for p in paths:
        L.append(f"| {p['secondary']} | {p['gain_15hz_per_s2']:.3g} | {p['damper_share_15hz']:.2f} | "
                 f"{p['mean_psd_g2_per_hz']:.2g} | {p['worst_ratio']:.3g} |")
    L.append("")
    pb = [r for r in rows if r["controller"] == "passive_best" and r["speed_m_s"] == NOMINAL.speed_m_s]
    p0 = [r for r in rows if r["controller"] == "passive" and r["speed_m_s"] == NOMINAL.speed_m_s]
    if pb:
        r = pb[0]
        ref = (f" (Table 2's passive: Wk {_fmt(p0[0]['wk_rms_m_s2'])} m/s², Sperling {_fmt(p0[0]['sperling_wz'])}, "
               f"UTACV {_fmt(p0[0]['utacv_worst_ratio'])})") if p0 else ""
        L.append(f"The passive redesign at 150 m/s (the grid's best on training seeds, within 0.9 × the travel limit): "
                 f"k_s = {r['secondary_stiffness_N_per_m']:.3g} N/m, "
                 f"b_s = {r['secondary_damping_N_s_per_m']:.3g} N s/m: "
                 f"Wk {_fmt(r['wk_rms_m_s2'])} m/s², Sperling {_fmt(r['sperling_wz'])}, UTACV worst ratio "
                 f"{_fmt(r['utacv_worst_ratio'])}{ref}.")
        L.append("")
    L.append("## Wk per controller at 150 m/s (mean over seeds)")
    L.append("")
    pts = sorted({(r["force_limit_N"], r["bandwidth_hz"], r["damper_bandwidth_hz"], r["damper_force_range_N"])
                  for r in rows if r["speed_m_s"] == NOMINAL.speed_m_s})
    L.append("| force [kN] | bandwidth [Hz] | damper [Hz] | damper range [kN] | " + " | ".join(ctrls) + " |")
    L.append("|---|---|---|---|" + "---|" * len(ctrls))
    for pt in pts:
        cells = []
        for c in ctrls:
            rs = [r for r in rows if r["controller"] == c and r["speed_m_s"] == NOMINAL.speed_m_s and
                  (r["force_limit_N"], r["bandwidth_hz"], r["damper_bandwidth_hz"], r["damper_force_range_N"]) == pt]
            cells.append(_fmt(rs[0]["wk_rms_m_s2"]) if rs else "")
        L.append(f"| {pt[0] / 1e3:g} | {pt[1]:g} | {pt[2]:g} | {pt[3] / 1e3:g} | " + " | ".join(cells) + " |")
    L.append("")
    bad = sorted({r["qp_status"] for r in rows if r["controller"].startswith("clairvoyant") and r.get("qp_status")
                  and r["qp_status"] != "solved"})
    if bad:
        L.append(f"OSQP did not report 'solved' for every clairvoyant QP ({', '.join(bad)}; per row in points.csv, "
                 "`qp_status`): there the QP's actions are those of its last iterate, and their Wk, simulated on the "
                 "model, is what is reported (a value reached, not a certified optimum).")
        L.append("")
    gaps = [(r.get("open_loop_wk_rms_m_s2", math.nan), r["wk_rms_m_s2"], r["qp_wk_rms_m_s2"]) for r in rows
            if r["controller"] == "clairvoyant"]
    if gaps:
        ol = [a / q - 1 for a, _, q in gaps if q and math.isfinite(q) and math.isfinite(a)]
        cl = [c / q - 1 for _, c, q in gaps if q and math.isfinite(q) and math.isfinite(c)]
        if cl:
            L.append(f"Linearisation gap of the clairvoyant (sequential) QP over {len(cl)} points: its plan realised on "
                     f"the nonlinear env in closed loop (the deviation feedback, the row's Wk) is "
                     f"{min(cl) * 100:+.1f} % to {max(cl) * 100:+.1f} % off the QP's value"
                     + (f"; replayed open loop, {min(ol) * 100:+.1f} % to {max(ol) * 100:+.1f} %" if ol else "") + ".")
            L.append("")
    losses = []
    for res in results:
        if res.get("controller") != "clairvoyant":
            continue
        for q in (res.get("extra") or {}).get("qp", []):
            for ref, w in (q.get("references_wk_rms_m_s2") or {}).items():
                c = q.get("closed_loop_wk_rms_m_s2", math.nan)
                if math.isfinite(c) and math.isfinite(w) and c > w:
                    p = res["point"]
                    losses.append(f"{p['force_limit_N'] / 1e3:g} kN / {p['bandwidth_hz']:g} Hz seed {q['seed']}: "
                                  f"{c:.3g} against {ref} {w:.3g}")
    compared = sum(len(q.get("references_wk_rms_m_s2") or {}) for res in results if res.get("controller") ==
                   "clairvoyant" for q in (res.get("extra") or {}).get("qp", []))
    if any(r["controller"] == "clairvoyant" for r in rows):
        if not compared:
            L.append("The clairvoyant was compared with no reference on the same track (none was evaluated in its "
                     "units: `--clairvoyant-starts passive`, or no reference among the controllers).")
        elif losses:
            L.append(f"**The clairvoyant is above a reference on the same track** at {len(losses)} (point, seed, "
                     "reference): " + "; ".join(losses[:8]) + ".")
        else:
            L.append(f"The clairvoyant (closed-loop replay) is at or below every reference evaluated on the same track "
                     f"at every point where it ran ({compared} comparisons).")
        L.append("")
    from .study import monotonicity_violations

    viol = monotonicity_violations(rows)
    cv_rises = monotonicity_violations(rows, controllers=("clairvoyant", "clairvoyant_bound"))
    if viol:
        L.append(f"**Sanity check failed:** {len(viol)} pair(s) of points where a controller's Wk rose by more than "
                 "the seeds' CI when only the force limit or a bandwidth grew (a redesign bug): "
                 + "; ".join(f"{v['controller']}: {v['field']} {v['from']:g} → {v['to']:g}, Wk "
                             f"{v['wk_rms_m_s2'][0]:.3g} → {v['wk_rms_m_s2'][1]:.3g}" for v in viol[:8]) + ".")
    if not viol:
        L.append("Sanity check: no reference's Wk (lqg, preview_lqr, mpc) rises by more than the seeds' CI where only "
                 "the force limit or a bandwidth grows (`baselines.hardware_study.study.monotonicity_violations`).")
    if cv_rises:
        L.append("The clairvoyant QPs' own rises (an iterated heuristic, not a redesign): "
                 + "; ".join(f"{v['controller']}: {v['field']} {v['from']:g} → {v['to']:g}, Wk "
                             f"{v['wk_rms_m_s2'][0]:.3g} → {v['wk_rms_m_s2'][1]:.3g}" for v in cv_rises[:8]) + ".")
    L.append("")
    cpu = sum(float(r.get("cpu_seconds", 0.0)) for r in results)
    wall = sum(float(r.get("seconds", 0.0)) for r in results)
    L.append(f"The units took {cpu:.0f} s of CPU ({wall:.0f} s of wall-clock time summed over the units).")
    L.append("")
    L.append("`clairvoyant` is a hindsight controller: a feasible dissipative plan of the whole track (iterated QPs "
             "with the sign of the damper's velocity fixed, started from the passive run's and the best reference's "
             "signs) realised on the nonlinear env with an LQR feedback on the deviation from the plan (the best of a "
             "few feedback gains, open loop included): what knowing the track reaches with this hardware, an upper "
             "estimate of the clairvoyant optimum, not a bound; `clairvoyant_bound` (when run) is the relaxed QP, a "
             "lower bound on the linear model up to OSQP's tolerance (baselines/clairvoyant/).")
    if figures:
        L.append("")
        L.append("Figures: " + ", ".join(f"[{f}](figures/{f})" for f in figures) + ".")
    L.append("")
    L.append("Every number here is computed from points.csv by `baselines.hardware_study.answer.readme_text`.")
    return "\n".join(L) + "\n"
