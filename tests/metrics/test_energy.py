"""The energy balance the evaluator's power metrics enter, closed over an episode of the pod.

Work of the actuator + work of the guideway (its motion against the magnetic force) + work of the
drag/propulsion moment on the pitch + the work of the speed-dependent lift (∂U_m/∂t) = damper
dissipation + change of the stored energy (vertical kinetic, secondary springs, magnetic
potential). Integrated on the physics' own trajectory: the compiled RK4 stepper
(:func:`hyperloop_env.model.stepping.pod_step`) run at a substep 1/8 of the env's, the commands
held over each 5 ms control step as the env holds them; checked against ``solve_ivp``. Then the
physics' step-mean power signals at the env's own step against those exact works, and the
evaluator's power metrics built on them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hyperloop_env  # noqa: F401  (registers the envs)
from hyperloop_env.metrics.evaluation import episode_metrics, power_metrics, rollout
from hyperloop_env.model import kernel_row as kr
from hyperloop_env.model import physics as ph
from hyperloop_env.model import track as trk
from hyperloop_env.model.params import ActuatorParams, VehicleParams
from hyperloop_env.model.stepping import pod_derivative, pod_step

DT = 0.005  # the env's control step
FINE = 16  # fine steps per control step (the env's RK4 takes 4)
T_S = 0.6


class _Policy:
    """Random held commands in [-1, 1] on both channels of both corners (the actuator does work both ways)."""

    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        n = np.asarray(obs).shape[0]
        return self.rng.uniform(-1, 1, size=(n, 4)).astype(np.float32), None


def _fine_run(seed=3, speed=150.0):
    """The fine trajectory and its per-sample forces: a dict of arrays over the N+1 fine instants."""
    v = VehicleParams()
    act = ActuatorParams()
    p = kr.pod_param_vector(v, act)
    track = trk.roughness(np.random.default_rng(seed), speed * T_S * 1.2 + 30, roughness_A_m=1e-6, speed_m_s=speed)
    rng = np.random.default_rng(seed + 1)
    n_ctrl = int(round(T_S / DT))
    actions = rng.uniform(-1, 1, size=(n_ctrl, 4))
    y = np.zeros((1, 12))
    y[0, 1] = speed
    sig = np.zeros((1, ph.n_signals(2)))
    h = DT / FINE
    # the signals of the initial state (a zero-length step), as the env's reset computes them
    _, sig = pod_step(y.copy(), speed, 0.0, np.zeros(4), p, track, 0.0, 1, signals=sig)
    ys, sigs = [y[0].copy()], [sig[0].copy()]
    for k in range(n_ctrl):
        for _ in range(FINE):
            y, sig = pod_step(y, speed, 0.0, actions[k], p, track, h, 1, signals=sig)
            ys.append(y[0].copy())
            sigs.append(sig[0].copy())
    return dict(p=p, track=track, actions=actions, y=np.array(ys), sig=np.array(sigs), h=h, speed=speed)


def _energy_terms(run):
    p, y, sig, h = run["p"], run["y"], run["sig"], run["h"]
    L2 = 0.5 * p[kr.P_L]
    nc = ph.N_CSIG
    V = y[:, 1]
    lift_v = p[kr.P_LL] * V * V / (V * V + p[kr.P_BETA] ** 2)
    alpha = p[kr.P_ALPHA]

    def trap(f):
        return float(np.sum(0.5 * (f[1:] + f[:-1])) * h)

    def stieltjes(f, x):  # ∫ f dx along the trajectory
        return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(x)))

    E_stored = 0.5 * p[kr.P_MS] * y[:, 3] ** 2 + 0.5 * p[kr.P_I] * y[:, 5] ** 2
    W_act = W_track = W_damp = W_lift = 0.0
    for c, sgn in enumerate((1.0, -1.0)):
        o = c * nc
        ip = 6 + 2 * c
        z_p, v_p = y[:, ip], y[:, ip + 1]
        z_s = y[:, 2] + sgn * L2 * y[:, 4]
        gap = sig[:, o + ph.S_GAP]
        z_t = sig[:, o + ph.S_TRACK]
        F_m = lift_v * np.exp(-alpha * gap) - p[kr.P_W]  # eq. 1a about the balanced weight
        # U_m(gap, V) = lift_v(V)/α e^(−α gap) + W gap, so that F_m = −∂U_m/∂z_p
        U_m = lift_v / alpha * np.exp(-alpha * gap) + p[kr.P_W] * gap
        U_m -= lift_v[0] / alpha * math.exp(-alpha * p[kr.P_H0]) + p[kr.P_W] * p[kr.P_H0]
        E_stored = E_stored + 0.5 * p[kr.P_MP] * v_p**2 + 0.5 * p[kr.P_KS] * (z_s - z_p) ** 2 + U_m
        W_act += trap(sig[:, o + ph.S_POWER])  # F_a (ż_p − ż_s)
        W_damp += trap(sig[:, o + ph.S_DAMP] * sig[:, o + ph.S_TRAVEL_RATE])  # F_b (ż_s − ż_p), dissipated
        W_track += stieltjes(F_m, z_t)  # the guideway moving under the magnet: ∫ F_m ż_t dt
        W_lift += stieltjes(np.exp(-alpha * gap) / alpha, lift_v)  # ∂U_m/∂t at the gap held
    vo = 2 * nc
    moment = p[kr.P_H] * (sig[:, vo + 6] - sig[:, vo + 5])  # H (P − drag) on the pitch
    W_pitch = trap(moment * y[:, 5])
    return dict(E=E_stored, W_act=W_act, W_track=W_track, W_damp=W_damp, W_lift=W_lift, W_pitch=W_pitch)


@pytest.fixture(scope="module")
def run():
    return _fine_run()


def test_energy_balance_closes_within_one_percent(run):
    e = _energy_terms(run)
    dE = e["E"][-1] - e["E"][0]
    inflow = e["W_act"] + e["W_track"] + e["W_pitch"] + e["W_lift"]
    residual = inflow - e["W_damp"] - dE
    scale = max(abs(e["W_act"]), abs(e["W_track"]), e["W_damp"])
    assert e["W_damp"] > 0  # the damper dissipates
    assert abs(e["W_act"]) > 0.05 * e["W_damp"]  # the actuator's share is not negligible in this run
    assert abs(residual) < 0.01 * scale, e
    # and the balance is not closed by the small terms: leaving out the actuator's work opens it
    assert abs(residual - e["W_act"]) > 0.05 * scale


def test_fine_trajectory_matches_solve_ivp(run):
    """The RK4 trajectory the balance uses is the ODE's (DOP853 at tight tolerances), state by state."""
    p, track, actions = run["p"], run["track"], run["actions"]
    taud = p[kr.P_TAUD]
    y = np.zeros(12)
    y[1] = run["speed"]
    u = np.zeros(2)  # realised damper commands (their lag is exact for a held command)
    fine = run["y"]
    n_check = 40  # 0.2 s is enough to compare trajectories that separate slowly
    for k in range(n_check):
        F = actions[k, [0, 2]] * p[kr.P_FMAX]
        uc = actions[k, [1, 3]] * p[kr.P_DRANGE]
        u0 = u.copy()

        def rhs(t, s, F=F, uc=uc, u0=u0):
            ud = uc + (u0 - uc) * math.exp(-t / taud)
            return pod_derivative(s, run["speed"], 0.0, F, ud, p, track)

        sol = solve_ivp(rhs, (0.0, DT), y, method="DOP853", rtol=1e-10, atol=1e-13)
        y = sol.y[:, -1]
        u = uc + (u0 - uc) * math.exp(-DT / taud)
    ref = fine[n_check * FINE]
    scale = np.max(np.abs(fine[: n_check * FINE + 1]), axis=0)
    err = np.abs(y - ref)[2:] / scale[2:]  # the vertical states (the surge position is ~30 m)
    assert np.max(err) < 1e-4, err


def test_step_means_at_the_env_resolution(run):
    """The physics' step-mean powers at the env's own step (5 ms, 4 RK4 substeps), summed over the episode,
    against the exact works of the fine run; the end-of-step samples (``actuator_power_W``) are not."""
    p, track, actions = run["p"], run["track"], run["actions"]
    y = np.zeros((1, 12))
    y[0, 1] = run["speed"]
    _, sig = pod_step(y.copy(), run["speed"], 0.0, np.zeros(4), p, track, 0.0, 1)
    nc = ph.N_CSIG
    acc = np.zeros(4)
    samples = 0.0
    for k in range(actions.shape[0]):
        y, sig = pod_step(y, run["speed"], 0.0, actions[k], p, track, DT, 4, signals=sig)
        s = sig[0]
        acc += DT * np.array([s[ph.S_POWER_MEAN] + s[nc + ph.S_POWER_MEAN],
                              s[ph.S_ABS_POWER_MEAN] + s[nc + ph.S_ABS_POWER_MEAN],
                              s[ph.S_DAMP_POWER_MEAN] + s[nc + ph.S_DAMP_POWER_MEAN], 0.0])
        samples += DT * (abs(s[ph.S_POWER]) + abs(s[nc + ph.S_POWER]))
    fine = run["sig"]
    h = run["h"]

    def trap(x):
        return float(np.sum(0.5 * (x[1:] + x[:-1])) * h)

    exact_signed = trap(fine[:, ph.S_POWER] + fine[:, nc + ph.S_POWER])
    exact_abs = trap(np.abs(fine[:, ph.S_POWER]) + np.abs(fine[:, nc + ph.S_POWER]))
    exact_damp = trap(fine[:, ph.S_DAMP] * fine[:, ph.S_TRAVEL_RATE]
                      + fine[:, nc + ph.S_DAMP] * fine[:, nc + ph.S_TRAVEL_RATE])
    assert acc[0] == pytest.approx(exact_signed, rel=0.01)
    assert acc[1] == pytest.approx(exact_abs, rel=0.01)
    assert acc[2] == pytest.approx(exact_damp, rel=0.01)
    # the end-of-step samples on this random command: measurably off (why the step means exist)
    assert abs(samples / exact_abs - 1) > 0.03


def test_evaluator_power_metrics():
    """The evaluator's power metrics on an env rollout (a random controller): pod totals of the env's step means."""
    recs = rollout(_Policy(0), "hyperloop_env/HyperloopPod-v1", {"episode_s": 1.0}, "roughness", [11], name="random")
    m = episode_metrics(recs[0])
    s = recs[0].signals
    assert m.mean_damper_power_W > 0
    assert m.mean_actuator_abs_power_W >= abs(m.mean_actuator_signed_power_W) > 0
    assert m.peak_actuator_power_W >= m.mean_actuator_power_W
    np.testing.assert_allclose(m.mean_actuator_abs_power_W, np.mean(np.sum(s["actuator_abs_power_mean_W"], axis=1)))
    np.testing.assert_allclose(m.mean_damper_power_W, np.mean(np.sum(s["damper_power_mean_W"], axis=1)))
    speed = float(np.mean(s["speed_m_s"]))
    assert speed == pytest.approx(150.0, rel=0.01)
    assert m.actuator_energy_J_per_km == pytest.approx(1000 * m.mean_actuator_abs_power_W / speed, rel=1e-12)


def test_power_metrics_nan_without_signals():
    from hyperloop_env.metrics.evaluation import EpisodeRecord

    rec = EpisodeRecord("x", "roughness", 0, DT, {"actuator_power_W": np.zeros((0, 2))}, np.zeros(0), np.zeros(0),
                        None)
    assert all(math.isnan(v) for v in power_metrics(rec).values())


def test_passive_pod_does_no_actuator_work():
    class Zero:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((np.asarray(obs).shape[0], 4), np.float32), None

    m = episode_metrics(rollout(Zero(), "hyperloop_env/HyperloopPod-v1", {"episode_s": 0.5}, "roughness", [5])[0])
    assert m.mean_actuator_power_W == 0 and m.peak_actuator_power_W == 0 and m.actuator_energy_J_per_km == 0
    assert m.mean_actuator_abs_power_W == 0 and m.mean_actuator_signed_power_W == 0
    assert m.mean_damper_power_W > 0
