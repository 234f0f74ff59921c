"""Gymnasium and SB3 API of the envs (envs/pod.py, envs/vector.py, envs/sb3.py, render.py).

Registration, the env checkers with warnings as errors, seeded determinism, single
env against vector env, the zero action against the physics core, pickling,
argument and action validation, scenarios and ``info``, episode end, the optional
features (domain randomisation, speed profile, sensor delay, Wk reward), wrappers,
rendering and the SB3 adapter.

"""

import copy
import dataclasses
import importlib
import importlib.util
import os
import pickle
import subprocess
import sys
import time
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from gymnasium.vector import AutoresetMode

import hyperloop_env
from hyperloop_env.model import physics, stepping
from hyperloop_env.envs import tasks
from hyperloop_env.model import track as trk
from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

POD = hyperloop_env.POD_ID
QUARTER = hyperloop_env.QUARTER_ID
IDS = [POD, QUARTER]
N_ACT = {POD: 4, QUARTER: 2}
N_CORNERS = {POD: 2, QUARTER: 1}
SCENARIOS = ("roughness", "bump_5mm", "step_1mm", "white_noise_1mm", "combined_sines")
TRACK_NAMES = {"roughness": "roughness", "bump_5mm": "bump", "step_1mm": "step", "white_noise_1mm": "white_noise",
               "combined_sines": "sines"}
SHORT = dict(episode_s=0.5, max_episode_steps=100)  # 0.5 s episodes: an autoreset within a short rollout
DT = 0.005
NSUB = 4
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

INFO_KEYS = (
    "body_acc_m_s2", "air_gap_m", "track_m", "suspension_travel_m", "actuator_force_N", "damper_force_N",
    "pitch_rad", "speed_m_s", "time_s", "reward_terms",
)
PER_CORNER_KEYS = ("body_acc_m_s2", "air_gap_m", "track_m", "suspension_travel_m", "actuator_force_N",
                   "damper_force_N")


def _actions(env_id, n_steps, seed=0, n_envs=None, scale=1.0):
    rng = np.random.default_rng(seed)
    shape = (n_steps, N_ACT[env_id]) if n_envs is None else (n_steps, n_envs, N_ACT[env_id])
    return (scale * rng.uniform(-1.0, 1.0, shape)).astype(np.float32)


def _rollout(env, actions, seed, options=None):
    """(obs, rewards, terminated, truncated, infos) of one episode-or-less rollout."""
    obs0, info0 = env.reset(seed=seed, options=options)
    obs, rew, term, trunc, infos = [obs0], [], [], [], [info0]
    for a in actions:
        o, r, te, tr, info = env.step(a)
        obs.append(o)
        rew.append(r)
        term.append(te)
        trunc.append(tr)
        infos.append(info)
        if te or tr:
            break
    return np.array(obs), np.array(rew), np.array(term), np.array(trunc), infos


def _assert_same(a, b, path="info"):
    """Exact equality of nested dicts / arrays / scalars."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _assert_same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=path)
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


# ---------------------------------------------------------------------------
# Registration


def test_import_registers_both_ids():
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps == hyperloop_env.MAX_EPISODE_STEPS
        assert isinstance(spec.entry_point, str) and spec.entry_point.startswith("hyperloop_env.envs.pod:")
        assert isinstance(spec.vector_entry_point, str)
        assert spec.vector_entry_point.startswith("hyperloop_env.envs.vector:")


def test_make_with_module_prefix_in_fresh_interpreter():
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'hyperloop_env' not in sys.modules\n"
        "env = gym.make('hyperloop_env:hyperloop_env/HyperloopPod-v1')\n"
        "obs, info = env.reset(seed=0)\n"
        "env.step(env.action_space.sample())\n"
        "print(env.spec.max_episode_steps, obs.shape)\n"
    )
    pythonpath = os.pathsep.join(p for p in (REPO, os.environ.get("PYTHONPATH")) if p)
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": pythonpath})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(hyperloop_env.MAX_EPISODE_STEPS), "(16,)"]


# ---------------------------------------------------------------------------
# Env checkers


@pytest.mark.parametrize("observe", ["sensors", "state"])
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_env_checker(env_id, observe):
    env = gym.make(env_id, observe=observe)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped)


def test_observation_bounds_are_finite():
    env = gym.make(POD)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped)


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_env_checker(env_id):
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(env_id).unwrapped, warn=True)


# ---------------------------------------------------------------------------
# Determinism, single env against vector env, zero action against the physics core


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory(env_id):
    acts = _actions(env_id, 150)
    a = _rollout(gym.make(env_id), acts, seed=123)
    b = _rollout(gym.make(env_id), acts, seed=123)
    for x, y in zip(a[:4], b[:4]):
        np.testing.assert_array_equal(x, y)
    assert len(a[4]) == len(b[4])
    for ia, ib in zip(a[4], b[4]):
        _assert_same(ia, ib)
    # reseeding the same env instance repeats it too
    env = gym.make(env_id)
    c = _rollout(env, acts, seed=123)
    d = _rollout(env, acts, seed=123)
    np.testing.assert_array_equal(c[0], d[0])
    np.testing.assert_array_equal(c[0], a[0])


@pytest.mark.parametrize("env_id", IDS)
def test_different_seeds_give_different_roughness(env_id):
    acts = np.zeros((50, N_ACT[env_id]), np.float32)
    env = gym.make(env_id, sensor_noise=0.0)
    obs_a = _rollout(env, acts, seed=1)[0]
    grid_a = env.unwrapped.track.grid.copy()
    obs_b = _rollout(env, acts, seed=2)[0]
    grid_b = env.unwrapped.track.grid.copy()
    assert grid_a.shape == grid_b.shape and np.any(grid_a != 0)
    assert not np.array_equal(grid_a, grid_b)
    assert not np.array_equal(obs_a[1:], obs_b[1:])


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("env_id", IDS)
def test_single_env_matches_vector_env(env_id, mode):
    n_envs, n_steps, seed = 3, 230, 11  # two autoresets at 100 steps per episode
    acts = _actions(env_id, n_steps, seed=5, n_envs=n_envs)
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", autoreset_mode=mode,
                        **SHORT)
    assert venv.metadata["autoreset_mode"] == mode
    v_obs, _ = venv.reset(seed=seed)
    V_obs, V_rew, V_term, V_trunc, V_final = [v_obs], [], [], [], []
    for t in range(n_steps):
        o, r, te, tr, info = venv.step(acts[t])
        V_obs.append(o)
        V_rew.append(r)
        V_term.append(te)
        V_trunc.append(tr)
        V_final.append(info.get("final_obs"))
    V_obs = np.array(V_obs)
    assert np.array(V_trunc).sum() == 2 * n_envs  # every pod was truncated twice

    for i in range(n_envs):
        env = gym.make(env_id, **SHORT)
        o, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(o, V_obs[0, i])
        pending_reset = False
        for t in range(n_steps):
            if pending_reset:  # NEXT_STEP: this step only resets the pod
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
                pending_reset = False
            else:
                o, r, te, tr, _ = env.step(acts[t, i])
                if te or tr:
                    if mode == AutoresetMode.SAME_STEP:
                        np.testing.assert_array_equal(o, V_final[t][i])
                        o, _ = env.reset()
                    else:
                        pending_reset = True
            np.testing.assert_array_equal(o, V_obs[t + 1, i], err_msg=f"pod {i} step {t}")
            assert r == V_rew[t][i] and te == V_term[t][i] and tr == V_trunc[t][i], (i, t)


def _as_stored(track):
    """The track as the env's core stores it (float32 samples, core.py) and so as its physics sees it."""
    return dataclasses.replace(track, grid=track.grid.astype(np.float32).astype(np.float64))


def test_zero_action_is_the_passive_pod_of_the_physics_core():
    env = gym.make(POD, observe="state", sensor_noise=0.0)
    env.reset(seed=7)
    core = env.unwrapped.core
    params = physics.pod_param_vector(VehicleParams(), ActuatorParams())
    np.testing.assert_array_equal(core.params[0], params)
    stored, given = _as_stored(env.unwrapped.track), env.unwrapped.track
    exact, close = core.states[0].copy(), core.states[0].copy()
    zeros = np.zeros(4)
    for _ in range(300):
        env.step(zeros.astype(np.float32))
        exact = stepping.pod_step(exact, 150.0, 0.0, zeros, params, stored, DT, NSUB)[0][0]
        close = stepping.pod_step(close, 150.0, 0.0, zeros, params, given, DT, NSUB)[0][0]
        # fast-math (contraction) may fuse operations differently per compiled specialisation
        np.testing.assert_allclose(core.states[0], exact, rtol=1e-12, atol=1e-15)
        # the float64 profile differs from the stored one by float32 rounding (~1e-10 m)
        np.testing.assert_allclose(core.states[0, 2:], close[2:], rtol=0, atol=1e-8)
    assert np.abs(exact[[2, 4, 6, 8]]).max() > 1e-4  # the roughness did move the pod


def test_zero_action_is_the_passive_quarter_of_the_physics_core():
    env = gym.make(QUARTER, observe="state", sensor_noise=0.0)
    env.reset(seed=7)
    core = env.unwrapped.core
    params = physics.quarter_param_vector(QuarterParams(), ActuatorParams())
    np.testing.assert_array_equal(core.params[0], params)
    stored, given = _as_stored(env.unwrapped.track), env.unwrapped.track
    exact, close, pos = core.states[0].copy(), core.states[0].copy(), 0.0
    zeros = np.zeros(2)
    for _ in range(300):
        env.step(zeros.astype(np.float32))
        close = stepping.quarter_step(close, pos, 150.0, zeros, params, given, DT, NSUB)[0][0]
        exact, pos, _ = stepping.quarter_step(exact, pos, 150.0, zeros, params, stored, DT, NSUB)
        exact, pos = exact[0], pos[0]
        np.testing.assert_array_equal(core.states[0], exact)
        assert core.pos[0] == pos
        np.testing.assert_allclose(core.states[0], close, rtol=0, atol=1e-8)
    assert np.abs(exact[[0, 2]]).max() > 1e-4


@pytest.mark.parametrize("env_id", IDS)
def test_ideal_and_physical_actuators_agree_at_zero_action(env_id):
    zeros = np.zeros((200, N_ACT[env_id]), np.float32)
    envs = [gym.make(env_id, actuators=mode, observe="state", sensor_noise=0.0) for mode in ("ideal", "physical")]
    a, b = (_rollout(e, zeros, seed=4) for e in envs)
    for x, y in zip(a[:4], b[:4]):
        np.testing.assert_array_equal(x, y)
    for ia, ib in zip(a[4], b[4]):
        _assert_same(ia, ib)


# ---------------------------------------------------------------------------
# Pickling and subprocesses


_PICKLE_BUG = pytest.mark.xfail(strict=True, reason=(
    "bug: SuspensionCore keeps views into its packed buffer (states, sig, reward, ... of fb; status/steps of ib) "
    "and PodEnv._act is a view of core.actions; pickle and deepcopy turn them into copies, so the clone "
    "ignores its actions and reports stale states and rewards"))


@pytest.mark.parametrize("clone_fn", [
    pytest.param(lambda e: pickle.loads(pickle.dumps(e)), id="pickle"),
    pytest.param(copy.deepcopy, id="deepcopy"),
])
@pytest.mark.parametrize("env_id", IDS)
def test_pickle_round_trip(env_id, clone_fn):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=3)
    acts = _actions(env_id, 20)
    for a in acts[:10]:
        env.step(a)
    env.render()  # a cached figure must not break pickling
    clone = clone_fn(env)
    for a in acts[10:]:
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2
    np.testing.assert_array_equal(clone.unwrapped.physics_state, env.unwrapped.physics_state)
    assert clone.render().shape == env.render().shape


@pytest.mark.parametrize("env_id", IDS)
def test_pickle_of_a_fresh_env_and_its_renderer(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=3)
    env.render()
    data = pickle.dumps(env)
    clone = pickle.loads(data)
    assert len(data) < 5_000_000  # the cached figure is not pickled
    clone.reset(seed=3)  # a fresh reset after unpickling
    frame = clone.render()
    assert frame.shape == env.render().shape and frame.dtype == np.uint8


def test_sb3_subproc_vec_env_steps():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    prefixed = "hyperloop_env:" + POD  # the child process need not have imported hyperloop_env
    venv = SubprocVecEnv([lambda: gym.make(prefixed, sensor_noise=0.0) for _ in range(2)])
    try:
        venv.seed(5)
        obs = venv.reset()
        assert obs.shape == (2, 16)
        for _ in range(5):
            obs, rewards, dones, infos = venv.step(np.zeros((2, 4), np.float32))
        assert obs.shape == (2, 16) and rewards.shape == (2,) and not dones.any()
        ref = gym.make(POD, sensor_noise=0.0)
        ref.reset(seed=6)
        for _ in range(5):
            ref_obs = ref.step(np.zeros(4, np.float32))[0]
        np.testing.assert_array_equal(obs[1], ref_obs)
    finally:
        venv.close()


# ---------------------------------------------------------------------------
# Validation of actions, arguments and reset options


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("env_id", IDS)
def test_non_finite_action_raises(env_id, bad):
    env = gym.make(env_id)
    env.reset(seed=0)
    a = np.zeros(N_ACT[env_id], np.float32)
    a[-1] = bad
    state = env.unwrapped.core.states.copy()
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(a)
    np.testing.assert_array_equal(env.unwrapped.core.states, state)  # nothing advanced
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    acts = np.zeros((2, N_ACT[env_id]), np.float32)
    acts[1, 0] = bad
    with pytest.raises(ValueError, match="NaN or inf"):
        venv.step(acts)


def test_rejected_action_leaves_the_observation_stream_unchanged():
    a, b = gym.make(POD), gym.make(POD)
    a.reset(seed=0)
    b.reset(seed=0)
    with pytest.raises(ValueError):
        b.step(np.full(4, np.nan, np.float32))
    zeros = np.zeros(4, np.float32)
    np.testing.assert_array_equal(a.step(zeros)[0], b.step(zeros)[0])


@pytest.mark.parametrize("env_id", IDS)
def test_wrong_action_shape_raises(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(N_ACT[env_id] + 1, np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((1, N_ACT[env_id]), np.float32))
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, N_ACT[env_id]), np.float32))


@pytest.mark.parametrize("env_id", IDS)
def test_out_of_bound_actions_are_clipped(env_id):
    n = N_ACT[env_id]
    base = _actions(env_id, 60, seed=2)
    hi = base.copy()
    hi[:, 0] = 1.0
    hi[:, 1] = -1.0
    lo = base.copy()
    lo[:, 0] = 5.0
    lo[:, 1] = -7.5
    a = _rollout(gym.make(env_id, actuators="ideal"), hi, seed=9)
    b = _rollout(gym.make(env_id, actuators="ideal"), lo, seed=9)
    for x, y in zip(a[:4], b[:4]):
        np.testing.assert_array_equal(x, y)
    assert n >= 2


@pytest.mark.parametrize("env_id", IDS)
def test_unknown_argument_is_named(env_id):
    with pytest.raises(TypeError, match="foo"):
        gym.make(env_id, foo=1)
    with pytest.raises(TypeError, match="foo"):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", foo=1)


@pytest.mark.parametrize("env_id", IDS)
def test_unknown_scenario_and_reset_option_raise(env_id):
    with pytest.raises(ValueError, match="no_such_track"):
        gym.make(env_id, scenario="no_such_track")
    env = gym.make(env_id)
    with pytest.raises(ValueError, match="no_such_track"):
        env.reset(seed=0, options={"scenario": "no_such_track"})
    with pytest.raises(ValueError, match="bogus_option"):
        env.reset(seed=0, options={"bogus_option": 1})
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="no_such_track"):
        venv.reset(seed=0, options={"scenario": "no_such_track"})


# ---------------------------------------------------------------------------
# Scenarios, info, episode end


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("env_id", IDS)
def test_scenarios_run_and_info_is_complete(env_id, scenario):
    env = gym.make(env_id, scenario=scenario)
    obs, info = env.reset(seed=0)
    assert env.unwrapped.track.name == TRACK_NAMES[scenario]
    n_c = N_CORNERS[env_id]
    for k, a in enumerate(_actions(env_id, 40, scale=0.3)):
        obs, reward, terminated, truncated, info = env.step(a)
        assert env.observation_space.contains(obs)
        assert isinstance(reward, float) and np.isfinite(reward)
        assert not terminated and not truncated
        for key in INFO_KEYS:
            assert key in info, key
        for key in PER_CORNER_KEYS:
            assert np.shape(info[key]) == (n_c,), key
            assert np.all(np.isfinite(info[key])), key
        assert set(info["reward_terms"]) == {"comfort", "effort", "travel", "gap", "damper", "termination"}
        assert info["cost"] >= 0.0
        assert sum(info["reward_terms"].values()) == pytest.approx(reward, rel=1e-12, abs=1e-15)
        assert info["time_s"] == pytest.approx((k + 1) * DT)
        assert info["speed_m_s"] == pytest.approx(150.0, rel=1e-3)
        assert info["termination"] is None


def test_reset_option_switches_scenario():
    env = gym.make(POD)
    env.reset(seed=0, options={"scenario": "bump_5mm"})
    assert env.unwrapped.track.name == "bump"
    env.reset(seed=0, options={"track": trk.step(1e-3, 2.0)})
    assert env.unwrapped.track.name == "step"


@pytest.mark.parametrize("env_id", IDS)
def test_track_signal_is_the_track_under_each_corner(env_id):
    env = gym.make(env_id, scenario="bump_5mm", observe="state", sensor_noise=0.0)
    env.reset(seed=0)
    core = env.unwrapped.core
    for _ in range(24):  # into the bump (15-30 m at 150 m/s)
        obs, _, _, _, info = env.step(np.zeros(N_ACT[env_id], np.float32))
    if env_id == POD:
        X, half = core.states[0, 0], 0.5 * core.params[0, physics.P_L]
        expected = env.unwrapped.track.elevation(np.array([X + half, X - half]))
    else:
        expected = env.unwrapped.track.elevation(np.array([core.pos[0]]))
    assert np.all(expected > 1e-3)
    np.testing.assert_allclose(info["track_m"], expected, rtol=1e-9)
    np.testing.assert_allclose(obs[4], expected[0], rtol=1e-6)  # state observation: z_t of the (front) corner


@pytest.mark.parametrize("env_id", IDS)
def test_travel_limit_terminates(env_id):
    # ideal actuators at -1 push the magnets down and the body up: the travel grows to 40 mm
    env = gym.make(env_id, actuators="ideal")
    acts = np.zeros((200, N_ACT[env_id]), np.float32)
    acts[:, 0::2] = -1.0
    obs, rew, term, trunc, infos = _rollout(env, acts, seed=0)
    assert term[-1] and not trunc[-1] and len(rew) < 50
    assert infos[-1]["termination"] == "travel_limit"
    assert np.abs(infos[-1]["suspension_travel_m"]).max() >= 0.04
    assert all(i["termination"] is None for i in infos[:-1])


@pytest.mark.parametrize("env_id", IDS)
def test_contact_terminates(env_id):
    # with the travel limit out of the way the magnets close the gap below 25 mm
    env = gym.make(env_id, actuators="ideal", travel_limit_m=1.0, min_gap_m=0.025)
    acts = np.zeros((200, N_ACT[env_id]), np.float32)
    acts[:, 0::2] = -1.0
    obs, rew, term, trunc, infos = _rollout(env, acts, seed=0)
    assert term[-1] and not trunc[-1] and len(rew) < 50
    assert infos[-1]["termination"] == "contact"
    assert infos[-1]["air_gap_m"].min() <= 0.025


def test_truncation_by_time_limit():
    env = gym.make(QUARTER, max_episode_steps=20)
    obs, rew, term, trunc, infos = _rollout(env, np.zeros((50, 2), np.float32), seed=0)
    assert len(rew) == 20 and trunc[-1] and not term.any() and not trunc[:-1].any()
    assert infos[-1]["termination"] is None
    assert infos[-1]["time_s"] == pytest.approx(20 * DT)
    assert gym.make(POD).spec.max_episode_steps * DT == pytest.approx(5.0)


# ---------------------------------------------------------------------------
# Optional features


@pytest.mark.parametrize("env_id", IDS)
def test_domain_randomization_changes_parameters_within_bounds(env_id):
    env = gym.make(env_id, domain_randomization=0.2)
    core = env.unwrapped.core
    nominal = core.nominal_params
    rows = []
    env.reset(seed=0)
    rows.append(core.params[0].copy())
    for _ in range(5):
        env.reset()
        rows.append(core.params[0].copy())
    rows = np.array(rows)
    for k in (physics.P_MP, physics.P_MS, physics.P_LL):
        assert len(np.unique(rows[:, k])) == len(rows), k  # new draws at every reset
    nz = nominal != 0
    ratio = rows[:, nz] / nominal[nz]
    assert np.all(ratio >= 0.8 - 1e-12) and np.all(ratio <= 1.2 + 1e-12)
    np.testing.assert_array_equal(rows[:, ~nz], 0.0)
    np.testing.assert_array_equal(gym.make(env_id).unwrapped.core.nominal_params, nominal)


@pytest.mark.parametrize("env_id", IDS)
def test_speed_profile_slows_the_pod(env_id):
    env = gym.make(env_id, speed_profile=((0.0, 5.0), (150.0, 148.5)))  # 0.3 m/s², within the pod's limit
    env.reset(seed=0)
    speeds = [env.step(np.zeros(N_ACT[env_id], np.float32))[4]["speed_m_s"] for _ in range(200)]
    assert np.all(np.diff(speeds) <= 1e-9)
    assert speeds[0] > 149.9 and speeds[-1] == pytest.approx(149.7, abs=0.02)  # 0.3 m/s per s for 1 s


@pytest.mark.parametrize("env_id", IDS)
def test_sensor_delay_shifts_observations(env_id):
    acts = _actions(env_id, 30, seed=8)
    plain = _rollout(gym.make(env_id, sensor_noise=0.0), acts, seed=1)[0]
    delayed = _rollout(gym.make(env_id, sensor_noise=0.0, sensor_delay_steps=2), acts, seed=1)[0]
    np.testing.assert_array_equal(delayed[2:], plain[:-2])
    np.testing.assert_array_equal(delayed[1], plain[0])  # before the delay line fills: the initial reading
    assert not np.array_equal(delayed, plain)


@pytest.mark.parametrize("env_id", IDS)
def test_wk_weighted_reward(env_id):
    spec = importlib.util.find_spec("hyperloop_env.metrics.criteria")
    if spec is None:
        pytest.skip("hyperloop_env.metrics.criteria is not there yet")
    criteria = importlib.import_module("hyperloop_env.metrics.criteria")
    if not hasattr(criteria, "weighting_sos"):
        pytest.skip("hyperloop_env.metrics.criteria.weighting_sos is not there yet")
    acts = _actions(env_id, 100, seed=3, scale=0.5)
    wk = _rollout(gym.make(env_id, reward_weighting="wk"), acts, seed=2)
    raw = _rollout(gym.make(env_id), acts, seed=2)
    assert np.all(np.isfinite(wk[1])) and np.all(wk[1] <= 0)
    np.testing.assert_array_equal(wk[0], raw[0])  # weighting changes the reward only
    assert not np.array_equal(wk[1], raw[1])
    for info, r in zip(wk[4][1:], wk[1]):
        assert sum(info["reward_terms"].values()) == pytest.approx(r, rel=1e-12, abs=1e-15)


# ---------------------------------------------------------------------------
# Wrappers and rendering


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_wrappers_run_an_episode(env_id):
    env = gym.make(env_id, max_episode_steps=50)
    env = gym.wrappers.RecordEpisodeStatistics(env)
    env = gym.wrappers.NormalizeObservation(env)
    env = gym.wrappers.FrameStackObservation(env, 4)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, env.unwrapped.observation_space.shape[0])
    done, steps = False, 0
    while not done:
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        done = term or trunc
        steps += 1
    assert steps == 50 and obs.shape[0] == 4 and np.all(np.isfinite(obs))
    assert info["episode"]["l"] == 50


@pytest.mark.parametrize("env_id", IDS)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array", scenario="bump_5mm")
    env.reset(seed=0)
    first = env.render()
    assert isinstance(first, np.ndarray) and first.dtype == np.uint8
    assert first.ndim == 3 and first.shape[2] == 3 and first.shape[0] >= 200 and first.shape[1] >= 300
    assert first.std() > 5.0
    t0 = time.perf_counter()
    for a in _actions(env_id, 25, scale=0.5):
        env.step(a)
        frame = env.render()
    per_frame = (time.perf_counter() - t0) / 25
    assert frame.shape == first.shape and not np.array_equal(frame, first)
    assert per_frame < 0.25  # ~20 ms on a laptop; loose, for loaded CI machines
    env.close()
    assert env.unwrapped._renderer is None


def test_render_without_render_mode_warns():
    env = gym.make(QUARTER)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


# ---------------------------------------------------------------------------
# SB3 adapter


def test_sb3_adapter_shapes_seeds_and_terminal_observation():
    from hyperloop_env.envs.sb3 import make_sb3_vec_env

    n_envs, seed, horizon = 3, 21, 10
    venv = make_sb3_vec_env(QUARTER, n_envs, seed=seed, max_episode_steps=horizon, episode_s=horizon * DT)
    obs = venv.reset()
    assert obs.shape == (n_envs, 7) and obs.dtype == np.float32
    singles = [gym.make(QUARTER, max_episode_steps=horizon, episode_s=horizon * DT) for _ in range(n_envs)]
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=seed + i)[0])
    zeros = np.zeros((n_envs, 2), np.float32)
    for t in range(horizon):
        obs, rewards, dones, infos = venv.step(zeros)
        assert rewards.dtype == np.float32 and rewards.shape == (n_envs,)
        assert dones.dtype == np.bool_ and len(infos) == n_envs
        ref = [env.step(zeros[0]) for env in singles]
        if t < horizon - 1:
            assert not dones.any() and all(info == {} for info in infos)
            np.testing.assert_array_equal(obs, np.array([r[0] for r in ref]))
    assert dones.all()
    for i, (info, r) in enumerate(zip(infos, ref)):
        np.testing.assert_array_equal(info["terminal_observation"], r[0])
        assert info["TimeLimit.truncated"] is True
        assert info["termination"] is None and "air_gap_m" in info
        np.testing.assert_array_equal(obs[i], singles[i].reset()[0])  # already reset, same generator
    venv.close()


def test_sb3_adapter_terminated_episode_is_not_a_time_limit():
    from hyperloop_env.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(QUARTER, 2, seed=0, actuators="ideal")
    venv.reset()
    acts = np.array([[-1.0, 0.0], [0.0, 0.0]], np.float32)
    for _ in range(50):
        obs, rewards, dones, infos = venv.step(acts)
        if dones.any():
            break
    assert dones.tolist() == [True, False]
    assert infos[0]["TimeLimit.truncated"] is False and infos[0]["termination"] == "travel_limit"
    assert infos[0]["terminal_observation"].shape == (7,) and infos[1] == {}


def test_sb3_adapter_attributes_and_methods():
    from hyperloop_env.envs.sb3 import SB3VecEnvAdapter, make_sb3_vec_env

    venv = make_sb3_vec_env(POD, 2, seed=3)
    venv.reset()
    assert venv.get_attr("control_dt_s") == [DT, DT]
    assert venv.get_attr("render_mode", indices=[1]) == [None]
    states = venv.get_attr("physics_state")
    assert len(states) == 2 and states[0].shape == (12,)
    np.testing.assert_array_equal(venv.get_attr("params", indices=[1])[0], venv.venv.unwrapped.core.params[1])
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    assert venv.has_attr("num_envs") and not venv.has_attr("no_such_attribute")
    venv.set_attr("some_flag", 7)
    assert venv.get_attr("some_flag") == [7, 7]
    with pytest.raises(ValueError, match="all"):
        venv.set_attr("some_flag", 8, indices=[0])
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]
    assert len(venv.env_method("__repr__")) == 2
    # arbitrary per-env seeds, as SB3 may set them
    venv._seeds = [5, 9]
    obs = venv.reset()
    for i, s in enumerate((5, 9)):
        np.testing.assert_array_equal(obs[i], gym.make(POD).reset(seed=s)[0])
    assert venv.seed(4) == [4, 5]
    venv.set_options({"scenario": "bump_5mm"})  # one dict for all pods
    venv.reset()
    assert venv.venv.unwrapped.core.scenario == "bump_5mm"
    venv.set_options([{"scenario": "step_1mm"}, {}])
    with pytest.raises(ValueError, match="same reset options"):
        venv.reset()
    venv.close()
    next_step = gym.make_vec(POD, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="SAME_STEP"):
        SB3VecEnvAdapter(next_step)


def test_sb3_vec_monitor_and_ppo_learn():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from hyperloop_env.envs.sb3 import make_sb3_vec_env

    venv = VecMonitor(make_sb3_vec_env(QUARTER, 4, seed=0, max_episode_steps=20, episode_s=0.1))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(256)
    assert model.num_timesteps == 256
    assert len(model.ep_info_buffer) >= 8  # 64 steps x 4 envs of 20-step episodes
    assert all(ep["l"] == 20 for ep in model.ep_info_buffer)
    venv.close()


# ---------------------------------------------------------------------------
# Known bugs of the vector env, pinned


def test_vector_reset_accepts_a_seed_list():
    venv = gym.make_vec(QUARTER, num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=[5, 9])
    for i, s in enumerate((5, 9)):
        np.testing.assert_array_equal(obs[i], gym.make(QUARTER).reset(seed=s)[0])


def test_vector_reset_seed_list_with_none_keeps_that_generator():
    venv = gym.make_vec(QUARTER, num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=[5, 9])
    single = gym.make(QUARTER)
    single.reset(seed=5)
    obs, _ = venv.reset(seed=[None, 9])  # SyncVectorEnv: pod 0 goes on with its generator
    np.testing.assert_array_equal(obs[0], single.reset()[0])


def test_next_step_autoreset_info_describes_the_reset_pod():
    venv = gym.make_vec(QUARTER, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=3)
    venv.reset(seed=0)
    for _ in range(3):
        venv.step(np.zeros((2, 2)))
    _, rewards, _, _, info = venv.step(np.zeros((2, 2)))  # the reset step
    np.testing.assert_array_equal(rewards, 0.0)
    assert list(info["termination"]) == [None, None]
    np.testing.assert_array_equal(info["time_s"], 0.0)


def _assert_info_equal(vec, single, where):
    assert set(vec) >= set(single), (where, set(single) - set(vec))
    for k, v in single.items():
        if isinstance(v, dict):
            assert {kk: float(vv) for kk, vv in vec[k].items()} == v, (k, where)
        elif isinstance(v, np.ndarray):
            np.testing.assert_array_equal(vec[k], v, err_msg=f"{k} {where}")
        else:
            assert vec[k] == v, (k, where, vec[k], v)


def _pod_info(info, i):
    return {k: ({kk: vv[i] for kk, vv in v.items()} if isinstance(v, dict) else v[i])
            for k, v in info.items() if not k.startswith(("final", "_final"))}


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("env_id, kwargs, push", [
    (POD, {}, False),  # every pod truncated at 100 steps
    (QUARTER, {"actuators": "ideal"}, True),  # pod 0 pushed to its travel limit: terminated every ~17 steps
])
def test_vector_info_matches_the_single_env_info(env_id, kwargs, push, mode):
    """Pod i's info equals the single env's on every step; on the step that ends an episode
    ``final_info`` holds the last step's info and the top-level entries the new episode's (as
    SyncVectorEnv); on NEXT_STEP's reset step the info is that of the single env's reset()."""
    n_envs, n_steps = 2, 120
    acts = _actions(env_id, n_steps, seed=3, n_envs=n_envs)
    if push:
        acts[:, 0, 0] = 1.0
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", autoreset_mode=mode,
                        **SHORT, **kwargs)
    venv.reset(seed=4)
    steps = [venv.step(acts[t]) for t in range(n_steps)]
    ended = 0
    for i in range(n_envs):
        env = gym.make(env_id, **SHORT, **kwargs)
        env.reset(seed=4 + i)
        pending_reset = False
        for t in range(n_steps):
            _, _, v_te, v_tr, info = steps[t]
            if pending_reset:
                _, single = env.reset()
                _assert_info_equal(_pod_info(info, i), single, f"pod {i} reset step {t}")
                pending_reset = False
                continue
            _, _, te, tr, single = env.step(acts[t, i])
            assert (te, tr) == (v_te[i], v_tr[i]), (i, t)
            if not (te or tr):
                _assert_info_equal(_pod_info(info, i), single, f"pod {i} step {t}")
                continue
            ended += 1
            if mode == AutoresetMode.SAME_STEP:
                _assert_info_equal(info["final_info"][i], single, f"pod {i} final step {t}")
                _, single = env.reset()
                _assert_info_equal(_pod_info(info, i), single, f"pod {i} new episode at step {t}")
            else:
                _assert_info_equal(_pod_info(info, i), single, f"pod {i} last step {t}")
                pending_reset = True
    assert ended >= (5 if push else 2)


def test_vector_step_returns_fresh_arrays():
    """The arrays a step returns are its own: later steps, autoresets included, do not change them."""
    venv = gym.make_vec(POD, num_envs=3, vectorization_mode="vector_entry_point", episode_s=0.5, max_episode_steps=2)
    venv.reset(seed=0)
    returned, kept = [], []
    for t in range(6):  # steps 2 and 5 end the episodes, steps 3 and 6 reset the pods
        r = venv.step(np.full((3, 4), 0.5 if t % 2 else -0.5, dtype=np.float32))
        returned.append(r)
        kept.append(copy.deepcopy(r))
    assert any(r[3].all() for r in kept)
    for r, k in zip(returned, kept):
        for a, b in zip(r[:4], k[:4]):
            np.testing.assert_array_equal(a, b)
        for key, v in r[4].items():
            if isinstance(v, dict):
                for kk in v:
                    np.testing.assert_array_equal(v[kk], k[4][key][kk])
            else:
                np.testing.assert_array_equal(v, k[4][key])
    obs, rew, term, trunc, _ = returned[-1]
    assert obs.dtype == np.float32 and rew.dtype == np.float64 and term.dtype == bool and trunc.dtype == bool
    assert rew.flags.c_contiguous and term.flags.c_contiguous and trunc.flags.c_contiguous


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_vector_env_steps_in_a_child_forked_after_a_parallel_step():
    """GNU OpenMP cannot run in a child forked after it started (numba aborts that child); the
    batched steppers then use their serial kernels, with the same results."""
    venv = gym.make_vec(POD, num_envs=4, vectorization_mode="vector_entry_point")
    venv.reset(seed=2)
    a = np.full((4, 4), 0.3, dtype=np.float32)
    venv.step(a)  # starts the thread pool
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - runs in the child
        try:
            obs = venv.step(a)[0]
            os.write(w, pickle.dumps((physics.PARALLEL_OK, obs)))
        finally:
            os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as f:
        data = f.read()
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0, status
    parallel_ok, child_obs = pickle.loads(data)
    np.testing.assert_array_equal(child_obs, venv.step(a)[0])
    assert physics.PARALLEL_OK
    if physics.numba.threading_layer() == "omp":
        assert not parallel_ok


@pytest.mark.parametrize("env_id", IDS)
def test_episode_s_sets_the_episode_length_and_a_time_limit_can_only_shorten_it(env_id):
    """gym.make(id, episode_s=0.5) keeps the registered 1000-step limit; the env truncates at 0.5 s
    (the track's end) itself. A shorter max_episode_steps truncates earlier."""
    for kw, length in (({"episode_s": 0.5}, 100), ({"episode_s": 0.5, "max_episode_steps": 5000}, 100),
                       ({"max_episode_steps": 50}, 50), ({"episode_s": 0.5, "max_episode_steps": 60}, 60)):
        env = gym.make(env_id, sensor_noise=0.0, **kw)
        env.reset(seed=0)
        a = np.zeros(env.action_space.shape, dtype=np.float32)
        ends = [t for t in range(length + 1) if env.step(a)[3]]
        assert ends[:1] == [length - 1], (kw, ends)
        venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", sensor_noise=0.0, **kw)
        venv.reset(seed=0)
        assert venv.unwrapped.max_episode_steps == length
        ends = [t for t in range(length) if venv.step(np.zeros(venv.action_space.shape, dtype=np.float32))[3].all()]
        assert ends == [length - 1], (kw, ends)


def test_termination_reasons_are_documented():
    assert set(tasks.TERMINATION_REASONS.values()) >= {None, "contact", "travel_limit", "non_finite"}


# ---------------------------------------------------------------------------------------------
# Integrator under the stiffest input: a saturated semi-active damper (c -> c_max)


def _acc_rms(env_id, substeps, action, seed=3, **kw):
    env = gym.make(env_id, substeps=substeps, sensor_noise=0.0, **kw)
    env.reset(seed=seed)
    rng = np.random.default_rng(0)
    acc = []
    for _ in range(400):
        a = rng.uniform(-1, 1, env.action_space.shape) if action is None else action
        _, _, term, _, info = env.step(np.asarray(a, dtype=np.float32))
        acc.append(info["body_acc_m_s2"])
        assert not term
    return float(np.sqrt(np.mean(np.square(acc))))


@pytest.mark.parametrize("env_id", [hyperloop_env.POD_ID, hyperloop_env.QUARTER_ID])
@pytest.mark.parametrize("damper", [1.0, -1.0, None])
def test_default_step_resolves_a_saturated_damper(env_id, damper):
    """Body acceleration at the default 4 substeps within 1 % of 32 substeps, damper held at +-1 or random.

    With c_max = 2e5 N s/m this was 38 % off (the damper mode at 4150 1/s is beyond RK4 at 1.25 ms).
    """
    n = 2 if env_id == hyperloop_env.POD_ID else 1
    action = None if damper is None else [0.0, damper] * n
    ref = _acc_rms(env_id, 32, action)
    assert _acc_rms(env_id, 4, action) == pytest.approx(ref, rel=0.01)


def test_light_primary_with_stiff_damper_still_resolved():
    """The worst corner of domain randomisation (m_p - 20 %) passes the guard and stays accurate."""
    q = QuarterParams().scaled(0.8, 0.8, 1.0)
    ref = _acc_rms(hyperloop_env.QUARTER_ID, 32, [0.0, 1.0], quarter=q)
    assert _acc_rms(hyperloop_env.QUARTER_ID, 4, [0.0, 1.0], quarter=q) == pytest.approx(ref, rel=0.01)


def test_integration_step_that_cannot_resolve_the_damper_is_refused():
    with pytest.raises(ValueError, match="damper mode.*raise substeps to at least 4"):
        gym.make(hyperloop_env.POD_ID, substeps=3)
    with pytest.raises(ValueError, match="domain_randomization=0.2"):
        gym.make(hyperloop_env.POD_ID, substeps=3, domain_randomization=0.2)
    stiff = ActuatorParams(damper_max_N_s_per_m=2e5)
    with pytest.raises(ValueError, match="damper_max_N_s_per_m"):
        gym.make(hyperloop_env.QUARTER_ID, actuators=stiff)
    gym.make(hyperloop_env.QUARTER_ID, actuators=stiff, substeps=8)  # fine with a shorter step
    gym.make(hyperloop_env.POD_ID, actuators="ideal", substeps=2)  # ideal: only b_s (1046 1/s)


# ---------------------------------------------------------------------------------------------
# Sensor noise (drawn in the kernel from a counter-based generator keyed by the pod's np_random)


def _noise_samples(env_id, n_steps, seed=0, **kw):
    noisy = gym.make(env_id, **kw)
    clean = gym.make(env_id, sensor_noise=0.0, **{k: v for k, v in kw.items() if k != "sensor_noise"})
    a = np.zeros(N_ACT[env_id], np.float32)
    rows = [noisy.reset(seed=seed)[0] - clean.reset(seed=seed)[0]]
    for _ in range(n_steps):
        rows.append(noisy.step(a)[0].astype(float) - clean.step(a)[0].astype(float))
    return np.array(rows)


@pytest.mark.parametrize("env_id", IDS)
def test_sensor_noise_is_white_gaussian_with_the_documented_std(env_id):
    n_c = 2 if env_id == POD else 1
    std = np.array(tasks.sensor_noise_defaults(n_c))
    assert std.shape == (N_OBS_SENSORS[env_id],)
    # float32 observations: compare where the rounding of the clean value is far below the noise
    # (and not the velocity estimates, which integrate the accelerometer's noise)
    ok = np.abs(std) > 1e-4
    e = _noise_samples(env_id, 3000, sensor_noise=1.0)[:, ok] / std[ok]
    assert np.all(np.abs(e.mean(axis=0)) < 0.1)
    np.testing.assert_allclose(e.std(axis=0), 1.0, rtol=0.06)
    assert np.all(np.abs(np.mean(e[1:] * e[:-1], axis=0)) < 0.08)  # white in time
    c = np.corrcoef(e.T)
    assert np.all(np.abs(c[np.triu_indices_from(c, 1)]) < 0.08)  # independent channels
    kurt = np.mean(e**4, axis=0) / np.mean(e**2, axis=0) ** 2
    np.testing.assert_allclose(kurt, 3.0, atol=0.4)  # Gaussian, not uniform (1.8)


def test_sensor_noise_scale_and_seed():
    a = _noise_samples(POD, 200, seed=4, sensor_noise=2.0)
    b = _noise_samples(POD, 200, seed=4, sensor_noise=1.0)
    np.testing.assert_allclose(a[:, :5], 2.0 * b[:, :5], rtol=1e-3, atol=4e-6)  # same draws, scaled (float32 obs)
    c = _noise_samples(POD, 200, seed=5, sensor_noise=1.0)
    assert not np.allclose(b, c)
    assert np.all(np.abs(b[0, :5]) > 0)  # the first reading after reset is noisy too


N_OBS_SENSORS = {POD: 16, QUARTER: 7}


@pytest.mark.parametrize("env_id", IDS)
def test_body_velocity_estimate_follows_the_true_body_velocity(env_id):
    env = gym.make(env_id)  # sensors with the default noise
    obs, _ = env.reset(seed=11)
    labels = [n for n, _ in env.unwrapped.observation_labels]
    assert len(labels) == N_OBS_SENSORS[env_id] == obs.shape[0]
    core = env.unwrapped.core
    iv = labels.index("body_velocity_estimate_front" if env_id == POD else "body_velocity_estimate")
    ia = labels.index("actuator_force_front" if env_id == POD else "actuator_force")
    rng = np.random.default_rng(0)
    est, true, force, force_true = [], [], [], []
    for _ in range(800):
        obs, *_ = env.step(rng.uniform(-0.5, 0.5, env.action_space.shape).astype(np.float32))
        y = core.states[0]
        true.append(y[3] + 0.5 * core.params[0, physics.P_L] * y[5] if env_id == POD else y[3])
        est.append(obs[iv])
        force.append(obs[ia])
        force_true.append(y[10] if env_id == POD else y[4])
    est, true = np.array(est[200:]), np.array(true[200:])  # after the 2 s integrator settles
    assert np.corrcoef(est, true)[0, 1] > 0.95
    assert np.sqrt(np.mean((est - true) ** 2)) < 0.3 * np.sqrt(np.mean(true**2))
    np.testing.assert_allclose(force, force_true, atol=60.0)  # 10 N load-cell noise
    assert np.std(force_true) > 200.0


def test_state_observations_have_no_estimates():
    env = gym.make(POD, observe="state")
    assert env.observation_space.shape == (13,)
    assert not any("estimate" in n for n, _ in env.unwrapped.observation_labels)


def test_damper_weight_penalises_the_damper_command():
    a = np.array([0.0, 0.5], np.float32)
    free, paid = gym.make(QUARTER, sensor_noise=0.0), gym.make(QUARTER, sensor_noise=0.0, damper_weight=2.0)
    free.reset(seed=0)
    paid.reset(seed=0)
    _, r0, *_, i0 = free.step(a)
    _, r1, *_, i1 = paid.step(a)
    assert i0["reward_terms"]["damper"] == 0.0
    assert i1["reward_terms"]["damper"] == pytest.approx(-2.0 * 0.25)
    assert r1 == pytest.approx(r0 - 0.5)
    with pytest.raises(ValueError, match="damper_weight"):
        gym.make(QUARTER, damper_weight=-1.0)
