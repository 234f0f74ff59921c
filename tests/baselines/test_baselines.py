"""Classical baselines (baselines/): the predict protocol, the paper's compensators, skyhook, LQR.

The linear checks use python-control on the sampled corner model
(:func:`baselines.design.sampled_plant`): closed-loop eigenvalues of the
discretised lead (Table 3) and lead + PD (Table 4) at the env's 200 Hz, and the LQR's
measured cost against the Riccati prediction x0ᵀ P x0.
"""

import control
import gymnasium as gym
import numpy as np
import pytest

import hyperloop_env  # noqa: F401  (registers the ids)
from baselines import CONTROLLERS, design, env_spec, make_controller
from hyperloop_env.model.params import ActuatorParams, QuarterParams
from hyperloop_env.model.physics import quarter_state_space

POD = "hyperloop_env/HyperloopPod-v1"
QUARTER = "hyperloop_env/QuarterSuspension-v1"

#: (controller name, options) exercised by the episode tests
CASES = [
    ("passive", {}),
    ("lead", {}),
    ("lead_pd", {}),
    ("skyhook", {}),
    ("skyhook", {"mode": "groundhook"}),
    ("skyhook", {"mode": "hybrid"}),
    ("lqr", {}),
]


def _episode(env, ctrl, seed=0):
    """One episode; returns (number of steps, truncated?, actions (T, n_act))."""
    obs, _ = env.reset(seed=seed)
    start = True
    actions = []
    while True:
        a, _ = ctrl.predict(obs, episode_start=start)
        start = False
        assert a.dtype == np.float32 and a.shape == env.action_space.shape
        actions.append(a)
        obs, r, terminated, truncated, info = env.step(a)
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        if terminated or truncated:
            return len(actions), truncated, np.array(actions)


# ---------------------------------------------------------------------------
# protocol


def test_passive_returns_zeros():
    env = gym.make(POD, actuators="physical")
    ctrl = make_controller("passive", env)
    obs, _ = env.reset(seed=0)
    a, state = ctrl.predict(obs)
    assert a.shape == (4,) and a.dtype == np.float32 and not a.any() and state is None
    batch = np.stack([obs] * 3)
    a, _ = ctrl.predict(batch, episode_start=np.ones(3, bool))
    assert a.shape == (3, 4) and not a.any()


@pytest.mark.parametrize("env_id", [QUARTER, POD])
@pytest.mark.parametrize("actuators", ["ideal", "physical"])
@pytest.mark.parametrize("observe", ["state", "sensors"])
def test_every_controller_runs_a_full_episode(env_id, actuators, observe):
    env = gym.make(env_id, actuators=actuators, observe=observe, scenario="bump_5mm")
    for name, options in CASES:
        if name == "lqr" and observe != "state":
            continue
        ctrl = make_controller(name, env, **options)
        steps, truncated, actions = _episode(env, ctrl)
        if name == "skyhook" and options.get("mode") == "groundhook" and actuators == "ideal":
            # ideal groundhook on the bump throws the primary ~45 mm off the track (81 mm gap): v1 ends
            # that episode at the lift-off limit (the lift law out of range), as it should
            assert steps < hyperloop_env.MAX_EPISODE_STEPS or truncated
            continue
        assert truncated and steps == hyperloop_env.MAX_EPISODE_STEPS, (name, options)
        assert np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)
        if name != "passive":
            assert np.abs(actions).max() > 0, (name, options)


@pytest.mark.parametrize("actuators", ["ideal", "physical"])
def test_controllers_survive_roughness(actuators):
    """The default scenario (random roughness) with the state observation on the pod.

    Not the lead on z_p: with ideal actuators it hits the travel limit on about a third
    of the roughness seeds (documented in LeadController).
    """
    env = gym.make(POD, actuators=actuators, observe="state")
    for name in ("passive", "lead_pd", "skyhook", "lqr"):
        steps, truncated, actions = _episode(env, make_controller(name, env), seed=3)
        assert truncated, name
        assert np.all(np.abs(actions) <= 1.0)


@pytest.mark.parametrize("name", ["lead", "lead_pd", "skyhook"])
def test_batch_predict_equals_per_env_predict(name):
    n = 3
    venv = gym.make_vec(QUARTER, num_envs=n, vectorization_mode="vector_entry_point", actuators="physical",
                        observe="sensors")
    batch_ctrl = make_controller(name, venv)
    singles = [make_controller(name, venv) for _ in range(n)]
    obs, _ = venv.reset(seed=5)
    start = np.ones(n, bool)
    for _ in range(60):
        a, _ = batch_ctrl.predict(obs, episode_start=start)
        assert a.shape == (n, 2)
        for i, c in enumerate(singles):
            ai, _ = c.predict(obs[i], episode_start=bool(start[i]))
            np.testing.assert_allclose(a[i], ai, rtol=1e-6, atol=1e-7)
        start[:] = False
        obs, _, term, trunc, _ = venv.step(a)
    assert np.abs(batch_ctrl.filter_state).max() > 0


def test_episode_start_resets_filter_state():
    env = gym.make(POD, actuators="ideal", observe="sensors")
    ctrl = make_controller("lead_pd", env)
    obs, _ = env.reset(seed=1)
    start = True
    for _ in range(40):
        a, _ = ctrl.predict(obs, episode_start=start)
        start = False
        obs, *_ = env.step(a)
    fresh = make_controller("lead_pd", env)
    a_fresh, _ = fresh.predict(obs)  # first call: from rest
    a_cont, _ = ctrl.predict(obs, episode_start=False)
    assert not np.allclose(a_cont, a_fresh)
    ctrl.predict(obs, episode_start=False)
    a_reset, _ = ctrl.predict(obs, episode_start=True)
    np.testing.assert_array_equal(a_reset, a_fresh)
    # batch: only the flagged env restarts
    batch = np.stack([obs, obs])
    ctrl.reset()
    ctrl.predict(batch, episode_start=np.array([True, True]))
    ctrl.predict(batch)
    a2, _ = ctrl.predict(batch, episode_start=np.array([False, True]))
    np.testing.assert_array_equal(a2[1], a_fresh)
    assert not np.allclose(a2[0], a_fresh)
    # reset(): the next call starts from rest
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.predict(obs)[0], a_fresh)


def test_malformed_observation_raises():
    env = gym.make(QUARTER, observe="state")
    ctrl = make_controller("lead", env)
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(6,\)"):
        ctrl.predict(np.zeros(5))
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        ctrl.predict(np.zeros((2, 6, 1)))
    bad = obs.copy()
    bad[2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ctrl.predict(bad)
    with pytest.raises(ValueError, match="episode_start"):
        ctrl.predict(np.stack([obs] * 3), episode_start=np.ones(2, bool))


def test_unknown_names_and_options_raise():
    env = gym.make(QUARTER)
    with pytest.raises(ValueError, match="'pid'"):
        make_controller("pid", env)
    with pytest.raises(ValueError, match="gain"):
        make_controller("lead", env, gain=1.0)
    with pytest.raises(ValueError, match="mode"):
        make_controller("skyhook", env, mode="moonhook")
    with pytest.raises(ValueError, match="foo"):
        make_controller("passive", env, foo=1)
    with pytest.raises(ValueError, match="observe='state'"):
        make_controller("lqr", env)  # default observe="sensors"
    with pytest.raises(ValueError, match="z_p"):
        make_controller("lead", env, measurement="z_p")  # not measurable with sensors
    with pytest.raises(ValueError, match="cannot find"):
        make_controller("lead", gym.make("Pendulum-v1"))
    assert sorted(CONTROLLERS) == ["lead", "lead_pd", "lqg", "lqr", "passive", "skyhook"]


def test_env_spec_from_every_kind_of_env():
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    single = gym.make(POD, actuators="ideal", observe="state", control_dt_s=0.004)
    venv = gym.make_vec(POD, num_envs=2, vectorization_mode="vector_entry_point", actuators="ideal",
                        observe="state", control_dt_s=0.004)
    dummy = DummyVecEnv([lambda: Monitor(gym.make(POD, actuators="ideal", observe="state", control_dt_s=0.004))])
    for env in (single, single.unwrapped, venv, dummy):
        spec = env_spec(env)
        assert (spec.n_corners, spec.n_obs, spec.n_act, spec.observe) == (2, 13, 4, "state")
        assert spec.control_dt_s == 0.004 and spec.force_limit_N == 50_000.0
        assert spec.corner.secondary_mass_kg == 1325.0
    try:
        from hyperloop_env.envs.sb3 import make_sb3_vec_env
    except ImportError:  # pragma: no cover - the adapter is optional here
        return
    sb3 = make_sb3_vec_env(QUARTER, n_envs=2, seed=0)
    assert env_spec(sb3).n_obs == 7


def test_evaluate_policy_accepts_a_controller():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make(QUARTER, actuators="ideal", observe="sensors", episode_s=1.0, max_episode_steps=200))
    passive = evaluate_policy(make_controller("passive", env), env, n_eval_episodes=2, warn=False)
    mean, std = evaluate_policy(make_controller("lead_pd", env), env, n_eval_episodes=2)
    assert np.isfinite(mean) and np.isfinite(std)
    assert mean > passive[0]  # lead + PD (gap and accelerometer) beats passive on the default roughness


# ---------------------------------------------------------------------------
# signs (docs/reference.md §3.4: both forces on the primary, reaction on the body)


def test_signs_push_the_primary_down_and_damp_the_body():
    env = gym.make(QUARTER, actuators="ideal", observe="state")
    labels = [n for n, _ in env.unwrapped.observation_labels]
    obs = np.zeros(len(labels), np.float32)
    obs[labels.index("z_p")] = 1e-3
    assert make_controller("lead", env).predict(obs)[0][0] < 0  # F_a < 0 on a primary above equilibrium
    # body moving up (z_s rising at 0.01 m/s), primary at rest
    b_s, F_d = 5.04e4, 20_000.0
    pd = make_controller("lead_pd", env)
    sky = make_controller("skyhook", env)
    obs = np.zeros(len(labels), np.float32)
    pd.predict(obs, episode_start=True)
    obs[labels.index("z_s")] = 0.01 * env.unwrapped.control_dt_s
    obs[labels.index("zdot_s")] = 0.01
    a_pd = pd.predict(obs)[0]
    a_sky = sky.predict(obs, episode_start=True)[0]
    # the damper's total force on the primary, b_s (ż_s − ż_p) + u_d, is positive, so the
    # body receives a downward force: both damp the body
    assert b_s * 0.01 + a_pd[1] * F_d > 0 and a_pd[1] > 0
    assert b_s * 0.01 + a_sky[1] * F_d > 0
    # skyhook's command is u_d = c_sky ż_s − b_s (ż_s − ż_p): total force c_sky ż_s
    c_sky = sky.options["sky_damping_N_s_per_m"]
    assert a_sky[1] == pytest.approx((c_sky - b_s) * 0.01 / F_d, rel=1e-6)


# ---------------------------------------------------------------------------
# linear analysis at the env's control step


@pytest.mark.parametrize("actuators", ["ideal", "physical"])
@pytest.mark.parametrize("observe", ["state", "sensors"])
def test_discrete_lead_closed_loop_is_stable(actuators, observe):
    env = gym.make(QUARTER, actuators=actuators, observe=observe)
    lead = make_controller("lead", env)
    assert lead.options["lead_gain_N_per_m"] == 1.887e6  # Table 3, unchanged
    ev = lead.closed_loop_eigenvalues()
    assert np.abs(ev).max() < 1.0, np.sort(np.abs(ev))
    # the paper's gains leave a lightly damped body mode (~2.4 Hz), but inside the circle
    assert np.abs(ev).max() > 0.99
    ev_pd = make_controller("lead_pd", env).closed_loop_eigenvalues()
    assert np.abs(ev_pd).max() < 1.0, np.sort(np.abs(ev_pd))


def test_lead_closed_loop_matches_python_control_feedback():
    """The sampled loop built by hand equals control.feedback of c2d(plant, zoh) and c2d(K_lead, tustin)."""
    dt = 0.005
    q = QuarterParams()
    lin = quarter_state_space(q)
    plant = control.ss(lin.A, lin.B[:, 1:2], lin.C[0:1], 0)  # F_a -> z_p
    loop = control.feedback(control.c2d(plant, dt, "zoh"), control.c2d(control.ss(design.lead_tf()), dt, "tustin"))
    env = gym.make(QUARTER, actuators="ideal", observe="state")
    ours = make_controller("lead", env).closed_loop_eigenvalues()
    ref = control.poles(loop)
    # ours also carries the two held-input states (eigenvalues 0)
    ours = ours[np.abs(ours) > 1e-9]
    np.testing.assert_allclose(np.sort_complex(ours), np.sort_complex(ref), atol=1e-9)


def test_pd_alone_destabilises_the_sampled_loop():
    """Documented in LeadPDController: Table 4's PD without the lead is unstable at 200 Hz."""
    q, act, dt = QuarterParams(), ActuatorParams(mode="ideal"), 0.005
    plant = design.sampled_plant(q, act, dt, "state")
    pd = design.discretise(design.pd_tf(), dt)
    S = np.zeros((1, 6))
    S[0, 2] = 1.0  # z_s
    ctrl = control.ss(pd.A, pd.B @ S, np.vstack([0 * pd.C, pd.C]), np.vstack([0 * pd.D @ S, pd.D @ S]), dt)
    assert np.abs(control.poles(design.close_loop(plant, ctrl))).max() > 1.0


@pytest.mark.parametrize("actuators", ["ideal", "physical"])
def test_lqr_cost_matches_riccati_on_the_discrete_model(actuators):
    """Drive the ZOH model the LQR was designed on with the controller's predict: J = x0ᵀ P x0."""
    env = gym.make(QUARTER, linear=True, observe="state", actuators=actuators)
    ctrl = make_controller("lqr", env)
    d = ctrl.design
    assert np.abs(d.closed_loop_eigenvalues).max() < 1.0
    # a 0.5 mm track step (1 mm would saturate the 5 kN physical actuator for a step)
    x = np.array([-5e-4, 0.0, -5e-4, 0.0] + ([0.0] if len(d.states) == 5 else []))
    x0 = x.copy()
    J = 0.0
    for k in range(4000):
        obs = np.zeros(6)
        obs[:4] = x[:4]  # z_t = 0: positions are relative to the track
        if len(x) == 5:
            obs[5] = x[4]
        a, _ = ctrl.predict(obs.astype(np.float32), episode_start=(k == 0))
        u = -d.K @ x
        np.testing.assert_allclose(a, u, rtol=1e-5, atol=1e-6)  # float32 obs and actions
        J += d.stage_cost(x, u)
        x = d.A @ x + d.B @ u
    assert J == pytest.approx(ctrl.riccati_cost(x0), rel=1e-6)
    # the sampled plant closed with the controller has dlqr's eigenvalues (plus the held-input states' zeros)
    ev = ctrl.closed_loop_eigenvalues()
    ev = ev[np.abs(ev) > 1e-9]
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(d.closed_loop_eigenvalues), atol=1e-8)


def test_lqr_cost_in_the_linear_env_matches_riccati():
    """The env's linear quarter (RK4, 4 substeps) over the 1 mm step: measured cost within 2 % of x0ᵀ P x0.

    The step is at 15 m, reached exactly at step 20 (t = 0.1 s at 150 m/s): the first
    observation that sees it gives x0 (positions relative to the track). From there the
    track is constant, so the env runs the homogeneous model the LQR was designed on.
    """
    env = gym.make(QUARTER, linear=True, observe="state", actuators="ideal", scenario="step_1mm", sensor_noise=0,
                   episode_s=10.0, max_episode_steps=2000)
    ctrl = make_controller("lqr", env)
    obs, _ = env.reset(seed=0)
    start = True
    x0, J = None, 0.0
    for _ in range(2000):
        x = ctrl.design_state(obs)[0]
        a, _ = ctrl.predict(obs, episode_start=start)
        start = False
        assert np.all(np.abs(a) < 1.0)  # the clip never binds: the loop is linear
        if x0 is None and obs[4] != 0.0:
            x0 = x.copy()
        if x0 is not None:
            J += ctrl.design.stage_cost(x, a.astype(float))
        obs, _, terminated, truncated, _ = env.step(a)
        assert not terminated
    assert x0 is not None and x0[0] == pytest.approx(-1e-3, rel=1e-3)
    assert J == pytest.approx(ctrl.riccati_cost(x0), rel=0.02)


def test_lqr_cost_forms_and_pod():
    env = gym.make(POD, observe="state", actuators="ideal")
    c_int = make_controller("lqr", env)
    c_smp = make_controller("lqr", env, cost="sampled")
    assert c_int.options["cost"] == "integral" and c_smp.options["cost"] == "sampled"
    for c in (c_int, c_smp):
        assert np.all(np.linalg.eigvalsh(c.R) > 0) and np.abs(c.design.closed_loop_eigenvalues).max() < 1
    x0 = np.array([[-1e-3, 0, -1e-3, 0], [0, 0, 0, 0]])
    assert c_int.riccati_cost(x0) == pytest.approx(c_int.riccati_cost(x0[0]))
    with pytest.raises(ValueError, match="cost"):
        make_controller("lqr", env, cost="h2")


@pytest.mark.parametrize("weights", [{}, {"effort_weight": 10.0, "damper_weight": 10.0}])
def test_lqr_reward_cost_is_exactly_the_envs_cost(weights):
    """cost="reward": the design's stage cost x_kᵀQx_k + 2x_kᵀNu_k + u_kᵀRu_k equals minus the env's reward.

    On a flat stretch of track (step_1mm before the step arrives), the linear quarter with ideal
    actuators is exactly linear and its RK4 step is exactly ``rk4_map``, so the two agree to
    rounding. (Physical actuators saturate and the damper is projected: not an LQ problem.)
    """
    actuators = "ideal"
    env = gym.make("hyperloop_env/QuarterSuspension-v1", linear=True, observe="state", actuators=actuators,
                   scenario="step_1mm", sensor_noise=0.0, **weights)
    ctrl = make_controller("lqr", env, cost="reward")
    assert ctrl.options["travel_weight"] == 0.1  # the env's weights
    assert ctrl.options["damper_weight"] == weights.get("damper_weight", 0.0)
    env.reset(seed=0)
    core = env.unwrapped.core
    core.states[0, :4] = [1e-3, 0.02, -2e-3, 0.05]
    n = ctrl.design.A.shape[0]
    for k in range(15):  # the step is at 15 m: 100 ms at 150 m/s
        x = core.states[0, :n].copy()  # track flat at 0: these are the design's relative coordinates
        u = -ctrl.design.K @ x
        assert np.all(np.abs(u) < 1.0)  # no clipping
        _, r, *_ = env.step(u.astype(np.float32))
        np.testing.assert_allclose(ctrl.design.stage_cost(x, u.astype(np.float32).astype(float)), -r, rtol=1e-6)


def test_rk4_map_matches_the_compiled_linear_quarter():
    """design.rk4_map is the env's discrete dynamics: one control step of the kernel from unit states."""
    env = gym.make(QUARTER, linear=True, observe="state", actuators="ideal", scenario="step_1mm", sensor_noise=0.0)
    env.reset(seed=0)
    core = env.unwrapped.core
    Ac, Bc = design.continuous_corner(core.quarter, core.actuators)
    scale = np.array([core.actuators.force_limit_N, core.actuators.damper_force_range_N])
    Ad, Bd = design.rk4_map(Ac, Bc[:, 1:] * scale, core.control_dt_s, core.substeps)
    for j in range(4):
        env.reset(seed=0)
        x0 = np.zeros(4)
        x0[j] = 1e-3
        core.states[0, :4] = x0
        env.step(np.zeros(2, np.float32))
        np.testing.assert_allclose(core.states[0, :4], Ad @ x0, rtol=1e-9, atol=1e-15)
    env.reset(seed=0)
    env.step(np.array([0.5, 0.0], np.float32))
    np.testing.assert_allclose(core.states[0, :4], Bd @ [0.5, 0.0], rtol=1e-9, atol=1e-15)


def test_lq_benchmark_reference_is_the_unsaturated_optimum():
    """agents.lq_benchmark: the LQR designed on the env's own cost beats every other linear law there
    and never reaches the action bounds (so clipping cannot spoil its optimality)."""
    from agents.lq_benchmark import LQ_ENV_ID, LQ_ENV_KWARGS, run

    res = run(None, seeds=2)
    rows = res["rows"]
    opt = rows["lqr (cost=reward, optimal)"]
    assert opt["terminations"] == 0
    assert opt["cost_per_step"] < rows["lqr (default baseline)"]["cost_per_step"] < rows["passive"]["cost_per_step"]
    env = gym.make(LQ_ENV_ID, **LQ_ENV_KWARGS)
    ctrl = make_controller("lqr", env, cost="reward")
    obs, _ = env.reset(seed=1_000_000)
    peak = 0.0
    for k in range(1000):
        a, _ = ctrl.predict(obs, episode_start=k == 0)
        peak = max(peak, float(np.abs(a).max()))
        obs, *_ = env.step(a)
    assert peak < 0.95
    # LQRs designed for other weights cost more on the env's cost (same seeds)
    from hyperloop_env.metrics import evaluation

    def cost(c):
        recs = evaluation.rollout(c, LQ_ENV_ID, LQ_ENV_KWARGS, "roughness", [1_000_000, 1_000_001])
        return np.mean([-np.mean(r.reward) for r in recs])

    # (LQR is the optimum for a white disturbance; the roughness slope is white only within its band,
    # so a design for nearby weights can tie on given seeds: none may win by more than 0.1 %)
    best = cost(ctrl)
    others = {}
    for other in ({"travel_weight": 1.0}, {"gap_weight": 1.0}, {"effort_weight": 1.0}, {"damper_weight": 1.0}):
        others[str(other)] = c = cost(make_controller("lqr", env, cost="reward", **other))
        assert c > best * (1 - 1e-3), other
    assert max(others.values()) > 1.01 * best


def test_actuators_as_a_dict_of_fields():
    env = gym.make(QUARTER, actuators={"mode": "ideal", "damper_force_range_N": 1e5})
    assert env.unwrapped.core.actuators == ActuatorParams(mode="ideal", damper_force_range_N=1e5)
    with pytest.raises(ValueError, match="unknown ActuatorParams field.*'force_N'"):
        gym.make(QUARTER, actuators={"force_N": 3})
