"""The sweep report: its figures, its Markdown tables and :func:`write_report`.

The figures (final Wk RMS per training seed, learning curves), the Markdown tables (``report.md``)
and :func:`write_report` (``sweep.json``, ``report.md``, ``figures/``, each renamed into place complete)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hyperloop_env.utils.io import jsonable
from hyperloop_env.utils.plotting import pyplot

from .aggregation import CURVES, KEY_METRICS, REFERENCE


# --------------------------------------------------------------------------- report (figures, Markdown)


def plot_final_metric(agg: dict, path: Path, key: str = "wk_rms_m_s2", label: str = "Wk RMS body acc. [m/s²]"):
    """Per-seed values of each algorithm (points), their mean ± 95 % CI, and the baselines' mean ± CI."""
    plt = pyplot()
    scenarios = list(dict.fromkeys(sc for by_sc in agg["summary"].values() for sc in by_sc)) or \
        list(dict.fromkeys(sc for by_sc in agg["baselines"].values() for sc in by_sc))
    if not scenarios:
        return False
    names = list(agg["summary"]) + list(agg["baselines"])
    fig, axes = plt.subplots(1, len(scenarios), figsize=(max(4.0, 0.6 * len(names) + 1.5) * len(scenarios), 4.2),
                             squeeze=False)
    for ax, sc in zip(axes[0], scenarios):
        for j, name in enumerate(names):
            agent = name in agg["summary"]
            e = (agg["summary"] if agent else agg["baselines"]).get(name, {}).get(sc)
            if e is None:
                continue
            v = e[key]
            if agent:
                vals = v["values"]
                x = j + (np.linspace(-0.15, 0.15, len(vals)) if len(vals) > 1 else np.zeros(len(vals)))
                ax.scatter(x, vals, s=16, color="C0", zorder=3)
            err = v["ci95"] if math.isfinite(v["ci95"]) else 0.0
            ax.errorbar([j], [v["mean"]], yerr=[err], fmt="s" if agent else "o", color="k" if agent else "0.5",
                        capsize=4, zorder=4)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=45, ha="right", fontsize=8)
        ax.set_title(sc, fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0][0].set_ylabel(label)
    fig.suptitle("agents: a point per training seed, mean ± 95 % CI across seeds\n"
                 "baselines: mean ± 95 % CI across evaluation episodes", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def plot_learning_curves(agg: dict, tag: str, path: Path, label: str):
    """Mean across training seeds ± 95 % CI band of ``tag`` against env steps, per algorithm."""
    by_algo = agg["curves"].get(tag)
    if not by_algo:
        return False
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for i, (algo, c) in enumerate(by_algo.items()):
        steps = np.array(c["steps"], dtype=float)
        mean = np.array(c["mean"], dtype=float)
        ci = np.array(c["ci95"], dtype=float)
        ax.plot(steps, mean, color=f"C{i}", marker="o" if len(steps) < 20 else None, ms=3,
                label=f"{algo} (n={c['n']})")
        if np.isfinite(ci).any():
            ax.fill_between(steps, mean - ci, mean + ci, color=f"C{i}", alpha=0.2, lw=0)
    for j, (ctrl, v) in enumerate(agg.get("curve_baselines", {}).get(tag, {}).items()):
        if ctrl in ("passive", REFERENCE):
            ax.axhline(v, color="0.4", ls="--" if ctrl == "passive" else ":", lw=1, label=f"{ctrl} (same episodes)")
    ax.set_xlabel("env steps")
    ax.set_ylabel(label)
    ax.set_title("Learning curves: mean across training seeds ± 95 % CI", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def fmt_ci(v: dict, scale: float = 1.0) -> str:
    """``mean ± 95 % CI`` of a statistic (:func:`agents.sweep.aggregation.aggregate`'s), times ``scale``."""
    m, h = v["mean"], v["ci95"]
    if m is None or not math.isfinite(m):
        return "n/a"
    m *= scale
    if h is None or not math.isfinite(h):
        return f"{m:.3g}"
    return f"{m:.3g} ± {h * scale:.2g}"


def _fmt_iqm(v: dict, scale: float = 1.0) -> str:
    x = v.get("iqm")
    return "n/a" if x is None or not math.isfinite(x) else f"{x * scale:.3g}"


def _markdown(agg: dict, figures: dict) -> str:
    meta = agg["meta"]
    ev = meta.get("evaluation") or {}
    lines = [f"# Sweep report: {meta['name']}", ""]
    seeds = meta["seeds"]
    lines.append(f"Env `{meta['env_id']}`; algorithms {', '.join(meta['algos'])}; training seeds "
                 f"{', '.join(map(str, seeds))} ({len(seeds)}); backend {meta['backend']}"
                 f"{' at ' + meta['address'] if meta.get('address') else ''}, {meta['cpus_per_trial']} CPU(s) per "
                 f"trial. train.py arguments: `{' '.join(meta['train_args'])}`.")
    lines.append("")
    if ev.get("seeds"):
        s = ev["seeds"]
        disjoint = ev.get("seeds_disjoint_from_training")
        held = ("disjoint from the training seeds" if disjoint else
                f"NOT held out: seed(s) {', '.join(map(str, ev.get('seeds_overlapping_training', [])))} were "
                "training seeds too" if disjoint is False else "the runs' training seeds are not all known")
        lines.append(f"Final benchmark of every run: scenarios {', '.join(ev.get('scenarios') or [])}; evaluation "
                     f"seeds {s[0]}…{s[-1]} ({len(s)}, {held}); env arguments `{ev.get('env_kwargs')}`.")
        lines.append("")
    lines.append("Agents: each run's value is its mean over the evaluation seeds; the table gives the mean "
                 "± the half width of the 95 % confidence interval (Student t) across training seeds, and the "
                 "interquartile mean (IQM, rliable). Baselines are deterministic given the evaluation seeds: "
                 "mean ± 95 % CI across evaluation episodes. "
                 f"Δ Wk vs {REFERENCE}: per run, relative difference on the same episodes, then mean ± CI.")
    lines.append("")
    for w in meta.get("warnings", []):
        lines += [f"**Warning:** {w}", ""]
    scenarios = list(dict.fromkeys(sc for d in (agg["summary"], agg["baselines"]) for by in d.values() for sc in by))
    for sc in scenarios:
        lines += [f"## {sc}", ""]
        hdr = ("| controller | n | Wk RMS IQM [m/s²] | " + " | ".join(c[1] for c in KEY_METRICS)
               + f" | contacts | Δ Wk vs {REFERENCE} |")
        lines += [hdr, "|" + "---|" * (5 + len(KEY_METRICS))]
        for algo, by_sc in agg["summary"].items():
            e = by_sc.get(sc)
            if e is None:
                continue
            d = e.get(f"vs_{REFERENCE}", {}).get("wk_rms_relative")
            delta = "—" if d is None else (f"{100 * d['mean']:+.1f} %" + (f" ± {100 * d['ci95']:.1f}"
                                                                          if math.isfinite(d["ci95"]) else ""))
            lines.append(f"| **{algo}** | {e['n_seeds']} seeds | {_fmt_iqm(e['wk_rms_m_s2'])} | "
                         + " | ".join(fmt_ci(e[k], s) for k, _, s in KEY_METRICS)
                         + f" | {100 * e['contact_rate']['mean']:.0f} % | {delta} |")
        for ctrl, by_sc in agg["baselines"].items():
            e = by_sc.get(sc)
            if e is None:
                continue
            lines.append(f"| {ctrl} | {e['n_episodes']} episodes | {_fmt_iqm(e['wk_rms_m_s2'])} | "
                         + " | ".join(fmt_ci(e[k], s) for k, _, s in KEY_METRICS)
                         + f" | {e['contacts']}/{e['n_episodes']} | |")
        lines.append("")
    if figures.get("final"):
        lines += ["## Final Wk RMS per training seed", "", f"![final Wk RMS]({figures['final']})", ""]
    if figures.get("curves"):
        lines += ["## Learning curves", ""]
        for label, p in figures["curves"].items():
            lines += [f"![{label}]({p})", ""]
    lines += ["## Trials", "", "| trial | status | attempts | time [s] | host | note |", "|---|---|---|---|---|---|"]
    for t in agg["trials"]:
        note = (t["errors"][-1].splitlines()[0] if t["errors"] else "").replace("|", "\\|")
        el = t.get("elapsed_s")
        lines.append(f"| {t['name']} | {t['status']} | {t.get('attempts') or '—'} | "
                     f"{'—' if el is None else f'{el:.0f}'} | {t.get('host') or '—'} | {note} |")
    lines.append("")
    failed = [t for t in agg["trials"] if t["status"] == "failed"]
    if failed:
        lines += [f"**{len(failed)} trial(s) failed** and are left out of the statistics above; their logs are in "
                  "`logs/`, the last error of each in `sweep.json` (trials[].errors). Re-run the same command to "
                  "retry them (complete runs are skipped).", ""]
    lines.append("Files: `sweep.json` (this summary, per-seed values, curves, trials), `runs/<algo>_seed<k>/` "
                 "(each run: model, config, metrics.json, report.md), `logs/`.")
    return "\n".join(lines) + "\n"


def write_report(od, agg: dict) -> Path:
    """sweep.json, report.md and figures/ staged into the sweep's :class:`~hyperloop_env.utils.outdir.OutputDir`
    (held by the caller): built in a staging folder, then moved into place and listed in its manifest."""

    def build(d: Path):
        (d / "figures").mkdir()
        figures = {"curves": {}}
        if plot_final_metric(agg, d / "figures" / "final_wk_rms.png"):
            figures["final"] = "figures/final_wk_rms.png"
        for tag, label in CURVES:
            name = "learning_" + tag.replace("/", "_") + ".png"
            if plot_learning_curves(agg, tag, d / "figures" / name, label):
                figures["curves"][label] = f"figures/{name}"
        (d / "report.md").write_text(_markdown(agg, figures))
        (d / "sweep.json").write_text(json.dumps(jsonable(agg), indent=2))

    od.stage(build)
    return Path(od.path) / "sweep.json"
