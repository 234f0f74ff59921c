"""The env arguments: one declaration (envs/config.py) that the constructors' signatures follow."""

from __future__ import annotations

import dataclasses
import math
import inspect
import os
import pickle
import subprocess
import sys
import typing

import gymnasium as gym
import numpy as np
import pytest

import hyperloop_env
from hyperloop_env.envs import config as cfg
from hyperloop_env.envs.core import SCENARIOS, SuspensionCore, TaskConfig
from hyperloop_env.envs.pod import PodEnv, QuarterSuspensionEnv
from hyperloop_env.envs.vector import VECTOR_ARGS, PodVectorEnv, QuarterSuspensionVectorEnv
from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
POD, QUARTER = hyperloop_env.POD_ID, hyperloop_env.QUARTER_ID
CONFIGS = {PodEnv: cfg.PodConfig, QuarterSuspensionEnv: cfg.QuarterConfig,
           PodVectorEnv: cfg.PodConfig, QuarterSuspensionVectorEnv: cfg.QuarterConfig}

#: a value other than the default for every field (each valid for its env)
NON_DEFAULT = {
    "actuators": "ideal", "observe": "state", "scenario": "bump_5mm", "speed_m_s": 120.0,
    "speed_profile": ([0.0, 5.0], [150.0, 149.0]), "control_dt_s": 0.004, "substeps": 5, "episode_s": 1.0,
    "roughness_A_m": 2e-6, "roughness_form": "eq16", "domain_randomization": 0.1, "sensor_noise": 0.5,
    "sensor_delay_steps": 1, "reward_weighting": "wk", "acc_ref_m_s2": 0.5, "effort_weight": 0.02,
    "travel_weight": 0.2, "gap_weight": 0.3, "damper_weight": 0.01, "travel_limit_m": 0.03, "min_gap_m": 0.004,
    "max_gap_m": 0.07, "max_pitch_rad": 0.05, "termination_penalty": 10.0, "cost_travel_m": 0.02,
    "cost_gap_deviation_m": 0.01, "preview_s": 0.02, "preview_noise_m": 1e-4,
    "render_mode": "rgb_array", "vehicle": VehicleParams(body_mass_kg=3000.0), "quarter": QuarterParams(),
    "linear": True,
}


def _keyword_only(fn):
    return [p for p in inspect.signature(fn).parameters.values() if p.kind is inspect.Parameter.KEYWORD_ONLY]


def _fields(config_cls):
    return [(f.name, f.default, f.type) for f in dataclasses.fields(config_cls)]


# ---------------------------------------------------------------------------
# The signatures are the config's fields


@pytest.mark.parametrize("env_cls", list(CONFIGS), ids=lambda c: c.__name__)
def test_constructor_keywords_are_the_config_fields(env_cls):
    params = [(p.name, p.default, p.annotation) for p in _keyword_only(env_cls.__init__)]
    fields = _fields(CONFIGS[env_cls])
    if env_cls in (PodVectorEnv, QuarterSuspensionVectorEnv):  # the vector env does not render
        fields = [(n, d, "None" if n == "render_mode" else t) for n, d, t in fields]
    assert params == fields
    kinds = [p.kind for p in inspect.signature(env_cls.__init__).parameters.values()]
    assert kinds[-1] is inspect.Parameter.VAR_KEYWORD  # the catch that names unknown arguments


@pytest.mark.parametrize("env_cls", [PodVectorEnv, QuarterSuspensionVectorEnv], ids=lambda c: c.__name__)
def test_vector_env_keeps_its_own_parameters(env_cls):
    params = inspect.signature(env_cls.__init__).parameters
    own = [p.name for p in params.values() if p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD][1:]
    assert tuple(own) == VECTOR_ARGS
    assert params["num_envs"].default == 1 and params["parallel"].default is True
    assert params["max_episode_steps"].default is None


def test_sb3_factory_keywords_are_both_configs_fields():
    pytest.importorskip("stable_baselines3")
    from hyperloop_env.envs.sb3 import make_sb3_vec_env

    params = [(p.name, p.default, p.annotation) for p in _keyword_only(make_sb3_vec_env)]
    union = {n: (n, d, "None" if n == "render_mode" else t)
             for c in (cfg.PodConfig, cfg.QuarterConfig) for n, d, t in _fields(c)}
    assert params == list(union.values()) + [("max_episode_steps", None, "int | None")]
    assert list(inspect.signature(make_sb3_vec_env).parameters)[:3] == ["env_id", "n_envs", "seed"]


@pytest.mark.parametrize("config_cls", [cfg.PodConfig, cfg.QuarterConfig], ids=lambda c: c.__name__)
def test_config_defaults_are_the_cores(config_cls):
    """The core keeps defaults of its own (it is built directly in places): they must be the config's."""
    core = inspect.signature(SuspensionCore.__init__).parameters
    kw = config_cls().core_kwargs()
    assert kw.pop("task") == TaskConfig()
    for name, value in kw.items():
        assert core[name].default == value, name
    assert set(kw) | {"task"} <= set(core)


def test_config_defaults_are_todays():
    """The defaults as they were before the config existed (split_kwargs, SuspensionCore), plus v1's limits."""
    expected = dict(actuators="physical", observe="sensors", scenario="roughness", speed_m_s=150.0,
                    speed_profile=None, control_dt_s=0.005, substeps=4, episode_s=5.0, roughness_A_m=1e-6,
                    roughness_form="eq17", domain_randomization=0.0, sensor_noise=1.0, sensor_delay_steps=0,
                    reward_weighting="none", acc_ref_m_s2=1.0, effort_weight=0.01, travel_weight=0.1,
                    gap_weight=0.1, damper_weight=0.0, travel_limit_m=0.04, min_gap_m=0.005, max_gap_m=None,
                    max_pitch_rad=math.radians(2.0), termination_penalty=50.0, cost_travel_m=0.03,
                    cost_gap_deviation_m=0.02, preview_s=0.0, preview_noise_m=0.0, render_mode=None)
    assert dataclasses.asdict(cfg.PodConfig()) == {**expected, "vehicle": None}
    assert dataclasses.asdict(cfg.QuarterConfig()) == {**expected, "quarter": None, "linear": False}
    assert cfg.PodConfig().task == TaskConfig()


def test_scenario_type_lists_the_scenarios():
    assert typing.get_args(cfg.Scenario) == SCENARIOS


@pytest.mark.parametrize("config_cls", [cfg.EnvConfig, cfg.PodConfig, cfg.QuarterConfig], ids=lambda c: c.__name__)
def test_every_field_has_a_docstring(config_cls):
    lines = inspect.getsource(config_cls).splitlines()
    for name in {f.name for f in dataclasses.fields(config_cls)} & set(vars(config_cls)["__annotations__"]):
        i = next(k for k, line in enumerate(lines) if line.startswith(f"    {name}: "))
        doc = lines[i + 1].strip()
        assert doc.startswith('"""') and doc.endswith('"""') and len(doc) > 10, name


def test_arguments_table_lists_every_argument():
    doc = PodEnv.__doc__
    table = doc[doc.index("## Arguments"):doc.index("## Example")]
    rows = [line.split("|")[1] for line in table.splitlines() if line.strip().startswith("| ")][1:]
    named = {n.strip() for row in rows for n in row.replace("/", ",").split(",")}
    assert named == set(cfg.PodConfig.field_names())
    quarter = QuarterSuspensionEnv.__doc__
    for name in ("quarter", "linear", "vehicle"):
        assert f"``{name}``" in quarter[quarter.index("## Arguments"):]


# ---------------------------------------------------------------------------
# Every argument reaches the env


@pytest.mark.parametrize("env_cls", list(CONFIGS), ids=lambda c: c.__name__)
def test_each_argument_reaches_the_config(env_cls):
    config_cls = CONFIGS[env_cls]
    vector = env_cls in (PodVectorEnv, QuarterSuspensionVectorEnv)
    for name in config_cls.field_names():
        if vector and name == "render_mode":
            continue
        value = NON_DEFAULT[name]
        env = env_cls(**{name: value})
        assert getattr(env.config, name) is value, name
        assert env.config == dataclasses.replace(config_cls(), **{name: value})


def test_config_splits_into_core_and_task():
    c = cfg.QuarterConfig(effort_weight=0.02, reward_weighting="wk", min_gap_m=0.004, linear=True, render_mode=None)
    kw = c.core_kwargs()
    assert kw["task"] == TaskConfig(effort_weight=0.02, weighting="wk", min_gap_m=0.004)
    assert kw["linear"] is True and "render_mode" not in kw and "effort_weight" not in kw
    assert "vehicle" not in kw and "vehicle" in cfg.PodConfig().core_kwargs()


def test_config_rejects_impossible_task_values():
    with pytest.raises(ValueError, match="effort_weight"):
        cfg.PodConfig(effort_weight=-1.0)
    with pytest.raises(ValueError, match="reward_weighting"):
        cfg.QuarterConfig(reward_weighting="iso")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.PodConfig().speed_m_s = 1.0  # type: ignore[misc]


def test_env_takes_only_its_own_config():
    from hyperloop_env.envs.pod import _SuspensionEnv
    from hyperloop_env.envs.vector import _SuspensionVectorEnv

    with pytest.raises(TypeError, match="QuarterConfig"):
        _SuspensionEnv.__init__(QuarterSuspensionEnv.__new__(QuarterSuspensionEnv), cfg.PodConfig())
    with pytest.raises(TypeError, match="PodConfig"):
        _SuspensionVectorEnv.__init__(PodVectorEnv.__new__(PodVectorEnv), cfg.QuarterConfig(), 2)


# ---------------------------------------------------------------------------
# Unknown names


@pytest.mark.parametrize("env_id", [POD, QUARTER])
def test_unknown_argument_lists_the_accepted_ones(env_id):
    config_cls = cfg.PodConfig if env_id == POD else cfg.QuarterConfig
    accepted = sorted(config_cls.field_names())
    with pytest.raises(TypeError) as e:
        gym.make(env_id, foo=1, bar=2)
    assert str(e.value).startswith(f"unknown argument(s) ['bar', 'foo']; accepted: {accepted}")  # gym.make adds more
    with pytest.raises(TypeError) as e:
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", foo=1)
    assert str(e.value).startswith(f"unknown argument(s) ['foo']; accepted: {sorted(accepted + list(VECTOR_ARGS))}")
    other = "linear" if env_id == POD else "vehicle"  # the other env's argument is unknown here
    with pytest.raises(TypeError, match=f"unknown argument.*'{other}'"):
        gym.make(env_id, **{other: NON_DEFAULT[other]})


def test_sb3_factory_passes_only_what_applies():
    pytest.importorskip("stable_baselines3")
    from hyperloop_env.envs.sb3 import make_sb3_vec_env

    q = make_sb3_vec_env(QUARTER, 2, seed=0, linear=True, episode_s=0.5)
    assert q.venv.unwrapped.config == cfg.QuarterConfig(linear=True, episode_s=0.5)
    assert q.venv.unwrapped.max_episode_steps == 100
    p = make_sb3_vec_env(POD, 2, seed=0, max_episode_steps=7)
    assert p.venv.unwrapped.config == cfg.PodConfig() and p.venv.unwrapped.max_episode_steps == 7
    with pytest.raises(TypeError, match=r"unknown argument\(s\) \['linear'\]"):
        make_sb3_vec_env(POD, 2, linear=True)
    with pytest.raises(TypeError, match=r"unknown argument\(s\) \['foo'\]; accepted"):
        make_sb3_vec_env(POD, 2, foo=1)


# ---------------------------------------------------------------------------
# The package


def test_envs_reachable_after_bare_import():
    code = ("import sys, inspect, hyperloop_env\n"
            "assert 'hyperloop_env.envs' not in sys.modules\n"  # the kernels are not loaded by the import
            "print(list(inspect.signature(hyperloop_env.envs.PodEnv).parameters)[:2])\n")
    pythonpath = os.pathsep.join(p for p in (REPO, os.environ.get("PYTHONPATH")) if p)
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": pythonpath})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "['actuators', 'observe']"
    assert "envs" in dir(hyperloop_env)
    with pytest.raises(AttributeError, match="no_such_module"):
        hyperloop_env.no_such_module  # noqa: B018


def test_env_with_config_pickles():
    env = gym.make(QUARTER, actuators=ActuatorParams(mode="ideal"), sensor_noise=np.zeros(7))
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    assert clone.config.actuators == env.unwrapped.config.actuators
    a = np.full(2, 0.3, dtype=np.float32)
    np.testing.assert_array_equal(clone.step(a)[0], env.unwrapped.step(a)[0])
