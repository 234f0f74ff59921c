"""The strong references: the tuned ``lqr`` (baselines.tuning) and the ``lqg`` (baselines.lqg).

* the Kalman filter's steady-state error covariance P⁺ against the error covariance
  measured on a long simulated run of its linear model with the same noise;
* the tuning's cache: a second call hits it, another configuration misses it, the
  key ignores what does not shape the dynamics, the package's entries are found;
* closed-loop episodes of the tuned ``lqr`` and of ``lqg`` on the pod and the quarter;
* batched predict equals per-env predict (the internal states of both);
* the evaluator's actuator saturation fraction.
"""

import math

import gymnasium as gym
import numpy as np
import pytest
import scipy.signal

import hyperloop_env
from baselines import design, env_spec, lqg, make_controller, tuning
from baselines.controllers import lqr_design_for
from hyperloop_env import plugins
from hyperloop_env.metrics import evaluation
from hyperloop_env.metrics.criteria import weighting_sos

POD = hyperloop_env.POD_ID
QUARTER = hyperloop_env.QUARTER_ID
HELD_OUT = [evaluation.EVAL_SEED_BASE, evaluation.EVAL_SEED_BASE + 1]
#: the options the shipped entries hold for the default physical pod (a free damper on the Wk cost, its lag modelled)
WK_OPTIONS = dict(cost="wk", damper_lag=True, travel_weight=30.0, effort_weight=1e-2 / 3)


# ---------------------------------------------------------------------------
# Kalman filter


@pytest.mark.parametrize("delay", [0, 2])
def test_kalman_error_covariance_matches_a_simulated_run(delay):
    """Simulate the filter's own linear model with its noise: the measured cov(s − ŝ) is P⁺ within sampling error.

    The error of a linear filter evolves on its own, ``e+ = (I − MC)(A e + ν) − M v``, whatever the
    state does, with one slow mode: the corner's common velocity (both bodies moving together) is
    seen only through the integrated accelerometers, |λ| = 0.99988 (8,700 steps). The run therefore
    starts each of many chains from a draw of P⁺ (the true state drawn, the estimate zero) and checks
    that the error covariance stays there: P⁺ is the steady state. A wrong P⁺ drifts within the run
    (the other modes settle in tens of steps).
    """
    spec = env_spec(gym.make(QUARTER, observe="sensors"))
    d, _ = lqr_design_for(spec, **WK_OPTIONS)
    std = np.array([1e-5, 1e-5, 1e-3, 1e-2, 1e-2, 10.0])
    kd = lqg.kalman_design(d, std, delay, lqg.track_velocity_intensity(150.0, 1e-6), force_noise_N=300.0)
    assert np.abs(kd.eigenvalues).max() < 1.0
    rng = np.random.default_rng(0)
    n = kd.A.shape[0]

    def sqrt_psd(P):
        w, U = np.linalg.eigh(0.5 * (P + P.T))
        return U * np.sqrt(np.clip(w, 0.0, None))

    Lw, L0 = sqrt_psd(kd.W), sqrt_psd(kd.P_post)
    Lv = np.sqrt(np.diag(kd.V))
    chains, steps, measured_steps = 1000, 600, 400
    s = rng.standard_normal((chains, n)) @ L0.T
    est = np.zeros((chains, n))
    u = np.zeros((chains, 2))
    acc = np.zeros((n, n))
    for k in range(steps):
        u_prev = u
        s = s @ kd.A.T + u_prev @ kd.B.T + rng.standard_normal((chains, n)) @ Lw.T
        y = s @ kd.C.T + rng.standard_normal((chains, len(Lv))) * Lv
        est = kd.filter(est, u_prev, y)
        u = np.clip(-(est[:, :kd.n_lqr] @ d.K.T), -1.0, 1.0)  # closed loop: the error does not depend on it
        if k >= steps - measured_steps:
            e = s - est
            acc += e.T @ e
    measured = acc / (chains * measured_steps)
    # the corner's states, and the relative velocity (the travel rate, measured) and the common velocity
    T = np.zeros((6, n))
    T[[0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
    T[4, [1, 3]] = [-1.0, 1.0]
    T[5, [1, 3]] = 0.5
    pred = np.diag(T @ kd.P_post @ T.T)
    meas = np.diag(T @ measured @ T.T)
    # positions and relative velocity: 400 steps x 1000 chains of fast errors; the velocities carry the
    # slow common mode, whose 1000 chains barely decorrelate within the run (4.5 % standard error)
    fast, slow = [0, 2, 4], [1, 3, 5]
    np.testing.assert_allclose(meas[fast], pred[fast], rtol=0.05)
    np.testing.assert_allclose(meas[slow], pred[slow], rtol=0.15)
    assert kd.P_post[4, 4] < 1.0  # the load cell and the model pin the actuator force to within 1 N


def test_kalman_design_reads_the_env_sensor_model():
    env = gym.make(POD, observe="sensors", sensor_noise=2.0, sensor_delay_steps=1)
    ctrl = make_controller("lqg", env, lqr_options=WK_OPTIONS)
    kd = ctrl.kalman
    assert kd.channels == lqg.KALMAN_CHANNELS and kd.delay_steps == 1
    np.testing.assert_allclose(np.sqrt(np.diag(kd.V)), 2.0 * np.array([1e-5, 1e-5, 1e-3, 1e-2, 1e-2, 10.0]),
                               rtol=1e-6)
    assert kd.track_velocity_intensity_m2_s == pytest.approx(math.pi * 1e-6 * 150.0)
    with pytest.raises(ValueError, match="observe='sensors'"):
        make_controller("lqg", gym.make(POD, observe="state"))


def test_wk_filter_is_the_evaluators():
    A, B, C, D = design.wk_filter(0.005)
    x = np.random.default_rng(1).standard_normal(400)
    ref = scipy.signal.sosfilt(weighting_sos("wk", 200.0), x)
    w = np.zeros(A.shape[0])
    out = []
    for a in x:
        out.append(C @ w + D * a)
        w = A @ w + B * a
    np.testing.assert_allclose(out, ref, atol=1e-12)


# ---------------------------------------------------------------------------
# tuning and its cache


def test_tuning_cache_hits_and_misses(tmp_path, monkeypatch):
    monkeypatch.setenv(tuning.CACHE_DIR_ENV, str(tmp_path))
    kw = dict(linear=True, actuators="ideal", speed_m_s=140.0)  # not among the shipped entries
    first = tuning.tune_lqr(QUARTER, kw, seeds=[0, 1], budget=3)
    assert not first.cached and first.evaluations == 3 and (tmp_path / tuning.CACHE_FILE).is_file()
    assert first.wk_rms_m_s2 <= first.default_wk_rms_m_s2
    second = tuning.tune_lqr(QUARTER, dict(kw, episode_s=2.0, observe="sensors"), seeds=[0, 1], budget=3)
    assert second.cached and second.key == first.key and second.options == first.options
    other = tuning.tune_lqr(QUARTER, dict(kw, speed_m_s=120.0), seeds=[0, 1], budget=2)
    assert not other.cached and other.key != first.key
    # the benchmark's lookup finds the user cache's entry (no tuning, nothing printed)
    env = gym.make(QUARTER, observe="state", **kw)
    assert tuning.tuned_lqr_options(env, auto_tune=False) == first.options
    # a configuration without an entry: the defaults, with a warning, when the one-off tuning is off
    with pytest.warns(UserWarning, match="default options"):
        assert tuning.tuned_lqr_options(gym.make(QUARTER, observe="state", speed_m_s=99.0), auto_tune=False) == {}
    with pytest.raises(ValueError, match="training seeds"):
        tuning.tune_lqr(QUARTER, kw, seeds=[evaluation.EVAL_SEED_BASE], budget=1)


def test_cache_key_holds_the_dynamics_only():
    def key(env_id=POD, **kw):
        return tuning.config_key(tuning.config_identity(gym.make(env_id, **kw)))

    base = key()
    assert key(episode_s=1.0, observe="state", scenario="bump_5mm", sensor_noise=3.0, effort_weight=1.0) == base
    for kw in (dict(actuators="ideal"), dict(speed_m_s=120.0), dict(travel_limit_m=0.03), dict(sensor_delay_steps=1)):
        assert key(**kw) != base, kw
    assert key(QUARTER) != base
    # the package ships the default pod and quarter (physical and ideal actuators)
    for env_id in (POD, QUARTER):
        for act in ("physical", "ideal"):
            entry = tuning.lookup(key(env_id, actuators=act))
            assert entry is not None and entry["source"] == "package", (env_id, act)
            assert entry["procedure_version"] == tuning.TUNING_VERSION
            assert all(s < evaluation.EVAL_SEED_BASE for s in entry["seeds"])
            assert entry["objective_wk_rms_m_s2"] < 0.92 * entry["default_wk_rms_m_s2"]


# ---------------------------------------------------------------------------
# closed loops


@pytest.mark.parametrize("env_id", [POD, QUARTER])
def test_tuned_lqr_and_lqg_run_full_episodes(env_id, monkeypatch):
    monkeypatch.setenv(tuning.AUTOTUNE_ENV, "0")  # the shipped entries must serve: no tuning here
    wk = {}
    for name in ("lqr", "lqr_default", "lqg"):
        entry = plugins.controller_entry(name)
        probe = gym.make(env_id, observe=entry.observe)
        ctrl = entry.factory(probe)
        if name == "lqr":
            assert ctrl.options["cost"] == "wk" and ctrl.options["damper_lag"]  # the tuned options
        if name == "lqg":  # the tuned lqr's gain
            tuned = plugins.make_controller("lqr", gym.make(env_id, observe="state"))
            assert ctrl.options["lqr_options"] == tuned.options
        recs = evaluation.rollout(ctrl, env_id, {}, "roughness", HELD_OUT, name=name)
        ms = [evaluation.episode_metrics(r) for r in recs]
        assert all(m.termination == "time_limit" and m.episode_length_s == pytest.approx(5.0) for m in ms), name
        wk[name] = np.mean([m.wk_rms_m_s2 for m in ms])
    assert wk["lqr"] < 0.92 * wk["lqr_default"], wk
    assert wk["lqg"] < 1.1 * wk["lqr"], wk


def test_tuned_false_gives_the_defaults():
    env = gym.make(POD, observe="state")
    assert plugins.make_controller("lqr", env, tuned=False).options == make_controller("lqr", env).options
    assert plugins.make_controller("lqr_default", env).options == make_controller("lqr", env).options
    assert plugins.controller_entry("lqg").observe == "sensors"


@pytest.mark.parametrize("name", ["lqr", "lqg"])
def test_batch_predict_equals_per_env_predict(name):
    n = 3
    observe = "state" if name == "lqr" else "sensors"
    venv = gym.make_vec(POD, num_envs=n, vectorization_mode="vector_entry_point", observe=observe,
                        sensor_delay_steps=1 if name == "lqg" else 0)
    options = WK_OPTIONS if name == "lqr" else {"lqr_options": WK_OPTIONS}
    batch_ctrl = make_controller(name, venv, **options)
    singles = [make_controller(name, venv, **options) for _ in range(n)]
    obs, _ = venv.reset(seed=5)
    start = np.ones(n, bool)
    for _ in range(80):
        a, _ = batch_ctrl.predict(obs, episode_start=start)
        assert a.shape == (n, 4)
        for i, c in enumerate(singles):
            ai, _ = c.predict(obs[i], episode_start=bool(start[i]))
            np.testing.assert_allclose(a[i], ai, rtol=1e-6, atol=1e-7)
        start[:] = False
        obs, *_ = venv.step(a)
    assert np.abs(batch_ctrl.filter_state).max() > 0


def test_lqr_internal_states_are_the_linear_filter_when_nothing_clips():
    """The tuned law (Wk filter and damper lag inside the controller) equals its LTI output map; stable loop."""
    env = gym.make(QUARTER, observe="state", actuators="ideal")
    ctrl = make_controller("lqr", env, cost="wk", travel_weight=30.0)
    assert np.abs(ctrl.closed_loop_eigenvalues()).max() < 1.0
    env = gym.make(QUARTER, observe="state")
    ctrl = make_controller("lqr", env, **WK_OPTIONS)
    assert np.abs(ctrl.closed_loop_eigenvalues()).max() < 1.0
    sysd = ctrl.output_map()
    A, B, C, D = (np.asarray(m) for m in (sysd.A, sysd.B, sysd.C, sysd.D))
    rng = np.random.default_rng(2)
    x = np.zeros(A.shape[0])
    scale = np.array([ctrl.spec.force_limit_N, ctrl.spec.damper_force_range_N])
    for k in range(50):
        obs = np.zeros(6)
        obs[[0, 1, 2, 3, 5]] = rng.normal(0, [1e-5, 1e-4, 1e-5, 1e-4, 10.0])
        a, _ = ctrl.predict(obs, episode_start=k == 0)
        if k == 0:  # an episode starts at rest: the controller takes the first ż_s as the previous one
            x[ctrl._internal.p_index] = obs[3]
        f = C @ x + D @ obs
        x = A @ x + B @ obs
        assert np.all(np.abs(f / scale) < 1.0)
        np.testing.assert_allclose(a, f / scale, rtol=1e-4, atol=1e-6)


# ---------------------------------------------------------------------------
# the evaluator's saturation metric


def test_actuator_saturation_fraction():
    acts = np.array([[1.0, 1.0, -0.5, 0.0], [-0.9995, 0.0, 0.2, 1.0], [0.3, -1.0, 1.2, 0.0], [0.0, 0.0, 0.0, 0.0]])
    # actuator channels 0 and 2: 1.0, -0.5, -0.9995, 0.2, 0.3, 1.2, 0, 0 -> 3 of 8 at the bound
    assert evaluation.actuator_saturation_fraction(acts) == pytest.approx(3 / 8)
    assert math.isnan(evaluation.actuator_saturation_fraction(None))
    env = gym.make(QUARTER, observe="state")
    rec = evaluation.rollout(make_controller("lqr", env), QUARTER, {}, "roughness", [0], name="lqr")[0]
    assert rec.actions.shape == (1000, 2)
    m = evaluation.episode_metrics(rec)
    assert m.actuator_saturation_fraction == pytest.approx(np.mean(np.abs(rec.actions[:, 0]) >= 0.999))
    assert 0.3 < m.actuator_saturation_fraction < 0.95  # the default lqr sits at its 5 kN bound much of the time
    assert "actuator_saturation_fraction" in evaluation.NUMERIC_METRICS
