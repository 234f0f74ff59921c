"""The suite's leaderboard: rows, the finding, ``leaderboard.md`` / ``leaderboard.json`` and figures.

:func:`build` computes everything (pure: no files, no matplotlib); :func:`write` writes
it into a staging directory (the caller's :class:`~hyperloop_env.utils.outdir.OutputDir`), with
the per-condition benchmark report (``report.md``, ``metrics.json``, ``metrics.csv``,
``figures/``) beside it. Scores and aggregates: :mod:`hyperloop_env.metrics.scores`.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from hyperloop_env.benchmark.engine import observation_label
from hyperloop_env.benchmark.report import suite_seeds_phrase
from hyperloop_env.benchmark.writer import write_benchmark_files
from hyperloop_env.metrics import scores as sc
from hyperloop_env.metrics.evaluation import summarize
from hyperloop_env.utils.io import jsonable
from hyperloop_env.utils.plotting import pyplot

__all__ = ["build", "write", "format_interval"]

#: the classical controller that "beats lead_pd in every condition" is measured against
LEAD_PD = "lead_pd"


def _sig(x: float, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "–"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}" if abs(x) >= 1e-3 else f"{x:.{digits - 1}e}"


def format_interval(value: float, low: float, high: float) -> str:
    """``0.81 [0.77, 0.85]``: the value to the decimal of the interval's half width's first significant digit."""
    if not all(math.isfinite(v) for v in (value, low, high)):
        return "–"
    half = max(high - low, 0.0) / 2.0
    if half <= 1e-12 * max(abs(value), 1e-300):
        return _sig(value)
    decimals = max(0, -int(math.floor(math.log10(half))))
    return f"{value:.{decimals}f} [{low:.{decimals}f}, {high:.{decimals}f}]"


def _observes(name: str, model_paths: dict, model_labels: dict) -> str:
    if name in model_paths:
        return model_labels.get(name, "its training observation") + " (learned)"
    return observation_label(name, {})


def build(suite, table: dict, agg: dict, prof: dict, metrics, ood: dict | None = None, elapsed_s: float = math.nan,
          backend: str = "serial", models: dict | None = None, model_labels: dict | None = None) -> dict:
    """The leaderboard as a JSON-able dict (rows sorted by IQM score, best first)."""
    ood = dict(ood or {})
    model_labels = dict(model_labels or {})
    models = dict(models or {})
    conds = [c.name for c in suite.conditions]
    constant_speed = {c.name for c in suite.conditions if "speed_profile" not in c.env_kwargs}
    wk: dict = {}
    for m in metrics:
        wk.setdefault(m.controller, {}).setdefault(m.scenario, []).append(m.wk_rms_m_s2)
    means = {ctrl: {c: float(np.mean(v)) for c, v in per.items()} for ctrl, per in wk.items()}
    cmeans = sc.condition_means(table)
    rows = []
    for ctrl in table["scores"]:
        a = agg.get(ctrl, {})
        fails = table["failures"].get(ctrl, {})
        beats = None
        if LEAD_PD in means and ctrl != LEAD_PD:
            beats = [c for c in conds if means[ctrl].get(c, math.inf) < means[LEAD_PD].get(c, -math.inf)
                     and not fails.get(c, 0)]
        worst = min(((v, c) for c, v in cmeans.get(ctrl, {}).items() if v is not None), default=(None, None))
        reasons = ood.get(ctrl, {})
        rows.append({
            "controller": ctrl,
            "kind": "model" if ctrl in models else ("zero" if ctrl == suite.zero else
                                                    "reference" if ctrl in suite.references else "baseline"),
            "observes": _observes(ctrl, models, model_labels),
            **{k: a.get(k) for k in sc.AGGREGATES},
            "failures": int(sum(fails.values())),
            "failures_constant_speed": int(sum(v for c, v in fails.items() if c in constant_speed)),
            "beats_lead_pd_in": beats,
            "worst_condition": worst[1], "worst_condition_score": worst[0],
            "out_of_distribution_conditions": sorted(c for c, r in reasons.items() if r),
            "out_of_distribution_reasons": {c: r for c, r in reasons.items() if r},
            "model_path": models.get(ctrl),
        })
    rows.sort(key=lambda r: -(r["iqm"]["value"] if r.get("iqm") else -math.inf))
    board = {
        "suite": {"name": suite.name, "version": suite.version, "source": suite.source, "env_id": suite.env_id,
                  "zero": suite.zero, "references": list(suite.references),
                  "conditions": [{"name": c.name, "description": c.description, "env_kwargs": c.env_kwargs,
                                  "seeds": list(c.seeds)} for c in suite.conditions]},
        "score": {"metric": table["key"], "failure_score": table["failure_score"],
                  "conditions": table["conditions"]},
        "rows": rows,
        "condition_scores": cmeans,
        "condition_wk_rms_m_s2": means,
        "scores": table["scores"],
        "failures": table["failures"],
        "performance_profiles": prof,
        "elapsed_s": elapsed_s,
        "backend": backend,
    }
    board["finding"] = finding(board)
    return board


def finding(board: dict) -> list[str]:
    """The leaderboard's headline, a few sentences computed from it."""
    rows = [r for r in board["rows"] if r.get("iqm")]
    conds = board["suite"]["conditions"]
    n_seeds = {len(c["seeds"]) for c in conds}
    seeds = suite_seeds_phrase(n_seeds.pop() if len(n_seeds) == 1 else None,
                               [s for c in conds for s in c["seeds"]])
    out = [f"Suite `{board['suite']['name']}`: {len(conds)} conditions, {seeds}; score 0 = "
           f"{board['suite']['zero']}, 1 = the best of {', '.join(board['suite']['references'])} in each condition, "
           f"an early end = {board['score']['failure_score']:g}."]
    unscored = [c for c, i in board["score"]["conditions"].items() if not i["scored"]]
    if unscored:
        why = "; ".join(f"{c}: {board['score']['conditions'][c]['why_not']}" for c in unscored)
        out.append(f"Not scored ({why}).")
    if not rows:
        return out
    top = rows[0]
    iq = top["iqm"]
    out.append(f"Highest IQM score: **{top['controller']}**, {format_interval(iq['value'], iq['low'], iq['high'])}"
               + (f"; next {rows[1]['controller']}, "
                  f"{format_interval(rows[1]['iqm']['value'], rows[1]['iqm']['low'], rows[1]['iqm']['high'])}"
                  if len(rows) > 1 else "") + ".")
    for r in board["rows"]:
        if r["kind"] != "model":
            continue
        iq = r.get("iqm")
        s = f"Model **{r['controller']}**: IQM {format_interval(iq['value'], iq['low'], iq['high']) if iq else '–'}"
        if r["beats_lead_pd_in"] is not None:
            n = len(r["beats_lead_pd_in"])
            missing = [c["name"] for c in conds if c["name"] not in r["beats_lead_pd_in"]]
            s += f"; lower Wk than lead_pd in {n} of {len(conds)} conditions"
            if missing:
                s += f" (not in: {', '.join(missing)})"
        s += f"; {r['failures']} episode(s) ended early"
        if r["out_of_distribution_conditions"]:
            s += (f"; **out of its training distribution** in {len(r['out_of_distribution_conditions'])} of "
                  f"{len(conds)} conditions")
        out.append(s + ".")
    failing = [f"{r['controller']} ({r['failures']})" for r in board["rows"] if r["failures"] and r["kind"] != "model"]
    if failing:
        out.append(f"Episodes ended early: {', '.join(failing)}.")
    return out


# --------------------------------------------------------------------------- writing


def markdown(board: dict, figures: dict) -> str:
    rows = board["rows"]
    conds = [c["name"] for c in board["suite"]["conditions"]]
    L = ["# Leaderboard: suite " + f"`{board['suite']['name']}`", ""]
    L += [" ".join(board["finding"]), ""]
    L += [f"![IQM score with 95 % stratified-bootstrap CIs]({figures['aggregates']})", ""]
    L += ["| rank | controller | observes | IQM score [95 % CI] | mean | median | optimality gap | ended early "
          "(constant speed) | lower Wk than lead_pd |", "|---|---|---|---|---|---|---|---|---|"]
    for k, r in enumerate(rows, 1):
        def f(key):
            a = r.get(key)
            return format_interval(a["value"], a["low"], a["high"]) if a else "–"

        beats = "–" if r["beats_lead_pd_in"] is None else f"{len(r['beats_lead_pd_in'])}/{len(conds)}"
        name = r["controller"] + (" †" if r["out_of_distribution_conditions"] else "")
        L.append(f"| {k} | {name} | {r['observes']} | {f('iqm')} | {f('mean')} | {f('median')} | "
                 f"{f('optimality_gap')} | {r['failures']} ({r['failures_constant_speed']}) | {beats} |")
    if any(r["out_of_distribution_conditions"] for r in rows):
        L += ["", "† evaluated out of its training distribution in some conditions (below)."]
    L += ["", f"![Performance profiles]({figures['profiles']})", "",
          f"![Mean score per condition]({figures['heatmap']})", ""]
    L += ["## Mean score per condition", "",
          "| condition | " + " | ".join(r["controller"] for r in rows) + " |",
          "|---|" + "---|" * len(rows)]
    cs = board["condition_scores"]
    for c in conds:
        cells = []
        for r in rows:
            v = cs.get(r["controller"], {}).get(c)
            n = board["failures"].get(r["controller"], {}).get(c, 0)
            cell = "–" if v is None else f"{v:.2f}"
            if n:
                cell += f" ({n}✗)"
            if c in r["out_of_distribution_conditions"]:
                cell += " †"
            cells.append(cell)
        L.append(f"| {c} | " + " | ".join(cells) + " |")
    L += ["", "(n✗): episodes that ended early, scored as failures.", ""]
    L += ["## Mean Wk-weighted RMS body acceleration [m/s²] per condition", "",
          "| condition | passive (score 0) | best reference (score 1) | " + " | ".join(r["controller"] for r in rows)
          + " |", "|---|---|---|" + "---|" * len(rows)]
    wk = board["condition_wk_rms_m_s2"]
    for c in conds:
        i = board["score"]["conditions"][c]
        cells = [_sig(wk.get(r["controller"], {}).get(c)) for r in rows]
        L.append(f"| {c} | {_sig(i['zero'])} | {i['best_reference']} {_sig(i['best'])} | " + " | ".join(cells) + " |")
    L += ["", "## Conditions", "", "| condition | what | env arguments | seeds |", "|---|---|---|---|"]
    for c in board["suite"]["conditions"]:
        s = c["seeds"]
        seeds = f"{s[0]}–{s[-1]}" if s == list(range(s[0], s[0] + len(s))) else ", ".join(map(str, s))
        L.append(f"| {c['name']} | {c['description']} | `{json.dumps(c['env_kwargs'])}` | {seeds} |")
    ood_rows = [r for r in rows if r["out_of_distribution_reasons"]]
    if ood_rows:
        L += ["", "## Out of the training distribution", ""]
        for r in ood_rows:
            L.append(f"- **{r['controller']}** ({r['model_path']}):")
            for c, reasons in r["out_of_distribution_reasons"].items():
                L.append(f"  - {c}: {'; '.join(reasons)}")
    L += ["", "## Method", "",
          f"Score per episode: (P − x) / (P − B) on the Wk-weighted RMS body acceleration x, with P the mean of "
          f"{board['suite']['zero']} and B the lowest mean of the references that ended no episode early in that "
          f"condition; an episode that ends early scores {board['score']['failure_score']:g} (the floor). "
          "Aggregates over all (condition, seed) scores with 95 % stratified-bootstrap confidence intervals "
          "(rliable; seeds resampled within each condition): interquartile mean (IQM), mean, median, optimality "
          "gap (mean shortfall below 1). See hyperloop_env/metrics/scores.py.", "",
          f"Ran in {board['elapsed_s']:.0f} s on the {board['backend']} backend. Per-condition details, PSDs and "
          "time responses: [report.md](report.md).", ""]
    return "\n".join(L)


def _plots(d: Path, board: dict) -> dict:
    plt = pyplot()
    figs = {"aggregates": "figures/suite_aggregates.png", "profiles": "figures/suite_profiles.png",
            "heatmap": "figures/suite_condition_scores.png"}
    rows = [r for r in board["rows"] if r.get("iqm")]
    names = [r["controller"] for r in rows][::-1]
    colours = {"model": "C3", "reference": "C0", "zero": "0.4", "baseline": "C2"}
    fig, axes = plt.subplots(1, len(sc.AGGREGATES), figsize=(3.0 * len(sc.AGGREGATES), 0.45 * len(names) + 1.4),
                             sharey=True)
    titles = {"iqm": "IQM", "mean": "mean", "median": "median", "optimality_gap": "optimality gap"}
    for ax, key in zip(axes, sc.AGGREGATES):
        for y, r in enumerate(rows[::-1]):
            a = r[key]
            ax.plot([a["low"], a["high"]], [y, y], lw=6, color=colours[r["kind"]], alpha=0.45, solid_capstyle="butt")
            ax.plot([a["value"]], [y], "|", color="k", ms=12)
        ax.set_title(titles[key])
        ax.axvline(0.0 if key != "optimality_gap" else 1.0, color="0.6", lw=0.8, ls=":")
        ax.axvline(1.0 if key != "optimality_gap" else 0.0, color="0.6", lw=0.8, ls="--")
        ax.grid(axis="x", alpha=0.3)
        ax.set_xlabel("normalised score" if key != "optimality_gap" else "gap below 1 (lower is better)")
    axes[0].set_yticks(range(len(names)))
    axes[0].set_yticklabels(names)
    from matplotlib.patches import Patch

    kinds = [k for k in ("model", "reference", "baseline", "zero") if any(r["kind"] == k for r in rows)]
    labels = {"model": "learned", "reference": "reference (score 1)", "baseline": "classical", "zero": "zero (score 0)"}
    if kinds:
        fig.legend(handles=[Patch(color=colours[k], alpha=0.45, label=labels[k]) for k in kinds],
                   loc="lower center", ncol=len(kinds), fontsize=8, frameon=False)
    fig.suptitle("Aggregate scores, 95 % stratified-bootstrap CIs (0 = passive, 1 = best reference)", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(d / figs["aggregates"], dpi=150)
    plt.close(fig)

    prof = board["performance_profiles"]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    taus = np.array(prof.get("taus", []))
    for k, r in enumerate(rows):
        p = prof["profiles"].get(r["controller"])
        if p is None:
            continue
        line, = ax.plot(taus, p["fraction"], lw=2.0 if r["kind"] == "model" else 1.3, label=r["controller"],
                        color=f"C{k % 10}")
        ax.fill_between(taus, p["low"], p["high"], color=line.get_color(), alpha=0.15, lw=0)
    ax.axvline(0.0, color="0.6", lw=0.8, ls=":")
    ax.axvline(1.0, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("normalised score τ")
    ax.set_ylabel("fraction of episodes with score > τ")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="lower left", ncol=2)
    ax.set_title("Performance profiles (all conditions and seeds), 95 % CIs", fontsize=10)
    fig.tight_layout()
    fig.savefig(d / figs["profiles"], dpi=150)
    plt.close(fig)

    conds = [c["name"] for c in board["suite"]["conditions"]]
    cols = [r["controller"] for r in board["rows"]]
    M = np.array([[board["condition_scores"].get(c, {}).get(k) if board["condition_scores"].get(c, {}).get(k)
                   is not None else np.nan for c in cols] for k in conds], dtype=float)
    fig, ax = plt.subplots(figsize=(0.8 * len(cols) + 3.0, 0.32 * len(conds) + 1.6))
    im = ax.imshow(np.clip(M, -1.0, 1.5), cmap="RdYlGn", vmin=-1.0, vmax=1.5, aspect="auto")
    for i in range(M.shape[0]):
        if not board["score"]["conditions"][conds[i]]["scored"]:
            why = board["score"]["conditions"][conds[i]]["why_not"].split(":")[0]
            ax.text((M.shape[1] - 1) / 2, i, f"not scored ({why})", ha="center", va="center", fontsize=7,
                    color="0.35")
            continue
        for j in range(M.shape[1]):
            if np.isfinite(M[i, j]):
                ax.text(j, i, f"{M[i, j]:.2f}", ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(cols)))
    ax.set_xticklabels(cols, rotation=35, ha="right")
    ax.set_yticks(range(len(conds)))
    ax.set_yticklabels(conds)
    fig.colorbar(im, ax=ax, label="mean score (clipped to [−1, 1.5])")
    ax.set_title("Mean normalised score per condition", fontsize=10)
    fig.tight_layout()
    fig.savefig(d / figs["heatmap"], dpi=150)
    plt.close(fig)
    return figs


def write(d: Path, board: dict, metrics, records) -> None:
    """Everything into the staging directory ``d``: the per-condition report, then the leaderboard."""

    conds = [c["name"] for c in board["suite"]["conditions"]]
    zero = board["suite"]["zero"]
    result = {"meta": {"env_id": board["suite"]["env_id"], "env_kwargs": {}, "suite": board["suite"]["name"],
                       "controllers": [r["controller"] for r in board["rows"]], "scenarios": conds,
                       "conditions": board["suite"]["conditions"], "seeds": sorted({s for c in board["suite"]
                                                                                    ["conditions"] for s in c["seeds"]}),
                       "reference": zero, "elapsed_s": board["elapsed_s"],
                       "seeds_per_scenario": len(board["suite"]["conditions"][0]["seeds"]),
                       "observations": {r["controller"]: r["observes"] for r in board["rows"]}},
              "summary": summarize(metrics, reference=zero), "rows": []}
    result["rows"] = [m.row() for m in metrics]
    write_benchmark_files(d, result, metrics, records, None)
    figs = _plots(d, board)
    (d / "leaderboard.json").write_text(json.dumps(jsonable(board), indent=2))
    (d / "leaderboard.md").write_text(markdown(board, figs))
    with open(d / "scores.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["controller", "condition", "seed", "score"])
        seeds = {c["name"]: c["seeds"] for c in board["suite"]["conditions"]}
        for ctrl, per in board["scores"].items():
            for c, vals in per.items():
                for s, v in zip(sorted(seeds[c]), vals):  # scores are in seed order
                    w.writerow([ctrl, c, s, v])
