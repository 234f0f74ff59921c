"""Benchmark report: the finding and the Markdown from evaluator results.

The metrics come from :mod:`hyperloop_env.metrics.evaluation`; this module picks, compares and
rounds them (pure functions: :func:`format_ci`, :func:`compute_finding`,
:func:`finding_lines`, :func:`summary_table_lines`, :func:`metrics_table_lines`,
:func:`best_reference`, :func:`seed_sentence`) and writes them out. The figures are drawn by
:mod:`hyperloop_env.benchmark.figures` (the ``plot_*`` functions, which compute nothing that is
not also available without matplotlib, and their axis helpers :func:`psd_ylim`,
:func:`episode_limits`, :func:`controller_colors`, :func:`read_evaluations`); their names stay
importable from here (``report.plot_learning_curve``, ``report._plt``, ...).

Layout of report.md (:func:`write_markdown`): the finding in a few sentences, one
headline figure (Wk RMS per controller and scenario), one compact table, then the
per-scenario details (the full metrics table, the PSD and time-response figures), the
per-seed spread and the definitions. :func:`write_report` draws every figure and writes
report.md into a benchmark's output directory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hyperloop_env.metrics import criteria  # noqa: F401  (``report.criteria``: the UTACV curve the PSD figures draw)
from hyperloop_env.metrics.evaluation import EVAL_SEED_BASE

#: the band over which the evaluator compares the PSD with the UTACV curve (``episode_metrics``' ``band_hz``)
ASSESSMENT_BAND_HZ = (0.5, 20.0)
#: a CI half width at or below this fraction of |mean| is rounding noise (identical seeds), not a spread
NEGLIGIBLE_CI = 1e-6
#: the finding names controllers whose actuator sits at its bound at least this share of the time
SATURATION_NOTE = 0.10
#: the finding names controllers with at least this many times the comparison's PSD power above the band
HIGH_FREQUENCY_NOTE = 10.0


# --------------------------------------------------------------------------- numbers


def _fixed(x: float, decimals: int, signed: bool = False) -> str:
    """``x`` rounded to ``decimals`` (negative: to tens, hundreds, ...), without a "-0"."""
    if decimals < 0:
        x, decimals = round(x, decimals), 0
    s = f"{x:{'+' if signed else ''}.{decimals}f}"
    if float(s) == 0.0:
        s = s.lstrip("+-")
    return s


def _significant(x: float, digits: int = 3, signed: bool = False) -> str:
    """``x`` to ``digits`` significant digits: fixed point for 1e-3 <= |x| < 1e5, else ``1.23e-7``."""
    if x == 0:
        return "0"
    e = math.floor(math.log10(abs(x)))
    if abs(round(x, digits - 1 - e)) >= 10.0 ** (e + 1):  # 0.09996 -> 0.100: one decade up
        e += 1
    if -3 <= e < 5:
        return _fixed(x, digits - 1 - e, signed)
    return f"{_fixed(x / 10.0**e, digits - 1, signed)}e{e}"


def format_ci(mean, half_width=math.nan, signed: bool = False) -> str:
    """``mean ± half_width`` with the mean rounded to the CI: two significant digits of the CI.

    * The CI is rounded to two significant digits and the mean to the same decimal:
      ``format_ci(2.1234, 0.334)`` is ``"2.12 ± 0.33"``, ``format_ci(692.3, 230.1)`` is ``"690 ± 230"``.
    * No CI (NaN: one seed) or a negligible one (at most :data:`NEGLIGIBLE_CI` x |mean|, as
      identical seeds of a deterministic scenario give): the mean to 3 significant digits
      and no "±": ``format_ci(0.123, 1.9e-17)`` is ``"0.123"``.
    * Magnitudes below 1e-3 or from 1e5 share one exponent: ``"(1.230 ± 0.045)e-7"``.
    * A NaN or infinite mean is ``"n/a"``. ``signed`` writes a "+" on positive means.
    """
    m = math.nan if mean is None else float(mean)
    h = math.nan if half_width is None else abs(float(half_width))
    if not math.isfinite(m):
        return "n/a"
    if not math.isfinite(h) or h <= NEGLIGIBLE_CI * abs(m):
        return _significant(m, 3, signed)
    h = float(f"{h:.2g}")
    decimals = 1 - math.floor(math.log10(h))
    e = math.floor(math.log10(max(abs(m), h)))
    if -3 <= e < 5:
        return f"{_fixed(m, decimals, signed)} ± {_fixed(h, decimals)}"
    d = decimals + e
    return f"({_fixed(m / 10.0**e, d, signed)} ± {_fixed(h / 10.0**e, d)})e{e}"


def _num(x) -> float:
    """A summary value as a float: None (JSON's null for NaN) is NaN."""
    return math.nan if x is None else float(x)


def format_entry(entry, key, scale=1.0):
    v = entry[key]
    return format_ci(_num(v["mean"]) * scale, _num(v["ci95"]) * scale)


def episodes_ended_early(entry) -> int:
    return int(entry.get("terminations", entry.get("contacts", 0)))


#: a reference whose mean Wk RMS [m/s²] is below this does not move (rounding level): nothing is relative to it
NO_MOTION_M_S2 = 1e-9


def relative_to_reference(summary: dict, controller: str, scenario: str, reference: str | None,
                          key: str = "wk_rms_m_s2") -> tuple[float, float] | None:
    """(relative difference, its CI half width) of ``controller`` against ``reference`` on the same seeds.

    From the summary's paired differences: ``mean(a - b) / |mean(b)|`` and the paired CI
    half width over the same ``|mean(b)|``. None without a reference or a paired difference.
    """
    if reference is None or controller == reference:
        return None
    d = summary.get(controller, {}).get(scenario, {}).get(f"vs_{reference}", {}).get(key)
    ref = summary.get(reference, {}).get(scenario, {}).get(key)
    if not d or not ref:
        return None
    base = abs(_num(ref["mean"]))
    if not base > NO_MOTION_M_S2:  # the reference does not move (a flat track, passive): no ratio means anything
        return None
    half = _num(d["ci95"]) / base
    return _num(d["relative_difference"]), half


def format_relative(rel: tuple[float, float] | None) -> str:
    """``(-0.4523, 0.031)`` -> ``"-45.2 ± 3.1 %"`` (rounded to the CI; ``"—"`` for None)."""
    if rel is None or not math.isfinite(rel[0]):
        return "—"
    return f"{format_ci(100 * rel[0], 100 * rel[1], signed=True)} %"


# --------------------------------------------------------------------------- the finding (pure)


@dataclass(frozen=True)
class ScenarioFinding:
    """The lowest Wk RMS of one scenario among the controllers whose episodes all ran to the end."""

    scenario: str
    best: str | None  # None: no controller ran every episode to the end
    best_wk: tuple[float, float] = (math.nan, math.nan)  # mean, CI half width [m/s²]
    reference: str | None = None
    reference_wk: tuple[float, float] | None = None
    relative: tuple[float, float] | None = None  # best vs reference: (relative difference, CI half width)
    lower_but_ended_early: tuple[str, ...] = ()  # lower Wk RMS than the best, over episodes that ended early
    within_ci: tuple[str, ...] = ()  # others with no episode ended early whose mean lies within the best's CI
    reference_ended_early: bool = False
    evaluated: tuple[str, ...] = ()  # the controllers evaluated on this scenario
    best_observes: str | None = None  # what the best controller observes (meta["observations"])


@dataclass(frozen=True)
class Finding:
    """What a report opens with. Each list entry names a controller and a scenario."""

    scenarios: tuple[ScenarioFinding, ...]
    ended_early: tuple[tuple[str, str, int, int, str], ...] = ()  # controller, scenario, ended, seeds, reasons
    utacv_exceeded: tuple[tuple[str, str, float, float], ...] = ()  # controller, scenario, worst ratio, at [Hz]
    saturated: tuple[tuple[str, str, float], ...] = ()  # controller, scenario, fraction of steps at the bound
    high_frequency: tuple[tuple[str, str, float, str], ...] = ()  # controller, scenario, power ratio, against
    band_hz: tuple[float, float] = ASSESSMENT_BAND_HZ


def mean_psds(metrics, scenario: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{controller: (frequencies [Hz], mean PSD over seeds [g²/Hz])} of ``scenario``, positive frequencies."""
    by_ctrl: dict[str, list] = {}
    for m in metrics:
        if m.scenario == scenario and m.psd_g2_per_hz is not None and m.psd_g2_per_hz.size:
            by_ctrl.setdefault(m.controller, []).append(m)
    out = {}
    for ctrl, ms in by_ctrl.items():
        n = min(x.psd_g2_per_hz.size for x in ms)
        f = np.asarray(ms[0].psd_frequencies_hz[:n], dtype=float)
        p = np.mean([x.psd_g2_per_hz[:n] for x in ms], axis=0)
        keep = f > 0
        out[ctrl] = (f[keep], p[keep])
    return out


def band_power(f: np.ndarray, p: np.ndarray, f_lo: float, f_hi: float = math.inf) -> float:
    """Integral of the PSD ``p`` over ``f_lo <= f < f_hi`` (rectangle rule on the Welch bins) [g²]."""
    if f.size < 2:
        return math.nan
    df = float(np.median(np.diff(f)))
    sel = (f >= f_lo) & (f < f_hi)
    return float(np.sum(p[sel]) * df) if sel.any() else math.nan


def high_frequency_ratios(metrics, scenario: str, reference: str | None, f_lo: float = ASSESSMENT_BAND_HZ[1]
                          ) -> dict[str, tuple[float, str]]:
    """{controller: (PSD power above ``f_lo`` over the comparison's, comparison)}.

    The comparison is the reference, or (without one) the median of the other controllers.
    Above the criterion's band the UTACV ratio says nothing, yet there a controller that
    feeds sensor noise to its actuator can stand out by orders of magnitude.
    """
    powers = {c: band_power(f, p, f_lo) for c, (f, p) in mean_psds(metrics, scenario).items()}
    powers = {c: v for c, v in powers.items() if math.isfinite(v)}
    out = {}
    for ctrl, v in powers.items():
        if reference is not None and reference in powers:
            if ctrl == reference:
                continue
            base, against = powers[reference], reference
        else:
            others = [w for c, w in powers.items() if c != ctrl]
            if not others:
                continue
            base, against = float(np.median(others)), "the median of the others"
        if base > 0:
            out[ctrl] = (v / base, against)
    return out


def compute_finding(summary: dict, meta: dict, reference: str | None, metrics=None) -> Finding:
    """The report's finding from the summary (and, with ``metrics``, the termination reasons and the PSDs)."""
    ctrls, scenarios = meta["controllers"], meta["scenarios"]
    per_sc, ended, utacv, sat, hf = [], [], [], [], []
    for sc in scenarios:
        best = best_reference(summary, ctrls, sc)
        evaluated = tuple(c for c in ctrls if sc in summary.get(c, {}))
        if best is None:
            per_sc.append(ScenarioFinding(sc, None, reference=reference, evaluated=evaluated))
            continue
        name, wk = best
        e = summary[name][sc]["wk_rms_m_s2"]
        ref_e = summary.get(reference, {}).get(sc) if reference else None
        entries = {c: summary[c][sc] for c in ctrls if sc in summary.get(c, {})}
        lower = tuple(c for c, x in entries.items() if episodes_ended_early(x) and x["wk_rms_m_s2"]["mean"] < wk)
        half = _num(e["ci95"]) if math.isfinite(_num(e["ci95"])) else 0.0
        within = tuple(c for c, x in entries.items() if c != name and not episodes_ended_early(x) and not x.get("contacts")
                       and half > NEGLIGIBLE_CI * abs(wk) and x["wk_rms_m_s2"]["mean"] <= wk + half)
        per_sc.append(ScenarioFinding(
            sc, name, (_num(e["mean"]), _num(e["ci95"])), reference,
            (_num(ref_e["wk_rms_m_s2"]["mean"]), _num(ref_e["wk_rms_m_s2"]["ci95"])) if ref_e else None,
            relative_to_reference(summary, name, sc, reference), lower, within,
            bool(ref_e and episodes_ended_early(ref_e)), evaluated, meta.get("observations", {}).get(name)))
    reasons: dict[tuple[str, str], dict[str, int]] = {}
    for m in metrics or ():
        if m.termination not in (None, "time_limit"):
            r = reasons.setdefault((m.controller, m.scenario), {})
            r[m.termination] = r.get(m.termination, 0) + 1
    for sc in scenarios:
        for c in ctrls:
            e = summary.get(c, {}).get(sc)
            if e is None:
                continue
            n_end = episodes_ended_early(e)
            if n_end:
                why = reasons.get((c, sc))
                text = (", ".join(f"{k} {v}" if len(why) > 1 else k for k, v in sorted(why.items())) if why
                        else (f"{e['contacts']} by contact" if e.get("contacts") else ""))
                ended.append((c, sc, n_end, int(e["n_seeds"]), text))
            ratio = _num(e.get("utacv_worst_ratio", {}).get("mean"))
            if math.isfinite(ratio) and ratio > 1.0:
                utacv.append((c, sc, ratio, _num(e.get("utacv_worst_frequency_hz", {}).get("mean"))))
            frac = _num(e.get("actuator_saturation_fraction", {}).get("mean"))
            if math.isfinite(frac) and frac >= SATURATION_NOTE:
                sat.append((c, sc, frac))
        if metrics is not None:
            for c, (ratio, against) in high_frequency_ratios(metrics, sc, reference).items():
                if ratio >= HIGH_FREQUENCY_NOTE:
                    hf.append((c, sc, ratio, against))
    return Finding(tuple(per_sc), tuple(ended), tuple(utacv), tuple(sat), tuple(hf))


def _list(items: list[str], limit: int = 6) -> str:
    if len(items) > limit:
        items = items[:limit] + [f"{len(items) - limit} more"]
    return ", ".join(items[:-1]) + (" and " if len(items) > 1 else "") + items[-1]


def _magnitude(x: float) -> str:
    """A ratio for prose: 1.04x, 3.2x, 45x, 1,200x, 3e5x."""
    if x < 10:
        return f"{x:.3g}×"
    if x < 1e4:
        return f"{float(f'{x:.2g}'):,.0f}×"
    mantissa, exponent = f"{x:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}×"


def finding_lines(f: Finding) -> list[str]:
    """The finding as Markdown bullet points."""
    lines = []
    for s in f.scenarios:
        if s.best is None:
            lines.append(f"- **{s.scenario}**: no controller ran every episode to the end.")
            continue
        observes = f" (observes: {s.best_observes})" if s.best_observes and s.best_observes != "?" else ""
        text = (f"- **{s.scenario}**: `{s.best}`{observes} has the lowest Wk-weighted RMS body acceleration, "
                f"{format_ci(*s.best_wk)} m/s²")
        if s.reference is not None and s.best == s.reference:
            text += f"; no controller improves on the reference `{s.reference}`"
        elif s.relative is not None and s.reference_wk is not None:
            rel, half = s.relative
            ref_text = f"`{s.reference}`'s {format_ci(*s.reference_wk)} m/s²"
            early = f"; `{s.reference}`'s episodes ended early" if s.reference_ended_early else ""
            if math.isfinite(half) and abs(rel) <= half:
                text += f", not distinguishable from {ref_text} ({format_relative(s.relative)}, paired{early})"
            else:
                word = "lower" if rel < 0 else "higher"
                shown = format_relative((abs(rel), half)).lstrip("+")
                text += f", {shown} {word} than {ref_text} (paired over the same seeds{early})"
        if s.within_ci:
            text += f"; within that CI: {_list([f'`{c}`' for c in s.within_ci])}"
        if s.lower_but_ended_early:
            names = _list([f"`{c}`" for c in s.lower_but_ended_early])
            text += f" ({names} lower, but over episodes that ended early)"
        lines.append(text + ".")
    order = [s.scenario for s in f.scenarios]
    evaluated = {s.scenario: s.evaluated for s in f.scenarios}
    if f.ended_early:
        items = {(c, sc): f"`{c}` ({n}/{total}{': ' + why if why else ''})" for c, sc, n, total, why in f.ended_early}
        lines.append(f"- Episodes ended early in {_by_scenario(items, order)}.")
    else:
        lines.append("- No episode ended early.")
    lo, hi = f.band_hz
    if f.utacv_exceeded:
        groups = []
        for sc in order:
            rows = [x for x in f.utacv_exceeded if x[1] == sc]
            if not rows:
                continue
            if len(rows) > 2 and len(rows) == len(evaluated.get(sc, ())):
                least, most = min(rows, key=lambda x: x[2]), max(rows, key=lambda x: x[2])
                groups.append(f"{sc}: every controller, from {_magnitude(least[2])} the limit (`{least[0]}`) "
                              f"to {_magnitude(most[2])} (`{most[0]}`)")
            else:
                groups.append(f"{sc}: " + _list([f"`{c}` ({_magnitude(r)} the limit"
                                                 + (f", near {hz:.2g} Hz)" if math.isfinite(hz) else ")")
                                                 for c, _, r, hz in rows], limit=len(rows)))
        lines.append(f"- Above the UTACV criterion ({lo:g}–{hi:g} Hz; worst PSD / limit, mean over seeds) in "
                     + "; ".join(groups) + ".")
    else:
        lines.append(f"- Every controller meets the UTACV criterion ({lo:g}–{hi:g} Hz) in every scenario.")
    if f.saturated:
        items = {(c, sc): f"`{c}` {100 * frac:.0f} %" for c, sc, frac in f.saturated}
        lines.append(f"- Actuator command at its bound (share of steps) in {_by_scenario(items, order)}.")
    if f.high_frequency:
        items = {(c, sc): f"`{c}` ({_magnitude(r)} {'`' + a + '`' if not a.startswith('the ') else a})"
                 for c, sc, r, a in f.high_frequency}
        lines.append(f"- Above {hi:g} Hz, outside the criterion's band (so not in its ratio), the body-acceleration "
                     f"PSD carries much more power in {_by_scenario(items, order)}.")
    return lines


def _by_scenario(items: dict[tuple[str, str], str], order) -> str:
    """{(controller, scenario): text} as "sc1: a, b; sc2: c", scenarios in ``order``."""
    parts = []
    for sc in order:
        texts = [t for (_, s), t in items.items() if s == sc]
        if texts:
            parts.append(f"{sc}: {_list(texts, limit=len(texts))}")
    return "; ".join(parts)


# --------------------------------------------------------------------------- tables (pure)


TABLE_COLUMNS = (
    ("wk_rms_m_s2", "Wk RMS [m/s²]", 1.0),
    ("wb_rms_m_s2", "Wb RMS [m/s²]", 1.0),
    ("en12299_ccz_m_s2", "C_Cz max [m/s²]", 1.0),
    ("rms_body_acc_m_s2", "RMS acc [m/s²]", 1.0),
    ("peak_body_acc_m_s2", "peak acc [m/s²]", 1.0),
    ("sperling_wz", "Sperling Wz", 1.0),
    ("utacv_worst_ratio", "UTACV worst ratio", 1.0),
    ("utacv_met_up_to_hz", "UTACV met to [Hz]", 1.0),
    ("max_suspension_travel_m", "max travel [mm]", 1e3),
    ("min_air_gap_m", "min gap [mm]", 1e3),
    ("rms_actuator_force_N", "RMS F_a [kN]", 1e-3),
    ("actuator_saturation_fraction", "F_a at bound [%]", 100.0),
    ("mean_actuator_power_W", "mean power [kW]", 1e-3),
    ("mean_actuator_abs_power_W", "mean |P| [kW]", 1e-3),
    ("mean_actuator_signed_power_W", "net power [kW]", 1e-3),
    ("peak_actuator_power_W", "peak power [kW]", 1e-3),
    ("mean_damper_power_W", "damper dissipation [kW]", 1e-3),
    ("actuator_energy_J_per_km", "actuator energy [kJ/km]", 1e-3),
    ("peak_pitch_deg", "peak pitch [°]", 1.0),
    ("total_cost", "total cost", 1.0),
    ("cost_violation_steps", "cost steps", 1.0),
)

#: paired differences against the reference shown as extra columns of the full table: (metric, label)
DELTA_COLUMNS = (("wk_rms_m_s2", "Δ Wk"), ("wb_rms_m_s2", "Δ Wb"))


def summary_table_lines(summary: dict, meta: dict, reference: str | None) -> list[str]:
    """The compact table: one row per scenario x controller (Wk RMS, vs reference, ended early, saturation)."""
    vs = f"Wk vs {reference} (paired)" if reference else "Wk vs best"
    lines = [f"| scenario | controller | Wk RMS [m/s²] | {vs} | ended early | F_a at bound [%] |",
             "|---|---|---|---|---|---|"]
    for sc in meta["scenarios"]:
        best = best_reference(summary, meta["controllers"], sc)
        for ctrl in meta["controllers"]:
            e = summary.get(ctrl, {}).get(sc)
            if e is None:
                continue
            wk = format_entry(e, "wk_rms_m_s2")
            is_best = best is not None and best[0] == ctrl
            if is_best:
                wk = f"**{wk}**"
            if reference:
                rel = "reference" if ctrl == reference else format_relative(
                    relative_to_reference(summary, ctrl, sc, reference))
            else:
                m = e["wk_rms_m_s2"]["mean"]
                rel = (f"{m / best[1]:.2f}×" if best is not None and math.isfinite(m) and best[1] > 0 else "n/a")
            name = f"**{ctrl}**" if is_best else ctrl
            lines.append(f"| {sc} | {name} | {wk} | {rel} | {episodes_ended_early(e)}/{e['n_seeds']} | "
                         f"{format_entry(e, 'actuator_saturation_fraction', 100.0)} |")
    return lines


def metrics_table_lines(summary: dict, meta: dict, scenario: str, reference: str | None) -> list[str]:
    """The full table of one scenario: every metric of :data:`TABLE_COLUMNS`, then the paired differences; with a
    clairvoyant for the scenario (``meta["bound"][scenario]``, :func:`bound_summary`) a "headroom to the bound"
    column beside the headroom to the best found, and the clairvoyant's row (its Wk RMS only)."""
    observations = meta.get("observations", {})
    best = best_reference(summary, meta["controllers"], scenario)
    bound = (meta.get("bound") or {}).get(scenario)
    has_bound = bool(bound and bound.get("applies"))
    hdr = ("| controller | observes | ended early | headroom | " + ("headroom to the bound | " if has_bound else "")
           + " | ".join(c[1] for c in TABLE_COLUMNS) + " |")
    deltas = DELTA_COLUMNS if reference else ()
    hdr += "".join(f" {label} vs {reference} |" for _, label in deltas)
    lines = [hdr, "|" + "---|" * (4 + has_bound + len(TABLE_COLUMNS) + len(deltas))]
    for ctrl in meta["controllers"]:
        e = summary.get(ctrl, {}).get(scenario)
        if e is None:
            continue
        wk = e["wk_rms_m_s2"]["mean"]
        head = f"{wk / best[1]:.2f}" if best is not None and math.isfinite(wk) and best[1] > 0 else "n/a"
        if has_bound:
            hb = bound["headroom"].get(ctrl)
            head += f" | {hb:.2f}" if hb is not None and math.isfinite(hb) else " | n/a"
        row = (f"| {ctrl} | {observations.get(ctrl, '?')} | {episodes_ended_early(e)}/{e['n_seeds']} | {head} | "
               + " | ".join(format_entry(e, k, s) for k, _, s in TABLE_COLUMNS) + " |")
        for key, _ in deltas:
            d = e.get(f"vs_{reference}", {}).get(key)
            row += (f" {100 * d['relative_difference']:+.1f} % |" if d else " — |")
        lines.append(row)
    if has_bound:
        cells = [_sig_or_na(bound["wk_rms_m_s2"])] + ["—"] * (len(TABLE_COLUMNS) - 1)
        hb = bound["wk_rms_m_s2"] / best[1] if best is not None and best[1] > 0 else math.nan
        lines.append(f"| {CLAIRVOYANT_LABEL} | exact state, the whole track | {bound['ended_early']}/"
                     f"{len(bound['seeds'])} | {'n/a' if not math.isfinite(hb) else f'{hb:.2f}'} | 1.00 | "
                     + " | ".join(cells) + " |" + " — |" * len(deltas))
    return lines


#: what a report says of seeds in the range the project trains on (the one-off benchmark and the suite alike)
TRAINING_RANGE_NOTE = (f"**seeds below {EVAL_SEED_BASE:,} lie in the range the project trains on**: not held out "
                       "unless the model was trained elsewhere")


def seeds_held_out(seeds) -> bool:
    """All ``seeds`` are at or above :data:`~hyperloop_env.metrics.evaluation.EVAL_SEED_BASE` (the project trains below it)."""
    return all(int(s) >= EVAL_SEED_BASE for s in seeds)


def suite_seeds_phrase(n_seeds, seeds) -> str:
    """``"5 held-out seeds each"`` for a suite's conditions, or the same count flagged when some lie in the training range.

    ``n_seeds``: the seeds per condition (None: they differ); ``seeds``: every seed of the suite.
    """
    if seeds_held_out(seeds):
        return f"{n_seeds} held-out seeds each" if n_seeds is not None else "their own held-out seeds"
    count = f"{n_seeds} seeds each" if n_seeds is not None else "their own seeds"
    return f"{count} ({TRAINING_RANGE_NOTE})"


def seed_sentence(meta: dict) -> str:
    """Whether the evaluation seeds are disjoint from the training seeds, from the seeds actually used.

    ``meta["seeds_disjoint_from_training"]`` (True/False, set by a caller that knows the
    training seeds) decides; otherwise the seeds are compared with the project's split
    (training below :data:`~hyperloop_env.metrics.evaluation.EVAL_SEED_BASE`, evaluation from it).
    """

    known = meta.get("seeds_disjoint_from_training")
    if known is True:
        return "evaluation seeds disjoint from the training seeds"
    if known is False:
        return "**some evaluation seeds were also training seeds**"
    if seeds_held_out(meta["seeds"]):
        return f"held-out seeds >= {EVAL_SEED_BASE:,}, above the project's training seeds"
    return TRAINING_RANGE_NOTE


def best_reference(summary: dict, controllers, scenario: str):
    """(name, mean Wk RMS) of the controller with the lowest Wk RMS in ``scenario`` among those
    whose episodes all ran to the end, or None."""
    best = None
    for ctrl in controllers:
        e = summary.get(ctrl, {}).get(scenario)
        if e is None or e.get("contacts", 0) or e.get("terminations", 0):
            continue
        wk = e["wk_rms_m_s2"]["mean"]
        if math.isfinite(wk) and (best is None or wk < best[1]):
            best = (ctrl, wk)
    return best

#: what the report calls the clairvoyant row: the best hindsight controller found, not a certified bound
CLAIRVOYANT_LABEL = "clairvoyant (hindsight)"


def bound_summary(per_seed: list[dict], metrics, scenario: str, controllers) -> dict:
    """The clairvoyant of one scenario (or suite condition) from its per-episode results, and every controller's
    headroom to it.

    ``per_seed``: what :func:`hyperloop_env.plugins.clairvoyant_function` returned for each seed (``applies``,
    ``reason``, ``seed``, ``wk_rms_m_s2``, ...); ``metrics``: the evaluator's per-episode metrics (their
    ``scenario`` the label ``scenario``). Returns ``{"applies", "reason", "seeds", "wk_rms_m_s2" (mean over the
    seeds), "qp_wk_rms_m_s2", "open_loop_wk_rms_m_s2", "ended_early", "seconds", "headroom": {controller: mean Wk on
    the same seeds / the clairvoyant's mean}}``; where it does not apply, ``applies`` False and the reason.
    """
    per_seed = list(per_seed)
    if not per_seed or not all(r.get("applies") for r in per_seed):
        why = next((r.get("reason", "") for r in per_seed if not r.get("applies")), "no episode")
        return {"applies": False, "reason": why}
    seeds = [int(r["seed"]) for r in per_seed]
    wk = float(np.mean([r["wk_rms_m_s2"] for r in per_seed]))

    def mean_of(key):
        vals = [float(r.get(key, math.nan)) for r in per_seed]
        return float(np.mean(vals)) if vals else math.nan

    head = {}
    for ctrl in controllers:
        by_seed = {m.seed: m.wk_rms_m_s2 for m in metrics if m.controller == ctrl and m.scenario == scenario}
        if all(s in by_seed for s in seeds) and wk > 0:
            head[ctrl] = float(np.mean([by_seed[s] for s in seeds])) / wk
    return {"applies": True, "reason": "", "seeds": seeds, "wk_rms_m_s2": wk,
            "qp_wk_rms_m_s2": mean_of("qp_wk_rms_m_s2"), "open_loop_wk_rms_m_s2": mean_of("open_loop_wk_rms_m_s2"),
            "ended_early": int(sum(r.get("termination", "time_limit") != "time_limit" for r in per_seed)),
            "seconds": float(sum(float(r.get("seconds", 0.0)) for r in per_seed)), "headroom": head}


def _sig_or_na(x) -> str:
    return _significant(float(x)) if x is not None and math.isfinite(float(x)) else "n/a"


def bound_lines(bound: dict | None) -> list[str]:
    """The sentence of report.md's details on the clairvoyant of one scenario (empty without one)."""
    if not bound:
        return []
    if not bound.get("applies"):
        return [f"Clairvoyant (`--bound`): does not apply here: {bound.get('reason', '')}.", ""]
    n = len(bound["seeds"])
    early = f"; {bound['ended_early']} of its episodes ended early" if bound.get("ended_early") else ""
    text = (f"Clairvoyant (`--bound`): Wk RMS **{_sig_or_na(bound['wk_rms_m_s2'])} m/s²** over {n} seed"
            f"{'s' if n != 1 else ''} ({', '.join(map(str, bound['seeds'][:6]))}{'…' if n > 6 else ''}){early}: the "
            "best controller found that knows the whole track in advance (a plan of the episode by iterated QPs on "
            "the linearised pod, realised on this env with a feedback on the deviation from it; "
            "baselines/clairvoyant/). It is feasible, **not a certified lower bound**: a better hindsight "
            "controller may exist (the certified relaxed bound is the hardware study's `clairvoyant_bound`, "
            f"nearly vacuous). The plan's own value on the linear model: {_sig_or_na(bound['qp_wk_rms_m_s2'])} "
            f"m/s². Headroom to the bound: each controller's Wk RMS on those seeds over the clairvoyant's (1 = as "
            "good as hindsight found).")
    return [text, ""]


# --------------------------------------------------------------------------- Markdown


DEFINITIONS = (
    "Values are means over seeds ± the half width of the 95 % confidence interval (Student t), the mean rounded "
    "to the CI's two significant digits; a value without ± was the same on every seed (or comes from one seed). "
    "Wk: ISO 2631-1 frequency-weighted RMS of the body's vertical acceleration; "
    "Wb: the same with the ISO 2631-4 / EN 12299 weighting of guided transport; "
    "C_Cz max: EN 12299 continuous comfort (Wb RMS over a moving 5 s window), its maximum over "
    "the episode (one window in a 5 s episode, so equal to Wb RMS; n/a when shorter); "
    "UTACV ratio: worst PSD / criterion over 0.5–20 Hz (< 1 meets it); F_a at bound: the share "
    "of steps (and corners) whose actuator command is at its limit (|action| ≥ 0.999); "
    "headroom: each controller's Wk RMS over the lowest of the controllers with no episode ended early; "
    "headroom to the bound (with `--bound`): its Wk RMS over the clairvoyant's on the same seeds, the clairvoyant "
    "being the best hindsight controller found (feasible, not a certified lower bound); "
    "Δ: the paired relative difference to the reference on the same seeds; "
    "total cost and cost steps: sum of the env's safe-RL `info[\"cost\"]` and the number of steps with cost > 0 "
    "(n/a when the env provides no cost)."
)


def write_markdown(path: Path, summary: dict, meta: dict, figures: dict, reference: str | None, metrics=None,
                   extra: str | None = None):
    """report.md: the finding, the headline figure (``figures["headline"]``), the compact table, then the details.

    ``figures``: {scenario: {label: relative path}, "headline": path, "spread": path}, any of them
    absent. ``metrics`` (optional): the per-episode metrics, for the termination reasons and the
    PSD note of the finding.
    """
    path = Path(path)
    finding = compute_finding(summary, meta, reference, metrics)
    n_seeds = int(meta.get("seeds_per_scenario") or len(meta["seeds"]))  # a suite: each condition its own seeds
    lines = [f"# Benchmark report: {meta['env_id']}", "", "## Finding", ""]
    lines += finding_lines(finding)
    lines.append("")
    if "headline" in figures:
        lines += [f"![Wk RMS per controller and scenario]({figures['headline']})", ""]
    lines.append(f"Means over {n_seeds} seed{'s' if n_seeds != 1 else ''} ± 95 % CI, rounded to the CI (no ±: the "
                 "same on every seed); bold: the lowest Wk RMS among the controllers with no episode ended early. "
                 "Every metric per scenario under [Details](#details-per-scenario); definitions at the end.")
    lines.append("")
    lines += summary_table_lines(summary, meta, reference)
    lines.append("")
    if meta.get("conditions"):  # a suite's per-condition report: the seeds and env arguments differ by condition
        lines.append(f"Controllers: {', '.join(meta['controllers'])}. Conditions of suite `{meta.get('suite')}`: "
                     f"{', '.join(meta['scenarios'])}, {suite_seeds_phrase(n_seeds, meta['seeds'])}; their env "
                     "arguments and "
                     "seeds: [leaderboard.md](leaderboard.md#conditions).")
    else:
        lines.append(f"Controllers: {', '.join(meta['controllers'])}. Scenarios: {', '.join(meta['scenarios'])}. "
                     f"Seeds: {meta['seeds'][0]}…{meta['seeds'][-1]} ({n_seeds}; {seed_sentence(meta)}). "
                     f"Env arguments: `{meta['env_kwargs']}`.")
    lines.append("")
    ood = {name: per for name, per in (meta.get("out_of_distribution") or {}).items() if any(per.values())}
    if ood:
        lines += ["## Out of the training distribution", "",
                  "These models are evaluated where they were not trained (allowed; their figures describe a "
                  "transfer, not their training condition):", ""]
        for name, per in ood.items():
            lines.append(f"- **{name}**:")
            for sc, reasons in per.items():
                if reasons:
                    lines.append(f"  - {sc}: {'; '.join(reasons)}")
        lines.append("")
    observations = meta.get("observations", {})
    lines += ["## Details per scenario", ""]
    for sc in meta["scenarios"]:
        lines += [f"### {sc}", ""]
        best = best_reference(summary, meta["controllers"], sc)
        if best is not None:
            name = best[0]
            wk = summary[name][sc]["wk_rms_m_s2"]
            lines.append(f"Best figure found: Wk RMS **{format_ci(wk['mean'], wk['ci95'])} m/s²**, "
                         f"by `{name}` ({observations.get(name, 'observation not declared')}), with no episode ended "
                         "early. Headroom: each controller's Wk RMS over that figure (1 = the best found).")
            lines.append("")
        lines += bound_lines((meta.get("bound") or {}).get(sc))
        lines += metrics_table_lines(summary, meta, sc, reference)
        lines.append("")
        for label, fig in figures.get(sc, {}).items():
            lines += [f"![{label}]({fig})", ""]
    if "spread" in figures:
        lines += ["## Per-seed spread", "", f"![per-seed spread]({figures['spread']})", ""]
    if extra:  # e.g. the frequency analysis of --analysis (hyperloop_env.analysis.write_analysis)
        lines += [extra, ""]
    lines += ["## Definitions", "", DEFINITIONS, ""]
    lines.append("Files: `metrics.csv` (one row per controller × scenario × seed, units in the column names), "
                 "`metrics.json` (the same rows plus this summary).")
    path.write_text("\n".join(lines) + "\n")
