"""Writing the analysis: transmissibility.csv, margins.csv, robustness.csv, the figures, a markdown fragment.

The writers here write into a directory they are given (the CLI's staged :class:`~hyperloop_env.utils.outdir.OutputDir`,
or another tool's staging directory: :func:`write_analysis` is what the benchmark's ``--analysis`` calls).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from hyperloop_env.analysis.figures import comfort_psd, plot_comfort_psd, plot_robustness, plot_transmissibility
from hyperloop_env.analysis.frequency import CSV_COLUMNS, MARGIN_COLUMNS, FrequencyAnalysis, analyse_frequency
from hyperloop_env.analysis.policies import AnalysedPolicy, controller_policy, policy_object
from hyperloop_env.analysis.robustness import ROBUSTNESS_COLUMNS
from hyperloop_env.analysis.sweep import SweepPlan, plan_sweep
from hyperloop_env.metrics import criteria
from hyperloop_env.utils.io import jsonable

__all__ = ["write_csv", "write_frequency_files", "write_robustness_files", "frequency_markdown", "AnalysisReport",
           "write_analysis", "exceedance_bands", "slug"]


#: the band over which the report states the largest distortion (the evaluator's comfort band)
COMFORT_BAND_HZ = (0.5, 20.0)


def _cell(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v) if math.isinf(v) else f"{v:.6g}"
    return v


def write_csv(path, rows: list[dict], columns) -> None:
    """``rows`` (dicts) as CSV with ``columns``; NaN as an empty cell."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _cell(r.get(k, math.nan)) for k in columns})


def exceedance_bands(analysis: FrequencyAnalysis, name: str, curve=None) -> list[tuple[float, float]]:
    """The frequency bands [Hz] (between neighbouring sweep frequencies) where ``name``'s heave PSD exceeds UTACV."""
    curve = curve or criteria.utacv_curve(0.1, 100.0)
    f, P = comfort_psd(analysis, name)
    bad = P > curve.limit(f)
    bands, start = [], None
    for i, b in enumerate(bad):
        if b and start is None:
            start = f[i]
        if not b and start is not None:
            bands.append((float(start), float(f[i - 1])))
            start = None
    if start is not None:
        bands.append((float(start), float(f[-1])))
    return bands


def write_frequency_files(d, analysis: FrequencyAnalysis, prefix: str = "", per_controller: bool = False) -> list[str]:
    """transmissibility.csv, margins.csv, analysis.json and the figures into ``d``; returns the relative paths."""
    d = Path(d)
    (d / "figures").mkdir(parents=True, exist_ok=True)
    files = [f"{prefix}transmissibility.csv", f"{prefix}margins.csv", f"{prefix}frequency.json"]
    write_csv(d / files[0], analysis.rows(), CSV_COLUMNS)
    write_csv(d / files[1], analysis.margin_rows(), MARGIN_COLUMNS)
    meta = {"env_id": analysis.env_id, "env_kwargs": analysis.env_kwargs, "speed_m_s": analysis.speed_m_s,
            "roughness_A_m": analysis.roughness_A_m, "roughness_form": analysis.roughness_form,
            "plan": dataclasses.asdict(analysis.plan),
            "controllers": {c.name: {"source": c.source, "linear": c.linear is not None,
                                     "linear_exact": c.linear_exact,
                                     "terminated_hz": c.sweep.frequencies_hz[c.sweep.terminated].tolist(),
                                     "utacv_exceeded_hz": exceedance_bands(analysis, c.name)}
                            for c in analysis.controllers}}
    (d / files[2]).write_text(json.dumps(jsonable(meta), indent=2))
    figs = [f"figures/{prefix}transmissibility.png", f"figures/{prefix}transmissibility_gain.png"]
    plot_comfort_psd(analysis, d / figs[0])
    plot_transmissibility(analysis, d / figs[1])
    if per_controller:
        for c in analysis.controllers:
            p = f"figures/{prefix}transmissibility_{slug(c.name)}.png"
            plot_comfort_psd(analysis, d / p, names=[c.name])
            figs.append(p)
    return files + figs


def slug(name: str) -> str:
    """``name`` as a file-name part (letters, digits, - _ . kept; the rest as _)."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


def write_robustness_files(d, rows, prefix: str = "") -> list[str]:
    """robustness.csv (one row per episode) and its figure into ``d``; returns the relative paths."""
    d = Path(d)
    (d / "figures").mkdir(parents=True, exist_ok=True)
    files = [f"{prefix}robustness.csv", f"figures/{prefix}robustness.png"]
    write_csv(d / files[0], [r.row() for r in rows], ROBUSTNESS_COLUMNS)
    plot_robustness(rows, d / files[1])
    return files


def _fmt(v, unit=""):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, float) and math.isinf(v):
        return "∞"
    return f"{v:.3g}{unit}"


def frequency_markdown(analysis: FrequencyAnalysis, figures: dict[str, str], heading: str = "##") -> str:
    """The analysis as markdown: per controller its figure, where it exceeds UTACV, its distortion and margins."""
    p = analysis.plan
    intro = (f"A guideway sine of {p.amplitude_m:g} m at {len(p.frequencies_hz)} frequencies "
             f"{p.frequencies_hz[0]:.3g}–{p.frequencies_hz[-1]:.3g} Hz (one pod each, one vector env; the rear corner "
             f"meets it L/V after the front), {p.settle_s:g} s to settle, then whole periods fitted. The figure is "
             f"the heave body-acceleration transmissibility squared times the track PSD (A = "
             f"{analysis.roughness_A_m:g} m, {analysis.roughness_form}, {analysis.speed_m_s:g} m/s) against UTACV. "
             "Sensors read noise-free during the sweep; see docs/analysis.md.")
    lines = [f"{heading} Frequency response (stepped sine, python -m hyperloop_env.analysis)", "", intro, ""]
    for c in analysis.controllers:
        bands = exceedance_bands(analysis, c.name)
        j = c.sweep.outputs.index("body_acc_heave")
        f = c.sweep.frequencies_hz
        band = (f >= COMFORT_BAND_HZ[0]) & (f <= COMFORT_BAND_HZ[1]) & np.isfinite(c.sweep.thd[:, j])
        thd = c.sweep.thd[band, j]
        worst = float(np.max(thd)) if thd.size else math.nan
        at = float(f[band][np.argmax(thd)]) if thd.size else math.nan
        lines.append(f"{heading}# {c.name}")
        lines.append("")
        if c.name in figures:
            lines += [f"![transmissibility of {c.name}]({figures[c.name]})", ""]
        where = ", ".join(f"{a:.3g}–{b:.3g} Hz" for a, b in bands) or "nowhere in the swept band"
        lines.append(f"- above the UTACV limit: {where}")
        lines.append(f"- largest harmonic distortion of the heave acceleration over {COMFORT_BAND_HZ[0]:g}–"
                     f"{COMFORT_BAND_HZ[1]:g} Hz: {_fmt(worst)} (at {_fmt(at, ' Hz')})"
                     + (" (nonlinear response: read its gain as a describing function)" if worst > 0.05 else ""))
        if c.sweep.terminated.any():
            lines.append(f"- episodes ended early at {', '.join(f'{f:.3g}' for f in c.sweep.frequencies_hz[c.sweep.terminated])} Hz")
        for m in c.margins:
            if not m["stable"]:
                lines.append(f"- margins at {m['channel']}: none: the linear loop is itself unstable (what keeps the "
                             "env's loop stable is outside the linear model, e.g. the physical damper's dissipativity)")
                continue
            if all(math.isinf(m[k]) for k in ("gain_margin_up_db", "gain_margin_down_db", "disk_margin")):
                lines.append(f"- margins at {m['channel']}: nothing is fed back there (no margin at stake)")
                continue
            lines.append(f"- margins at {m['channel']}{'' if c.linear_exact else ' (linear part)'}: gain "
                         f"+{_fmt(m['gain_margin_up_db'], ' dB')} / −{_fmt(m['gain_margin_down_db'], ' dB')} "
                         f"(closed-loop eigenvalues), disk margin α = {_fmt(m['disk_margin'])} "
                         f"(±{_fmt(m['disk_gain_margin_db'], ' dB')}, ±{_fmt(m['disk_phase_margin_deg'], '°')})")
        lines.append("")
    return "\n".join(lines)


@dataclasses.dataclass(frozen=True)
class AnalysisReport:
    """What :func:`write_analysis` wrote: the files (relative to its directory), the figures, the markdown."""

    files: list
    figures: dict
    markdown: str
    analysis: FrequencyAnalysis


def write_analysis(policies: dict, env_id: str, env_kwargs: dict, out_dir, plan: SweepPlan | None = None,
                   subdir: str = "analysis", heading: str = "##", progress=None) -> AnalysisReport:
    """The frequency analysis of ``policies`` written into ``out_dir/subdir`` (for the benchmark's ``--analysis``).

    ``policies`` maps a row name to a registered controller name (built here as the benchmark builds it),
    to a policy object with ``predict`` (a built controller or a loaded model, as the benchmark holds them:
    its ``observe`` and ``env_overrides`` attributes, where it has them, over ``env_kwargs``) or to an
    :class:`~hyperloop_env.analysis.policies.AnalysedPolicy`. ``out_dir`` is a directory the caller owns
    (its staging directory); returns the files written and a markdown fragment whose figure links are
    relative to ``out_dir``. ``plan`` defaults to a 24-frequency sweep, 0.1–50 Hz.
    """
    built = []
    for name, pol in policies.items():
        if isinstance(pol, AnalysedPolicy):
            built.append(dataclasses.replace(pol, name=name))
        elif isinstance(pol, str):
            built.append(controller_policy(pol, env_id, env_kwargs, row_name=name))
        elif callable(getattr(pol, "predict", None)):
            built.append(policy_object(pol, env_kwargs, name))
        else:
            raise TypeError(f"write_analysis: policy {name!r} must be a controller name, an AnalysedPolicy or an "
                            f"object with predict(), got {type(pol).__name__}")
    plan = plan or plan_sweep(n=24)
    analysis = analyse_frequency(built, env_id, env_kwargs, plan, progress=progress)
    d = Path(out_dir) / subdir
    d.mkdir(parents=True, exist_ok=True)
    rel = write_frequency_files(d, analysis, per_controller=True)
    figures = {c.name: f"{subdir}/figures/transmissibility_{slug(c.name)}.png" for c in analysis.controllers}
    md = frequency_markdown(analysis, figures, heading)
    md += (f"\nAll controllers: [{subdir}/figures/transmissibility.png]({subdir}/figures/transmissibility.png); "
           f"tables [{subdir}/transmissibility.csv]({subdir}/transmissibility.csv), "
           f"[{subdir}/margins.csv]({subdir}/margins.csv).\n")
    return AnalysisReport([f"{subdir}/{r}" for r in rel], figures, md, analysis)
