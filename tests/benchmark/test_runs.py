"""Training runs in the suite: several models of one method as one row, aggregated over runs (rliable)."""

from __future__ import annotations

import csv
import io
import json
import shutil
import types
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import trim_mean

from hyperloop_env import benchmark
from hyperloop_env.benchmark.leaderboard import SCORES_COLUMNS, scores_csv_text, write_scores_csv
from hyperloop_env.metrics import scores

# the tiny suite's 1 s episodes lie outside the models' training distribution (5 s): warned, and marked
pytestmark = pytest.mark.filterwarnings("ignore:.*outside its training distribution:UserWarning")

MODELS = Path(__file__).resolve().parents[2] / "agents" / "models"
SHIPPED = MODELS / "ppo_residual_HyperloopPod-v1"
PREVIEW = MODELS / "ppo_residual_preview_HyperloopPod-v1" / "model.zip"
V0 = MODELS / "sac_HyperloopPod-v0" / "model.zip"

# two short conditions, two seeds each: a few seconds of rollouts
TINY = """name: tiny
zero: passive
references: [lqr]
seeds_per_condition: 2
seed_base: 4100000
conditions:
  - name: nominal
    env: {episode_s: 1.0}
  - name: step
    scenario: step_1mm
    env: {episode_s: 1.0}
"""


def _m(ctrl, cond, seed, wk, termination="time_limit"):
    return types.SimpleNamespace(controller=ctrl, scenario=cond, seed=seed, wk_rms_m_s2=wk, termination=termination)


def _table(n_runs=4, seed=0):
    rng = np.random.default_rng(seed)
    ms = []
    for cond, P, B in (("c1", 2.0, 0.5), ("c2", 1.0, 0.2), ("c3", 1.5, 0.4)):
        for i in range(5):
            d = 0.02 * rng.normal()
            ms += [_m("passive", cond, i, P + d), _m("ref", cond, i, B + d)]
            for k in range(n_runs):
                ms.append(_m(f"x#{k}", cond, i, (P + B) / 2 + 0.05 * rng.normal() + 0.03 * k))
    t = scores.score_table(ms, ["c1", "c2", "c3"], "passive", ["ref"])
    return t, {"x": [f"x#{k}" for k in range(n_runs)], "ref": ["ref"], "passive": ["passive"]}


def test_probability_of_improvement_is_rliables():
    from rliable import metrics

    rng = np.random.default_rng(1)
    for _ in range(20):
        x = np.round(rng.normal(size=(int(rng.integers(1, 6)), 12)), 1)  # rounded: ties
        y = np.round(rng.normal(size=(int(rng.integers(1, 6)), 12)), 1)
        y[: min(len(x), len(y)), :2] = x[: min(len(x), len(y)), :2]
        assert scores.probability_of_improvement(x, y) == pytest.approx(metrics.probability_of_improvement(x, y),
                                                                        abs=1e-12)
    same = rng.normal(size=(3, 7))
    assert scores.probability_of_improvement(same, same.copy()) == 0.5 == metrics.probability_of_improvement(same, same)


def test_runs_are_aggregated_over_runs_with_one_runs_definitions():
    t, runs = _table()
    mats, scored, n_seeds = scores.run_matrices(t, runs)
    assert mats["x"].shape == (4, 3 * 5) and scored == ["c1", "c2", "c3"] and n_seeds == 5
    # row k is run k, condition by condition, seeds in order
    assert list(mats["x"][2, 5:10]) == t["scores"]["x#2"]["c2"]
    agg = scores.aggregate_runs(t, {"x": runs["x"]}, reps=200)["x"]
    assert agg["iqm"]["value"] == pytest.approx(trim_mean(mats["x"].ravel(), 0.25), abs=1e-15)
    assert agg["mean"]["value"] == pytest.approx(mats["x"].mean(), abs=1e-15)
    per_condition = [np.mean([t["scores"][f"x#{k}"][c] for k in range(4)]) for c in scored]
    assert agg["median"]["value"] == pytest.approx(np.median(per_condition), abs=1e-15)
    assert agg["optimality_gap"]["value"] == pytest.approx(np.mean(1 - np.minimum(mats["x"], 1)), abs=1e-15)
    for a in agg.values():
        assert a["low"] < a["value"] < a["high"]
    # one run, as a matrix of runs: the one-run row's point estimates (and no interval: no runs to resample)
    one = scores.aggregate_runs(t, {"ref": ["ref"]}, reps=100)["ref"]
    single = scores.aggregate(t, reps=100)["ref"]
    for k in scores.AGGREGATES:
        assert one[k]["value"] == pytest.approx(single[k]["value"], abs=1e-15)
        assert one[k]["low"] == one[k]["high"] == pytest.approx(one[k]["value"], abs=1e-15)
    # each run's own estimates are the one-run ones of its label
    per = scores.per_run_aggregates(t, {"x": runs["x"]})["x"]
    assert [p["iqm"] for p in per] == [scores.aggregate(t, reps=10)[f"x#{k}"]["iqm"]["value"] for k in range(4)]
    # seeded, and a method's interval does not depend on the other methods
    assert scores.aggregate_runs(t, runs, reps=200)["x"] == agg
    poi = scores.improvement_probabilities(t, runs, ["x"], reps=100)["x"]
    assert poi["passive"]["value"] == 1.0 and poi["ref"]["value"] == 0.0
    prof = scores.run_profiles(t, {"x": runs["x"]}, reps=50)["profiles"]["x"]
    assert len(prof["runs"]) == 4 and np.all(np.diff(prof["fraction"]) <= 1e-12)


# --------------------------------------------------------------------------- with models


def _perturbed_run(src: Path, dst: Path, seed: int, scale: float = 0.3) -> Path:
    """A copy of the shipped run with its policy's weights moved by ~``scale`` (relative) and its record's seed."""
    import torch
    from stable_baselines3 import PPO

    dst.mkdir(parents=True)
    for f in ("config.yml", "vecnormalize.pkl"):
        shutil.copy(src / f, dst / f)
    record = json.loads((src / "run.json").read_text())
    record["seed"] = seed
    (dst / "run.json").write_text(json.dumps(record))
    model = PPO.load(src / "model.zip", device="cpu",
                     custom_objects={"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0})
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(scale * p.abs().mean() * torch.randn(p.shape, generator=g))
    model.save(dst / "model.zip")
    return dst / "model.zip"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    suite = root / "tiny.yaml"
    suite.write_text(TINY)
    paths = [_perturbed_run(SHIPPED, root / "ppo" / f"run{k}", seed=10 + k) for k in (0, 2, 10)]
    single = _perturbed_run(SHIPPED, root / "other" / "run0", seed=99)
    return types.SimpleNamespace(root=root, suite=suite, paths=paths, single=single)


@pytest.fixture(scope="module")
def board(runs):
    """The CLI on the tiny suite: a glob of three runs and one single model."""
    out = runs.root / "out"
    assert benchmark.main(["--suite", str(runs.suite), "--controllers", "", "--no-progress", "--bootstrap-reps", "200",
                           "--model", f"ppo={runs.root}/ppo/run*/model.zip", "--model", f"one={runs.single}",
                           "--out", str(out)]) == 0
    return json.loads((out / "leaderboard.json").read_text()), out


def _independent_scores(board):
    """{label: {condition: [scores in seed order]}} recomputed from the episodes' Wk: (P - x) / (P - B)."""
    wk: dict = {}
    for e in board["episodes"]:
        label = e["controller"] if e["controller"] in ("passive", "lqr", "one") else f"{e['controller']}#{e['run']}"
        wk.setdefault(label, {}).setdefault(e["condition"], []).append((e["eval_seed"], e["wk_rms_m_s2"]))
    out = {}
    for label, per in wk.items():
        out[label] = {}
        for c, vals in per.items():
            P = np.mean([v for _, v in wk["passive"][c]])
            B = np.mean([v for _, v in wk["lqr"][c]])
            out[label][c] = [(P - v) / (P - B) for _, v in sorted(vals)]
    return out


def test_a_glob_of_runs_is_one_row_aggregated_over_runs(board, runs):
    b, _ = board
    rows = {r["controller"]: r for r in b["rows"]}
    assert set(rows) == {"passive", "lqr", "ppo", "one"}
    ppo = rows["ppo"]
    assert ppo["runs"] == 3 and ppo["ci_over"] == "runs" and ppo["kind"] == "model"
    # natural order of the glob: run0, run2, run10; each run's record gives its training seed
    assert ppo["model_paths"] == [str(p) for p in runs.paths]
    assert ppo["training_seeds"] == [10, 12, 20]
    assert [r["training_seed"] for r in b["runs"]["ppo"]] == [10, 12, 20]
    # the IQM over runs x episodes, by hand from the episodes' Wk (scipy's trimmed mean on the flattened matrix)
    s = _independent_scores(b)
    conds = ["nominal", "step"]
    flat = np.array([s[f"ppo#{k}"][c] for k in range(3) for c in conds]).ravel()
    assert ppo["iqm"]["value"] == pytest.approx(trim_mean(flat, 0.25), rel=1e-12)
    assert ppo["iqm"]["low"] <= ppo["iqm"]["value"] <= ppo["iqm"]["high"]
    per_run = [trim_mean(np.ravel([s[f"ppo#{k}"][c] for c in conds]), 0.25) for k in range(3)]
    assert [r["iqm"] for r in b["runs"]["ppo"]] == pytest.approx(per_run, rel=1e-12)
    assert ppo["per_run_iqm"]["min"] == pytest.approx(min(per_run)) and ppo["per_run_iqm"]["max"] == pytest.approx(
        max(per_run))
    assert min(per_run) < max(per_run)  # the perturbed runs differ
    # probability of improvement over lqr: rliable's, on the runs x (condition, seed) matrices
    from rliable import metrics

    x = np.array([np.ravel([s[f"ppo#{k}"][c] for c in conds]) for k in range(3)])
    y = np.array([np.ravel([s["lqr"][c] for c in conds])])
    poi = b["probability_of_improvement"]["ppo"]
    assert set(poi) == {"passive", "lqr", "one"}
    assert poi["lqr"]["value"] == pytest.approx(metrics.probability_of_improvement(x, y), abs=1e-12)
    assert poi["lqr"]["low"] <= poi["lqr"]["value"] <= poi["lqr"]["high"]
    # a single model stays a single run: CIs over episodes, the same numbers as the one-run code path
    one = rows["one"]
    assert one["runs"] == 1 and one["ci_over"] == "episodes" and one["training_seeds"] == [99]
    for lab in ("passive", "lqr", "one"):
        for c in conds:
            assert b["scores"][lab][c] == pytest.approx(s[lab][c], rel=1e-12)
    ref = scores.aggregate({"conditions": b["score"]["conditions"], "scores": {"one": b["scores"]["one"]}},
                           reps=200)["one"]
    assert {k: one[k] for k in scores.AGGREGATES} == ref
    assert "one" not in b["probability_of_improvement"]  # one run: nothing to resample


def test_the_runs_are_in_the_files(board):
    b, out = board
    md = (out / "leaderboard.md").read_text()
    # (†: the tiny suite's 1 s episodes are outside the 5 s the model was trained on)
    assert any(line.split(" | ")[1:4] == ["ppo †", "sensors (learned)", "3 ‡"] for line in md.splitlines())
    assert "## Runs" in md and "## Probability of improvement" in md and "CIs are over runs" in md
    for fig in ("suite_aggregates", "suite_profiles"):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 10_000
    # every run's episodes in metrics.csv; report.md shows the first run
    labels = {r["controller"] for r in csv.DictReader(io.StringIO((out / "metrics.csv").read_text()))}
    assert labels == {"passive", "lqr", "one", "ppo#0", "ppo#1", "ppo#2"}
    assert "ppo#0" in (out / "report.md").read_text() and "ppo#1" not in (out / "report.md").read_text()
    # the per-episode table: one row per run x condition x seed, with the run's training seed
    rows = list(csv.DictReader(io.StringIO((out / "scores.csv").read_text())))
    assert list(rows[0]) == list(SCORES_COLUMNS)
    ppo = [r for r in rows if r["controller"] == "ppo"]
    assert len(ppo) == 3 * 2 * 2
    assert {(r["run"], r["training_seed"]) for r in ppo} == {("0", "10"), ("1", "12"), ("2", "20")}
    assert {r["algorithm"] for r in ppo} == {"ppo"} and {r["observation"] for r in ppo} == {"sensors"}
    lqr = [r for r in rows if r["controller"] == "lqr"]
    assert {r["algorithm"] for r in lqr} == {"lqr"} and {r["training_seed"] for r in lqr} == {""}
    by = {(r["controller"], r["run"], r["condition"], int(r["eval_seed"])): float(r["score"]) for r in rows}
    seeds = {c["name"]: c["seeds"] for c in b["suite"]["conditions"]}
    assert [by[("ppo", "2", "step", s)] for s in seeds["step"]] == b["scores"]["ppo#2"]["step"]
    # the public writer: the same table from leaderboard.json, filtered, and never over a file unasked
    dst = out.parent / "rl_protocol" / "scores.csv"
    write_scores_csv(out / "leaderboard.json", dst, controllers=["ppo"])
    assert list(csv.DictReader(io.StringIO(dst.read_text()))) == ppo
    with pytest.raises(ValueError, match="exists"):
        write_scores_csv(b, dst)
    assert scores_csv_text([b, b], controllers=["lqr"]).count("\n") == 1 + 2 * len(lqr)


@pytest.mark.parametrize("models, match", [
    (["ppo={root}/nothing/run*/model.zip"], "the glob matches no file"),
    (["ppo={p0}", "ppo={p0}"], "are the same file"),
    (["ppo={p0}", "ppo={copy}"], "identical bytes"),
    (["ppo={p0}", f"ppo={V0}"],
     "on different env ids: .* on 'hyperloop_env/HyperloopPod-v1', .*sac.* on 'hyperloop_env/HyperloopPod-v0'"),
    (["ppo={p0}", f"ppo={PREVIEW}"], "in different observation modes: .* in 'sensors', .* in 'state \\+ 0.5 s preview'"),
    (["lqr={p0}"], "two rows are named 'lqr': the model's NAME collides with a controller row"),
    (["a#1={p0}"], "reserved for run labels"),
    (["{p0}", "{p1}"], "two rows are named 'model'"),
    (["{root}/ppo/run*/model.zip"], "a glob needs a NAME"),
])
def test_bad_runs_are_refused_before_any_work(runs, capsys, models, match):
    copy = runs.root / "copy" / "model.zip"
    if not copy.exists():
        copy.parent.mkdir()
        shutil.copytree(runs.paths[0].parent, copy.parent, dirs_exist_ok=True)
    out = runs.root / "refused"
    args = ["--suite", str(runs.suite), "--controllers", "", "--out", str(out), "--no-progress"]
    for m in models:
        args += ["--model", m.format(root=runs.root, p0=runs.paths[0], p1=runs.paths[1], copy=copy)]
    with pytest.raises(SystemExit) as e:
        benchmark.main(args)
    assert e.value.code == 2
    err = capsys.readouterr().err
    import re

    assert re.search(match, err), err
    assert not out.exists()
