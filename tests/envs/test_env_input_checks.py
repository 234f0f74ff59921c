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


# ---------------------------------------------------------------------------
# Issue 25: impossible configurations, booleans, reward overflow and sizes


def _refused(message, cls=PodEnv, error=(ValueError, TypeError), **kwargs):
    with pytest.raises(error, match=message) as e:
        cls(**kwargs)
    return str(e.value)


def test_speed_profile_extrapolated_to_a_negative_speed_before_its_first_point_is_refused():
    # times 4..5 s, speeds 1.0..1.3: the first segment, followed back to t = 0, drove the pod at -0.2 m/s
    for cls in (PodEnv, QuarterSuspensionEnv):
        msg = _refused(r"speed_profile starts at t = 4 s and is extrapolated back to t = 0 along its first segment "
                       r"\(0\.3 m/s²\), to V\(0\) = -0\.2 m/s: the speed must be positive and finite over the whole "
                       r"episode; add a point at t = 0", cls, speed_profile=[[4.0, 5.0], [1.0, 1.3]])
        assert "speed_profile" in msg
    # a late start that stays positive is accepted and runs at the extrapolated speed
    env = QuarterSuspensionEnv(speed_profile=[[1.0, 5.0], [150.0, 150.4]], episode_s=0.05)
    env.reset(seed=0)
    assert env.core.vref[0] == pytest.approx(149.9)


def test_a_speed_profile_beginning_after_the_episode_has_its_first_segment_checked():
    # its first segment (50 m/s² of braking) drives the whole 5 s episode: beyond the pod's limit
    _refused(r"speed_profile accelerates or brakes at up to 50 m/s²", speed_profile=([10.0, 11.0], [150.0, 100.0]))


@pytest.mark.parametrize("profile, message", [
    (([0.0, 1e-310], [150.0, 151.0]), "speed_profile changes speed at a non-finite rate"),
    (([False, True], [150.0, 151.0]), r"speed_profile must be None, a callable t -> V \[m/s\] or"),
    (([0.0, 1.0], ["150", "151"]), r"speed_profile must be None, a callable t -> V \[m/s\] or"),
    ((np.arange(100_001.0), np.full(100_001, 150.0)), "speed_profile has 100,001 points, above the limit of 100,000"),
    (lambda t: True, r"speed_profile\(0\) must return a speed in m/s \(a number\): got True \(a bool is not a number\)"),
])
def test_malformed_speed_profiles_are_refused(profile, message):
    _refused(message, QuarterSuspensionEnv, speed_profile=profile)


@pytest.mark.parametrize("cls", [PodEnv, QuarterSuspensionEnv])
@pytest.mark.parametrize("above_h0", [0.014, 0.064, 0.0, -1e-7])
def test_minimum_gap_at_or_above_the_equilibrium_gap_is_refused(cls, above_h0):
    h0 = cls().core.vehicle.corner_params.equilibrium_gap_m if cls is PodEnv else cls().core.quarter.equilibrium_gap_m
    min_gap = h0 + above_h0  # 0.05 and 0.1 m (every episode ended at step 1), h0 itself, and within 1 µm of it
    _refused(rf"min_gap_m = {min_gap} m is at or above the equilibrium air gap h0 = {h0:.4g} m \(less 1e-06 m, as "
             r"h0 − min_gap_m divides the gap term\): every episode would end in contact at its first step", cls,
             min_gap_m=min_gap)
    cls(min_gap_m=h0 - 1e-6, episode_s=0.05)  # the largest minimum gap accepted


def test_maximum_gap_below_the_equilibrium_gap_names_max_gap_not_the_speed_profile():
    for cls in (PodEnv, QuarterSuspensionEnv):
        msg = _refused(r"max_gap_m = 0\.01 must exceed the equilibrium gap h0 = 0\.036\d* m", cls, max_gap_m=0.01)
        assert "speed_profile" not in msg


@pytest.mark.parametrize("delay", [401, 10**6, 10**9])
def test_sensor_delay_above_its_ceiling_is_refused_before_allocating(delay):
    _refused(rf"sensor_delay_steps = {delay} is above the limit of 400 control steps", sensor_delay_steps=delay)


def test_sensor_delay_at_its_ceiling_runs():
    env = QuarterSuspensionEnv(sensor_delay_steps=400, episode_s=0.05)
    env.reset(seed=0)
    obs2, reward, *_ = env.step(np.zeros(2, dtype=np.float32))
    assert np.all(np.isfinite(obs2)) and np.isfinite(reward)


def test_many_pods_with_a_long_delay_are_refused_by_their_state_size():
    import gymnasium as gym

    import hyperloop_env

    with pytest.raises(ValueError, match=r"num_envs = 65,536 pods x [\d,]+ floats of state each \(sensor_delay_steps "
                                         r"= 400.*above the limit of 2 GiB"):
        gym.make_vec(hyperloop_env.POD_ID, num_envs=65_536, vectorization_mode="vector_entry_point",
                     sensor_delay_steps=400)


def test_substeps_above_the_ceiling_are_refused():
    import gymnasium as gym

    import hyperloop_env

    with pytest.raises(ValueError, match="substeps = 1000000000 is above the limit of 1,000 RK4 substeps"):
        gym.make(hyperloop_env.POD_ID, substeps=10**9)
    _refused("substeps = 1001 is above the limit of 1,000", substeps=1001)
    # a control step that would need more substeps than accepted is told to shorten the control step
    _refused(r"shorten control_dt_s \(it would need .* substeps, above the limit of 1,000\)", control_dt_s=5.0)


@pytest.mark.parametrize("key", ["sensor_delay_steps", "sensor_noise", "effort_weight", "substeps", "episode_s",
                                 "termination_penalty", "min_gap_m", "max_gap_m", "preview_s", "speed_m_s",
                                 "acc_ref_m_s2", "domain_randomization"])
@pytest.mark.parametrize("value", [True, False, np.True_], ids=["True", "False", "np.True_"])
def test_booleans_are_not_numbers(key, value):
    _refused(key, **{key: value})


def test_boolean_sequences_and_strings_are_not_sensor_noise():
    _refused("sensor_noise must be a number", sensor_noise=[True] * 16)
    _refused("sensor_noise must be a number", sensor_noise="1.0")
    _refused("sensor_noise must be a number", sensor_noise=[[1.0], [1.0, 2.0]])


@pytest.mark.parametrize("kwargs, message", [
    ({"num_envs": True}, "num_envs must be an integer >= 1, got True"),
    ({"num_envs": np.True_}, "num_envs must be an integer >= 1, got "),
    ({"max_episode_steps": True}, "max_episode_steps must be None or an integer >= 1, got True"),
    ({"max_episode_steps": 0}, "max_episode_steps must be None or an integer >= 1, got 0"),
    ({"autoreset_mode": "later"}, "autoreset_mode must be NEXT_STEP or SAME_STEP, got 'later'"),
])
def test_vector_env_arguments_refuse_booleans(kwargs, message):
    import gymnasium as gym

    import hyperloop_env
    from hyperloop_env.envs import PodVectorEnv

    with pytest.raises(ValueError, match=message):
        PodVectorEnv(**kwargs)
    if "num_envs" in kwargs:
        with pytest.raises(ValueError, match=message):
            gym.make_vec(hyperloop_env.POD_ID, vectorization_mode="vector_entry_point", **kwargs)


@pytest.mark.parametrize("kwargs, message", [
    ({"termination_penalty": 1e308}, (r"termination_penalty = 1e\+308 is above the limit of 1e\+06, so that no "
                                      r"reward can overflow \(c_T x 10,000,000 steps")),
    ({"effort_weight": 1e7}, r"effort_weight = 10000000.0 is above the limit of 1e\+06"),
    ({"gap_weight": float("inf")}, "gap_weight must be a finite number >= 0, got inf"),
    ({"acc_ref_m_s2": 1e-300}, r"acc_ref_m_s2 = 1e-300 is below the limit of 1e-06: it divides a reward term"),
    ({"travel_limit_m": 1e-9}, r"travel_limit_m = 1e-09 is below the limit of 1e-06"),
    ({"max_pitch_rad": 4.0}, r"max_pitch_rad = 4.0 is above the limit of 1.5708 rad"),
])
def test_reward_weights_that_could_overflow_are_refused(kwargs, message):
    _refused(message, **kwargs)


def test_the_largest_termination_penalty_gives_a_finite_float32_reward():
    # max_gap_m just above h0: the pod lifts off within a few steps and is charged c_T per step left
    h0 = PodEnv().core.vehicle.corner_params.equilibrium_gap_m
    env = PodEnv(termination_penalty=1e6, max_gap_m=h0 + 1e-4, actuators="ideal")
    env.reset(seed=0)
    for _ in range(1000):
        _, reward, terminated, truncated, info = env.step(np.ones(4, dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and info["reward_terms"]["termination"] < -1e8
    assert np.isfinite(np.float32(reward))


@pytest.mark.parametrize("kwargs, message", [
    ({"preview_s": 1e308, "control_dt_s": 1e-3}, r"preview_s = 1e\+308 s is inf control steps ahead, above the limit of 400"),
    ({"speed_m_s": 1e308}, (r"the track for 1e\+308 m/s \(speed_m_s\) over episode_s = 5 s is inf m: .*above the "
                            "limit of 16,777,216 samples per pod")),
    ({"episode_s": 0.001}, r"episode_s = 0.001 s is shorter than one control step \(control_dt_s = 0.005 s\)"),
    ({"control_dt_s": 1e300}, r"episode_s = 5.0 s is shorter than one control step"),
    ({"preview_noise_m": 10.0}, r"preview_noise_m = 10.0 is above the limit of 1 m"),
    ({"sensor_noise": 1e7}, r"sensor_noise = 1e\+07 is above the limit of 1e\+06"),
    ({"sensor_noise": [1e7] + [0.0] * 15}, r"sensor_noise = 1e\+07 is above the limit of 1e\+06"),
    ({"scenario": "white_noise_1mm", "speed_m_s": 10.0}, (r"scenario 'white_noise_1mm' needs an initial speed of at "
                                                           r"least 25 m/s .* got 10 m/s \(speed_m_s")),
    ({"actuators": {"bandwidth_hz": -1.0}}, r"actuators: ActuatorParams.bandwidth_hz must be > 0"),
    ({"actuators": {"ideal_force_limit_N": 1e300, "mode": "ideal"}},
     r"actuators: ActuatorParams.ideal_force_limit_N = 1e\+300 is above the limit of 1e\+07 N"),
    ({"actuators": {"bandwidth_hz": 1e6}}, (r"integration step control_dt_s/substeps = 0.00125 s cannot resolve the "
                                            r"actuator's lag \(actuators: ActuatorParams.bandwidth_hz = 1000000.0 Hz")),
    ({"linear": 1}, "linear must be True or False"),
])
def test_sizes_and_ranges_have_ceilings(kwargs, message):
    _refused(message, QuarterSuspensionEnv if "linear" in kwargs else PodEnv, **kwargs)


def test_too_many_pods_name_num_envs_and_the_limit():
    import gymnasium as gym

    import hyperloop_env

    with pytest.raises(ValueError, match="num_envs = 70,000 is above the limit of 65,536 pods"):
        gym.make_vec(hyperloop_env.POD_ID, num_envs=70_000, vectorization_mode="vector_entry_point", episode_s=0.05)
    with pytest.raises(ValueError, match=r"num_envs = 1000000000 x .* GiB in all"):
        gym.make_vec(hyperloop_env.POD_ID, num_envs=10**9, vectorization_mode="vector_entry_point")


def test_switching_to_white_noise_at_a_low_speed_is_refused_at_reset():
    env = QuarterSuspensionEnv(speed_m_s=10.0, episode_s=0.05)
    with pytest.raises(ValueError, match="scenario 'white_noise_1mm' needs an initial speed of at least 25 m/s"):
        env.reset(seed=0, options={"scenario": "white_noise_1mm"})
    env.reset(seed=0)
    assert env.core.scenario == "roughness"
