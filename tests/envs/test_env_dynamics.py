"""Env v1: damper dynamics, model-validity terminations, exact discontinuities, no reward for crashing, cost."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hyperloop_env
from hyperloop_env.model import physics, stepping
from hyperloop_env.model import track
from hyperloop_env.envs import PodEnv, QuarterSuspensionEnv
from hyperloop_env.model.params import ActuatorParams, VehicleParams

DT = 0.005
V0 = 150.0


# ---------------------------------------------------------------------------------------------- damper lag


@pytest.mark.parametrize("cls", [QuarterSuspensionEnv, PodEnv])
def test_damper_command_follows_a_first_order_lag(cls):
    env = cls(actuators="physical", sensor_noise=0.0, scenario="step_1mm")
    env.reset(seed=0)
    n_act = env.action_space.shape[0]
    zero = np.zeros(n_act, np.float32)
    for _ in range(5):
        info = env.step(zero)[4]
    np.testing.assert_array_equal(info["damper_command_N"], 0.0)
    cmd = zero.copy()
    cmd[1::2] = 0.6  # every damper asked for 0.6 of its range
    act = ActuatorParams()
    u_c = 0.6 * act.damper_force_range_N
    tau = act.damper_time_constant_s
    assert tau == pytest.approx(1.0 / (2 * math.pi * 10.0))  # 10 Hz
    for k in range(1, 21):
        info = env.step(cmd)[4]
        expected = u_c * (1.0 - math.exp(-k * DT / tau))  # the analytic step response of the lag
        np.testing.assert_allclose(info["damper_command_N"], expected, rtol=1e-6)  # fastmath's exp: ~4e-8
    cmd[1::2] = 0.0  # and back
    for k in range(1, 11):
        info = env.step(cmd)[4]
    np.testing.assert_allclose(info["damper_command_N"], u_c * (1.0 - math.exp(-20 * DT / tau))
                               * math.exp(-10 * DT / tau), rtol=1e-6)


def test_ideal_damper_responds_at_once():
    env = QuarterSuspensionEnv(actuators="ideal", sensor_noise=0.0)
    env.reset(seed=0)
    info = env.step(np.array([0.0, 0.6], np.float32))[4]
    np.testing.assert_allclose(info["damper_command_N"], 0.6 * ActuatorParams(mode="ideal").damper_force_range_N)


def test_vector_env_has_the_same_lag():
    single = QuarterSuspensionEnv(sensor_noise=0.0)
    vec = gym.make_vec(hyperloop_env.QUARTER_ID, num_envs=3, vectorization_mode="vector_entry_point", sensor_noise=0.0)
    single.reset(seed=2)
    vec.reset(seed=[2, 3, 4])
    rng = np.random.default_rng(1)
    for _ in range(30):
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        s_info = single.step(a)[4]
        v_info = vec.step(np.stack([a] * 3))[4]
        np.testing.assert_array_equal(v_info["damper_command_N"][0], s_info["damper_command_N"])
        np.testing.assert_array_equal(v_info["body_acc_m_s2"][0], s_info["body_acc_m_s2"])


# ---------------------------------------------------------------------------------------------- terminations


def test_lift_off_ends_the_episode():
    assert PodEnv().unwrapped.core.max_gap_m == pytest.approx(0.036 + 2 * math.log(10) / (4 * math.pi / 0.12),
                                                              abs=2e-3)  # 80 mm: 1 % of the lift at h0
    env = PodEnv(max_gap_m=0.04, scenario="bump_5mm")  # the passive bump lifts the gap above 40 mm
    env.reset(seed=0)
    for _ in range(1000):
        obs, r, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        if terminated or truncated:
            break
    assert terminated and info["termination"] == "gap_range"
    assert info["air_gap_m"].max() >= 0.04


def test_pitch_limit_ends_the_episode():
    env = PodEnv(max_pitch_rad=math.radians(0.01), scenario="bump_5mm")  # the passive bump pitches ~0.04°
    env.reset(seed=0)
    for _ in range(1000):
        obs, r, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        if terminated or truncated:
            break
    assert terminated and info["termination"] == "pitch_limit"
    assert abs(info["pitch_rad"]) >= math.radians(0.01)


def test_too_fast_speed_profile_is_refused_naming_the_limit():
    limit = PodEnv().unwrapped.core.max_acceleration_m_s2
    assert 0.3 < limit < 0.4  # 0.345 m/s² at Table 2
    with pytest.raises(ValueError, match=rf"beyond the pod's limit of {limit:.3g} m/s²"):
        PodEnv(speed_profile=([0.0, 5.0], [150.0, 150.0 + 5 * 1.1 * limit]))
    with pytest.raises(ValueError, match="beyond the pod's limit"):
        PodEnv(speed_profile=lambda t: 150.0 - 2.0 * t)
    PodEnv(speed_profile=([0.0, 5.0], [150.0, 150.0 - 5 * limit]))  # at the limit: accepted


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["accelerating", "braking"])
def test_passive_pod_survives_ramps_at_the_accepted_limit(sign):
    limit = PodEnv().unwrapped.core.max_acceleration_m_s2
    vec = gym.make_vec(hyperloop_env.POD_ID, num_envs=8, vectorization_mode="vector_entry_point",
                       speed_profile=([0.0, 5.0], [150.0, 150.0 + sign * 5 * limit]))
    vec.reset(seed=list(range(1_000_000, 1_000_008)))
    for _ in range(999):
        _, _, terminated, truncated, _ = vec.step(np.zeros((8, 4), np.float32))
        assert not terminated.any()


# ---------------------------------------------------------------------------------------------- no reward for crashing


def _episode_return(env, action, seed=0):
    env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        _, r, terminated, truncated, info = env.step(action)
        total += r
        steps += 1
        if terminated or truncated:
            return total, steps, terminated


@pytest.mark.parametrize("actuators", ["ideal", "physical"])
@pytest.mark.parametrize("cls", [PodEnv, QuarterSuspensionEnv])
def test_ending_an_episode_early_never_pays(cls, actuators):
    env = cls(actuators=actuators)
    n = env.action_space.shape[0]
    passive, steps, terminated = _episode_return(env, np.zeros(n, np.float32))
    assert not terminated and steps == 1000
    ended = 0
    levels = (-1.0, -0.5, 0.5, 1.0)
    for a in levels:
        for d in levels:
            action = np.tile(np.array([a, d], np.float32), n // 2)
            ret, steps, terminated = _episode_return(env, action)
            if terminated:
                ended += 1
                assert ret < passive, (a, d, ret, passive)
    if actuators == "ideal":
        assert ended > 0  # the 50 kN actuator really crashes the pod


def test_termination_term_is_the_penalty_for_the_steps_left():
    env = PodEnv(actuators="ideal", termination_penalty=7.0)
    env.reset(seed=0)
    for k in range(1, 100):
        _, r, terminated, _, info = env.step(np.ones(4, np.float32))
        if terminated:
            break
    assert info["reward_terms"]["termination"] == pytest.approx(-7.0 * (1000 - k))
    assert r == pytest.approx(sum(info["reward_terms"].values()))


# ---------------------------------------------------------------------------------------------- cost channel


def test_cost_counts_soft_limit_violations():
    env = QuarterSuspensionEnv(cost_travel_m=0.001, cost_gap_deviation_m=0.5, scenario="bump_5mm", sensor_noise=0.0)
    env.reset(seed=0)
    costs, travel = [], []
    for _ in range(200):
        info = env.step(np.zeros(2, np.float32))[4]
        costs.append(info["cost"])
        travel.append(abs(info["suspension_travel_m"][0]))
    costs, travel = np.array(costs), np.array(travel)
    assert np.all(costs >= 0)
    np.testing.assert_array_equal(costs, (travel > 0.001).astype(float))
    assert costs.sum() > 0


def test_vector_cost_matches_single():
    single = PodEnv(sensor_noise=0.0, cost_gap_deviation_m=0.005)
    vec = gym.make_vec(hyperloop_env.POD_ID, num_envs=2, vectorization_mode="vector_entry_point", sensor_noise=0.0,
                       cost_gap_deviation_m=0.005)
    single.reset(seed=4)
    vec.reset(seed=[4, 5])
    total = 0.0
    for _ in range(300):
        s = single.step(np.zeros(4, np.float32))[4]["cost"]
        v = vec.step(np.zeros((2, 4), np.float32))[4]["cost"]
        assert v.shape == (2,) and v[0] == s
        total += s
    assert total > 0


# ---------------------------------------------------------------------------------------------- exact discontinuities

_IVP = dict(method="DOP853", rtol=1e-10, atol=1e-13, max_step=2e-4)


def _piecewise(rhs, t_breaks, y0, t_end, t_eval):
    """DOP853 restarted at each break; on each piece the track is read from inside it."""
    edges = [0.0] + [t for t in sorted(t_breaks) if 0 < t < t_end] + [t_end]
    ts, ys = [], []
    y = np.array(y0, dtype=float)
    for a, b in zip(edges[:-1], edges[1:]):
        mid = 0.5 * (a + b)
        sol = solve_ivp(lambda t, y: rhs(t, y, mid), (a, b), y, dense_output=True, **_IVP)
        assert sol.success
        sel = t_eval[(t_eval > a) & (t_eval <= b)]
        ts.append(sel)
        ys.append(sol.sol(sel))
        y = sol.y[:, -1]
    return np.concatenate(ts), np.concatenate(ys, axis=1)


def _one_sided(x, mid_x, t_feature_x):
    """Read the track at x, but on the side of the feature edge where the piece's midpoint lies."""
    eps = 1e-9
    if mid_x < t_feature_x and x >= t_feature_x:
        return t_feature_x - eps
    if mid_x > t_feature_x and x < t_feature_x:
        return t_feature_x + eps
    return x


def test_step_is_integrated_at_the_right_instant_quarter():
    trk = track.step(1e-3, 15.0)  # as the env's step_1mm scenario
    x_step = float(trk.features[0, 2])
    n = 120
    env = QuarterSuspensionEnv(scenario="step_1mm", sensor_noise=0.0, episode_s=n * DT, actuators="ideal")
    env.reset(seed=0)
    acc = np.array([env.step(np.zeros(2, np.float32))[4]["body_acc_m_s2"][0] for _ in range(n)])
    p = physics.quarter_param_vector(act=ActuatorParams(mode="ideal"))
    t_eval = DT * np.arange(1, n + 1)

    def rhs(t, y, mid):
        x = _one_sided(V0 * t, V0 * mid, x_step)
        return stepping.quarter_derivative(y, x, V0, 0.0, 0.0, p, trk)

    t, y = _piecewise(rhs, [x_step / V0], np.zeros(5), n * DT, t_eval)
    ref = np.diff(np.concatenate([[0.0], y[3]])) / DT
    peak = np.abs(ref).max()
    assert peak > 0.1
    assert np.abs(acc - ref).max() < 2e-3 * peak


def test_step_is_integrated_at_the_right_instant_pod():
    v = VehicleParams()
    half = 0.5 * v.spacing_m
    trk = track.step(1e-3, 15.0)  # as the env's step_1mm scenario
    x_step = float(trk.features[0, 2])
    n = 120
    env = PodEnv(scenario="step_1mm", sensor_noise=0.0, episode_s=n * DT, actuators="ideal")
    vec = gym.make_vec(hyperloop_env.POD_ID, num_envs=2, vectorization_mode="vector_entry_point",
                       scenario="step_1mm", sensor_noise=0.0, episode_s=n * DT, actuators="ideal")
    env.reset(seed=0)
    vec.reset(seed=[0, 1])
    rows = []
    for _ in range(n):
        info = env.step(np.zeros(4, np.float32))[4]
        vinfo = vec.step(np.zeros((2, 4), np.float32))[4]
        np.testing.assert_array_equal(vinfo["body_acc_m_s2"][0], info["body_acc_m_s2"])
        rows.append(info["body_acc_m_s2"])
    acc = np.array(rows)
    p = physics.pod_param_vector(v, ActuatorParams(mode="ideal"))
    y0 = np.zeros(12)
    y0[1] = V0
    # the front corner reaches the step when X + L/2 = x_step, the rear when X − L/2 = x_step
    breaks = [(x_step - half) / V0, (x_step + half) / V0]

    def rhs(t, y, mid):
        # the corners read the track on their own side of the step for this piece
        shift = 0.0
        X = y[0]
        for c, xc in ((0, X + half), (1, X - half)):
            xm = V0 * mid + (half if c == 0 else -half)
            side = _one_sided(xc, xm, x_step)
            if side != xc:
                shift = side - xc
        return stepping.pod_derivative(np.concatenate([[y[0] + shift], y[1:]]), V0, 0.0, (0.0, 0.0), (0.0, 0.0),
                                      p, trk) if shift else stepping.pod_derivative(y, V0, 0.0, (0.0, 0.0), (0.0, 0.0),
                                                                                   p, trk)

    t_eval = DT * np.arange(1, n + 1)
    t, y = _piecewise(rhs, breaks, y0, n * DT, t_eval)
    vel = np.column_stack([y[3] + half * y[5], y[3] - half * y[5]])
    ref = np.diff(np.vstack([np.zeros((1, 2)), vel]), axis=0) / DT
    peak = np.abs(ref).max(axis=0)
    assert np.all(peak > 0.1)
    assert np.all(np.abs(acc - ref).max(axis=0) < 2e-3 * peak)
