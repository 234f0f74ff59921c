"""Preview LQR and MPC (baselines.preview_control, baselines.mpc): the Riccati cost, the QP, closed loops."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal

import hyperloop_env
from hyperloop_env.metrics import criteria
from hyperloop_env.metrics.evaluation import episode_metrics, rollout
from hyperloop_env.model.params import ActuatorParams, VehicleParams

from baselines import preview_control
from baselines.mpc import MPC  # needs osqp (a dependency of the project)
from baselines.preview_control import PreviewLQR, PreviewWeights, preview_corner_model, preview_lqr_design

POD = hyperloop_env.POD_ID
QUARTER = hyperloop_env.QUARTER_ID
CORNER = VehicleParams().corner_params
DT = 0.005


def _model(n_preview=10, **kw):
    return preview_corner_model(CORNER, ActuatorParams(), DT, n_preview, PreviewWeights(travel_weight=10.0,
                                                                                      effort_weight=0.2), **kw)


def test_digital_wk_filter_is_the_evaluators():
    A, B, C, D = preview_control.digital_weighting_ss("wk", 200.0)
    x = np.random.default_rng(0).normal(size=400)
    y_ref = scipy.signal.sosfilt(criteria.weighting_sos("wk", 200.0), x)
    w, y = np.zeros(A.shape[0]), []
    for a in x:
        y.append(C @ w + D * a)
        w = A @ w + B * a
    np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("damper_lag", [False, True])
def test_model_is_the_exact_discretisation_of_the_corner(damper_lag):
    """One step of the model against solve_ivp of eq. 10 with the track linear over the step."""
    m = _model(n_preview=3, damper_lag=damper_lag)
    q, act = CORNER, ActuatorParams()
    b_s, c = q.secondary_damping_N_s_per_m, m.damping_N_s_per_m
    m_p, m_s, k_s, k_m = q.primary_mass_kg, q.secondary_mass_kg, q.secondary_stiffness_N_per_m, \
        q.magnetic_stiffness_N_per_m
    x0 = np.array([1e-3, 0.05, -2e-3, 0.02, 800.0] + ([-300.0] if damper_lag else []))
    d1, a = 1.5e-3, 0.4
    v0 = x0[3] - x0[1]

    def rhs(t, y):
        z_p, vp, z_s, vs, F = y[:5]
        z_t = d1 * t / DT  # relative to the track now
        v = vs - vp
        F_b = (b_s * v + y[5]) if damper_lag else c * v
        dF = (a * act.force_limit_N - F) / act.time_constant_s
        F_k = k_s * (z_s - z_p)
        out = [vp, (F_k + F_b + k_m * (z_t - z_p) + F) / m_p, vs, -(F_k + F_b + F) / m_s, dF]  # eq. 10a, 10b
        if damper_lag:
            out.append(((c - b_s) * v0 - y[5]) / act.damper_time_constant_s)
        return out

    sol = scipy.integrate.solve_ivp(rhs, (0, DT), x0, rtol=1e-11, atol=1e-14, method="DOP853")
    y1 = sol.y[:, -1].copy()
    y1[[0, 2]] -= d1  # the new reference: the track under the corner one step later
    X0 = np.concatenate([x0, np.zeros(m.n_filter), [d1, 2e-3, 2.5e-3]])
    X1 = m.A @ X0 + m.B[:, 0] * a
    np.testing.assert_allclose(X1[:m.n_mech], y1, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(X1[m.preview], [2e-3 - d1, 2.5e-3 - d1, 2.5e-3 - d1])  # shift, hold at the end


def test_preview_lqr_average_cost_is_the_riccati_prediction():
    """trace(P W): exactly (Lyapunov) and by simulating the loop under the disturbance model."""
    m = _model(n_preview=10)
    d = preview_lqr_design(m)
    K = d.K
    A_cl = m.A - m.B @ K
    sigma = 1e-3
    W = sigma**2 * np.outer(m.G, m.G)
    Sigma = scipy.linalg.solve_discrete_lyapunov(A_cl, W)
    Q_cl = m.Q - m.S @ K - K.T @ m.S.T + K.T @ m.R @ K  # stage cost of u = −K X
    exact = float(np.trace(Q_cl @ Sigma))
    assert d.average_cost(sigma) == pytest.approx(exact, rel=1e-8)
    # Monte Carlo: 64 independent chains, 6000 steps after a burn-in; the chains' spread gives the error
    rng = np.random.default_rng(0)
    chains, steps, burn = 64, 6000, 500
    X = np.zeros((chains, m.n))
    costs = np.zeros(chains)
    for k in range(burn + steps):
        a = -(X @ K[0])
        if k >= burn:
            costs += m.stage_cost(X, a)
        X = X @ m.A.T + a[:, None] * m.B[:, 0] + sigma * rng.standard_normal(chains)[:, None] * m.G
    per_chain = costs / steps
    err = per_chain.std(ddof=1) / np.sqrt(chains)
    assert abs(per_chain.mean() - exact) < 4 * err
    assert err < 0.05 * exact  # the check means something


def test_preview_lowers_the_riccati_cost():
    costs = [preview_lqr_design(_model(n)).average_cost(1e-3) for n in (0, 5, 20)]
    assert costs[0] > costs[1] > costs[2]


def _mpc(env, **kw):
    return MPC(env, **{"effort_weight": 0.2, "travel_weight": 10.0, **kw})


@pytest.fixture(scope="module")
def quarter_env():
    return gym.make(QUARTER, observe="state", preview_s=0.05)


def test_unconstrained_mpc_first_move_is_the_lqr(quarter_env):
    lqr = PreviewLQR(quarter_env)
    for H in (5, 40):
        mpc = _mpc(quarter_env, horizon_steps=H)
        np.testing.assert_allclose(mpc.design.K, lqr.K, rtol=1e-12)
        X0 = np.random.default_rng(H).normal(size=mpc.model.n) * 1e-5  # small: no constraint active
        U, _, ok = mpc.solve(X0)
        assert ok and np.all(np.abs(U) < 0.5)
        assert U[0] == pytest.approx(float(-(X0 @ lqr.K[0])), rel=1e-4, abs=1e-7)
        # the condensed cost is the MPC's cost summed along the prediction
        qp = mpc.qp
        Uc = np.linspace(-0.3, 0.2, H)
        XH = qp.Phi[H] @ X0 + qp.Gamma[H] @ Uc
        J = qp.cost(Uc, X0) + XH @ mpc.design.P @ XH
        J0 = qp.cost(np.zeros(H), X0) + (qp.Phi[H] @ X0) @ mpc.design.P @ (qp.Phi[H] @ X0)
        assert J - J0 == pytest.approx(0.5 * Uc @ qp.hessian @ Uc + qp.q(X0) @ Uc, rel=1e-8)


def test_mpc_first_move_matches_a_dense_qp_with_active_constraints(quarter_env):
    """OSQP's plan on the condensed QP is the optimum of the uncondensed one (states as variables).

    A KKT solve of the uncondensed QP (dense, scipy) on the active set, then the certificate of
    optimality of a convex QP: primal feasibility of every constraint and multipliers of the
    right sign on the active ones.
    """
    H = 5
    probe = _mpc(quarter_env, horizon_steps=H)
    m, P = probe.model, probe.design.P
    rng = np.random.default_rng(5)
    X0 = rng.normal(size=m.n) * 1e-2  # centimetres and cm/s: the actuator saturates
    X0[m.filter] = 0.0
    X0[4] = 3e3 * rng.normal()  # F_a [N]
    # a travel bound 0.2 mm inside what the box-constrained plan reaches at its last steps, so both bind
    free = _mpc(quarter_env, horizon_steps=H, travel_bound_m=1.0)
    U_box, _, ok = free.solve(X0)
    assert ok and np.sum(np.abs(np.abs(U_box) - 1.0) < 1e-4) >= 1  # the actuator bound is active
    qp = free.qp
    travel = np.array([m.travel_row @ (qp.Phi[j] @ X0 + qp.Gamma[j] @ U_box) for j in range(1, H + 1)])
    assert np.argmax(np.abs(travel)) >= 3  # where the actuator can still move it
    bound = np.max(np.abs(travel)) - 2e-4
    mpc = _mpc(quarter_env, horizon_steps=H, travel_bound_m=bound)
    U, _, ok = mpc.solve(X0)
    assert ok

    # the uncondensed QP in z = [u_0 … u_{H-1}, X_1 … X_H]: ½ zᵀ Hz z + fᵀ z, E z = e (dynamics)
    n = m.n
    nz = H + H * n
    iu = lambda j: j  # noqa: E731
    ix = lambda j: slice(H + (j - 1) * n, H + j * n)  # noqa: E731 - X_j, j = 1…H
    Hz = np.zeros((nz, nz))
    f = np.zeros(nz)
    Q, S, R = m.Q, m.S[:, 0], float(m.R[0, 0])
    Hz[0, 0] += 2 * R
    f[0] += 2 * S @ X0
    for j in range(1, H):
        Hz[ix(j), ix(j)] += 2 * Q
        Hz[ix(j), iu(j)] += 2 * S
        Hz[iu(j), ix(j)] += 2 * S
        Hz[iu(j), iu(j)] += 2 * R
    Hz[ix(H), ix(H)] += 2 * P
    E = np.zeros((H * n, nz))
    e = np.zeros(H * n)
    for j in range(H):
        rows = slice(j * n, (j + 1) * n)
        E[rows, ix(j + 1)] = np.eye(n)
        E[rows, iu(j)] = -m.B[:, 0]
        if j == 0:
            e[rows] = m.A @ X0
        else:
            E[rows, ix(j)] = -m.A
    # inequalities g z ≤ h: u_j ≤ 1, −u_j ≤ 1, ±travel(X_j) ≤ bound
    G, h = [], []
    for j in range(H):
        for sgn in (1.0, -1.0):
            g = np.zeros(nz)
            g[iu(j)] = sgn
            G.append(g)
            h.append(1.0)
    for j in range(1, H + 1):
        for sgn in (1.0, -1.0):
            g = np.zeros(nz)
            g[ix(j)] = sgn * m.travel_row
            G.append(g)
            h.append(bound)
    G, h = np.array(G), np.array(h)
    Xs = [qp.Phi[j] @ X0 + qp.Gamma[j] @ U for j in range(1, H + 1)]
    z_osqp = np.concatenate([U] + Xs)
    active = np.flatnonzero(G @ z_osqp > h - 1e-6)
    assert np.any(active < 2 * H) and np.any(active >= 2 * H)  # both kinds of constraint bind
    Ea = np.vstack([E, G[active]])
    ea = np.concatenate([e, h[active]])
    kkt = np.block([[Hz, Ea.T], [Ea, np.zeros((Ea.shape[0], Ea.shape[0]))]])
    sol = scipy.linalg.solve(kkt, np.concatenate([-f, ea]))
    z, mu = sol[:nz], sol[nz + H * n:]
    assert np.all(G @ z <= h + 1e-9)  # primal feasible
    assert np.all(mu >= -1e-9 * np.abs(mu).max())  # dual feasible: the active set is optimal
    np.testing.assert_allclose(U, z[:H], rtol=0, atol=1e-4)
    assert U[0] == pytest.approx(z[0], abs=1e-4)
    assert np.max(np.abs(U - U_box)) > 1e-2  # the travel bound changed the plan


def test_closed_loops_run_a_full_pod_episode():
    lqr = rollout(PreviewLQR(gym.make(POD, observe="state", preview_s=0.5)), POD, {}, "roughness", [1_000_000])
    mpc_ctrl = MPC(gym.make(POD, observe="state", preview_s=0.5))
    mpc = rollout(mpc_ctrl, POD, {}, "roughness", [1_000_000])
    for recs in (lqr, mpc):
        m = episode_metrics(recs[0])
        assert m.termination == "time_limit" and recs[0].length == 1000
        assert m.max_suspension_travel_m < 0.03
        assert m.wk_rms_m_s2 < 0.6  # passive ~2.2, the default lqr ~0.9
    assert mpc_ctrl.fallbacks == 0 and len(mpc_ctrl.solve_times_s) == 1000


def test_quarter_and_preview_options():
    env = gym.make(QUARTER, observe="state", preview_s=0.2)
    ctrl = PreviewLQR(env, preview_s=0.1)
    assert ctrl.env_overrides == {"preview_s": 0.2} and ctrl.model.preview_steps == 20  # reads the env's layout
    m = episode_metrics(rollout(ctrl, QUARTER, {}, "roughness", [1_000_000])[0])
    assert m.termination == "time_limit"
    ideal = PreviewLQR(gym.make(QUARTER, observe="state", preview_s=0.1, actuators="ideal"))
    assert ideal.model.mech_states == ("gap_dev", "zdot_p", "z_s_minus_z_t", "zdot_s")  # no lags
    m = episode_metrics(rollout(ideal, QUARTER, {"actuators": "ideal"}, "roughness", [1_000_000])[0])
    assert m.termination == "time_limit" and m.wk_rms_m_s2 < 1.0
    with pytest.raises(ValueError, match="preview"):
        PreviewLQR(env, preview_s=0.5)
    with pytest.raises(ValueError, match="observe='state'"):
        PreviewLQR(gym.make(QUARTER, preview_s=0.1))
    with pytest.raises(ValueError, match="unknown option"):
        PreviewLQR(env, bogus=1.0)
    with pytest.raises(ValueError, match="damper"):
        PreviewLQR(env, damper="free")


@pytest.mark.parametrize("cls", [PreviewLQR, MPC])
def test_batched_predict_equals_per_env_predict(cls):
    kw = dict(observe="state", preview_s=0.1)
    venv = gym.make_vec(POD, num_envs=3, vectorization_mode="vector_entry_point", **kw)
    batched = cls(venv)
    singles = [cls(venv) for _ in range(3)]
    obs, _ = venv.reset(seed=[1_000_000, 1_000_001, 1_000_002])
    start = np.ones(3, dtype=bool)
    for _ in range(60):
        act, _ = batched.predict(obs, episode_start=start)
        for i, s in enumerate(singles):
            a_i, _ = s.predict(obs[i], episode_start=bool(start[i]))
            np.testing.assert_allclose(act[i], a_i, rtol=0, atol=1e-6)
        obs, _, term, trunc, _ = venv.step(act)
        start = term | trunc
    venv.close()


def test_register_declares_the_env_it_needs():
    from hyperloop_env import plugins

    from baselines import mpc

    preview_control.register()
    mpc.register()
    for name in ("preview_lqr", "mpc"):
        e = plugins.controller_entry(name)
        assert e.observe == "state" and dict(e.env_overrides) == {"preview_s": 0.5}
        ctrl = e.factory(gym.make(POD, observe="state", preview_s=0.5))
        assert ctrl.observe == "state" and ctrl.env_overrides == {"preview_s": 0.5}


def test_a_faster_damper_never_makes_preview_lqr_worse():
    """The predictive damper's lead scales with the damper's time constant (exactly 2.5 steps at 10 Hz): with a
    fixed 2.5 steps a 100 Hz damper made preview_lqr worse than a 10 Hz one (0.506 against 0.479 m/s²), which
    the hardware study's sanity check found."""
    from baselines.preview_control import DEFAULT_DAMPER_LEAD_STEPS, PreviewLQR, damper_lead_steps_for
    from hyperloop_env.benchmark.engine import evaluate_pair

    assert damper_lead_steps_for(10.0) == DEFAULT_DAMPER_LEAD_STEPS == 2.5
    wk = []
    for bw in (10.0, 100.0):
        kw = {"actuators": {"mode": "physical", "damper_bandwidth_hz": bw}, "episode_s": 2.0, "observe": "state",
              "preview_s": 0.5}
        env = gym.make(hyperloop_env.POD_ID, **kw)
        ctrl = PreviewLQR(env)
        env.close()
        assert ctrl.options["damper_lead_steps"] == pytest.approx(2.5 * 10.0 / bw)
        ms, _ = evaluate_pair(ctrl, "p", hyperloop_env.POD_ID, kw, "roughness", [8500000, 8500001], in_worker=False)
        wk.append(np.mean([m.wk_rms_m_s2 for m in ms]))
    assert wk[1] <= wk[0], wk
