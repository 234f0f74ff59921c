"""The clairvoyant QP: its objective is the evaluator's Wk, its sequential iterate is dissipative, its relaxed
optimum lies below every controller's Wk on the same track, and its replay on the nonlinear env."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from baselines.clairvoyant import clairvoyant, clairvoyant_model, episode_track, replay
from hyperloop_env import POD_ID
from hyperloop_env.metrics import criteria
from hyperloop_env.model import track as trk
from hyperloop_env.model.params import VehicleParams

SEED = 8_700_000
KW = {"episode_s": 0.5}


def _heights(T, seed=0, V=150.0, dt=0.005):
    tr = trk.roughness(np.random.default_rng(seed), V * T * dt * 1.1 + 30, roughness_A_m=1e-6, speed_m_s=V)
    L2 = 0.5 * VehicleParams().spacing_m
    x = V * dt * np.arange(T + 1)
    return np.stack([tr.elevation(x + L2), tr.elevation(x - L2)], axis=1)


def _corner_acc(model, X, dt):
    rows = np.zeros((2, model.n))
    rows[:, 1] = 1.0
    L2 = 0.5 * VehicleParams().spacing_m
    rows[0, 3], rows[1, 3] = L2, -L2
    return np.diff(X @ rows.T, axis=0) / dt


def test_objective_is_the_evaluators_wk():
    """The augmented Wk filter states give exactly scipy's sosfilt of the model's mean accelerations from rest."""
    m = clairvoyant_model()
    T = 300
    H = _heights(T)
    d = np.hstack([H[:-1], np.diff(H, axis=0)])
    a = np.random.default_rng(1).uniform(-1, 1, (T, 4))
    X, Y = m.simulate(a, d)
    acc = _corner_acc(m, X, m.dt_s)
    wk = criteria.weighted_rms(acc.T, 1.0 / m.dt_s, kind="wk")
    np.testing.assert_allclose(np.sqrt(np.mean(Y**2, axis=0)), wk, rtol=1e-9)


@pytest.fixture(scope="module")
def episode():
    return episode_track(POD_ID, KW, "roughness", SEED)


@pytest.fixture(scope="module")
def solutions(episode):
    heights, vehicle, act, dt, travel, floor = episode
    rel = clairvoyant(heights, vehicle, act, dt, mode="relaxed", travel_limit_m=travel, gap_floor_m=floor)
    seq = clairvoyant(heights, vehicle, act, dt, mode="sequential", iterations=3, travel_limit_m=travel,
                      gap_floor_m=floor)
    return rel, seq


def test_sequential_is_dissipative_and_never_worse_than_passive(episode, solutions):
    heights, vehicle, act, dt, *_ = episode
    _, seq = solutions
    m = clairvoyant_model(vehicle, act, dt)
    assert seq.history[0] > seq.wk_rms_m_s2  # the passive run first, then better
    assert seq.wk_rms_m_s2 == min(seq.history) and seq.iterations >= 1
    X = seq.states[1:]
    v = X @ m.v_rows.T
    u = X[:, list(m.ud_index)]
    F = m.b_s * v + u  # the damper's force, the realised command inside the band: no projection needed
    lo, hi = np.minimum(m.c_min * v, m.c_max * v), np.maximum(m.c_min * v, m.c_max * v)
    tol = 2e-3 * np.max(np.abs(F))  # OSQP's tolerance
    assert np.all(F >= lo - tol) and np.all(F <= hi + tol)
    assert np.all(np.abs(seq.actions) <= 1.0)


def test_bound_is_below_every_controller_on_the_same_track(solutions, monkeypatch):
    """The relaxed QP's Wk (the lower bound) below passive, lqg and mpc on the same episode; the sequential one
    (feasible) below passive. (The relaxed bound is nearly vacuous, docs/hardware_study.md: this holds by a wide
    margin; the sequential iterate is the informative number.)"""
    import baselines  # noqa: F401
    from hyperloop_env.benchmark.engine import evaluate_pair

    rel, seq = solutions
    monkeypatch.setenv("HYPERLOOP_ENV_LQR_AUTOTUNE", "0")  # lqg at its defaults: no tuning run inside a test
    wk = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name in ("passive", "lqg", "mpc"):
            ms, _ = evaluate_pair(name, name, POD_ID, KW, "roughness", [SEED], None)
            wk[name] = ms[0].wk_rms_m_s2
    assert rel.wk_rms_m_s2 < min(wk.values()), (rel.wk_rms_m_s2, wk)
    assert rel.wk_rms_m_s2 <= seq.wk_rms_m_s2
    assert seq.wk_rms_m_s2 < wk["passive"]


def test_replay_on_the_nonlinear_env(solutions):
    """The sequential QP's actions played open loop: the nonlinear env's Wk within the linearisation gap of the QP's."""
    _, seq = solutions
    m = replay(seq.actions, POD_ID, KW, "roughness", SEED, "clairvoyant")
    assert m.termination == "time_limit"
    gap = m.wk_rms_m_s2 / seq.wk_rms_m_s2 - 1
    assert abs(gap) < 0.35, gap  # measured +5 … +32 % on the quick grid's 1 s episodes


def test_bad_inputs():
    with pytest.raises(ValueError, match="mode"):
        clairvoyant(_heights(10), mode="exact")
    with pytest.raises(ValueError, match="heights_m"):
        clairvoyant(np.zeros((5, 3)))
    from hyperloop_env.model.params import ActuatorParams

    with pytest.raises(ValueError, match="physical"):
        clairvoyant_model(actuators=ActuatorParams(mode="ideal"))


# --- the hindsight controller against the references on the same track (issue 23, point 5) -------------------------

#: the tolerance of "the clairvoyant is at or below every reference": 2 % of the reference's Wk (the sequential
#: QPs stop at OSQP's 1e-3 and their chain at rtol 1e-3; a genuine defeat, as the open-loop replay's at 50 kN
#: before the closed loop, was 40 % and more)
SANITY_RTOL = 0.02
SANITY_POINTS = {"default": {}, "50kN_200Hz": {"physical_force_limit_N": 50_000.0, "bandwidth_hz": 200.0}}


@pytest.mark.parametrize("point", sorted(SANITY_POINTS))
def test_clairvoyant_is_below_every_reference_on_the_same_track(point, monkeypatch):
    """The closed-loop-replayed clairvoyant (the sequential QPs from the passive run's and the best reference's
    signs, realised on the nonlinear env with the deviation feedback) at or below lqg, preview_lqr and mpc on the
    same 1 s track, at the default hardware and at 50 kN / 200 Hz; and the relaxed QP (the lower bound) below the
    sequential one. Fails if the hindsight controller loses to a reference by more than SANITY_RTOL."""
    import baselines  # noqa: F401
    from baselines.clairvoyant import hindsight_controller
    from hyperloop_env.benchmark.engine import evaluate_pair

    monkeypatch.setenv("HYPERLOOP_ENV_LQR_AUTOTUNE", "0")  # lqg at its defaults: no tuning run inside a test
    kw = {"episode_s": 1.0, "actuators": {"mode": "physical", **SANITY_POINTS[point]}}
    wk, recs = {}, {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name in ("lqg", "preview_lqr", "mpc"):
            ms, rr = evaluate_pair(name, name, POD_ID, kw, "roughness", [SEED], None)
            assert ms[0].termination == "time_limit"
            wk[name], recs[name] = ms[0].wk_rms_m_s2, rr[0]
        best = min(wk, key=wk.get)
        hc = hindsight_controller(POD_ID, kw, "roughness", SEED, start_records={best: recs[best]}, iterations=8)
    m = hc["metrics"]
    assert m.termination == "time_limit"
    for name, w in wk.items():
        assert m.wk_rms_m_s2 <= w * (1 + SANITY_RTOL), (point, m.wk_rms_m_s2, wk, hc["replays"])
    heights, vehicle, act, dt, travel, floor = episode_track(POD_ID, kw, "roughness", SEED)
    rel = clairvoyant(heights, vehicle, act, dt, mode="relaxed", travel_limit_m=travel, gap_floor_m=floor)
    # the relaxed QP's own optimum (OSQP's objective): its actions simulated on the model drift from the QP's
    # states over the horizon at OSQP's tolerance and are no bound there (baselines/clairvoyant/)
    assert rel.objective_wk_rms_m_s2 <= hc["best_qp_wk_rms_m_s2"], (rel.objective_wk_rms_m_s2,
                                                                     hc["best_qp_wk_rms_m_s2"])


def test_closed_loop_with_no_feedback_is_the_open_loop_replay(solutions, episode):
    """The tracking replay's state from the observation is the model's (K = 0 leaves the plan's actions as they
    are: the same episode as the open-loop replay), and the feedback closes the linearisation gap on this track."""
    from baselines.clairvoyant import replay_closed_loop, tracking_gain

    _, seq = solutions
    _, vehicle, act, dt, *_ = episode
    m = clairvoyant_model(vehicle, act, dt)
    ol = replay(seq.actions, POD_ID, KW, "roughness", SEED, "open")
    k0, _ = replay_closed_loop(seq, m, POD_ID, KW, "roughness", SEED, "k0", vehicle.spacing_m,
                               act.damper_time_constant_s, K=np.zeros((2, m.n)))
    assert k0.wk_rms_m_s2 == pytest.approx(ol.wk_rms_m_s2, rel=1e-6)
    cl, _ = replay_closed_loop(seq, m, POD_ID, KW, "roughness", SEED, "cl", vehicle.spacing_m,
                               act.damper_time_constant_s, K=tracking_gain(m, effort_weight=0.1, travel_weight=1.0))
    assert cl.termination == "time_limit"
    assert abs(cl.wk_rms_m_s2 / seq.wk_rms_m_s2 - 1) < 0.35
