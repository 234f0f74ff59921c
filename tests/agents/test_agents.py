"""Tests of the agents package: hyperparameter files, residual mode, trained-policy wrapper, train.py.

The end-to-end runs of ``python train.py`` are marked ``slow`` (tiny budgets: a few
hundred steps of 0.5 s episodes); ``pytest -m "not slow"`` skips them.
"""

from __future__ import annotations

import copy
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import hyperloop_env  # noqa: F401  (registers the ids)
from agents import config as cfg
from agents.policy import ObsNormalizer, TrainedPolicy, companion_files, detect_algo, load_policy
from agents.residual import ResidualPolicy, ResidualWrapper, VecResidualWrapper

POD = "hyperloop_env/HyperloopPod-v1"
QUARTER = "hyperloop_env/QuarterSuspension-v1"
REPO = Path(__file__).resolve().parents[2]
SHORT = {"episode_s": 0.5, "max_episode_steps": 100}


# --------------------------------------------------------------------------- config


@pytest.mark.parametrize("algo", cfg.ALGOS)
@pytest.mark.parametrize("env_id", [POD, QUARTER])
def test_default_hyperparams_load_and_build(algo, env_id):
    hp = cfg.load_hyperparams(algo, env_id)
    assert set(hp) <= cfg.accepted_keys(algo)
    assert set(cfg.TRAINING_KEYS) <= set(hp)
    kw = cfg.algo_kwargs(algo, hp, n_actions=4)
    assert isinstance(kw.get("policy_kwargs", {}), dict)
    assert not set(kw) & set(cfg.TRAINING_KEYS)


def test_default_sac_is_the_env_defaults():
    hp = cfg.load_hyperparams("sac", POD)
    assert hp["env_kwargs"] == {"actuators": "physical", "observe": "sensors", "scenario": "roughness"}
    assert hp["residual"] is False and hp["n_envs"] == 1
    assert 50_000 <= hp["n_timesteps"] <= 150_000


def test_unknown_key_is_rejected_by_name(tmp_path):
    with pytest.raises(ValueError, match="learning_rat"):
        cfg.load_hyperparams("sac", POD, {"learning_rat": 1e-3})
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump({POD: {"batch_size": 64, "not_a_key": 1}}))
    with pytest.raises(ValueError, match="not_a_key"):
        cfg.load_hyperparams("sac", POD, path)


def test_keys_of_another_algorithm_are_rejected():
    with pytest.raises(ValueError, match="n_epochs"):
        cfg.load_hyperparams("sac", POD, {"n_epochs": 5})  # a PPO argument
    with pytest.raises(ValueError, match="buffer_size"):
        cfg.load_hyperparams("ppo", POD, {"buffer_size": 10})  # an off-policy argument
    with pytest.raises(ValueError, match="tensorboard_log"):
        cfg.load_hyperparams("sac", POD, {"tensorboard_log": "x"})  # set by the trainer


def test_user_config_overrides_defaults(tmp_path):
    default = cfg.load_hyperparams("sac", POD)
    keyed = tmp_path / "keyed.yml"
    keyed.write_text(yaml.safe_dump({POD: {"batch_size": 64, "env_kwargs": {"episode_s": 1.0}}}))
    flat = tmp_path / "flat.yml"
    flat.write_text(yaml.safe_dump({"batch_size": 64, "env_kwargs": {"episode_s": 1.0}}))
    for path in (keyed, flat):
        hp = cfg.load_hyperparams("sac", POD, path)
        assert hp["batch_size"] == 64
        assert hp["env_kwargs"] == {**default["env_kwargs"], "episode_s": 1.0}  # merged, not replaced
        assert hp["gamma"] == default["gamma"]
    hp = cfg.load_hyperparams("sac", POD, flat, overrides={"batch_size": 32})
    assert hp["batch_size"] == 32


def test_config_without_the_env_and_bad_values():
    with pytest.raises(ValueError, match="no entry"):
        cfg.load_hyperparams("sac", POD, {QUARTER: {"batch_size": 64}})
    for key, value in [("n_timesteps", -5), ("frame_stack", 0), ("residual", "yes"), ("residual_scale", -1.0),
                       ("eval_seeds", []), ("normalize", "{'norm_obsx': True}"), ("policy_kwargs", "dict(")]:
        with pytest.raises(ValueError, match=key if key != "normalize" else "norm_obsx"):
            cfg.load_hyperparams("sac", POD, {key: value})
    with pytest.raises(FileNotFoundError):
        cfg.load_hyperparams("sac", POD, "/nonexistent/config.yml")


def test_zoo_style_values_are_parsed():
    hp = cfg.load_hyperparams("td3", POD, {"policy_kwargs": "dict(net_arch=[32, 32], activation_fn=nn.Tanh)",
                                           "learning_rate": "lin_1e-3", "n_timesteps": 1e3})
    assert hp["n_timesteps"] == 1000
    kw = cfg.algo_kwargs("td3", hp, n_actions=4)
    import torch

    assert kw["policy_kwargs"] == {"net_arch": [32, 32], "activation_fn": torch.nn.Tanh}
    assert kw["learning_rate"](1.0) == pytest.approx(1e-3) and kw["learning_rate"](0.5) == pytest.approx(5e-4)
    assert kw["action_noise"] is not None
    assert cfg.normalize_kwargs({"normalize": True, "gamma": 0.9}) == {"gamma": 0.9}
    assert cfg.normalize_kwargs({"normalize": False}) is None


# --------------------------------------------------------------------------- residual mode


def _run_with(env, actions_fn, steps, seed):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for t in range(steps):
        obs, *_ = env.step(actions_fn(obs, t))
        out.append(obs)
    return np.array(out)


def test_residual_scale_zero_is_lead_pd():
    baselines = pytest.importorskip("baselines")
    rng = np.random.default_rng(0)
    agent_actions = rng.uniform(-1, 1, size=(200, 4)).astype(np.float32)
    wrapped = ResidualWrapper(gym.make(POD), base="lead_pd", scale=0.0)
    got = _run_with(wrapped, lambda obs, t: agent_actions[t], 200, seed=3)
    ref_env = gym.make(POD)
    ctrl = baselines.make_controller("lead_pd", ref_env)
    starts = iter([True] + [False] * 1000)
    want = _run_with(ref_env, lambda obs, t: ctrl.predict(obs, episode_start=next(starts))[0], 200, seed=3)
    np.testing.assert_array_equal(got, want)
    # a second episode: the base controller restarts from rest
    again = _run_with(wrapped, lambda obs, t: agent_actions[t], 200, seed=3)
    np.testing.assert_array_equal(again, want)


class _ConstantController:
    """A stand-in base controller / model: a fixed action, counting its episode starts."""

    def __init__(self, value, n_act=4):
        self.value, self.n_act, self.starts, self.resets = float(value), n_act, 0, 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(obs)
        if episode_start is not None:
            self.starts += int(np.sum(episode_start))
        shape = (self.n_act,) if obs.ndim == 1 else (obs.shape[0], self.n_act)
        return np.full(shape, self.value, dtype=np.float32), state

    def reset(self):
        self.resets += 1


def test_residual_wrapper_adds_scaled_action_and_clips():
    base = _ConstantController(0.6)
    env = ResidualWrapper(gym.make(POD), base=base, scale=0.5)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0, -1.0, 0.2, 3.0], dtype=np.float32))
    np.testing.assert_allclose(info["env_action"], [1.0, 0.1, 0.7, 1.0], atol=1e-6)  # agent clipped to [-1, 1] first
    np.testing.assert_allclose(info["base_action"], 0.6)
    assert env.action_space == gym.make(POD).action_space
    assert base.starts == 1 and base.resets == 1
    with pytest.raises(ValueError, match="scale"):
        ResidualWrapper(gym.make(POD), base=base, scale=-0.1)


def test_vec_residual_scale_zero_is_lead_pd_on_native_vector_env():
    baselines = pytest.importorskip("baselines")
    from hyperloop_env.envs.sb3 import make_sb3_vec_env

    venv = VecResidualWrapper(make_sb3_vec_env(POD, n_envs=3, seed=5, **SHORT), base="lead_pd", scale=0.0)
    ref = make_sb3_vec_env(POD, n_envs=3, seed=5, **SHORT)
    ctrl = baselines.make_controller("lead_pd", ref)
    obs, ref_obs = venv.reset(), ref.reset()
    starts = np.ones(3, dtype=bool)
    for _ in range(150):  # past the end of the 100-step episodes (autoreset)
        obs, _, dones, _ = venv.step(np.ones((3, 4), dtype=np.float32))
        a, _ = ctrl.predict(ref_obs, episode_start=starts)
        ref_obs, _, ref_dones, _ = ref.step(a)
        starts = ref_dones
        np.testing.assert_array_equal(obs, ref_obs)
        np.testing.assert_array_equal(dones, ref_dones)


def test_residual_policy_combines_base_and_model():
    pol = ResidualPolicy(_ConstantController(0.5), _ConstantController(0.8), scale=0.4)
    a, _ = pol.predict(np.zeros(12, dtype=np.float32))
    assert a.shape == (4,) and a.dtype == np.float32
    np.testing.assert_allclose(a, 1.0)  # 0.8 + 0.4 * 0.5, clipped
    a, _ = ResidualPolicy(_ConstantController(-1.0), _ConstantController(0.1), 0.3).predict(np.zeros((5, 12)))
    assert a.shape == (5, 4)
    np.testing.assert_allclose(a, -0.2, atol=1e-6)


class _LinearModel:
    """A stand-in residual model: a fixed linear map of the observation it is given (records them)."""

    def __init__(self, n_in, seed=0):
        self.W = np.random.default_rng(seed).normal(size=(n_in, 4)) * 1e-3
        self.seen = []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(obs, dtype=np.float64)
        self.seen.append(obs.copy())
        return np.tanh(obs @ self.W).astype(np.float32), state


def test_the_base_acts_once_per_agent_action():
    """Without observe_base the base is called once per step, on the observation the agent acts on (never on
    an episode's final observation); with it, once per observation the agent sees."""
    from hyperloop_env.envs.sb3 import make_sb3_vec_env

    class Counting(_ConstantController):
        calls = 0

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            Counting.calls += 1
            return super().predict(obs, state, episode_start, deterministic)

    for observe_base, want in ((False, 150), (True, 151)):
        Counting.calls = 0
        venv = VecResidualWrapper(make_sb3_vec_env(POD, n_envs=2, seed=0, **SHORT), base=Counting(0.0),
                                  observe_base=observe_base)
        venv.reset()
        for _ in range(150):  # one autoreset at step 100
            venv.step(np.zeros((2, 4), dtype=np.float32))
        assert Counting.calls == want + (1 if observe_base else 0)  # + the copy's call on the final observations
        Counting.calls = 0
        env = ResidualWrapper(gym.make(POD, **SHORT), base=Counting(0.0), observe_base=observe_base)
        env.reset(seed=0)
        for _ in range(100):
            env.step(np.zeros(4, dtype=np.float32))
        assert Counting.calls == (101 if observe_base else 100)


def test_observe_base_appends_the_base_action_of_that_observation():
    """With observe_base the agent sees [obs, base action for obs]; the base advances once per observation,
    and the policy form replays the wrapper's closed loop exactly (single env and native vector env)."""
    baselines = pytest.importorskip("baselines")
    from hyperloop_env.envs.sb3 import make_sb3_vec_env

    env = ResidualWrapper(gym.make(POD, **SHORT), base="lqg", scale=0.3, observe_base=True)
    n_obs = gym.make(POD).observation_space.shape[0]
    assert env.observation_space.shape == (n_obs + 4,)
    model = _LinearModel(n_obs + 4)
    obs, _ = env.reset(seed=4)
    ref_env = gym.make(POD, **SHORT)
    ref_obs, _ = ref_env.reset(seed=4)
    from agents.residual import make_base_controller

    ref_pol = ResidualPolicy(_LinearModel(n_obs + 4), make_base_controller("lqg", ref_env), scale=0.3,
                             observe_base=True)  # the wrapper's base: the registered (tuned) lqg
    starts = True
    for _ in range(60):
        assert np.all(np.abs(obs[n_obs:]) <= 1.0)
        np.testing.assert_array_equal(obs[:n_obs], ref_obs)
        a, _ = model.predict(obs)
        b, _ = ref_pol.predict(ref_obs, episode_start=starts)
        starts = False
        obs, _, _, _, info = env.step(a)
        np.testing.assert_allclose(obs[n_obs:], env._base_action, atol=1e-7)  # the base's action for this obs
        ref_obs, *_ = ref_env.step(b)
        np.testing.assert_allclose(info["env_action"], b, atol=1e-6)
    np.testing.assert_array_equal(np.array(model.seen), np.array(ref_pol.model.seen))

    venv = VecResidualWrapper(make_sb3_vec_env(POD, n_envs=3, seed=5, **SHORT), base="lead_pd", scale=0.2,
                              observe_base=True)
    ref = make_sb3_vec_env(POD, n_envs=3, seed=5, **SHORT)
    ctrl = baselines.make_controller("lead_pd", ref)
    assert venv.observation_space.shape == (n_obs + 4,)
    obs, ref_obs = venv.reset(), ref.reset()
    starts = np.ones(3, dtype=bool)
    ended = 0
    for _ in range(150):  # past the end of the 100-step episodes (autoreset)
        a, _ = ctrl.predict(ref_obs, episode_start=starts)
        np.testing.assert_array_equal(obs[:, :n_obs], ref_obs)
        np.testing.assert_allclose(obs[:, n_obs:], a, atol=1e-7)
        obs, _, dones, infos = venv.step(np.zeros((3, 4), dtype=np.float32))
        ref_obs, _, ref_dones, ref_infos = ref.step(a)
        starts = ref_dones
        np.testing.assert_array_equal(dones, ref_dones)
        if dones.any():  # the final observation, widened too: with the base's action on it (from a copy of it)
            batch = ref_obs.copy()
            for i in np.flatnonzero(dones):
                batch[i] = ref_infos[i]["terminal_observation"]
            final, _ = copy.deepcopy(ctrl).predict(batch, episode_start=np.zeros(3, dtype=bool))
        for i in np.flatnonzero(dones):
            np.testing.assert_array_equal(infos[i]["terminal_observation"][:n_obs], ref_infos[i]["terminal_observation"])
            np.testing.assert_allclose(infos[i]["terminal_observation"][n_obs:], final[i], atol=1e-7)
            ended += 1
    assert ended == 3


# --------------------------------------------------------------------------- trained-policy wrapper


class _RecordingModel:
    def __init__(self):
        self.seen = []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(obs)
        self.seen.append(obs.copy())
        return np.zeros((obs.shape[0], 4), dtype=np.float32), state


def test_trained_policy_matches_vecnormalize_and_framestack():
    """The wrapper turns raw observations into exactly what the model saw in training."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    n, n_obs = 2, 16
    venv = VecNormalize(VecFrameStack(make_vec_env(POD, n_envs=n, seed=1, env_kwargs=SHORT), n_stack=3))
    venv.reset()
    for _ in range(40):  # gather some statistics
        venv.step(np.zeros((n, 4), dtype=np.float32))
    venv.training = False
    model = _RecordingModel()
    policy = TrainedPolicy(model, ObsNormalizer.from_vecnormalize(venv), frame_stack=3)
    starts = np.ones(n, dtype=bool)
    obs = venv.reset()
    for t in range(130):  # crosses an episode end (100 steps)
        raw = venv.get_original_obs()[:, -n_obs:]  # the newest raw observation of each env
        policy.predict(raw, episode_start=starts)
        np.testing.assert_allclose(model.seen[-1], obs, rtol=1e-5, atol=1e-6)
        obs, _, dones, _ = venv.step(np.full((n, 4), 0.1, dtype=np.float32))
        starts = dones
    a, _ = policy.predict(raw[0])
    assert a.shape == (4,)


# --------------------------------------------------------------------------- CLI errors (in process)


def _main_error(argv, capsys):
    from agents.train import main

    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code not in (0, None)
    return capsys.readouterr().err


def test_cli_errors(tmp_path, capsys):
    bad = tmp_path / "bad.yml"
    bad.write_text("learning_rat: 0.001\n")
    err = _main_error(["--config", str(bad), "--out", str(tmp_path)], capsys)
    assert "learning_rat" in err and "learning_rate" in err
    err = _main_error(["--env", "NoSuchEnv-v0", "--out", str(tmp_path)], capsys)
    assert "NoSuchEnv-v0" in err and POD in err and QUARTER in err
    err = _main_error(["--eval-only", str(tmp_path / "missing.zip")], capsys)
    assert "not found" in err
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a zip")
    err = _main_error(["--eval-only", str(corrupt)], capsys)
    assert "corrupt.zip" in err
    err = _main_error(["--resume", str(tmp_path / "nothing")], capsys)
    assert "nothing" in err
    err = _main_error(["--config", str(tmp_path / "nope.yml")], capsys)
    assert "nope.yml" in err
    bad_env = tmp_path / "bad_env.yml"
    bad_env.write_text("env_kwargs: {no_such_arg: 1}\n")
    err = _main_error(["--config", str(bad_env), "--out", str(tmp_path)], capsys)
    assert "no_such_arg" in err
    assert not (tmp_path / "sac_HyperloopPod_0").exists()  # nothing written for a bad run


def test_seed_arguments():
    from agents.train.cli import parse_seeds

    assert parse_seeds("3") == [1_000_000, 1_000_001, 1_000_002]
    assert parse_seeds("1000005") == [1_000_005]  # one seed, not a million of them
    assert parse_seeds("1000002-1000004") == [1_000_002, 1_000_003, 1_000_004]
    assert parse_seeds("7,1000001") == [7, 1_000_001]
    assert cfg.seed_list(2) == [1_000_000, 1_000_001] and cfg.seed_list([5, 6]) == [5, 6]


def test_companion_files_of_checkpoints(tmp_path):
    f = companion_files(tmp_path / "run" / "checkpoints" / "rl_model_1200_steps.zip")
    assert f["vecnormalize"].name == "rl_model_vecnormalize_1200_steps.pkl"
    assert f["replay_buffer"].name == "rl_model_replay_buffer_1200_steps.pkl"
    assert f["run_dir"] == (tmp_path / "run").resolve() and f["steps"] == 1200
    f = companion_files(tmp_path / "run" / "model.zip")
    assert f["vecnormalize"] == tmp_path / "run" / "vecnormalize.pkl"


# --------------------------------------------------------------------------- train.py end to end (slow)


def _tiny_config(path: Path, algo: str, **extra) -> Path:
    # the cheap baselines only: the OSQP MPC, LQG and the preview LQR add minutes to each subprocess here
    hp = {"env_kwargs": dict(SHORT), "eval_freq": 200, "eval_seeds": 1, "checkpoint_freq": 200,
          "benchmark_baselines": ["passive", "lead", "lead_pd", "skyhook", "lqr"]}
    if algo in ("sac", "td3"):
        hp.update(learning_starts=50, batch_size=64, buffer_size=5000, policy_kwargs="dict(net_arch=[32, 32])")
    else:
        # plain PPO on one condition (the default ppo.yml trains the residual on LQG over the suite's conditions)
        hp.update(n_steps=32, batch_size=64, n_epochs=2, policy_kwargs="dict(net_arch=[32, 32])", conditions=None,
                  residual=False, benchmark_suite=None)
    hp.update(extra)
    path.write_text(yaml.safe_dump(hp))
    return path


def _train(*args, timeout=240, check=True):
    cmd = [sys.executable, "train.py", "--no-progress", *map(str, args)]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def _num_timesteps(zip_path) -> int:
    from stable_baselines3 import PPO, SAC

    cls = PPO if detect_algo(zip_path) == "ppo" else SAC
    return int(cls.load(zip_path, device="cpu").num_timesteps)


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    conf = _tiny_config(root / "tiny_sac.yml", "sac")
    _train("--algo", "sac", "--timesteps", 400, "--config", conf, "--out", root, "--name", "sac",
           "--eval-seeds", 1, "--scenarios", "roughness")
    return root / "sac"


@pytest.mark.slow
def test_train_sac_end_to_end(sac_run):
    run = sac_run
    for name in ("model.zip", "vecnormalize.pkl", "config.yml", "run.json", "metrics.json", "metrics.csv",
                 "report.md", "evaluations.csv"):
        assert (run / name).is_file(), name
    assert _num_timesteps(run / "model.zip") == 400
    assert sorted(p.name for p in (run / "checkpoints").glob("rl_model_*_steps.zip")) == [
        "rl_model_200_steps.zip", "rl_model_400_steps.zip"]
    assert list((run / "tb").glob("SAC_1/events.out.tfevents.*"))
    metrics = json.loads((run / "metrics.json").read_text())
    assert {"sac", "passive", "lead", "lead_pd", "skyhook", "lqr"} <= set(metrics["summary"])
    assert metrics["meta"]["seeds"] == [1_000_000]
    conf = yaml.safe_load((run / "config.yml").read_text())
    assert conf[POD]["n_timesteps"] == 400 and conf[POD]["env_kwargs"]["episode_s"] == 0.5
    policy = load_policy(run / "model.zip")
    env = gym.make(POD, **SHORT)
    obs, _ = env.reset(seed=1_000_000)
    a, _ = policy.predict(obs)
    assert a.shape == (4,) and env.action_space.contains(a)


@pytest.mark.slow
def test_train_ppo_native_vector_env(tmp_path):
    conf = _tiny_config(tmp_path / "tiny_ppo.yml", "ppo", checkpoint_freq=128, eval_freq=0)
    r = _train("--algo", "ppo", "--n-envs", 4, "--timesteps", 256, "--config", conf, "--out", tmp_path,
               "--name", "ppo", "--no-benchmark")
    assert "4 envs" in r.stdout
    assert _num_timesteps(tmp_path / "ppo" / "model.zip") == 256
    assert (tmp_path / "ppo" / "vecnormalize.pkl").is_file()
    policy = load_policy(tmp_path / "ppo" / "model.zip")
    a, _ = policy.predict(np.zeros((3, 16), dtype=np.float32))
    assert a.shape == (3, 4)


@pytest.mark.slow
def test_resume_continues_step_count(sac_run, tmp_path):
    import shutil

    run = tmp_path / "sac"
    shutil.copytree(sac_run, run)
    ckpt = run / "checkpoints" / "rl_model_200_steps.zip"
    r = _train("--resume", ckpt, "--timesteps", 600, "--no-benchmark")
    assert "at 200 steps" in r.stdout
    assert _num_timesteps(run / "model.zip") == 600
    assert (run / "checkpoints" / "rl_model_600_steps.zip").is_file()
    assert len(list((run / "tb").iterdir())) == 1  # the same TensorBoard run goes on
    assert len(list((run / "tb" / "SAC_1").glob("events.*"))) == 2
    assert json.loads((run / "run.json").read_text())["num_timesteps"] == 600


@pytest.mark.slow
def test_eval_only(sac_run, tmp_path):
    r = _train("--eval-only", sac_run / "model.zip", "--eval-seeds", "1000005", "--scenarios", "bump_5mm",
               "--out", tmp_path, "--name", "ev")
    metrics = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert metrics["meta"]["scenarios"] == ["bump_5mm"] and metrics["meta"]["seeds"] == [1000005]
    assert "sac" in metrics["summary"] and "report.md" in r.stdout


@pytest.mark.slow
def test_clear_errors_from_the_command_line(sac_run, tmp_path):
    bad = tmp_path / "bad.yml"
    bad.write_text(yaml.safe_dump({POD: {"gradient_stepz": 2}}))
    cases = [
        (["--config", bad, "--out", tmp_path], "gradient_stepz"),
        (["--env", "hyperloop_env/Nope-v0", "--out", tmp_path], "registered hyperloop ids"),
        (["--eval-only", tmp_path / "missing.zip"], "not found"),
    ]
    corrupt_run = tmp_path / "corrupt_run"
    (corrupt_run / "checkpoints").mkdir(parents=True)
    for name in ("run.json", "config.yml"):
        (corrupt_run / name).write_bytes((sac_run / name).read_bytes())
    (corrupt_run / "checkpoints" / "rl_model_200_steps.zip").write_bytes(b"PK\x03\x04 truncated")
    cases += [(["--resume", corrupt_run], "rl_model_200_steps.zip"),
              (["--eval-only", corrupt_run / "checkpoints" / "rl_model_200_steps.zip"], "rl_model_200_steps.zip")]
    for argv, needle in cases:
        r = _train(*argv, check=False, timeout=120)
        assert r.returncode != 0, argv
        assert "train.py: error:" in r.stderr and needle in r.stderr, (argv, r.stderr)
        assert "Traceback" not in r.stderr, r.stderr


@pytest.mark.slow
def test_sigint_saves_a_checkpoint_that_resume_loads(tmp_path):
    conf = _tiny_config(tmp_path / "tiny.yml", "sac", eval_freq=0)
    cmd = [sys.executable, "train.py", "--no-progress", "--algo", "sac", "--timesteps", "100000", "--config", str(conf),
           "--out", str(tmp_path), "--name", "int", "--no-benchmark"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ckpt_dir = tmp_path / "int" / "checkpoints"
    deadline = time.monotonic() + 90
    try:
        while not list(ckpt_dir.glob("rl_model_*_steps.zip")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no checkpoint within 90 s"
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (out, err)
    state = json.loads((ckpt_dir / "state.json").read_text())
    assert state["interrupted"] is True
    steps = state["num_timesteps"]
    assert (ckpt_dir / state["checkpoint"]).is_file()
    assert (ckpt_dir / state["replay_buffer"]).is_file() and (ckpt_dir / state["vecnormalize"]).is_file()
    assert not (tmp_path / "int" / "model.zip").exists()
    r = _train("--resume", tmp_path / "int", "--timesteps", steps + 100, "--no-benchmark")
    assert f"at {steps} steps" in r.stdout
    assert _num_timesteps(tmp_path / "int" / "model.zip") == steps + 100


def test_the_learning_curve_lines_are_the_baselines_on_the_evaluation_episodes(monkeypatch, capsys):
    """The learning curve's baseline lines come from the in-training evaluation's own episodes (its env
    arguments, scenarios and seeds), not from the suite's nominal seeds; the suite's figures are the fallback."""
    from agents.train import evaluation as ev
    from hyperloop_env.benchmark.engine import evaluate_summary, make_baseline

    hp = {"eval_seeds": [1_000_000, 1_000_001], "eval_scenarios": ["roughness"],
          "env_kwargs": {"episode_s": 0.2, "actuators": "physical", "observe": "sensors"}}
    board = {"condition_wk_rms_m_s2": {name: {"nominal": 9.0} for name in ev.CURVE_BASELINES}}
    lines = ev._curve_baselines(hp, hyperloop_env.POD_ID, board)
    assert set(lines) == set(ev.CURVE_BASELINES)
    lqg = make_baseline("lqg", hyperloop_env.POD_ID, hp["env_kwargs"])
    assert lines["lqg"] == evaluate_summary(lqg, hyperloop_env.POD_ID, hp["env_kwargs"], ["roughness"],
                                            hp["eval_seeds"])["wk_rms_m_s2"]
    assert lines["passive"] > lines["lead_pd"] > lines["lqg"] > lines["mpc"] > 0

    def broken(*a, **k):
        raise RuntimeError("no controller")

    monkeypatch.setattr("hyperloop_env.benchmark.engine.make_baseline", broken)
    assert ev._curve_baselines(hp, hyperloop_env.POD_ID, board) == {n: 9.0 for n in ev.CURVE_BASELINES}
    assert "drawing the suite's nominal figures instead" in capsys.readouterr().err
