"""Sample-efficiency curves: each run's in-training evaluations as suite scores, IQM over runs with bootstrap bands.

Every protocol run evaluates itself every ``eval_freq`` env steps on the same few conditions
of the standard suite (:data:`agents.rl_protocol.methods.CURVE_CONDITIONS`) and in-training
evaluation seeds (1,000,000 +), one row per episode in its ``curve.csv``
(:mod:`agents.train.training`). Here those Wk figures become the suite's normalised scores
(:func:`hyperloop_env.metrics.scores.score_table`: 0 passive, 1 the best reference, on the same
conditions and seeds; the anchors are evaluated once and cached), and per method and
evaluation step the scores of all runs form rliable's ``runs x (condition, seed)`` matrix:
its IQM with a 95 % stratified-bootstrap interval is the curve and its band (Agarwal et al.
2021, fig. 8).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from hyperloop_env.metrics.scores import score_table
from hyperloop_env.utils.io import atomic_write_text

__all__ = ["ANCHOR_FILE", "CURVE_COLUMNS", "read_curve", "anchors", "run_curve", "aggregate_curves",
           "reference_levels", "write_curves"]

ANCHOR_FILE = "curve_anchors.json"
#: curves.csv: one row per (method, env steps): the IQM over runs and its 95 % interval, and each run's own IQM
CURVE_COLUMNS = ["method", "num_timesteps", "runs", "iqm", "iqm_low", "iqm_high", "run_iqm_min", "run_iqm_max",
                 "mean_wk_rms_m_s2"]


def read_curve(path: Path) -> dict[int, list[SimpleNamespace]]:
    """A run's curve.csv as ``{env steps: [episodes]}`` (each with condition, seed, Wk and termination)."""
    out: dict[int, list] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            try:
                steps = int(row["num_timesteps"])
                m = SimpleNamespace(scenario=row["condition"], seed=int(row["seed"]),
                                    wk_rms_m_s2=float(row["wk_rms_m_s2"]), termination=row["termination"] or None)
            except (KeyError, TypeError, ValueError):
                continue  # a line cut short by a kill
            out.setdefault(steps, []).append(m)
    return out


def anchors(out_dir: Path, env_id: str, conditions, seeds, zero: str, references, evaluate=None) -> list:
    """The zero controller's and the references' episodes on the curve conditions and seeds (cached in
    ``out_dir/curve_anchors.json``; recomputed when the conditions, seeds or controllers differ)."""
    path = Path(out_dir) / ANCHOR_FILE
    key = {"env_id": env_id, "conditions": [c.name for c in conditions], "seeds": [int(s) for s in seeds],
           "zero": zero, "references": list(references)}
    if path.is_file():
        saved = json.loads(path.read_text())
        if saved.get("key") == key:
            return [SimpleNamespace(**m) for m in saved["episodes"]]
    if evaluate is None:
        from hyperloop_env.benchmark.engine import evaluate_pair as evaluate
    episodes = []
    for c in conditions:
        kwargs = dict(c.env_kwargs)
        scenario = kwargs.pop("scenario", "roughness")
        for ctrl in (zero, *references):
            ms, _ = evaluate(ctrl, ctrl, env_id, kwargs, scenario, list(seeds), in_worker=False)
            episodes += [{"controller": ctrl, "scenario": c.name, "seed": int(m.seed),
                          "wk_rms_m_s2": float(m.wk_rms_m_s2), "termination": m.termination} for m in ms]
    atomic_write_text(path, json.dumps({"key": key, "episodes": episodes}, indent=1))
    return [SimpleNamespace(**m) for m in episodes]


def run_curve(curve: dict[int, list], anchor_episodes: list, conditions, zero: str, references) -> dict[int, dict]:
    """One run's curve: ``{env steps: {"scores": [score per (condition, seed)], "wk": mean Wk}}``.

    Steps at which the run lacks an episode of some (condition, seed) are left out (a run
    killed in the middle of an evaluation)."""
    names = [c.name for c in conditions]
    wanted = {(m.scenario, m.seed) for m in anchor_episodes if m.controller == zero}
    out = {}
    for steps, eps in sorted(curve.items()):
        got = {(m.scenario, m.seed): m for m in eps}
        if not wanted <= set(got):
            continue
        mine = [SimpleNamespace(controller="run", scenario=k[0], seed=k[1], wk_rms_m_s2=got[k].wk_rms_m_s2,
                                termination=got[k].termination) for k in sorted(wanted)]
        table = score_table(anchor_episodes + mine, names, zero, references)
        scores = [s for cond in names for s in table["scores"].get("run", {}).get(cond, [])]
        out[steps] = {"scores": scores, "wk": float(np.mean([m.wk_rms_m_s2 for m in mine]))}
    return out


def reference_levels(anchor_episodes: list, conditions, zero: str, references) -> dict[str, float]:
    """The IQM score of the zero controller and of each reference on the curve conditions and seeds (the curves'
    horizontal guides: where passive, LQG or MPC would sit)."""
    names = [c.name for c in conditions]
    table = score_table(anchor_episodes, names, zero, references)
    return {ctrl: _iqm([s for cond in names for s in table["scores"].get(ctrl, {}).get(cond, [])])
            for ctrl in (zero, *references)}


def _iqm(x) -> float:
    from scipy.stats import trim_mean

    return float(trim_mean(np.ravel(x), 0.25))


def aggregate_curves(per_run: dict[str, dict[int, dict]], reps: int = 2000, seed: int = 0) -> list[dict]:
    """One method's runs (``{run: run_curve}``) -> rows of :data:`CURVE_COLUMNS` (without ``method``), one per
    env-step count that every run reached. The interval: rliable's stratified bootstrap over runs."""
    from rliable import library as rly
    from rliable import metrics

    if not per_run:
        return []
    common = sorted(set.intersection(*(set(c) for c in per_run.values())))
    rows = []
    for steps in common:
        matrix = np.array([per_run[r][steps]["scores"] for r in sorted(per_run)], dtype=float)
        if matrix.ndim != 2 or matrix.shape[1] == 0:
            continue
        point = _iqm(matrix)
        if matrix.shape[0] > 1:
            est, ci = rly.get_interval_estimates({"m": matrix}, lambda s: np.array([metrics.aggregate_iqm(s)]),
                                                 reps=reps, random_state=np.random.RandomState(seed))
            low, high = float(ci["m"][0, 0]), float(ci["m"][1, 0])
        else:
            low = high = math.nan
        run_iqms = [_iqm(row) for row in matrix]
        rows.append({"num_timesteps": steps, "runs": matrix.shape[0], "iqm": point, "iqm_low": low,
                     "iqm_high": high, "run_iqm_min": min(run_iqms), "run_iqm_max": max(run_iqms),
                     "mean_wk_rms_m_s2": float(np.mean([per_run[r][steps]["wk"] for r in per_run]))})
    return rows


def write_curves(path: Path, rows_by_method: dict[str, list[dict]]) -> None:
    """``curves.csv``, whole or not at all."""
    import io

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CURVE_COLUMNS, lineterminator="\n")
    w.writeheader()
    for method, rows in rows_by_method.items():
        for r in rows:
            w.writerow({"method": method, **{k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()}})
    atomic_write_text(Path(path), buf.getvalue())
