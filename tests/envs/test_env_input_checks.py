"""Env arguments, reset options and speed profiles a careless or hostile user passes: a clear error before any work."""

from __future__ import annotations

import numpy as np
import pytest

from hyperloop_env.envs import PodEnv, QuarterSuspensionEnv


@pytest.mark.parametrize("kwargs, message", [
    ({"roughness_A_m": float("nan")}, "roughness_A_m must be a finite number in"),
    ({"roughness_A_m": float("inf")}, "roughness_A_m must be a finite number in"),
    ({"roughness_A_m": 1e-3}, r"roughness_A_m must be a finite number in \[0, 0.0001\]"),
    ({"roughness_A_m": -1e-6}, "roughness_A_m must be a finite number in"),
    ({"speed_profile": lambda t: float("nan")}, r"speed_profile\(0\) returned nan"),
    ({"speed_profile": lambda t: 150.0 if t < 1 else float("nan")}, r"speed_profile\(.*\) returned nan"),
    ({"speed_profile": ([0.0, 1.0], [150.0, float("nan")])}, "speeds must be positive and finite"),
    ({"speed_m_s": 1e12}, "above the limit of 16,777,216 samples per pod"),
    ({"episode_s": 1e9}, "above the limit of 10,000,000"),
    ({"speed_m_s": "150"}, "speed_m_s must be a number"),
    ({"foo": 1}, r"unknown argument\(s\) \['foo'\]; accepted: \["),
])
def test_bad_env_arguments_are_refused_at_construction(kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        PodEnv(**kwargs)


def test_too_many_pods_are_refused_before_allocation():
    import gymnasium as gym

    import hyperloop_env

    with pytest.raises(ValueError, match="GiB in all"):
        gym.make_vec(hyperloop_env.POD_ID, num_envs=200_000, vectorization_mode="vector_entry_point",
                     episode_s=30.0)


@pytest.mark.parametrize("options, error, message", [
    (5, TypeError, r"reset\(options=...\) must be a dict"),
    ("bump_5mm", TypeError, r"reset\(options=...\) must be a dict"),
    ({"scenario": "nope"}, ValueError, "unknown scenario 'nope'"),
    ({"seed": 3}, ValueError, r"unknown reset option\(s\) \['seed'\]"),
    ({"track": [0.0, 1.0]}, TypeError, "must be a hyperloop_env.model.track.TrackProfile"),
])
def test_bad_reset_options(options, error, message):
    env = QuarterSuspensionEnv()
    with pytest.raises(error, match=message):
        env.reset(seed=0, options=options)
    env.reset(seed=0)  # the env is still usable, with its scenario unchanged
    assert env.core.scenario == "roughness"


def test_step_before_reset_says_so():
    env = PodEnv()
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step(np.zeros(4, dtype=np.float32))


def test_speed_profile_going_bad_mid_episode_names_the_time():
    import gymnasium as gym

    import hyperloop_env

    # finite while the env is built, nan once the episode has begun: caught at the step that reaches it
    state = {"running": False}

    def profile(t):
        return float("nan") if state["running"] and t > 0.012 else 150.0

    v = gym.make_vec(hyperloop_env.POD_ID, num_envs=2, vectorization_mode="vector_entry_point",
                     speed_profile=profile, episode_s=0.05)
    v.reset(seed=0)
    state["running"] = True
    with pytest.raises(ValueError, match=r"speed_profile\(0\.01\d*\) returned nan"):
        for _ in range(10):
            v.step(np.zeros((2, 4), dtype=np.float32))
