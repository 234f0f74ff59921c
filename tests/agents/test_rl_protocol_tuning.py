"""The protocol's optuna tuning (agents.rl_protocol.tuning): its spaces, its trial configs, the study's logic."""

from __future__ import annotations

import csv
from pathlib import Path
from types import SimpleNamespace

import optuna
import pytest
import yaml

import hyperloop_env
from agents.config import load_hyperparams
from agents.rl_protocol import METHODS
from agents.rl_protocol import tuning
from agents.rl_protocol.cli import main as protocol_main
from agents.rl_protocol.methods import CURVE_CONDITIONS
from agents.train.training import CURVE_COLUMNS

PURE = sorted(n for n in METHODS if n != "ppo_residual")


def _extreme(space: dict, which: int) -> dict:
    """Every parameter at its low (0) or high (-1) end."""
    out = {}
    for k, (kind, arg) in space.items():
        v = arg[which]
        out[k] = int(v) if kind == "int" else v
    return out


@pytest.mark.parametrize("name", PURE)
@pytest.mark.parametrize("which", (0, -1))
def test_every_sampled_config_passes_the_config_checks(name, which, tmp_path):
    space = tuning.search_space(name)
    assert ("frame_stack" in space) == (METHODS[name].observation == "sensors")
    values = tuning.sample_overrides(optuna.trial.FixedTrial(_extreme(space, which)), space)
    doc = tuning.trial_config(name, values, timesteps=200_000)
    path = tmp_path / "c.yml"
    path.write_text(yaml.safe_dump(doc))
    hp = load_hyperparams(METHODS[name].algo, hyperloop_env.POD_ID, path)
    assert hp["n_timesteps"] == 200_000 and hp["eval_freq"] == 50_000
    assert hp["eval_seeds"] == list(tuning.VALIDATION_SEEDS) and hp["eval_conditions"] == list(CURVE_CONDITIONS)
    assert not hp["residual"]
    assert hp["paired_twin"] == (None if values["paired_twin"] == "none" else "passive")
    assert f"[{values['width']}, {values['width']}]" in hp["policy_kwargs"]
    for k in ("learning_rate", "gamma"):
        assert hp[k] == pytest.approx(values[k])
    # the protocol-ready form keeps the method's own run length and curve seeds
    own = load_hyperparams(METHODS[name].algo, hyperloop_env.POD_ID, METHODS[name].config)
    ready = tuning.trial_config(name, values)[hyperloop_env.POD_ID]
    assert ready["n_timesteps"] == own["n_timesteps"] and ready["eval_seeds"] == own["eval_seeds"]


def test_validation_seeds_are_disjoint_from_training_curves_and_suites():
    from agents.conditions import TRAINING_SEED_LIMIT
    from hyperloop_env.benchmark.suite import load_suite

    suite = load_suite("standard")
    suite_seeds = {s for c in suite.conditions for s in c.seeds}
    curve_seeds = {1_000_000, 1_000_001}
    for s in tuning.VALIDATION_SEEDS:
        assert s >= TRAINING_SEED_LIMIT and s not in curve_seeds and s not in suite_seeds


def test_residual_is_not_tuned_and_the_cli_says_so_before_any_work(tmp_path, capsys):
    with pytest.raises(ValueError, match="ppo_residual"):
        tuning.search_space("ppo_residual")
    with pytest.raises(SystemExit) as e:
        protocol_main(["--stage", "tune", "--methods", "ppo_residual", "--out", str(tmp_path / "o"),
                       "--work", str(tmp_path / "w")])
    assert e.value.code == 2 and "ppo_residual" in capsys.readouterr().err
    for argv, what in ((["--trials", "0"], "--trials"), (["--tune-timesteps", "10"], "--tune-timesteps")):
        with pytest.raises(SystemExit) as e:
            protocol_main(["--stage", "tune", "--methods", "ppo_preview", *argv, "--out", str(tmp_path / "o")])
        assert e.value.code == 2 and what in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and not (tmp_path / "w").exists()


def _fake_anchors(ctrl, _name, env_id, kwargs, scenario, seeds, in_worker=False):
    wk = {"passive": 2.0}.get(ctrl, 1.0)  # every reference at 1.0: score = (2 - x) / (2 - 1) = 2 - x
    return [SimpleNamespace(seed=s, wk_rms_m_s2=wk, termination=None) for s in seeds], None


def test_study_scores_prunes_resumes_and_writes_its_tables(tmp_path, monkeypatch):
    calls = []

    def fake_train(run_parent, config, algo, log_path, on_eval, stop_after=None):
        """A 'training run' whose validation Wk is 2 - (its learning rate's rank in the space): no torch."""
        hp = yaml.safe_load(config.read_text())[hyperloop_env.POD_ID]
        calls.append(hp)
        lr_lo, lr_hi = tuning.SEARCH_SPACES[algo]["learning_rate"][1]
        quality = (hp["learning_rate"] - lr_lo) / (lr_hi - lr_lo)
        run = run_parent / "run"
        run.mkdir(parents=True)
        rows = [",".join(CURVE_COLUMNS)]
        for k, steps in enumerate(range(hp["eval_freq"], hp["n_timesteps"] + 1, hp["eval_freq"]), 1):
            for c in CURVE_CONDITIONS:
                for s in hp["eval_seeds"]:
                    rows.append(f"{steps},{c},{s},{2.0 - quality * k / 4},time_limit,2026-12-21T00:00:00")
            (run / "curve.csv").write_text("\n".join(rows) + "\n")
            if on_eval(tuning.read_curve(run / "curve.csv")):
                return -1
        return 0

    monkeypatch.setattr(tuning, "_train", fake_train)
    work, out = tmp_path / "w", tmp_path / "o"
    assert tuning.tune("ppo_preview", work, out, trials=8, timesteps=4000, evaluate=_fake_anchors) == 0
    with open(out / "tuning" / "ppo_preview" / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    states = [r["state"] for r in rows]
    assert len(rows) == 8 and set(states) <= {"COMPLETE", "PRUNED"} and states.count("COMPLETE") >= tuning.PRUNER_STARTUP
    # the objective is the last evaluation's IQM: here 2 - Wk = the learning rate's place in its range
    space_lr = tuning.SEARCH_SPACES["ppo"]["learning_rate"][1]
    for r in rows:
        if r["state"] == "COMPLETE":
            q = (float(r["learning_rate"]) - space_lr[0]) / (space_lr[1] - space_lr[0])
            assert float(r["value"]) == pytest.approx(q, rel=1e-4, abs=1e-5)
            assert int(r["last_step"]) == 4000
        else:
            assert int(r["last_step"]) < 4000
    best = max((r for r in rows if r["state"] == "COMPLETE"), key=lambda r: float(r["value"]))
    ready = yaml.safe_load((out / "tuning" / "ppo_preview" / "best.yml").read_text())[hyperloop_env.POD_ID]
    assert ready["learning_rate"] == pytest.approx(float(best["learning_rate"]), rel=1e-5)
    assert ready["n_timesteps"] == 3_000_000  # the method's own length: a config to run the protocol with
    meta = (out / "tuning" / "ppo_preview" / "search_space.json").read_text()
    assert "2000000" in meta and "timesteps_per_trial" in meta

    # a trial the tuner was stopped in is marked failed on the next start; the study goes on to the new total
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(
        str(work / "tune" / "ppo_preview" / "study.log")))
    study = optuna.load_study(study_name="ppo_preview", storage=storage)
    study.ask()  # left RUNNING, as by a kill
    n_before = len(calls)
    assert tuning.tune("ppo_preview", work, out, trials=9, timesteps=4000, evaluate=_fake_anchors) == 0
    assert len(calls) == n_before + 1
    with open(out / "tuning" / "ppo_preview" / "trials.csv") as f:
        states = [r["state"] for r in csv.DictReader(f)]
    assert states.count("FAIL") == 1 and len(states) == 10
    # the same study with another budget is refused before any trial
    with pytest.raises(ValueError, match="another budget.*timesteps_per_trial"):
        tuning.tune("ppo_preview", work, out, trials=11, timesteps=8000, evaluate=_fake_anchors)
    assert len(calls) == n_before + 1


def _fake_run(d, seed, wk):
    d.mkdir(parents=True)
    root = str(Path(__file__).resolve().parents[2])
    import zipfile

    with zipfile.ZipFile(d / "model.zip", "w") as z:
        z.writestr("data", f'{{"tensorboard_log": "{root}/runs/x/tb"}}')
        z.writestr("policy.pth", bytes([seed]) * 8)
    (d / "run.json").write_text(f'{{"env_id": "{hyperloop_env.POD_ID}", "seed": {seed}, "num_timesteps": 3000, '
                                f'"argv": ["--config", "{root}/agents/hyperparams/x.yml"]}}')
    (d / "done.json").write_text(f'{{"elapsed_s": {1.5 + seed}, "host": "h", "started": "2026-12-21T00:00:00"}}')
    rows = [",".join(CURVE_COLUMNS)]
    for steps in (100, 200):
        for c in CURVE_CONDITIONS:
            for s in (1_000_000, 1_000_001):
                rows.append(f"{steps},{c},{s},{wk if steps == 200 else 1.9},time_limit,2026-12-21T00:00:00")
    (d / "curve.csv").write_text("\n".join(rows) + "\n")


def test_ship_takes_the_best_curve_of_ten_runs_and_refuses_fewer(tmp_path, capsys):
    import json

    from agents.rl_protocol.curves import anchors
    from hyperloop_env.benchmark.suite import load_suite

    out, ship = tmp_path / "o", tmp_path / "models"
    out.mkdir()
    suite = load_suite("standard")
    anchors(out, suite.env_id, [suite.condition(n) for n in CURVE_CONDITIONS], [1_000_000, 1_000_001], suite.zero,
            suite.references, evaluate=_fake_anchors)
    wks = [1.5, 1.2, 1.8, 1.1, 1.6, 1.4, 1.3, 1.7, 1.25, 1.45]  # seed 3 ends best (score 2 - 1.1 = 0.9)
    for seed, wk in enumerate(wks[:9]):
        _fake_run(out / "runs" / "ppo_sensors" / f"ppo_seed{seed}", seed, wk)
    argv = ["--stage", "ship", "--methods", "ppo_sensors", "--out", str(out), "--ship-dir", str(ship)]
    assert protocol_main(argv) == 1
    assert "at least 10" in capsys.readouterr().err and not ship.exists()
    _fake_run(out / "runs" / "ppo_sensors" / "ppo_seed9", 9, wks[9])
    assert protocol_main(argv) == 0
    dest = ship / f"ppo_sensors_{hyperloop_env.POD_ID.split('/')[-1]}"
    rec = json.loads((dest / "ship.json").read_text())
    assert rec["chosen_run"] == "ppo_seed3" and rec["runs"] == 10 and rec["training_seed"] == 3
    assert rec["per_run"]["ppo_seed3"]["curve_iqm"] == pytest.approx(0.9)
    import zipfile

    with zipfile.ZipFile(dest / "model.zip") as z:
        assert z.read("policy.pth") == bytes([3]) * 8  # the weights untouched
        assert json.loads(z.read("data"))["tensorboard_log"] == "runs/x/tb"
    # no path of this machine ships: the repository root becomes relative
    assert json.loads((dest / "run.json").read_text())["argv"] == ["--config", "agents/hyperparams/x.yml"]
    assert protocol_main(argv) == 2  # shipped before: replaced only with --overwrite
    assert protocol_main([*argv, "--overwrite"]) == 0
    # what each run cost: runs.csv from run.json and the sweep's done.json
    from agents.rl_protocol.cli import write_run_table

    assert write_run_table(out, list(METHODS)) == 10
    with open(out / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["training_seed"] for r in rows] == [str(k) for k in range(10)]
    assert rows[3]["wall_s"] == "4.5" and rows[3]["env_steps_per_s"] == "667" and rows[3]["resumed_from"] == ""
    # a run the sweep resumed: its speed is over the steps its last attempt trained
    d = out / "runs" / "ppo_sensors" / "ppo_seed4"
    (d / "done.json").write_text('{"elapsed_s": 2.5, "host": "h", "started": "x", "resumed_from": 1000}')
    write_run_table(out, list(METHODS))
    with open(out / "runs.csv") as f:
        row = list(csv.DictReader(f))[4]
    steps = json.loads((d / "run.json").read_text())["num_timesteps"]
    assert row["resumed_from"] == "1000" and row["env_steps_per_s"] == f"{(steps - 1000) / 2.5:.0f}"
