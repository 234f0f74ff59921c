"""Guideway preview in the observation (preview_s, preview_noise_m)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hyperloop_env
from hyperloop_env.envs import PodEnv, QuarterSuspensionEnv
from hyperloop_env.envs.sb3 import make_sb3_vec_env

DT = 0.005


def test_default_observation_is_unchanged():
    assert PodEnv().observation_space.shape == (16,)
    assert QuarterSuspensionEnv(observe="state").observation_space.shape == (6,)


@pytest.mark.parametrize("observe", ["sensors", "state"])
def test_quarter_preview_reads_the_track_ahead(observe):
    env = QuarterSuspensionEnv(preview_s=0.1, observe=observe, scenario="bump_5mm", sensor_noise=0.0)
    n0 = QuarterSuspensionEnv(observe=observe).observation_space.shape[0]
    assert env.observation_space.shape == (n0 + 20,)
    assert [name for name, _ in env.observation_labels[n0:n0 + 2]] == ["track_ahead_5ms", "track_ahead_10ms"]
    env.reset(seed=0)
    for _ in range(30):
        obs = env.step(np.zeros(2, np.float32))[0]
    x = 30 * DT * 150.0
    expected = env.track.elevation(x + 150.0 * DT * np.arange(1, 21))
    np.testing.assert_allclose(obs[n0:], expected, rtol=0, atol=1e-7)  # float32 observations
    assert np.abs(expected).max() > 1e-3  # the bump is in view


def test_pod_preview_per_corner_and_vector_equals_single():
    kw = dict(preview_s=0.05, scenario="step_1mm", sensor_noise=0.0)
    single = PodEnv(**kw)
    vec = gym.make_vec(hyperloop_env.POD_ID, num_envs=2, vectorization_mode="vector_entry_point", **kw)
    single.reset(seed=3)
    vec.reset(seed=[3, 4])
    half = 0.5 * single.core.vehicle.spacing_m
    for k in range(17):
        s_obs = single.step(np.zeros(4, np.float32))[0]
        v_obs = vec.step(np.zeros((2, 4), np.float32))[0]
        np.testing.assert_array_equal(v_obs[0], s_obs)
    X, V = single.core.states[0, 0], single.core.states[0, 1]
    ahead = V * DT * np.arange(1, 11)
    np.testing.assert_allclose(s_obs[16:26], single.track.elevation(X + half + ahead), atol=1e-9)
    np.testing.assert_allclose(s_obs[26:36], single.track.elevation(X - half + ahead), atol=1e-9)
    # X = 12.75 m: the front corner (at +0.32 m) sees the step at 15 m 3 steps ahead, the rear one 4
    assert (s_obs[16:26] > 5e-4).sum() == 8 and (s_obs[26:36] > 5e-4).sum() == 7


def test_survey_noise_is_a_static_map_error():
    env = QuarterSuspensionEnv(preview_s=0.05, preview_noise_m=1e-4, scenario="step_1mm", sensor_noise=0.0)
    obs0 = env.reset(seed=0)[0]
    obs1 = env.step(np.zeros(2, np.float32))[0]
    n0 = 7
    # at constant speed the spot k+1 steps ahead now is k steps ahead after one step: it reads the same
    np.testing.assert_allclose(obs1[n0:n0 + 9], obs0[n0 + 1:n0 + 10], atol=1e-9)
    assert 5e-5 < np.std(obs0[n0:]) < 2e-4
    again = QuarterSuspensionEnv(preview_s=0.05, preview_noise_m=1e-4, scenario="step_1mm", sensor_noise=0.0)
    np.testing.assert_array_equal(again.reset(seed=0)[0], obs0)  # seeded
    other = again.reset(seed=1)[0]
    assert not np.array_equal(other[n0:], obs0[n0:])


def test_sb3_adapter_carries_the_preview():
    venv = make_sb3_vec_env(hyperloop_env.POD_ID, n_envs=2, seed=0, preview_s=0.1)
    obs = venv.reset()
    assert obs.shape == (2, 16 + 40)
    obs, *_ = venv.step(np.zeros((2, 4), np.float32))
    assert obs.shape == (2, 56) and np.all(np.isfinite(obs))
    venv.close()


@pytest.mark.parametrize("kwargs, message", [
    ({"preview_s": -0.1}, "preview_s must be a finite number >= 0"),
    ({"preview_s": 0.001}, "shorter than one control step"),
    ({"preview_s": 10.0}, "above the limit of 400"),
    ({"preview_noise_m": float("nan")}, "preview_noise_m must be a finite number >= 0"),
])
def test_bad_preview_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PodEnv(**kwargs)
