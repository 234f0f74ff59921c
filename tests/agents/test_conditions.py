"""Training on a mixture of conditions (agents.conditions.ConditionMixVecEnv)."""

from __future__ import annotations

import numpy as np
import pytest

import hyperloop_env
from agents.conditions import TRAINING_SEED_LIMIT, ConditionMixVecEnv, resolve_conditions
from hyperloop_env.benchmark.suite import load_suite

SHORT = {"episode_s": 0.1}  # 20 control steps per episode


def test_suite_conditions_resolve_to_env_arguments():
    conds = resolve_conditions("suite:standard")
    assert conds == [c.env_kwargs for c in load_suite("standard").conditions]
    assert resolve_conditions(None) is None
    assert resolve_conditions([{"speed_m_s": 50.0}]) == [{"speed_m_s": 50.0}]
    for bad in ("standard", [], [3], {"speed_m_s": 5}):
        with pytest.raises(ValueError):
            resolve_conditions(bad)


def test_groups_change_condition_at_the_end_of_their_episode():
    conds = [{"speed_m_s": 50.0}, {"speed_m_s": 250.0}, {"scenario": "step_1mm"}]
    v = ConditionMixVecEnv(hyperloop_env.POD_ID, SHORT, conds, n_envs=4, group_size=2, seed=3)
    obs = v.reset()
    assert obs.shape == (4,) + v.observation_space.shape
    assert v.condition_counts.sum() == 2
    first = [k for k, _ in v.groups]
    A = np.zeros((4,) + v.action_space.shape, dtype=np.float32)
    for t in range(1, 21):
        v.step_async(A)
        obs, rew, done, infos = v.step_wait()
        assert rew.dtype == np.float32 and rew.shape == (4,) and len(infos) == 4
        if t < 20:
            assert not done.any()
    assert done.all()  # the time limit: every pod's episode ends, and its group draws again
    for info in infos:
        assert info["TimeLimit.truncated"] is True and info["terminal_observation"].shape == v.observation_space.shape
    assert v.condition_counts.sum() == 4
    assert obs.shape == (4,) + v.observation_space.shape and np.all(np.isfinite(obs))
    # the pool reuses built envs: at most one per condition per group here
    assert sum(len(x) for x in v._pool.values()) + len(v.groups) <= 2 * len(conds)
    assert len(first) == 2
    v.close()


def test_draws_follow_the_seed_and_stay_below_the_evaluation_seeds(monkeypatch):
    from hyperloop_env.envs.sb3 import SB3VecEnvAdapter
    from hyperloop_env.metrics.evaluation import EVAL_SEED_BASE

    conds = [{"speed_m_s": s} for s in (50.0, 100.0, 150.0, 200.0)]
    seen = []
    orig = SB3VecEnvAdapter.seed

    def spy(self, seed=None):
        seen.append(seed)
        return orig(self, seed)

    monkeypatch.setattr(SB3VecEnvAdapter, "seed", spy)

    def draws(seed):
        seen.clear()
        v = ConditionMixVecEnv(hyperloop_env.POD_ID, SHORT, conds, n_envs=2, group_size=1, seed=seed)
        v.reset()
        ks = [k for k, _ in v.groups]
        v.close()
        return ks, [s for s in seen if s != 0]  # 0: the seed every built env starts with

    a, b, c = draws(5), draws(5), draws(6)
    assert a == b and a != c
    assert a[1] and all(0 <= s < TRAINING_SEED_LIMIT <= EVAL_SEED_BASE for s in a[1] + c[1])


def test_a_residual_group_starts_from_its_base_controller():
    conds = [{}, {"sensor_delay_steps": 1}]
    v = ConditionMixVecEnv(hyperloop_env.POD_ID, SHORT, conds, n_envs=2, group_size=1, seed=0,
                           residual=("lead_pd", 0.1, 0.5))
    v.reset()
    A = np.ones((2,) + v.action_space.shape, dtype=np.float32)
    v.step_async(A)
    _, rew_full, _, _ = v.step_wait()
    assert np.all(np.isfinite(rew_full))
    assert all(g.venv.penalty == 0.5 for _, g in v.groups)
    v.close()


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="multiple of the group size"):
        ConditionMixVecEnv(hyperloop_env.POD_ID, SHORT, [{}], n_envs=3, group_size=2)
    with pytest.raises(ValueError, match="at least one"):
        ConditionMixVecEnv(hyperloop_env.POD_ID, SHORT, [], n_envs=2, group_size=1)
    with pytest.raises(ValueError, match="weights"):
        ConditionMixVecEnv(hyperloop_env.POD_ID, SHORT, [{}, {}], n_envs=2, group_size=1, weights=[1, -1])


def test_the_default_training_config_is_the_residual_on_lqg_over_the_suite():
    from agents import config as cfg
    from agents.train.common import DEFAULT_ALGO

    assert DEFAULT_ALGO == "ppo"
    hp = cfg.load_hyperparams("ppo", hyperloop_env.POD_ID)
    suite = load_suite("standard")
    assert hp["conditions"] == [c.env_kwargs for c in suite.conditions]  # resolved from "suite:standard"
    assert hp["residual"] and hp["residual_base"] == "lqg" and hp["benchmark_suite"] == "standard"
    assert hp["n_envs"] % hp["condition_group_size"] == 0
    with pytest.raises(ValueError, match="conditions"):
        cfg.validate_hyperparams("ppo", dict(hp, conditions="standard"), {})


def test_condition_weights_by_name_list_and_errors():
    """condition_weights: a mapping of the suite's names (unnamed ones weigh 1) or a list; bad ones are refused
    naming the key before any work."""
    from agents.config import validate_hyperparams
    from hyperloop_env.benchmark.suite import load_suite

    names = [c.name for c in load_suite("standard").conditions]
    base = {"conditions": "suite:standard", "n_envs": 8, "condition_group_size": 8}
    hp = validate_hyperparams("ppo", {**base, "condition_weights": {"roughness_x4": 3, "flat_track": 0}})
    w = hp["condition_weights"]
    assert len(w) == len(names) == len(hp["conditions"])
    assert w[names.index("roughness_x4")] == 3.0 and w[names.index("flat_track")] == 0.0
    assert w[names.index("nominal")] == 1.0
    assert validate_hyperparams("ppo", {**base, "condition_weights": [2.0] * len(names)})["condition_weights"] \
        == [2.0] * len(names)
    for bad, match in (({"nominall": 2}, "unknown: nominall"), ([1.0, 2.0], f"expected {len(names)} numbers"),
                       ([-1.0] * len(names), "finite numbers >= 0"), ("often", "a list of numbers")):
        with pytest.raises(ValueError, match=match):
            validate_hyperparams("ppo", {**base, "condition_weights": bad})
    with pytest.raises(ValueError, match="without conditions"):
        validate_hyperparams("ppo", {"condition_weights": [1.0]})
    assert validate_hyperparams("ppo", {"conditions": [{}, {}], "condition_weights": [np.int64(1), 2.5]})[
        "condition_weights"] == [1.0, 2.5]
    with pytest.raises(ValueError, match="residual_observe_base: needs residual: true"):
        validate_hyperparams("ppo", {"residual_observe_base": True})
    with pytest.raises(ValueError, match="needs conditions: 'suite:NAME'"):
        validate_hyperparams("ppo", {"conditions": [{}, {}], "condition_weights": {"a": 1}})


def test_condition_weights_reach_the_mixture():
    from agents.train.envs import make_train_env
    from agents.config import validate_hyperparams

    hp = validate_hyperparams("ppo", {"conditions": [{"speed_m_s": 50.0}, {"speed_m_s": 250.0}],
                                      "condition_weights": [0.0, 1.0], "n_envs": 2, "condition_group_size": 1,
                                      "env_kwargs": dict(SHORT), "normalize": False})
    venv = make_train_env("ppo", hyperloop_env.POD_ID, hp, seed=0)
    mix = venv.venv if hasattr(venv, "venv") else venv
    np.testing.assert_allclose(mix.weights, [0.0, 1.0])
    venv.close()


def test_paired_reward_is_the_gain_over_the_base_alone_on_the_same_track():
    """residual_paired_reward: each pod's reward minus its twin's, the twin running the base alone on the same
    seed. A zero residual is the base itself, so the difference is exactly 0; a residual's difference is its
    reward minus the base's own rollout of that track, computed independently here."""
    conds = [{"speed_m_s": 100.0}, {"sensor_delay_steps": 1}]
    kw = dict(SHORT, observe="sensors")
    mix = ConditionMixVecEnv(hyperloop_env.POD_ID, kw, conds, n_envs=4, group_size=2, seed=3,
                             residual=("lqg", 0.1, 0.5), paired=True)
    mix.reset()
    zero = np.zeros((4,) + mix.action_space.shape, dtype=np.float32)
    for _ in range(30):
        mix.step_async(zero)
        _, rew, _, _ = mix.step_wait()
        assert np.all(rew == 0.0)
    mix.close()

    # one group of two pods, a random residual over two episodes: against the same draws run by hand, with the
    # residual unpaired and with the base alone (a residual of scale 0); no penalty, whose share the
    # difference keeps
    rng = np.random.default_rng(0)
    acts = np.clip(rng.normal(0.0, 0.3, (40, 2) + mix.action_space.shape), -1, 1).astype(np.float32)

    def run(paired_env: bool):
        m = ConditionMixVecEnv(hyperloop_env.POD_ID, kw, conds[:1], n_envs=2, group_size=2, seed=5,
                               residual=("lqg", 0.1, 0.0), paired=paired_env)
        m.reset()
        out = []
        for a in acts:
            m.step_async(a)
            out.append(m.step_wait()[1])
        m.close()
        return np.array(out)

    paired, unpaired = run(True), run(False)
    # the base alone on the same draws: a residual of 0 without the penalty's charge
    m = ConditionMixVecEnv(hyperloop_env.POD_ID, kw, conds[:1], n_envs=2, group_size=2, seed=5,
                           residual=("lqg", 0.0, 0.0), paired=False)
    m.reset()
    base = np.array([(m.step_async(a), m.step_wait()[1])[1] for a in acts])
    m.close()
    np.testing.assert_allclose(paired, unpaired - base, rtol=1e-5, atol=1e-6)
    assert np.std(paired) < 0.1 * np.std(unpaired)  # the roughness's variance is what the difference removes


def test_paired_reward_needs_a_residual_and_conditions():
    from agents.config import validate_hyperparams

    for hp in ({"residual_paired_reward": True}, {"residual_paired_reward": True, "residual": True},
               {"residual_paired_reward": True, "conditions": [{}]}):
        with pytest.raises(ValueError, match="residual_paired_reward: needs residual: true and conditions"):
            validate_hyperparams("ppo", hp)
    with pytest.raises(ValueError, match="paired: needs a residual"):
        ConditionMixVecEnv(hyperloop_env.POD_ID, SHORT, [{}], n_envs=1, group_size=1, paired=True)
    assert validate_hyperparams("ppo", {"residual_paired_reward": True, "residual": True, "conditions": [{}]})[
        "residual_paired_reward"] is True


def test_the_default_pairing_leaves_with_the_residual_or_the_mixture():
    """The default file pairs its residual mixture's rewards; a config that turns the residual or the mixture off
    trains unpaired (no error about a key it never set), while a config that asks for pairing without them is
    refused."""
    from agents import config as cfg

    assert cfg.load_hyperparams("ppo", hyperloop_env.POD_ID)["residual_paired_reward"] is True
    for user in ({"residual": False}, {"conditions": None}):
        assert cfg.load_hyperparams("ppo", hyperloop_env.POD_ID, dict(user))["residual_paired_reward"] is False
    with pytest.raises(ValueError, match="residual_paired_reward: needs residual: true and conditions"):
        cfg.load_hyperparams("ppo", hyperloop_env.POD_ID, {"conditions": None, "residual_paired_reward": True})


class _Push:
    """A base controller that holds every actuator at +1 (the pod soon leaves its valid range)."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(obs)
        return np.ones(obs.shape[:-1] + (4,), dtype=np.float32), None


def test_paired_reward_at_early_ends():
    """A twin that ends early alone does not hand its termination penalty to its pod; a pod that ends early
    carries its own; ended together, the penalties cancel."""
    kw = {"episode_s": 1.0, "actuators": "ideal"}  # ±1 = 50 kN: a +1 pod leaves its travel range

    def run(scale, action):
        m = ConditionMixVecEnv(hyperloop_env.POD_ID, kw, [{}], n_envs=1, group_size=1, seed=0,
                               residual=(_Push(), scale, 0.0), paired=True)
        m.reset()
        rews, dones, twin_ends = [], [], []
        for _ in range(m.limits[0]):
            m.step_async(np.full((1, 4), action, dtype=np.float32))
            _, r, d, _ = m.step_wait()
            rews.append(float(r[0]))
            dones.append(bool(d[0]))
            twin_ends.append(bool(m.groups[0][1]._twin_start[0]))
        m.close()
        return np.array(rews), np.array(dones), np.array(twin_ends)

    # the pod is the base (+1), so both end together, at every early end: the difference is 0 throughout
    rews, dones, _ = run(0.0, 0.0)
    assert dones[:-1].any(), "the +1 base should end an episode early"
    assert np.all(rews == 0.0)
    # the pod holds 0 (base + 1 x -1), the twin +1 ends early alone: no penalty spike reaches the pod
    rews, dones, twin_ends = run(1.0, -1.0)
    assert not dones[:-1].any() and twin_ends[:-1].any()
    # a penalty would be 50 per step left (thousands here); the twin's own rewards under +1 reach ~100
    assert np.max(np.abs(rews)) < 500.0, np.max(np.abs(rews))
    # the pod pushes +1 (base 0 would need another base): its own early end carries its penalty
    m = ConditionMixVecEnv(hyperloop_env.POD_ID, kw, [{}], n_envs=1, group_size=1, seed=0,
                           residual=("passive", 1.0, 0.0), paired=True)
    m.reset()
    seen = []
    for _ in range(m.limits[0]):
        m.step_async(np.ones((1, 4), dtype=np.float32))
        _, r, d, _ = m.step_wait()
        seen.append((float(r[0]), bool(d[0])))
    m.close()
    first_end = next(i for i, (_, d) in enumerate(seen) if d)
    assert first_end < len(seen) - 1 and seen[first_end][0] < -50.0 * (len(seen) - first_end - 1) * 0.9


def test_pairing_reaches_the_mixture_and_old_pickles_resume():
    from agents.config import validate_hyperparams
    from agents.train.envs import make_train_env

    hp = validate_hyperparams("ppo", {"conditions": [{}], "residual": True, "residual_base": "lqg",
                                      "residual_paired_reward": True, "n_envs": 2, "condition_group_size": 2,
                                      "env_kwargs": dict(SHORT), "normalize": False})
    venv = make_train_env("ppo", hyperloop_env.POD_ID, hp, seed=0)
    mix = venv.venv if hasattr(venv, "venv") else venv
    assert mix.paired and all(g.twin is not None for lst in mix._pool.values() for g in lst)
    venv.close()
    # a mixture pickled before the pairing existed (a checkpoint's) lacks its attributes: it resumes unpaired
    old = ConditionMixVecEnv(hyperloop_env.POD_ID, SHORT, [{}], n_envs=1, group_size=1, residual=("lqg", 0.1))
    old.reset()
    for obj in [old] + [g for lst in old._pool.values() for g in lst] + [g for _, g in old.groups]:
        for name in ("paired", "twin", "twin_base", "_twin_obs", "_twin_start", "_twin_rew", "_steps"):
            obj.__dict__.pop(name, None)
    for _ in range(25):  # past a group restart (20 steps), which takes from the pool
        old.step_async(np.zeros((1, 4), dtype=np.float32))
        assert np.all(np.isfinite(old.step_wait()[1]))
    old.close()
