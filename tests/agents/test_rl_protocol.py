"""The RL protocol (agents.rl_protocol): its methods, the passive twin, in-training curves and their aggregation."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
from scipy.stats import trim_mean

import hyperloop_env
from agents.config import load_hyperparams
from agents.conditions import ConditionMixVecEnv
from agents.rl_protocol import METHODS
from agents.rl_protocol.cli import main as protocol_main
from agents.rl_protocol.curves import aggregate_curves, read_curve, run_curve
from agents.train.training import CURVE_COLUMNS, curve_conditions

SHORT = {"episode_s": 0.1}


@pytest.mark.parametrize("name", sorted(METHODS))
def test_every_method_config_loads_and_learns_the_whole_controller_where_it_says(name):
    m = METHODS[name]
    hp = load_hyperparams(m.algo, hyperloop_env.POD_ID, m.config)
    assert hp["conditions"], "trained on the suite's mixture"
    assert hp["eval_conditions"] == ["nominal", "roughness_x4", "sensor_delay_4", "step_1mm"]
    if name == "ppo_residual":
        assert hp["residual"] and hp["residual_base"] == "lqg" and hp["residual_paired_reward"]
        return
    assert not hp["residual"] and hp["paired_twin"] == "passive"
    want = {"sensors": ("sensors", 0.0), "preview": ("state", 0.5)}[m.observation]
    assert (hp["env_kwargs"]["observe"], float(hp["env_kwargs"].get("preview_s", 0.0))) == want


def test_config_errors_name_the_key(tmp_path):
    bad = tmp_path / "bad.yml"
    bad.write_text("eval_conditions: [nominal, no_such_condition]\n")
    with pytest.raises(ValueError, match="eval_conditions.*no_such_condition"):
        load_hyperparams("ppo", hyperloop_env.POD_ID, bad)
    # a bad benchmark_suite beside eval_conditions is named, not an uncaught SuiteError (found by the config fuzzer)
    bad.write_text("eval_conditions: [nominal]\nbenchmark_suite: '3e-4'\n")
    with pytest.raises(ValueError, match=r"^.*bad.yml: .*(eval_conditions|benchmark_suite)"):
        load_hyperparams("ppo", hyperloop_env.POD_ID, bad)
    bad.write_text("paired_twin: passive\n")  # ppo.yml's default is a residual: its twin is its base
    with pytest.raises(ValueError, match="paired_twin"):
        load_hyperparams("ppo", hyperloop_env.POD_ID, bad)


def test_passive_twin_reward_is_the_gain_over_passive_on_the_same_track():
    """paired_twin="passive": each pod's reward minus a passive twin's on the same condition and seed. The zero
    action is passive, so its paired reward is exactly 0; a random policy's is its unpaired reward minus
    passive's own rollout of the same draws, computed independently here."""
    conds = [{"speed_m_s": 100.0}]
    kw = dict(SHORT, observe="sensors")
    rng = np.random.default_rng(1)
    # with the preview too (the observation passive's own checks would refuse: the twin needs none)
    m = ConditionMixVecEnv(hyperloop_env.POD_ID, dict(SHORT, observe="state", preview_s=0.5), conds, n_envs=2,
                           group_size=2, seed=5, twin="passive")
    m.reset()
    m.step_async(np.zeros((2, 4), dtype=np.float32))
    assert np.all(m.step_wait()[1] == 0.0)
    m.close()

    def run(actions, twin):
        m = ConditionMixVecEnv(hyperloop_env.POD_ID, kw, conds, n_envs=2, group_size=2, seed=5, twin=twin)
        m.reset()
        out = [(m.step_async(a), m.step_wait()[1])[1] for a in actions]
        m.close()
        return np.array(out)

    shape = (30, 2, 4)
    zero = np.zeros(shape, dtype=np.float32)
    assert np.all(run(zero, "passive") == 0.0)
    acts = np.clip(rng.normal(0.0, 0.3, shape), -1, 1).astype(np.float32)
    np.testing.assert_allclose(run(acts, "passive"), run(acts, None) - run(zero, None), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="twin"):
        ConditionMixVecEnv(hyperloop_env.POD_ID, kw, conds, n_envs=2, group_size=2, residual=("lqg", 0.1),
                           twin="passive")


def test_condition_scaled_reward_is_the_paired_gain_over_the_conditions_passive_cost():
    """paired_scale "condition": each step's paired reward divided by the condition's passive cost per pod-step, as
    measured on the calibration episode: checked against unpaired rollouts and an independent passive episode; on a
    track that starts flat (the 1 mm step) the scaled rewards stay of the order of the episode's share of passive's
    cost (the running mean this replaced divided by a near-zero cost there: rewards of 1e8)."""
    from agents.conditions import CALIBRATION_SEED

    conds = [{"speed_m_s": 100.0}]
    kw = dict(SHORT, observe="sensors")
    rng = np.random.default_rng(2)

    def run(actions, twin, scale=None, conds=conds, kw=kw):
        m = ConditionMixVecEnv(hyperloop_env.POD_ID, kw, conds, n_envs=2, group_size=2, seed=5, twin=twin,
                               scale=scale)
        m.reset()
        out = [(m.step_async(a), m.step_wait()[1])[1] for a in actions]
        cost = m.condition_cost
        m.close()
        return np.array(out, dtype=np.float64), cost

    shape = (15, 2, 4)  # within the 0.1 s episode (20 steps): no early end, no new episode
    zero = np.zeros(shape, dtype=np.float32)
    acts = np.clip(rng.normal(0.0, 0.3, shape), -1, 1).astype(np.float32)
    (own, _), (passive, _) = run(acts, None), run(zero, None)
    scaled, cost = run(acts, "passive", "condition")
    # the calibration: passive on CALIBRATION_SEED for the whole (20-step) episode, by hand
    env = gym.make(hyperloop_env.POD_ID, **kw, **conds[0])
    seen = []
    for pod in range(2):
        env.reset(seed=CALIBRATION_SEED + pod)
        for _ in range(20):
            _, r, term, trunc, info = env.step(np.zeros(4, dtype=np.float32))
            seen.append(-(r - info["reward_terms"]["termination"]))
    env.close()
    assert cost[0] == pytest.approx(np.mean(seen), rel=1e-5)
    np.testing.assert_allclose(scaled, (own - passive) / cost[0], rtol=2e-4, atol=1e-6)
    assert np.all(run(zero, "passive", "condition")[0] == 0.0)
    # a track that starts flat: a random policy's scaled rewards over a whole episode stay bounded
    flat = dict(kw, scenario="step_1mm", episode_s=0.5)
    acts = np.clip(rng.normal(0.0, 0.3, (100, 2, 4)), -1, 1).astype(np.float32)
    r, cost = run(acts, "passive", "condition", conds=[{}], kw=flat)
    assert cost[0] > 0 and np.max(np.abs(r)) < 1e4 and abs(float(np.mean(r))) < 1e3
    with pytest.raises(ValueError, match="scale"):
        ConditionMixVecEnv(hyperloop_env.POD_ID, kw, conds, n_envs=2, group_size=2, scale="condition")
    with pytest.raises(ValueError, match="scale"):
        ConditionMixVecEnv(hyperloop_env.POD_ID, kw, conds, n_envs=2, group_size=2, twin="passive", scale="x")


def test_paired_scale_config_needs_a_paired_reward(tmp_path):
    bad = tmp_path / "bad.yml"
    bad.write_text("residual: false\nresidual_paired_reward: false\nconditions: suite:standard\n"
                   "paired_scale: condition\n")
    with pytest.raises(ValueError, match="paired_scale"):
        load_hyperparams("ppo", hyperloop_env.POD_ID, bad)
    bad.write_text("paired_scale: everything\n")
    with pytest.raises(ValueError, match="paired_scale"):
        load_hyperparams("ppo", hyperloop_env.POD_ID, bad)
    bad.write_text("residual: false\nresidual_paired_reward: false\npaired_twin: passive\npaired_scale: condition\n")
    assert load_hyperparams("ppo", hyperloop_env.POD_ID, bad)["paired_scale"] == "condition"


def test_curve_conditions_are_the_suites_over_the_run_env_kwargs():
    hp = load_hyperparams("ppo", hyperloop_env.POD_ID, METHODS["ppo_preview"].config)
    got = {name: (kw, sc) for name, kw, sc, base in curve_conditions(hyperloop_env.POD_ID, hp)}
    assert got["step_1mm"][1] == "step_1mm" and got["nominal"][1] == "roughness"
    assert got["sensor_delay_4"][0]["sensor_delay_steps"] == 4 and got["roughness_x4"][0]["roughness_A_m"] == 4e-6
    assert all(kw["observe"] == "state" and kw["preview_s"] == 0.5 for kw, _ in got.values())


def _ep(ctrl, cond, seed, wk, term="time_limit"):
    return SimpleNamespace(controller=ctrl, scenario=cond, seed=seed, wk_rms_m_s2=wk, termination=term)


def test_curve_scores_and_their_iqm_over_runs_against_a_hand_computation(tmp_path):
    conds = [SimpleNamespace(name="a"), SimpleNamespace(name="b")]
    seeds = [10, 11]
    # passive 2.0 / 4.0, best reference 1.0 / 2.0: score = (P - x) / (P - B)
    anchors = [_ep("passive", "a", s, 2.0) for s in seeds] + [_ep("passive", "b", s, 4.0) for s in seeds]
    anchors += [_ep("lqg", "a", s, 1.0) for s in seeds] + [_ep("lqg", "b", s, 2.0) for s in seeds]
    anchors += [_ep("mpc", "a", s, 1.5) for s in seeds] + [_ep("mpc", "b", s, 3.0) for s in seeds]
    rng = np.random.default_rng(0)
    runs, hand = {}, {}
    for r in range(4):
        path = tmp_path / f"curve{r}.csv"
        lines = [",".join(CURVE_COLUMNS)]
        for steps in (100, 200):
            for c, (P, B) in (("a", (2.0, 1.0)), ("b", (4.0, 2.0))):
                for s in seeds:
                    x = float(rng.uniform(B, P))
                    term = "gap_range" if (r, steps, c, s) == (3, 200, "b", 11) else "time_limit"
                    lines.append(f"{steps},{c},{s},{x!r},{term},2026-12-21T00:00:00")
                    hand.setdefault(steps, {}).setdefault(r, []).append(-1.0 if term != "time_limit"
                                                                        else (P - x) / (P - B))
        lines.append("300,a,10,0.5")  # a line cut short by a kill, and a step without every episode
        path.write_text("\n".join(lines) + "\n")
        runs[f"run{r}"] = run_curve(read_curve(path), anchors, conds, "passive", ["lqg", "mpc"])
    assert all(set(c) == {100, 200} for c in runs.values())
    rows = aggregate_curves(runs, reps=200)
    assert [r["num_timesteps"] for r in rows] == [100, 200]
    for row in rows:
        flat = np.concatenate([hand[row["num_timesteps"]][r] for r in range(4)])
        assert row["iqm"] == pytest.approx(trim_mean(flat, 0.25), rel=1e-12)
        assert row["iqm_low"] <= row["iqm"] <= row["iqm_high"] and row["runs"] == 4
        per_run = [trim_mean(hand[row["num_timesteps"]][r], 0.25) for r in range(4)]
        assert row["run_iqm_min"] == pytest.approx(min(per_run)) and row["run_iqm_max"] == pytest.approx(max(per_run))


def test_cli_refuses_bad_input_before_any_work(tmp_path, capsys):
    for argv, what in ((["--methods", "ppo_sensors,bogus"], "bogus"), (["--runs", "0"], "--runs"),
                       (["--stage", "train,fly"], "fly"), (["--num-cpus", "100000"], "--num-cpus")):
        with pytest.raises(SystemExit) as e:
            protocol_main([*argv, "--out", str(tmp_path / "p")])
        assert e.value.code == 2 and what in capsys.readouterr().err
    assert not (tmp_path / "p").exists()
    # nothing trained yet: the curves stage says so and writes nothing
    assert protocol_main(["--out", str(tmp_path / "p"), "--stage", "curves"]) == 1
    assert "no finished run" in capsys.readouterr().err and not (tmp_path / "p").exists()
