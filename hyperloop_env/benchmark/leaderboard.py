"""The suite's leaderboard: rows, the finding, ``leaderboard.md`` / ``leaderboard.json`` and figures.

:func:`build` computes everything (pure: no files, no matplotlib); :func:`write` writes
it into a staging directory (the caller's :class:`~hyperloop_env.utils.outdir.OutputDir`), with
the per-condition benchmark report (``report.md``, ``metrics.json``, ``metrics.csv``,
``figures/``) beside it. Scores and aggregates: :mod:`hyperloop_env.metrics.scores`.

A row is a method: one classical controller, one model, or several training runs of one method
(its aggregates over runs, each run's own under ``"runs"``, its probability of improvement over
the other rows). ``scores.csv`` is the per-episode table, run by run (:data:`SCORES_COLUMNS`,
:func:`scores_csv_text`); :func:`write_scores_csv` writes it for chosen rows of one or more
suite results (e.g. ``results/rl_protocol/scores.csv``).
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
from hyperloop_env.utils.outdir import check_output_file, write_output_file
from hyperloop_env.utils.plotting import pyplot

__all__ = ["build", "write", "format_interval", "scores_csv_text", "write_scores_csv", "SCORES_COLUMNS"]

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


def _method_figures(table: dict, metrics, runs: dict) -> tuple[dict, dict, dict]:
    """Per row (a method: its runs pooled): mean Wk per condition, mean score per condition, early ends per condition.

    A one-run row's figures are those of its label, computed as they always were.
    """
    label_of = {label: row for row, labels in runs.items() for label in labels}
    wk: dict = {}
    for m in metrics:
        wk.setdefault(label_of.get(m.controller, m.controller), {}).setdefault(m.scenario, []).append(m.wk_rms_m_s2)
    means = {row: {c: float(np.mean(v)) for c, v in per.items()} for row, per in wk.items()}
    by_label = sc.condition_means(table)
    cmeans, fails = {}, {}
    for row, labels in runs.items():
        if len(labels) == 1:
            cmeans[row] = by_label.get(labels[0], {})
            fails[row] = dict(table["failures"].get(labels[0], {}))
            continue
        per: dict = {}
        for label in labels:
            for c, v in table["scores"].get(label, {}).items():
                per.setdefault(c, []).extend(v)
        cmeans[row] = {c: (float(np.mean(v)) if v else None) for c, v in per.items()}
        fails[row] = {}
        for label in labels:
            for c, n in table["failures"].get(label, {}).items():
                fails[row][c] = fails[row].get(c, 0) + n
    return means, cmeans, fails


def build(suite, table: dict, agg: dict, prof: dict, metrics, ood: dict | None = None, elapsed_s: float = math.nan,
          backend: str = "serial", models: dict | None = None, model_labels: dict | None = None,
          runs: dict | None = None, bound: dict | None = None) -> dict:
    """The leaderboard as a JSON-able dict (rows sorted by IQM score, best first).

    ``bound``: ``{condition: bound_summary(...)}`` (:func:`hyperloop_env.benchmark.report.bound_summary`, the
    suite's ``--bound``): the clairvoyant's Wk per condition and each row's headroom to it, as ``board["bound"]``.

    ``runs``: the training runs (:func:`hyperloop_env.benchmark.suite.run_suite` computes it):
    ``{"runs": {row: [controller label of each run]}, "models": {row: [ModelRun records]},
    "aggregates": {row: aggregates over runs}, "profiles": run profiles, "per_run": {row: [each
    run's aggregates]}, "improvement": {row: {other row: P(row > other)}}}``; rows with several runs
    take their aggregates and profiles from it. Without it (or for the rows it leaves out) every
    controller of ``table`` is one run, ``models`` / ``model_labels`` / ``ood`` naming the models.
    """
    runs = dict(runs or {})
    run_map = {k: list(v) for k, v in (runs.get("runs") or {k: [k] for k in table["scores"]}).items()}
    model_runs = {row: [dict(r) for r in recs] for row, recs in (runs.get("models") or {}).items()}
    ood = dict(ood or {})
    model_labels = dict(model_labels or {})
    models = dict(models or {})
    for row, recs in model_runs.items():
        models[row] = recs[0]["path"] if len(recs) == 1 else None
        model_labels[row] = recs[0]["observes"]
        merged: dict = {}
        for r in recs:  # the conditions out of distribution for any run, with the first such run's reasons
            for c, why in r["out_of_distribution"].items():
                if why and c not in merged:
                    merged[c] = list(why)
        ood[row] = merged
    agg = {**agg, **(runs.get("aggregates") or {})}
    if runs.get("profiles", {}).get("profiles"):
        prof = {"taus": prof.get("taus", runs["profiles"]["taus"]),
                "profiles": {**prof.get("profiles", {}), **runs["profiles"]["profiles"]}}
    per_run = runs.get("per_run") or {}
    conds = [c.name for c in suite.conditions]
    constant_speed = {c.name for c in suite.conditions if "speed_profile" not in c.env_kwargs}
    means, cmeans, failures = _method_figures(table, metrics, run_map)
    rows = []
    for ctrl, labels in run_map.items():
        a = agg.get(ctrl, {})
        fails = failures.get(ctrl, {})
        beats = None
        if LEAD_PD in means and ctrl != LEAD_PD:
            beats = [c for c in conds if means[ctrl].get(c, math.inf) < means[LEAD_PD].get(c, -math.inf)
                     and not fails.get(c, 0)]
        worst = min(((v, c) for c, v in cmeans.get(ctrl, {}).items() if v is not None), default=(None, None))
        reasons = ood.get(ctrl, {})
        is_model = ctrl in models
        recs = model_runs.get(ctrl, [])
        per = per_run.get(ctrl, [])
        rows.append({
            "controller": ctrl,
            "kind": "model" if is_model else ("zero" if ctrl == suite.zero else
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
            "runs": len(labels),
            "ci_over": "runs" if len(labels) > 1 else "episodes",
            "run_labels": labels,
            "per_run_iqm": sc.spread(r["iqm"] for r in per) if len(labels) > 1 and len(per) == len(labels) else None,
            "model_paths": [r["path"] for r in recs] if recs else ([models[ctrl]] if is_model else None),
            "training_seeds": [r.get("training_seed") for r in recs] if recs else None,
        })
    rows.sort(key=lambda r: -(r["iqm"]["value"] if r.get("iqm") else -math.inf))
    run_rows = {}
    for row, recs in model_runs.items():
        per = per_run.get(row, [])
        fails_by_label = table["failures"]
        run_rows[row] = [{"run": k, "label": label, **recs[k], **(per[k] if k < len(per) else {}),
                          "failures": int(sum(fails_by_label.get(label, {}).values()))}
                         for k, label in enumerate(run_map[row])]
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
        "failures": failures,
        "performance_profiles": prof,
        "runs": run_rows,
        "probability_of_improvement": runs.get("improvement") or {},
        "episodes": _episodes(suite, table, metrics, run_map, model_runs),
        "elapsed_s": elapsed_s,
        "backend": backend,
    }
    board["power"] = _power_summary(metrics, run_map)
    if bound is not None:
        board["bound"] = bound
    board["finding"] = finding(board)
    return board


#: the power and energy figures of the leaderboard's power table: (EpisodeMetrics field, label, scale)
POWER_COLUMNS = (("mean_actuator_abs_power_W", "actuator mean abs power [kW]", 1e-3),
                 ("mean_actuator_signed_power_W", "actuator net power [kW]", 1e-3),
                 ("peak_actuator_power_W", "actuator peak power [kW]", 1e-3),
                 ("mean_damper_power_W", "damper dissipation [kW]", 1e-3),
                 ("actuator_energy_J_per_km", "actuator energy [kJ/km]", 1e-3))


def _power_summary(metrics, run_map: dict) -> dict:
    """{row: {field: mean over every episode of every run}} of :data:`POWER_COLUMNS` (the pod: both corners)."""
    label_row = {label: row for row, labels in run_map.items() for label in labels}
    acc: dict = {}
    for m in metrics:
        row = label_row.get(m.controller)
        if row is None:
            continue
        for field, _, _ in POWER_COLUMNS:
            v = getattr(m, field, math.nan)
            if isinstance(v, (int, float)) and math.isfinite(v):
                acc.setdefault(row, {}).setdefault(field, []).append(float(v))
    return {row: {f: sum(v) / len(v) for f, v in d.items()} for row, d in acc.items()}


#: the columns of :func:`scores_csv_text` / :func:`write_scores_csv` (one row per episode), in order
SCORES_COLUMNS = ("suite", "controller", "run", "algorithm", "observation", "training_seed", "model_path",
                  "condition", "eval_seed", "wk_rms_m_s2", "termination", "score")


def _episodes(suite, table: dict, metrics, run_map: dict, model_runs: dict) -> list[dict]:
    """One dict per episode (the :data:`SCORES_COLUMNS`), row by row, run by run, condition by condition, seed order."""
    where = {label: (row, k) for row, labels in run_map.items() for k, label in enumerate(labels)}
    by: dict = {}
    for m in metrics:
        by.setdefault((m.controller, m.scenario), []).append(m)
    out = []
    for row, labels in run_map.items():
        recs = model_runs.get(row)
        for k, label in enumerate(labels):
            rec = recs[k] if recs else None
            for c in suite.conditions:
                ms = sorted(by.get((label, c.name), []), key=lambda m: m.seed)  # the scores are in seed order
                vals = table["scores"].get(label, {}).get(c.name)
                for i, m in enumerate(ms):
                    out.append({
                        "suite": suite.name, "controller": where[label][0], "run": where[label][1],
                        "algorithm": (rec.get("algo") or "") if rec else row,
                        "observation": rec["observes"] if rec else observation_label(row, {}),
                        "training_seed": rec.get("training_seed") if rec else None,
                        "model_path": rec["path"] if rec else None,
                        "condition": c.name, "eval_seed": int(m.seed), "wk_rms_m_s2": float(m.wk_rms_m_s2),
                        "termination": m.termination or "",
                        "score": float(vals[i]) if vals is not None else None})
    return out


def scores_csv_text(boards, controllers=None) -> str:
    """The per-episode score table of one or more suite results as CSV text (:data:`SCORES_COLUMNS`).

    ``boards``: a leaderboard dict (:func:`~hyperloop_env.benchmark.suite.run_suite`'s result), the
    path of a ``leaderboard.json``, or a list of them (their rows concatenated); ``controllers``:
    keep only these rows (default all). The columns:

    * ``suite``: the suite's name; ``controller``: the leaderboard row (``--model NAME``, or a
      classical controller's name); ``run``: the run's index within its row (0, 1, ... in the
      order the paths were given, a glob's matches in natural order; 0 for one model or a
      classical controller, deterministic given the seed);
    * ``algorithm``: the run record's ``algo`` (``ppo``, ``sac``, ...; empty without a record),
      a classical controller's name; ``observation``: what it observes (``sensors``,
      ``state + 0.5 s preview``); ``training_seed``: the run record's ``seed`` (empty for a
      classical controller or without a record); ``model_path``: the model file (empty for a
      classical controller);
    * ``condition``, ``eval_seed``: the suite's condition and the episode's seed;
      ``wk_rms_m_s2``: its Wk-weighted RMS body acceleration [m/s²]; ``termination``:
      ``time_limit`` (ran to the end), or why it ended early (``contact``, ``gap_range``, ...); ``score``: its normalised score
      (:mod:`hyperloop_env.metrics.scores`; an early end is -1), empty where the condition is not
      scored.
    """
    import io

    if isinstance(boards, (dict, str, Path)):
        boards = [boards]
    keep = None if controllers is None else set(controllers)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(SCORES_COLUMNS), lineterminator="\n")
    w.writeheader()
    for b in boards:
        if not isinstance(b, dict):
            b = json.loads(Path(b).read_text())
        if "episodes" not in b:
            raise ValueError(f"suite {b.get('suite', {}).get('name')!r}: its leaderboard has no per-episode table "
                             "(written before the runs were recorded): run the suite again")
        for e in b["episodes"]:
            if keep is None or e["controller"] in keep:
                w.writerow({k: "" if e.get(k) is None else e[k] for k in SCORES_COLUMNS})
    return buf.getvalue()


def write_scores_csv(boards, path, controllers=None, overwrite: bool = False) -> Path:
    """Write :func:`scores_csv_text` to ``path`` whole or not at all; an existing file only with ``overwrite``.

    E.g. the RL protocol's table from a suite run of its runs:
    ``write_scores_csv("DIR/leaderboard.json", "results/rl_protocol/scores.csv", controllers=["sac_sensors"])``.
    """
    text = scores_csv_text(boards, controllers)
    p = check_output_file(path, overwrite=overwrite, flag="scores table")
    write_output_file(p, text)
    return p


def _sig_pair(a: float, b: float) -> tuple[str, str]:
    """``a`` and ``b`` to 3 significant digits, or to as many more (up to 7) as tell them apart."""
    for digits in range(3, 8):
        x, y = _sig(a, digits), _sig(b, digits)
        if x != y or a == b:
            break
    return x, y


def _seed_list(seeds) -> str:
    """[0, 1, 2, 3, 7] -> "0–3, 7"."""
    seeds = sorted(seeds)
    parts, start = [], None
    for i, x in enumerate(seeds):
        if start is None:
            start = x
        if i + 1 == len(seeds) or seeds[i + 1] != x + 1:
            parts.append(f"{start}" if start == x else f"{start}–{x}")
            start = None
    return ", ".join(parts)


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
        if r.get("runs", 1) > 1:
            s += f" over {r['runs']} training runs (CI over runs"
            seeds = [x for x in r.get("training_seeds") or [] if x is not None]
            if seeds:
                s += f"; training seeds {_seed_list(seeds)}"
            s += ")"
            if r.get("per_run_iqm"):
                s += ", per-run IQM {} to {}".format(*_sig_pair(r["per_run_iqm"]["min"], r["per_run_iqm"]["max"]))
            poi = board.get("probability_of_improvement", {}).get(r["controller"], {})
            refs = [c for c in board["suite"]["references"] if c in poi]
            if refs:
                s += "; probability of improvement over " + ", ".join(
                    f"{c} {format_interval(poi[c]['value'], poi[c]['low'], poi[c]['high'])}" for c in refs)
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
    L += ["| rank | controller | observes | runs | IQM score [95 % CI] | mean | median | optimality gap | ended early "
          "(constant speed) | lower Wk than lead_pd | per-run IQM, min – max |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for k, r in enumerate(rows, 1):
        def f(key):
            a = r.get(key)
            return format_interval(a["value"], a["low"], a["high"]) if a else "–"

        beats = "–" if r["beats_lead_pd_in"] is None else f"{len(r['beats_lead_pd_in'])}/{len(conds)}"
        name = r["controller"] + (" †" if r["out_of_distribution_conditions"] else "")
        n_runs = r.get("runs", 1)
        spread = r.get("per_run_iqm")
        spread = " – ".join(_sig_pair(spread["min"], spread["max"])) if spread else "–"
        L.append(f"| {k} | {name} | {r['observes']} | {n_runs}{' ‡' if n_runs > 1 else ''} | {f('iqm')} | "
                 f"{f('mean')} | {f('median')} | {f('optimality_gap')} | {r['failures']} "
                 f"({r['failures_constant_speed']}) | {beats} | {spread} |")
    if any(r["out_of_distribution_conditions"] for r in rows):
        L += ["", "† evaluated out of its training distribution in some conditions (below)."]
    if any(r.get("runs", 1) > 1 for r in rows):
        L += ["", "‡ several training runs: the row pools every run's episodes, and its CIs are over runs (the "
                  "stratified bootstrap resamples the runs within each (condition, seed)); a row of one run has its "
                  "CIs over the evaluation episodes (seeds resampled within each condition). Runs and the "
                  "probability of improvement: below."]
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
    L += _bound_markdown(board, rows, conds)
    power = board.get("power") or {}
    if power:
        L += ["", "## Power and energy (the pod, both corners; mean over every episode of the suite)", "",
              "| controller | " + " | ".join(label for _, label, _ in POWER_COLUMNS) + " |",
              "|---|" + "---|" * len(POWER_COLUMNS)]
        for r in rows:
            p = power.get(r["controller"], {})
            L.append(f"| {r['controller']} | " + " | ".join(_sig(p[f] * k) if f in p else "–"
                                                           for f, _, k in POWER_COLUMNS) + " |")
        L += ["", "Mechanical power F_a (ż_p − ż_s) averaged over each control step's integration substeps; the "
              "damper's is what it dissipates; energy per km of guideway at the episode's speed.", ""]
    L += ["", "## Conditions", "", "| condition | what | env arguments | seeds |", "|---|---|---|---|"]
    for c in board["suite"]["conditions"]:
        s = c["seeds"]
        seeds = f"{s[0]}–{s[-1]}" if s == list(range(s[0], s[0] + len(s))) else ", ".join(map(str, s))
        L.append(f"| {c['name']} | {c['description']} | `{json.dumps(c['env_kwargs'])}` | {seeds} |")
    L += _runs_markdown(board)
    ood_rows = [r for r in rows if r["out_of_distribution_reasons"]]
    if ood_rows:
        L += ["", "## Out of the training distribution", ""]
        for r in ood_rows:
            where = r["model_path"] if r.get("runs", 1) == 1 else f"{r['runs']} runs; the first run's reasons"
            L.append(f"- **{r['controller']}** ({where}):")
            for c, reasons in r["out_of_distribution_reasons"].items():
                L.append(f"  - {c}: {'; '.join(reasons)}")
    L += ["", "## Method", "",
          f"Score per episode: (P − x) / (P − B) on the Wk-weighted RMS body acceleration x, with P the mean of "
          f"{board['suite']['zero']} and B the lowest mean of the references that ended no episode early in that "
          f"condition; an episode that ends early scores {board['score']['failure_score']:g} (the floor). "
          "Aggregates over all (condition, seed) scores with 95 % stratified-bootstrap confidence intervals "
          "(rliable; seeds resampled within each condition): interquartile mean (IQM), mean, median, optimality "
          "gap (mean shortfall below 1). A method evaluated as several training runs (`--model NAME=PATH` "
          "repeated, or `NAME=GLOB`) is one row: its runs x (condition, seed) matrix, with CIs over runs (the "
          "bootstrap resamples runs within each (condition, seed)), each run's own aggregates and rliable's "
          "probability of improvement over every other row; a classical controller is one run. "
          "See hyperloop_env/metrics/scores.py. Every episode's score, run by run: scores.csv; report.md shows "
          "the first run (NAME#0) of a row with several.", "",
          f"Ran in {board['elapsed_s']:.0f} s on the {board['backend']} backend. Per-condition details, PSDs and "
          "time responses: [report.md](report.md).", ""]
    return "\n".join(L)


def _bound_markdown(board: dict, rows, conds) -> list[str]:
    """The "headroom to the bound" table of ``--bound`` (empty without it): per condition the clairvoyant's Wk and
    each row's mean Wk on the same seeds over it."""
    bound = board.get("bound")
    if not bound:
        return []
    shown = {r["controller"]: r.get("run_labels", [r["controller"]])[0] for r in rows}
    what = ("The clairvoyant is the best controller found that knows the whole track in advance (a plan of each "
            "episode by iterated QPs on the linearised pod, realised on the env with a feedback on the deviation "
            "from it; baselines/clairvoyant/): feasible, **not a certified lower bound**. Each cell: the row's "
            "mean Wk on the clairvoyant's seeds over the clairvoyant's (1 = as good as hindsight found; a row of "
            "several runs: its first run).")
    L = ["", "## Headroom to the bound (`--bound`)", "", what, "",
         "| condition | clairvoyant Wk [m/s²] (seeds) | " + " | ".join(r["controller"] for r in rows) + " |",
         "|---|---|" + "---|" * len(rows)]
    for c in conds:
        b = bound.get(c) or {}
        if not b.get("applies"):
            L.append(f"| {c} | does not apply: {b.get('reason', 'not computed')} | " + " | ".join("–" for _ in rows)
                     + " |")
            continue
        cells = []
        for r in rows:
            h = b["headroom"].get(shown[r["controller"]])
            cells.append("–" if h is None or not math.isfinite(h) else f"{h:.2f}")
        early = f", {b['ended_early']} ended early" if b.get("ended_early") else ""
        L.append(f"| {c} | {_sig(b['wk_rms_m_s2'])} ({len(b['seeds'])}{early}) | " + " | ".join(cells) + " |")
    return L


def _runs_markdown(board: dict) -> list[str]:
    """The models' runs (training seed, each run's aggregates) and the probability of improvement."""
    L = []
    if board.get("runs"):
        L += ["", "## Runs", "", "| controller | run | training seed | algorithm | env steps | IQM | mean | median | "
              "optimality gap | ended early | model |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for row, recs in board["runs"].items():
            for r in recs:
                steps = "–" if r.get("num_timesteps") is None else f"{r['num_timesteps']:,}"
                seed = "–" if r.get("training_seed") is None else str(r["training_seed"])
                L.append(f"| {row} | {r['run']} | {seed} | {r.get('algo') or '–'} | {steps} | "
                         + " | ".join(_sig(r.get(k)) for k in sc.AGGREGATES)
                         + f" | {r['failures']} | {r['path']} |")
        spread = [(r["controller"], r["runs"], r["per_run_iqm"]) for r in board["rows"] if r.get("per_run_iqm")]
        if spread:
            L += ["", "Spread between runs (per-run IQM): " + "; ".join(
                f"{name} ({n} runs): min {_sig(q['min'])}, quartiles {_sig(q['q25'])} / {_sig(q['median'])} / "
                f"{_sig(q['q75'])}, max {_sig(q['max'])}" for name, n, q in spread) + "."]
    poi = board.get("probability_of_improvement") or {}
    if poi:
        others = [r["controller"] for r in board["rows"]]
        L += ["", "## Probability of improvement", "",
              "P(X > Y): the probability that a run of X scores above a run of Y on an episode (condition, seed), "
              "ties a half, averaged over the episodes (rliable; Agarwal et al. 2021), with 95 % stratified-bootstrap "
              "CIs over both rows' runs. Above 0.5: X tends to score higher.", "",
              "| X \\ Y | " + " | ".join(others) + " |", "|---|" + "---|" * len(others)]
        for x, per in poi.items():
            cells = [format_interval(per[y]["value"], per[y]["low"], per[y]["high"]) if y in per else "–"
                     for y in others]
            L.append(f"| {x} | " + " | ".join(cells) + " |")
    return L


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
            per = [x.get(key) for x in board.get("runs", {}).get(r["controller"], [])]
            if len(per) > 1:  # each run's own value: the spread between runs
                ax.plot(per, [y] * len(per), "o", color="k", ms=2.5, alpha=0.6)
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
    several = any(r.get("runs", 1) > 1 for r in rows)
    fig.suptitle("Aggregate scores, 95 % stratified-bootstrap CIs (0 = passive, 1 = best reference)"
                 + ("\nrows of several runs: CIs over runs, dots: each run" if several else ""), fontsize=10)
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
        for run in p.get("runs", []) if len(p.get("runs", [])) > 1 else []:  # each run's own profile
            ax.plot(taus, run, lw=0.6, color=line.get_color(), alpha=0.5)
    ax.axvline(0.0, color="0.6", lw=0.8, ls=":")
    ax.axvline(1.0, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("normalised score τ")
    ax.set_ylabel("fraction of episodes with score > τ")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="lower left", ncol=2)
    ax.set_title("Performance profiles (all conditions and seeds), 95 % CIs"
                 + ("\nrows of several runs: CI band over runs, thin lines: each run" if several else ""), fontsize=10)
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
    """Everything into the staging directory ``d``: the per-condition report, then the leaderboard.

    ``metrics.csv`` / ``metrics.json`` hold every episode of every run (labels ``NAME#k``); report.md and its
    figures show the first run of a row with several (``NAME#0``), beside the one-run rows.
    """

    conds = [c["name"] for c in board["suite"]["conditions"]]
    zero = board["suite"]["zero"]
    shown = {r["controller"]: r.get("run_labels", [r["controller"]])[0] for r in board["rows"]}
    keep = set(shown.values())
    report_metrics = [m for m in metrics if m.controller in keep]
    result = {"meta": {"env_id": board["suite"]["env_id"], "env_kwargs": {}, "suite": board["suite"]["name"],
                       "controllers": [shown[r["controller"]] for r in board["rows"]], "scenarios": conds,
                       "conditions": board["suite"]["conditions"], "seeds": sorted({s for c in board["suite"]
                                                                                    ["conditions"] for s in c["seeds"]}),
                       "reference": zero, "elapsed_s": board["elapsed_s"],
                       "seeds_per_scenario": len(board["suite"]["conditions"][0]["seeds"]),
                       "observations": {shown[r["controller"]]: r["observes"] for r in board["rows"]},
                       **({"bound": board["bound"]} if board.get("bound") else {})},
              "summary": summarize(report_metrics, reference=zero), "rows": []}
    result["rows"] = [m.row() for m in metrics]
    write_benchmark_files(d, result, report_metrics, [r for r in records if r.controller in keep], None)
    figs = _plots(d, board)
    (d / "leaderboard.json").write_text(json.dumps(jsonable(board), indent=2))
    (d / "leaderboard.md").write_text(markdown(board, figs))
    (d / "scores.csv").write_text(scores_csv_text(board))
