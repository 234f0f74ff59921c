"""Aggregation of a sweep's run directories: what ``sweep.json`` holds (:func:`aggregate`).

Per algorithm and scenario, mean, 95 % CI and IQM across training seeds; the baselines; the
learning curves across seeds. :data:`KEY_METRICS` and :data:`CURVES` name what is aggregated."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import yaml

from hyperloop_env.utils.io import read_json

from .. import config as cfg
from ..train.rundir import seed_facts


REFERENCE = "lead_pd"


#: (metric, label, display scale) of the aggregate tables: the rows of each run's metrics.json
KEY_METRICS = (
    ("wk_rms_m_s2", "Wk RMS [m/s²]", 1.0),
    ("rms_body_acc_m_s2", "RMS acc [m/s²]", 1.0),
    ("utacv_worst_ratio", "UTACV worst ratio", 1.0),
    ("max_suspension_travel_m", "max travel [mm]", 1e3),
    ("mean_actuator_power_W", "mean power [kW]", 1e-3),
    ("total_reward", "episode reward", 1.0),
)

#: learning-curve tags: evaluations.csv columns (TensorBoard eval/* as a fallback), and SB3's training return
CURVES = (
    ("eval/wk_rms_m_s2", "in-training evaluation: Wk RMS [m/s²]"),
    ("eval/mean_reward", "in-training evaluation: episode reward"),
    ("rollout/ep_rew_mean", "training episodes: mean return (SB3; paired: the gain over the base)"),
)


# --------------------------------------------------------------------------- aggregation (data)


def _stat(values) -> dict:
    """mean, 95 % CI half width (Student t) and IQM of ``values``; None (JSON null) marks a missing value."""
    from hyperloop_env.metrics import stats

    vals = [math.nan if v is None else float(v) for v in values]
    mean, half = stats.mean_ci(vals) if vals else (math.nan, math.nan)
    iqm = stats.interquartile_mean(vals) if vals else math.nan
    return {"mean": mean, "ci95": half, "iqm": iqm, "n": len(vals)}


def _agent_name(run_dir: Path, metrics: dict) -> str | None:
    meta = read_json(run_dir / "run.json") or {}
    if meta.get("algo"):
        return meta["algo"] + ("_residual" if meta.get("residual") else "")
    ctrls = metrics.get("meta", {}).get("controllers") or []
    return ctrls[0] if ctrls else None


def _eval_set(run_dir: Path) -> tuple[list[str], list[int]] | None:
    """(scenarios, seeds) of a run's in-training evaluation (its config.yml)."""
    try:
        data = yaml.safe_load((run_dir / "config.yml").read_text())
        hp = next(iter(data.values()))
        return list(hp["eval_scenarios"]), cfg.seed_list(hp["eval_seeds"])
    except (OSError, yaml.YAMLError, AttributeError, KeyError, StopIteration, TypeError, ValueError):
        return None


def _csv_curves(run_dir: Path) -> dict:
    path = run_dir / "evaluations.csv"
    if not path.is_file():
        return {}
    by_step: dict[int, dict] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            try:
                by_step[int(row["num_timesteps"])] = {k: float(row[k]) for k in ("wk_rms_m_s2", "mean_reward")}
            except (KeyError, TypeError, ValueError):
                continue
    steps = sorted(by_step)
    return {f"eval/{k}": (steps, [by_step[s][k] for s in steps]) for k in ("wk_rms_m_s2", "mean_reward")} \
        if steps else {}


def _tb_curves(run_dir: Path, tags) -> dict:
    """Scalars ``tags`` from a run's TensorBoard event files: {tag: (steps, values)}, last value per step."""
    files = sorted((run_dir / "tb").glob("*/events.out.tfevents.*"))
    if not files:
        return {}
    try:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    except ImportError:
        return {}
    found: dict[str, dict[int, float]] = {}
    for f in files:
        try:
            ea = EventAccumulator(str(f), size_guidance={"scalars": 0})
            ea.Reload()
            for tag in set(tags) & set(ea.Tags().get("scalars", [])):
                for ev in ea.Scalars(tag):
                    found.setdefault(tag, {})[int(ev.step)] = float(ev.value)
        except Exception:  # noqa: BLE001 - a truncated event file (interrupted run) must not stop the report
            continue
    return {t: (sorted(d), [d[s] for s in sorted(d)]) for t, d in found.items()}


def _curve_across_seeds(per_run: list[tuple[list, list]]) -> dict:
    """Mean and 95 % CI across runs at each step (runs on the same step grid: eval_freq), or after linear
    interpolation onto a common grid over the steps all runs cover (SB3's episode-end logging)."""
    from hyperloop_env.metrics import stats

    grids = [tuple(s) for s, _ in per_run]
    if len(set(grids)) == 1:
        steps = np.array(grids[0], dtype=float)
        values = np.array([v for _, v in per_run], dtype=float)
    else:
        lo = max(s[0] for s, _ in per_run)
        hi = min(s[-1] for s, _ in per_run)
        if not hi > lo:
            return {}
        steps = np.linspace(lo, hi, 50)
        values = np.array([np.interp(steps, s, v) for s, v in per_run])
    ci = [stats.mean_ci(values[:, j]) for j in range(values.shape[1])]
    return {"steps": [int(round(s)) for s in steps], "mean": [m for m, _ in ci], "ci95": [h for _, h in ci],
            "n": int(values.shape[0])}


def aggregate(sweep_dir: Path, trials: list[dict], meta: dict) -> dict:
    """The sweep's aggregate (what sweep.json holds) from the run directories of ``trials``.

    Per algorithm and scenario the unit is the training seed: each run's metric
    is its mean over the evaluation seeds, and mean, 95 % CI and IQM are taken
    across runs. The baselines are deterministic given the evaluation seeds, so
    they come from the runs' benchmarks (every run evaluates them on the same
    tracks); their statistics are across evaluation episodes. ``vs_lead_pd``:
    per run, (agent − lead_pd) / lead_pd on the same evaluation episodes.
    """
    sweep_dir = Path(sweep_dir)
    per_run: dict[str, dict[str, dict]] = {}  # algo -> scenario -> {seed: {metric: value}}
    baselines: dict[tuple[str, str, int], dict] = {}
    mismatch = set()
    curves_raw: dict[str, dict[str, list]] = {}  # tag -> algo -> [(steps, values)]
    curve_refs: dict[str, dict[str, list]] = {}  # tag -> baseline -> [value per run]
    evaluated = {}
    training_seeds: set[int] = set()
    seeds_known = True
    for t in trials:
        if t["status"] not in ("done", "skipped"):
            continue
        run_dir = sweep_dir / t["run_dir"]
        algo = t["algo"]
        m = read_json(run_dir / "metrics.json")
        ts = (read_json(run_dir / "run.json") or {}).get("training_seeds")
        if isinstance(ts, list):
            training_seeds.update(int(x) for x in ts)
        else:
            seeds_known = False
        if m:
            agent = _agent_name(run_dir, m)
            evaluated.setdefault("seeds", m.get("meta", {}).get("seeds"))
            evaluated.setdefault("scenarios", m.get("meta", {}).get("scenarios"))
            evaluated.setdefault("env_kwargs", m.get("meta", {}).get("env_kwargs"))
            rows = m.get("rows", [])
            ref = {(r["scenario"], r["seed"]): r for r in rows if r["controller"] == REFERENCE}
            by_sc: dict[str, list] = {}
            for r in rows:
                if r["controller"] == agent:
                    by_sc.setdefault(r["scenario"], []).append(r)
                else:
                    key = (r["controller"], r["scenario"], r["seed"])
                    if key in baselines and baselines[key] != r:
                        mismatch.add(r["controller"])
                    baselines.setdefault(key, r)
            for sc, rs in by_sc.items():
                entry = {k: float(np.mean([math.nan if r[k] is None else r[k] for r in rs])) for k, _, _ in KEY_METRICS}
                entry["contact_rate"] = float(np.mean([bool(r["contact"]) for r in rs]))
                pairs = [(r["wk_rms_m_s2"], ref[(sc, r["seed"])]["wk_rms_m_s2"]) for r in rs if (sc, r["seed"]) in ref]
                if pairs and len(pairs) == len(rs):
                    a, b = np.array(pairs, dtype=float).T
                    entry[f"vs_{REFERENCE}"] = float((a.mean() - b.mean()) / abs(b.mean()))
                per_run.setdefault(algo, {}).setdefault(sc, {})[t["seed"]] = entry
            es = _eval_set(run_dir)
            if es is not None:  # the baselines' value on the in-training evaluation episodes, when benchmarked
                scs, seeds = es
                for ctrl in {k[0] for k in baselines}:
                    vals = [baselines.get((ctrl, sc, s)) for sc in scs for s in seeds]
                    if all(v is not None for v in vals):
                        for tag, col in (("eval/wk_rms_m_s2", "wk_rms_m_s2"), ("eval/mean_reward", "total_reward")):
                            curve_refs.setdefault(tag, {}).setdefault(ctrl, []).append(
                                float(np.mean([v[col] for v in vals])))
        found = _csv_curves(run_dir)
        tags = [tag for tag, _ in CURVES if tag not in found]
        found.update(_tb_curves(run_dir, tags))
        for tag, (steps, values) in found.items():
            if steps:
                curves_raw.setdefault(tag, {}).setdefault(algo, []).append((steps, values))

    summary = {}
    for algo, by_sc in per_run.items():
        for sc, by_seed in by_sc.items():
            seeds = sorted(by_seed)
            e = {"n_seeds": len(seeds), "seeds": seeds}
            for k, _, _ in KEY_METRICS:
                vals = [by_seed[s][k] for s in seeds]
                e[k] = {**_stat(vals), "values": vals}
            e["contact_rate"] = _stat([by_seed[s]["contact_rate"] for s in seeds])
            rel = [by_seed[s].get(f"vs_{REFERENCE}") for s in seeds]
            if all(v is not None for v in rel):
                e[f"vs_{REFERENCE}"] = {"wk_rms_relative": {**_stat(rel), "values": rel}}
            summary.setdefault(algo, {})[sc] = e
    base_summary = {}
    for ctrl in dict.fromkeys(k[0] for k in baselines):
        for sc in dict.fromkeys(k[1] for k in baselines if k[0] == ctrl):
            rs = [r for k, r in baselines.items() if k[0] == ctrl and k[1] == sc]
            e = {"n_episodes": len(rs), "contacts": int(sum(bool(r["contact"]) for r in rs))}
            for k, _, _ in KEY_METRICS:
                e[k] = _stat([r[k] for r in rs])
            base_summary.setdefault(ctrl, {})[sc] = e
    curves = {}
    for tag, by_algo in curves_raw.items():
        for algo, runs in by_algo.items():
            c = _curve_across_seeds(runs)
            if c:
                curves.setdefault(tag, {})[algo] = c
    curve_baselines = {tag: {c: float(np.mean(v)) for c, v in d.items()} for tag, d in curve_refs.items()}
    if evaluated.get("seeds"):
        facts = seed_facts(evaluated["seeds"], sorted(training_seeds), complete=seeds_known)
        evaluated.update(seeds_disjoint_from_training=facts["seeds_disjoint_from_training"],
                         seeds_overlapping_training=facts["seeds_overlapping_training"],
                         training_seeds=facts["training_seeds"])
    out_meta = {**meta, "evaluation": evaluated, "reference": REFERENCE,
                "n_complete": sum(t["status"] in ("done", "skipped") for t in trials),
                "n_failed": sum(t["status"] == "failed" for t in trials)}
    if mismatch:
        out_meta["warnings"] = [f"baseline rows differ between runs for {', '.join(sorted(mismatch))} "
                                "(runs with different env_kwargs or evaluation seeds?); the first run's are shown"]
    return {"meta": out_meta, "trials": trials, "summary": summary, "baselines": base_summary, "curves": curves,
            "curve_baselines": curve_baselines}
